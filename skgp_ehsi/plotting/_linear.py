"""Figures of an identified model's step and linear behaviour: Bode plots of its
linearisations, its static characteristic, its response to an input step against the linear
prediction, and its answer to a measured record's steps."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ._base import as_text, new_axes, panel_result, with_unit

__all__ = ["plot_bode", "plot_measured_steps", "plot_static_gain", "plot_step_response"]


def plot_bode(linearizations: Any, *, input: int = 0, frequencies: Any = None,
              labels: Sequence[str] | None = None, ax: Any = None):
    """Magnitude [dB] and phase [deg] of one or several linearisations, against frequency.

    Parameters
    ----------
    linearizations : Linearization or sequence of them
        From :meth:`~skgp_ehsi.GPSystemIdentifier.linearize`, for example at several
        operating points.
    input : int, default=0
        The input whose transfer to the output is drawn.
    frequencies : array-like, optional
        Angular frequencies [rad/s]; default 400 points from 1e-3 of the Nyquist frequency to
        just below it.
    labels : sequence of str, optional
        One per linearisation; default its operating input and output.
    ax : two matplotlib Axes, optional

    Returns
    -------
    axes : ndarray of two Axes

    Examples
    --------
    >>> import numpy as np
    >>> from skgp_ehsi.dynamics import Linearization
    >>> first_order = Linearization(np.array([[0.9]]), np.array([[0.1]]), np.eye(1),
    ...                             np.zeros((1, 1)), 0.01, ["y"], ["u"], 0.0, np.zeros(1))
    >>> magnitude, phase = plot_bode(first_order)
    >>> magnitude.get_ylabel()
    'magnitude [dB]'
    >>> import matplotlib.pyplot as plt; plt.close(magnitude.figure)
    """
    if not isinstance(linearizations, Sequence):
        linearizations = [linearizations]
    if labels is not None and len(labels) != len(linearizations):
        raise ValueError(f"labels must hold one label per linearisation "
                         f"({len(linearizations)}), got {len(labels)}.")
    magnitude_ax, phase_ax = new_axes(ax, 2, figsize=(7.0, 5.0))
    for k, linear in enumerate(linearizations):
        nyquist = np.pi / linear.dt
        w = (np.logspace(np.log10(1e-3 * nyquist), np.log10(0.999 * nyquist), 400)
             if frequencies is None else np.asarray(frequencies, dtype=float))
        response = linear.frequency_response(w, input=input)
        label = labels[k] if labels is not None else (
            f"u = {np.array2string(linear.inputs, precision=3)}, y = {linear.output:.3g}")
        with np.errstate(divide="ignore"):
            magnitude_ax.semilogx(w, 20 * np.log10(np.abs(response)), label=label)
        phase_ax.semilogx(w, np.degrees(np.unwrap(np.angle(response))), label=label)
    magnitude_ax.set_ylabel("magnitude [dB]")
    phase_ax.set_ylabel("phase [deg]")
    phase_ax.set_xlabel("frequency [rad/s]")
    magnitude_ax.set_title("Linearised model: frequency response")
    magnitude_ax.legend(fontsize="small")
    for axis in (magnitude_ax, phase_ax):
        axis.grid(True, which="both", alpha=0.3)
    return panel_result([magnitude_ax, phase_ax])


def plot_static_gain(model: Any, inputs: Any, *, output: int = 0, input: int = 0,
                     held: Any = None, search: tuple[float, float] | None = None,
                     ax: Any = None, quantity: str = "output", unit: str | None = None):
    """The equilibria of a fitted identifier against one constant input: its static curve.

    Each input value's every equilibrium is drawn, the stable ones filled and the unstable
    ones hollow (a bistable model shows both branches).

    Parameters
    ----------
    model : fitted GPSystemIdentifier
    inputs : array-like
        Values of input ``input``.
    output, input : int, default=0
    held : array-like, optional
        Values of the other inputs (all ``n_features_in_`` of them; entry ``input`` is
        ignored); default 0.
    search : (float, float), optional
        As in :meth:`~skgp_ehsi.GPSystemIdentifier.equilibria`.
    ax : matplotlib Axes, optional
    quantity, unit : str, default="output", None

    Returns
    -------
    ax : matplotlib Axes
    """
    (ax,) = new_axes(ax)
    base = np.zeros(model.n_features_in_) if held is None else np.array(held, dtype=float)
    stable, unstable = [], []
    for value in np.asarray(inputs, dtype=float).ravel().tolist():
        u = base.copy()
        u[input] = value
        for y in model.equilibria(u, output=output, search=search).tolist():
            try:
                is_stable = model.linearize(u, y=y, output=output).is_stable
            except ValueError:
                is_stable = False
            (stable if is_stable else unstable).append((value, y))
    for points, style in ((stable, dict(marker="o", linestyle="none", label="stable")),
                          (unstable, dict(marker="o", linestyle="none", fillstyle="none",
                                          label="unstable"))):
        if points:
            ax.plot(*np.array(points).T, **style)
    ax.set_xlabel(f"constant input {input}")
    ax.set_ylabel(with_unit(f"equilibrium {quantity}", unit))
    ax.set_title("Static characteristic of the identified model")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax


def plot_step_response(model: Any, u: Any, step: Any, *, n_samples: int = 200,
                       output: int = 0, ax: Any = None, quantity: str = "output",
                       unit: str | None = None):
    """The model's free run after an input step from rest, against its linearisation's.

    Parameters
    ----------
    model : fitted GPSystemIdentifier
    u : float or array-like
        The constant input(s) before the step; the model starts at its stable equilibrium
        there (see :meth:`~skgp_ehsi.GPSystemIdentifier.linearize`).
    step : float or array-like
        The change of the input(s) at the 10th sample.
    n_samples : int, default=200
    output : int, default=0
    ax : matplotlib Axes, optional
    quantity, unit : str, default="output", None

    Returns
    -------
    ax : matplotlib Axes
    """
    from scipy import signal

    (ax,) = new_axes(ax)
    linear = model.linearize(u, output=output)
    before = np.broadcast_to(np.asarray(u, dtype=float).ravel(), (model.n_features_in_,))
    change = np.broadcast_to(np.asarray(step, dtype=float).ravel(), (model.n_features_in_,))
    command = np.tile(before, (n_samples, 1))
    command[10:] += change
    initial = np.full((model.max_lag_ + 1, model.n_outputs_), linear.output)
    simulated = np.asarray(model.predict(_as_fitted(model, command, linear.dt),
                                         initial_output=initial)).reshape(n_samples, -1)[:, output]
    _, response, _ = signal.dlsim(linear.to_dlti(), command - before)
    time = np.arange(n_samples) * linear.dt
    ax.plot(time, simulated, label="identified model (free run)")
    ax.plot(time, linear.output + response[:, 0], "--", label="linearisation")
    ax.set_xlabel("time [s]" if linear.dt != 1.0 else "sample")
    ax.set_ylabel(with_unit(quantity, unit))
    ax.set_title(f"Step of {np.array2string(change, precision=3)} from rest at "
                 f"u = {np.array2string(before, precision=3)}")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)
    return ax


def _as_fitted(model: Any, command: np.ndarray, dt: float) -> Any:
    """``command`` (n_samples, n_inputs) as ``model.predict`` reads it: a DataFrame record
    with its input (and time) columns for a model fitted on DataFrame records."""
    if not getattr(model, "_record_mode", False):
        return command
    import pandas as pd

    from .._identification.records import record_columns

    frame = pd.DataFrame(command, columns=record_columns(model)[0])
    if model.time_column is not None:
        frame.insert(0, model.time_column, np.arange(len(command)) * dt)
    return frame


def plot_measured_steps(model: Any, X: Any, y: Any = None, *, input: int = 0, output: int = 0,
                        max_steps: int = 4, min_size: float = 0.1, min_hold: int = 10,
                        ax: Any = None, quantity: str = "output", unit: str | None = None):
    """The identified model against a measured record at the record's largest input steps.

    Each panel is one step of :meth:`~skgp_ehsi.GPSystemIdentifier.step_responses`: the
    measured output and the model's free run from the measured state just before the step,
    with the window's RMS error in the legend.

    Parameters
    ----------
    model : fitted GPSystemIdentifier
    X, y : as in :meth:`~skgp_ehsi.GPSystemIdentifier.score`
    input, output : int, default=0
    max_steps : int, default=4
        How many steps to draw: the largest jumps, in time order.
    min_size, min_hold : float, int
        As in :func:`skgp_ehsi.dynamics.steps.find_steps`.
    ax : ``max_steps`` matplotlib Axes (or as many as there are steps), optional
    quantity, unit : str, default="output", None

    Returns
    -------
    axes : ndarray of Axes, one per step drawn

    Raises
    ------
    ValueError
        When the record has no step of that size and hold.
    """
    if int(max_steps) != max_steps or max_steps < 1:
        raise ValueError(f"max_steps must be a positive integer, got {max_steps!r}.")
    responses = model.step_responses(X, y, input=input, output=output, min_size=min_size,
                                     min_hold=min_hold)
    if responses.empty:
        raise ValueError(f"no step of input {input} of at least {min_size} of its range, held "
                         f"{min_hold} samples before and after, in this record.")
    sizes = responses.groupby("step")["size"].first()
    chosen = sorted(sizes.abs().sort_values(ascending=False, kind="stable").index[:max_steps])
    axes = new_axes(ax, len(chosen), figsize=(7.0, 2.4 * len(chosen) + 0.6))
    names = getattr(model, "feature_names_in_", None)
    input_name = as_text(str(names[input])) if names is not None else f"input {input}"
    for axis, number in zip(axes, chosen, strict=True):
        window = responses[responses["step"] == number]
        error = np.sqrt(np.mean((window["measured"] - window["simulated"]) ** 2))
        axis.plot(window["time"], window["measured"], label="measured")
        axis.plot(window["time"], window["simulated"], "--",
                  label=f"identified model (RMS {error:.3g})")
        axis.axvline(0.0, color="grey", linewidth=0.8)
        axis.set_ylabel(with_unit(quantity, unit))
        at = int(window.loc[window["time"] == 0.0, "sample"].iloc[0])
        axis.set_title(f"Step of {input_name} by {sizes[number]:.3g} at sample {at}",
                       fontsize="medium")
        axis.legend(fontsize="small")
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time from the step [s]" if model.sampling_period_ != 1.0
                        else "samples from the step")
    return panel_result(axes)
