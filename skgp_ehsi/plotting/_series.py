"""Plots over time: measured against model trajectories, residuals, and the commands of records."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numpy as np
import pandas as pd

from ..dynamics.simulate import KStepPrediction, SimulationResult
from ._base import amount, new_axes, panel_result, with_unit

__all__ = ["plot_commands", "plot_residuals", "plot_trajectories"]


class _Curve(NamedTuple):
    label: str
    time: np.ndarray | None
    predicted: np.ndarray
    measured: np.ndarray | None
    diverged_at: float | None  # time of the first diverged sample of a free run


def _curves(item: Any, label: str | None, measured: Any, time: Any) -> list[_Curve]:
    """One prediction (simulation, k-step prediction or array) as curves to draw."""
    if isinstance(item, SimulationResult):
        known = _array(item.measured if item.measured is not None else measured)
        if item.position.ndim == 1:
            # A diverged run is cut before the diverging sample: mark its last sample.
            stop = item.time[-1] if item.diverged and item.time.size else None
            return [_Curve(label or "free run", item.time, item.position, known, stop)]
        curves = []
        for j, row in enumerate(item.position):
            at = int(item.diverged_at[j])
            stop = item.time[at] if at >= 0 else None
            curves.append(_Curve(f"{label or 'free run'} {j}", item.time, row, known, stop))
        return curves
    if isinstance(item, KStepPrediction):
        name = label or ("one step ahead" if item.k == 1 else f"{item.k} steps ahead")
        return [_Curve(name, item.time, item.position, item.measured, None)]
    predicted = np.asarray(item, dtype=float)
    if predicted.ndim != 1:
        raise ValueError(f"A predicted trajectory must be 1-D, got shape {predicted.shape}.")
    return [_Curve(label or "model", _array(time), predicted, _array(measured), None)]


def _array(values: Any) -> np.ndarray | None:
    return None if values is None else np.asarray(values, dtype=float)


def _rms(curve: _Curve) -> float | None:
    if curve.measured is None or curve.measured.shape != curve.predicted.shape:
        return None
    ok = np.isfinite(curve.predicted) & np.isfinite(curve.measured)
    if not ok.any():
        return None
    return float(np.sqrt(np.mean((curve.measured[ok] - curve.predicted[ok]) ** 2)))


def _per_panel(value: Any, n_panels: int, name: str) -> list:
    if n_panels == 1:
        return [value]
    if value is None:
        return [None] * n_panels
    if not isinstance(value, Sequence) or len(value) != n_panels:
        raise ValueError(f"With {n_panels} panels, {name} must be a list of {n_panels}.")
    return list(value)


def _titles(titles: Sequence[str] | str | None, n_panels: int) -> list:
    if titles is None:
        return [None] * n_panels
    titles = [titles] if isinstance(titles, str) else list(titles)
    if len(titles) != n_panels:
        raise ValueError(f"titles has {len(titles)} entries for {n_panels} panel(s).")
    return titles


def plot_trajectories(
    predictions: Any,
    *,
    measured: Any = None,
    time: Any = None,
    titles: Sequence[str] | str | None = None,
    ax: Any = None,
    quantity: str = "position",
    unit: str | None = "rad",
):
    """Measured against model output over time, for one or more records (the paper's Figs. 9-10).

    Parameters
    ----------
    predictions : prediction, dict of str to prediction, or list of those
        A prediction is a :class:`~skgp_ehsi.dynamics.SimulationResult` (free run), a
        :class:`~skgp_ehsi.dynamics.KStepPrediction` (e.g. ``k=1``, one step ahead) or a 1-D
        array. A dict draws several predictions of one record in one panel, labelled by its
        keys; a list draws one panel per record.
    measured : array-like or list of array-like, optional
        Measured output, for arrays (results carry their own); one per panel.
    time : array-like or list of array-like, optional
        Time stamps in seconds, for arrays; without them the axis counts samples.
    titles : str or list of str, optional
        Title of each panel, e.g. the record names.
    ax : matplotlib Axes or sequence of Axes, optional
        One per panel; default a new figure.
    quantity, unit : str, default="position", "rad"
        Name and unit of the output, for the axis label and the RMS errors in the legend;
        ``unit=None`` shows no unit (for a record whose unit is not known).

    Returns
    -------
    ax : matplotlib Axes, or ndarray of Axes for several panels

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(100) * 0.01
    >>> ax = plot_trajectories(np.sin(t) + 0.01, measured=np.sin(t), time=t)
    >>> [line.get_label() for line in ax.get_lines()]
    ['measured', 'model (RMS 0.01 rad)']
    >>> import matplotlib.pyplot as plt; plt.close(ax.figure)
    """
    panels = predictions if isinstance(predictions, list) else [predictions]
    n = len(panels)
    measured_by_panel = _per_panel(measured, n, "measured")
    time_by_panel = _per_panel(time, n, "time")
    titles_by_panel = _titles(titles, n)
    axes = new_axes(ax, n)
    for axis, panel, known, stamps, title in zip(
        axes, panels, measured_by_panel, time_by_panel, titles_by_panel, strict=True
    ):
        items = panel.items() if isinstance(panel, Mapping) else [(None, panel)]
        curves = [c for label, item in items for c in _curves(item, label, known, stamps)]
        reference = max(
            (c for c in curves if c.measured is not None),
            key=lambda c: c.measured.size,
            default=None,
        )
        if reference is not None:
            # A wide grey band under thin model lines: a close model stays visible on top.
            axis.plot(_axis_time(reference), reference.measured, color="0.55", lw=2.6,
                      label="measured", zorder=1)
        for k, curve in enumerate(curves):
            rms = _rms(curve)
            label = curve.label if rms is None else f"{curve.label} (RMS {amount(rms, unit)})"
            axis.plot(_axis_time(curve), curve.predicted, color=f"C{k}", lw=1.1,
                      ls="--" if k % 2 else "-", label=label, zorder=2)
            if curve.diverged_at is not None:
                axis.axvline(curve.diverged_at, color=f"C{k}", ls=":", lw=1.0,
                             label=f"{curve.label} diverged")
        axis.set_xlabel("time [s]" if curves[0].time is not None else "sample")
        axis.set_ylabel(with_unit(quantity, unit))
        if title:
            axis.set_title(title)
        axis.grid(True, alpha=0.3)
        axis.legend(loc="best", fontsize=8)
    return panel_result(axes)


def _axis_time(curve: _Curve) -> np.ndarray:
    n = curve.measured.size if curve.measured is not None else curve.predicted.size
    return curve.time if curve.time is not None else np.arange(n)


def plot_residuals(
    prediction: Any,
    measured: Any = None,
    *,
    X: Any = None,
    time: Any = None,
    kind: str = "time",
    ax: Any = None,
    quantity: str = "position",
    unit: str | None = "rad",
):
    """Measured minus model output: over time, as a histogram, or against the prediction.

    Parameters
    ----------
    prediction : SimulationResult, KStepPrediction, array-like or fitted regressor
        The model output; for a regressor, its ``predict(X)``.
    measured : array-like, optional
        Measured output (the target ``y`` for a regressor); results carry their own.
    X : array-like, optional
        Inputs, when ``prediction`` is a regressor.
    time : array-like, optional
        Time stamps in seconds for ``kind="time"``; default the result's, else sample numbers.
    kind : {"time", "histogram", "predicted"}, default="time"
        Residual against time, its distribution, or residual against predicted value.
    ax : matplotlib Axes, optional
    quantity, unit : str, default="position", "rad"

    Returns
    -------
    ax : matplotlib Axes

    Examples
    --------
    >>> import numpy as np
    >>> y = np.linspace(0.0, 1.0, 50)
    >>> ax = plot_residuals(y + 0.01 * np.sin(9 * y), measured=y, kind="histogram")
    >>> ax.get_xlabel()
    'residual, measured - model [rad]'
    >>> import matplotlib.pyplot as plt; plt.close(ax.figure)
    """
    if kind not in ("time", "histogram", "predicted"):
        raise ValueError(f'kind must be "time", "histogram" or "predicted", got {kind!r}.')
    if hasattr(prediction, "predict"):
        if X is None or measured is None:
            raise ValueError("For a regressor, pass X and measured (the target y).")
        prediction = prediction.predict(X)
    (curve,) = _curves(prediction, None, measured, time)[:1]
    if curve.measured is None or curve.measured.shape != curve.predicted.shape:
        raise ValueError("plot_residuals needs the measured output, of the prediction's length.")
    residual = curve.measured - curve.predicted
    ok = np.isfinite(residual)
    (ax,) = new_axes(ax, figsize=(8.0, 3.2))
    rms = float(np.sqrt(np.mean(residual[ok] ** 2))) if ok.any() else np.nan
    mean = float(np.mean(residual[ok])) if ok.any() else np.nan
    label = with_unit("residual, measured - model", unit)
    if kind == "time":
        ax.plot(_axis_time(curve)[ok], residual[ok], lw=0.8, label="residual")
        ax.axhline(0.0, color="black", lw=0.8)
        for sign in (1, -1):
            ax.axhline(sign * rms, color="C3", ls="--", lw=0.8,
                       label=f"± RMS ({amount(rms, unit)})" if sign == 1 else None)
        ax.set_xlabel("time [s]" if curve.time is not None else "sample")
        ax.set_ylabel(label)
        ax.legend(loc="best", fontsize=8)
    elif kind == "histogram":
        values = residual[ok]
        span = float(np.ptp(values)) if values.size else 0.0
        centre = float(np.mean(values)) if values.size else 0.0
        half = max(abs(centre) * 1e-3, 1e-12)
        # numpy refuses "auto" bins for (almost) constant residuals: give them a range.
        bins, window = ("auto", None) if span > 4 * half else (10, (centre - half, centre + half))
        ax.hist(values, bins=bins, range=window, color="C0", alpha=0.8)
        ax.axvline(0.0, color="black", lw=0.8)
        ax.set_xlabel(label)
        ax.set_ylabel("samples")
    else:
        ax.plot(curve.predicted[ok], residual[ok], ".", ms=2.5, alpha=0.6)
        ax.axhline(0.0, color="black", lw=0.8)
        ax.set_xlabel(with_unit(f"model {quantity}", unit))
        ax.set_ylabel(label)
    ax.set_title(f"{quantity.capitalize()} residuals: RMS {amount(rms, unit)}, "
                 f"mean {amount(mean, unit)}")
    ax.grid(True, alpha=0.3)
    return ax


def _command_series(record: Any, column: str, time_column: str, period: float | None):
    if isinstance(record, SimulationResult):
        return record.time, np.asarray(record.command, dtype=float)
    if isinstance(record, pd.DataFrame):
        if column not in record.columns:
            raise ValueError(f"The record has no {column!r} column: {list(record.columns)}.")
        command = record[column].to_numpy(dtype=float)
        if time_column in record.columns:
            return record[time_column].to_numpy(dtype=float), command
    else:
        command = np.asarray(record, dtype=float)
        if command.ndim != 1:
            raise ValueError(f"A command must be 1-D, got shape {command.shape}.")
    if period is not None:
        return np.arange(command.size) * period, command
    return None, command


def plot_commands(
    records: Any,
    *,
    titles: Sequence[str] | str | None = None,
    column: str = "command",
    time_column: str = "time",
    sampling_period: float | None = None,
    ax: Any = None,
    unit: str | None = "V",
    label: str | None = None,
):
    """The commands of one or more records, one panel each (as in the paper's Fig. 11).

    Parameters
    ----------
    records : DataFrame, dict of str to DataFrame, list, SimulationResult or array-like
        Records with a ``column`` (and ``time_column``) column, as from
        :func:`~skgp_ehsi.datasets.load_actuator_records`; a dict titles each panel by its
        key; a Bunch from :func:`~skgp_ehsi.datasets.load_actuator` gives its record.
    titles : list of str, optional
        Panel titles; default the dict keys or record names.
    column, time_column : str, default="command", "time"
        Columns to read from DataFrames.
    sampling_period : float, optional
        Seconds per sample, for records without time stamps.
    ax : matplotlib Axes or sequence of Axes, optional
        One per record; default a new figure.
    unit : str or None, default="V"
        Unit of the command on the axis label; None shows none.
    label : str, optional
        Name of the command on the axis label; default ``column``.

    Returns
    -------
    ax : matplotlib Axes, or ndarray of Axes for several records

    Examples
    --------
    >>> import numpy as np
    >>> axes = plot_commands({"steps": np.repeat([0.0, 2.0, -1.0], 20),
    ...                       "sine": np.sin(np.arange(60) / 5)}, sampling_period=0.01)
    >>> [axis.get_title() for axis in axes]
    ['steps', 'sine']
    >>> import matplotlib.pyplot as plt; plt.close(axes[0].figure)
    """
    if isinstance(records, Mapping) and not hasattr(records, "record"):
        names, items = list(records.keys()), list(records.values())
    else:
        items = records if isinstance(records, list | tuple) else [records]
        names = [getattr(item, "record_name", None) for item in items]
    items = [getattr(item, "record", item) for item in items]  # a load_actuator Bunch
    if titles is not None:
        names = _titles(titles, len(items))
    axes = new_axes(ax, len(items), figsize=(8.0, 1.2 + 1.9 * len(items)))
    for axis, item, name in zip(axes, items, names, strict=True):
        stamps, command = _command_series(item, column, time_column, sampling_period)
        axis.plot(stamps if stamps is not None else np.arange(command.size), command, lw=1.0,
                  drawstyle="steps-post")
        axis.set_ylabel(with_unit(label or column, unit))
        axis.set_xlabel("time [s]" if stamps is not None else "sample")
        if name:
            axis.set_title(str(name))
        axis.grid(True, alpha=0.3)
    return panel_result(axes)
