"""Run a fitted one-step model on its own predictions: free run and k-step-ahead prediction.

The model sees the feature vector of :class:`~skgp_ehsi.dynamics.DynamicFeatures` (``x1``
position, ``x2`` speed, ``x3`` command, then lags), but after the initial state every position in
it is the model's own prediction and the speed is derived from those predictions with the same
causal filter that produced the training speed. The loop is the engine's
(:func:`skgp_ehsi.gp.simulation.step_segments`, through ``_stepping``): one ``predict`` call
per step serves every trajectory of a batch.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from numpy.lib.stride_tricks import sliding_window_view
from sklearn.base import clone
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted

from ._stepping import default_bound, free_run, resolve_plan, run_steps
from .derivative import derive_speed
from .features import DynamicFeatures

__all__ = [
    "KStepPrediction",
    "SimulationDivergedWarning",
    "SimulationResult",
    "predict_k_step",
    "simulate_free_run",
    "simulate_record",
]


class SimulationDivergedWarning(UserWarning):
    """A simulated trajectory left the divergence bound or became non-finite."""


@dataclass(eq=False)
class SimulationResult:
    """Trajectory of a free-run simulation.

    For one trajectory the arrays are 1-D and end before the first diverged sample; for a batch
    they have shape ``(n_trajectories, n_samples)`` and hold NaN from each trajectory's
    ``diverged_at`` on.

    Attributes
    ----------
    time : ndarray
        Time stamps in seconds.
    command : ndarray
        Command applied at each sample.
    position : ndarray
        Simulated position; the first ``n_initial`` samples are the initial state.
    speed : ndarray
        Speed derived from the simulated position.
    diverged : bool or ndarray of bool
        Whether the (each) trajectory diverged.
    diverged_at : int, None or ndarray of int
        First sample whose prediction was non-finite or beyond the bound; None (or -1 in a
        batch) when it did not diverge.
    initial_state_note : str
        Where the initial state came from; quote it beside any figure computed from the run.
    n_initial : int
        Number of initial samples, not predicted by the model.
    measured : ndarray or None
        Measured position over the same samples, when the run reproduces a record.
    """

    time: np.ndarray
    command: np.ndarray
    position: np.ndarray
    speed: np.ndarray
    diverged: Any
    diverged_at: Any
    initial_state_note: str
    n_initial: int
    measured: np.ndarray | None = None

    def to_frame(self) -> pd.DataFrame:
        """The trajectory as a DataFrame; a batch in long format with a ``trajectory`` column."""
        columns = {
            "time": self.time,
            "command": self.command,
            "position": self.position,
            "speed": self.speed,
        }
        if self.measured is not None:
            columns["measured_position"] = self.measured
        if self.position.ndim == 1:
            return pd.DataFrame(columns)
        n_traj, n_samples = self.position.shape
        long = {"trajectory": np.repeat(np.arange(n_traj), n_samples)}
        long.update(
            {name: np.broadcast_to(v, self.position.shape).ravel() for name, v in columns.items()}
        )
        frame = pd.DataFrame(long)
        return frame[np.isfinite(frame["position"].to_numpy())].reset_index(drop=True)


@dataclass(eq=False)
class KStepPrediction:
    """Positions predicted ``k`` steps ahead, aligned with the samples they predict.

    Attributes
    ----------
    k : int
        Horizon in samples.
    index : ndarray of int
        Record row of each prediction; the prediction started from row ``index - k``.
    time : ndarray
        Time stamps of those rows.
    position : ndarray
        k-step-ahead predicted position; NaN where that window diverged, so score
        ``position[~diverged]`` against ``measured[~diverged]``.
    measured : ndarray
        Measured position at the same rows.
    diverged : ndarray of bool
        Windows that diverged before reaching ``k`` steps.
    initial_state_note : str
        Where each window's initial state came from.
    """

    k: int
    index: np.ndarray
    time: np.ndarray
    position: np.ndarray
    measured: np.ndarray
    diverged: np.ndarray
    initial_state_note: str

    def to_frame(self) -> pd.DataFrame:
        """The predictions as a DataFrame indexed by record row."""
        return pd.DataFrame(
            {"time": self.time, "measured_position": self.measured, "position": self.position},
            index=pd.Index(self.index, name="row"),
        )


def _warn_diverged(diverged_at, bound, time, what):
    hit = diverged_at[diverged_at >= 0]
    if hit.size == 0:
        return
    first = int(hit.min())
    singular, plural = what
    count = f"{hit.size} of {diverged_at.size} {plural}" if diverged_at.size > 1 else singular
    warnings.warn(
        f"Simulation diverged in {count}, first at sample {first} (t = {time[first]:g} s): the "
        f"predicted position was non-finite or beyond divergence_bound={bound:g}. The result "
        "keeps the trajectory up to that sample.",
        SimulationDivergedWarning,
        stacklevel=3,
    )


def _result(time, command, position, speed, diverged_at, note, n_initial, single, measured=None):
    if not single:
        return SimulationResult(
            time, command, position, speed, diverged_at >= 0, diverged_at, note, n_initial, measured
        )
    at = int(diverged_at[0]) if diverged_at[0] >= 0 else None
    end = position.shape[1] if at is None else at
    measured = None if measured is None else measured[:end]
    return SimulationResult(
        time[:end],
        command[0, :end],
        position[0, :end],
        speed[0, :end],
        at is not None,
        at,
        note,
        n_initial,
        measured,
    )


def simulate_free_run(
    model: Any,
    command: Any,
    initial_position: Any,
    initial_speed: Any = 0.0,
    *,
    sampling_period: float | None = None,
    speed_time_constant: float | None = None,
    target: str = "position",
    features: DynamicFeatures | None = None,
    divergence_bound: float | None = None,
) -> SimulationResult:
    """Simulate a one-step model on its own predictions from a command sequence.

    At sample ``k`` the model maps ``(x1, x2, x3[, lags])`` to the position at ``k + 1`` (or its
    increment); the speed follows from the predicted positions with the filter of
    :func:`~skgp_ehsi.dynamics.derivative.speed_step`. Several command sequences (rows of a 2-D
    ``command``) are simulated together with one ``predict`` call per step.

    Parameters
    ----------
    model : regressor or Pipeline
        A fitted regressor over the features of :class:`DynamicFeatures`, or a fitted Pipeline
        whose first step is a DynamicFeatures; its settings (speed source, lags, time constant,
        sampling period) are then read from that step, and the later steps predict from the
        feature vector the simulator maintains.
    command : array-like of shape (n_samples,) or (n_trajectories, n_samples)
        Command at each sample, including the initial ones.
    initial_position : float or array-like
        Position at the first samples, oldest first: a float, an array of shape (n_initial,), or,
        for a batch, (n_trajectories,) or (n_trajectories, n_initial). Lags reaching before it
        repeat its first value. Take ``max_lag_ + 1`` measured samples when you have them.
    initial_speed : float or array-like, default=0.0
        Speed at the initial samples: a float (or one per trajectory) is the speed at the last
        initial sample, also reported for the earlier ones; or an array shaped like
        ``initial_position``. Only the last enters the simulation.
    sampling_period : float or None, default=None
        Sampling period in seconds; needed unless the features know it. A model without speed
        does not need it: unknown, the time axis then counts samples.
    speed_time_constant : float or None, default=None
        Time constant of the speed filter, when the features do not give it.
    target : {"position", "increment"}, default="position"
        What the model predicts: the next position, or ``position[k + 1] - position[k]``.
    features : DynamicFeatures or None, default=None
        Feature layout of a bare regressor, fitted or not (its parameters are read, and its
        fitted ``sampling_period_`` if any).
        None means ``DynamicFeatures()``: ``x1, x2, x3`` with measured speed and no lags.
    divergence_bound : float or None, default=None
        The run stops when a predicted ``|position|`` exceeds it or is not finite, or when
        the speed derived from the predictions turns non-finite. None means 1000 times the
        largest ``|initial_position|`` (1000 if that is 0).

    Returns
    -------
    result : SimulationResult
        On divergence, a :class:`SimulationDivergedWarning` is emitted and the result holds the
        trajectory up to the diverging sample.

    Examples
    --------
    >>> import numpy as np
    >>> from sklearn.linear_model import LinearRegression
    >>> model = LinearRegression().fit(np.eye(3), [1.0, 0.0, 0.1])
    >>> model.coef_, model.intercept_ = np.array([1.0, 0.0, 0.01]), 0.0  # x1 + 0.01 x3
    >>> result = simulate_free_run(model, np.ones(4), 0.0, sampling_period=0.1)
    >>> result.position.round(3)
    array([0.  , 0.01, 0.02, 0.03])
    >>> result.speed.round(3)
    array([0. , 0.1, 0.1, 0.1])
    """
    plan = resolve_plan(model, features, sampling_period, speed_time_constant, target)
    command = np.asarray(command, dtype=float)
    if command.ndim not in (1, 2) or command.shape[-1] == 0:
        raise ValueError(f"command must be 1-D or 2-D and non-empty, got shape {command.shape}.")
    single = command.ndim == 1
    command = np.atleast_2d(command)
    n_traj, n_samples = command.shape
    history = np.asarray(initial_position, dtype=float)
    if single and history.ndim <= 1:
        history = np.atleast_1d(history)[None, :]
    elif not single and history.ndim <= 1:  # one current position per trajectory (or for all)
        history = (
            np.broadcast_to(history, (n_traj,))[:, None] if history.size in (1, n_traj) else history
        )
    if history.ndim != 2 or history.shape[0] != n_traj:
        raise ValueError(
            f"initial_position of shape {np.shape(initial_position)} does not fit "
            f"{n_traj} trajectories of {n_samples} samples."
        )
    n_initial = history.shape[1]
    if n_initial > n_samples:
        raise ValueError(f"{n_initial} initial samples but only {n_samples} commands.")
    speed_history = np.asarray(initial_speed, dtype=float)
    if not single and speed_history.ndim == 1 and speed_history.shape != history.shape:
        speed_history = speed_history[:, None]
    speed_history = np.broadcast_to(speed_history, history.shape)
    for name, values in [
        ("command", command),
        ("initial_position", history),
        ("initial_speed", speed_history),
    ]:
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name} holds NaN or infinite values.")
    bound = default_bound(history, divergence_bound)
    position, speed, diverged_at = free_run(plan, command, history, speed_history, bound)
    time = np.arange(n_samples) * plan.sampling_period
    _warn_diverged(diverged_at, bound, time, ("the run", "trajectories"))
    note = (
        f"initial state given: {n_initial} position sample(s) and the speed at the last; "
        "earlier lags edge-padded (at rest)"
    )
    return _result(time, command, position, speed, diverged_at, note, n_initial, single)


def _prepare(model, record, features, sampling_period, speed_time_constant, target):
    """Read a record with the model's feature settings; return the plan, signals, speed, time."""
    if isinstance(model, Pipeline) and isinstance(model.steps[0][1], DynamicFeatures):
        reader = model.steps[0][1]
        check_is_fitted(reader)
    else:
        # Unfitted, so that the record is read as the model's features would read it and not
        # checked against what the user's (maybe fitted) features saw.
        reader = clone(features) if features is not None else DynamicFeatures()
    columns = reader.read_signals(record)
    found = columns.sampling_period
    if sampling_period is None:
        sampling_period = found
    elif found is not None and not np.isclose(sampling_period, found, rtol=1e-2, atol=0.0):
        raise ValueError(
            f"sampling_period={sampling_period!r} but the record is sampled every {found:g} s."
        )
    plan = resolve_plan(model, features, sampling_period, speed_time_constant, target)
    if reader.speed == "measured":
        speed = columns.speed
    elif reader.speed == "derived":  # as in training
        speed = derive_speed(columns.position, plan.sampling_period, reader.speed_time_constant)
    else:
        speed = np.zeros_like(columns.position)
    n = columns.position.shape[0]
    time = columns.time if columns.time is not None else np.arange(n) * plan.sampling_period
    return plan, columns, speed, time


def simulate_record(
    model: Any,
    record: Any,
    *,
    target: str = "position",
    sampling_period: float | None = None,
    speed_time_constant: float | None = None,
    features: DynamicFeatures | None = None,
    divergence_bound: float | None = None,
) -> SimulationResult:
    """Free-run a model on a record's command, from the record's first measured samples.

    The initial state is the first ``max_lag + 1`` rows of the record (position, and speed as the
    features read it: measured, or derived); from there on the model sees only its own
    predictions. The result's ``initial_state_note`` says so and ``measured`` holds the record's
    position for scoring.

    Parameters
    ----------
    model : regressor or Pipeline
        As in :func:`simulate_free_run`.
    record : pandas.DataFrame or array-like
        A record with the columns the features read.
    target, sampling_period, speed_time_constant, features
        As in :func:`simulate_free_run`; a sampling period not given is read from the record.
    divergence_bound : float or None, default=None
        As in :func:`simulate_free_run`; None means 1000 times the largest measured
        ``|position|``.

    Returns
    -------
    result : SimulationResult

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from sklearn.linear_model import LinearRegression
    >>> from sklearn.pipeline import make_pipeline
    >>> from skgp_ehsi.dynamics import DynamicFeatures, make_one_step_data, rms_error
    >>> t = np.arange(200) * 0.01
    >>> u = np.sign(np.sin(2 * np.pi * t))
    >>> p = np.concatenate([[0.0], np.cumsum(0.001 * u[:-1])])
    >>> record = pd.DataFrame({"time": t, "command": u, "position": p})
    >>> model = make_pipeline(DynamicFeatures(speed=None), LinearRegression())
    >>> model = model.fit(*make_one_step_data(record))
    >>> result = simulate_record(model, record)
    >>> result.initial_state_note.split(";")[0]
    'initial state from the first 1 measured sample(s) (rows 0-0: position, speed unused)'
    >>> bool(rms_error(result.measured, result.position) < 1e-9)
    True
    """
    plan, columns, speed, time = _prepare(
        model, record, features, sampling_period, speed_time_constant, target
    )
    n_initial = max(plan.position_lags, plan.command_lags) + 1
    if columns.position.shape[0] < n_initial:
        raise ValueError(
            f"The record has {columns.position.shape[0]} rows; the initial state needs {n_initial}."
        )
    bound = default_bound(columns.position, divergence_bound)
    command, history = columns.command[None, :], columns.position[None, :n_initial]
    position, speed_out, diverged_at = free_run(
        plan, command, history, speed[None, :n_initial], bound
    )
    _warn_diverged(diverged_at, bound, time, ("the run", "trajectories"))
    source = {"measured": "measured speed", "derived": "derived speed", None: "speed unused"}
    note = (
        f"initial state from the first {n_initial} measured sample(s) (rows 0-{n_initial - 1}:"
        f" position, {source[plan.speed]}); from row {n_initial} on the model runs on its "
        "own predictions"
    )
    return _result(
        time, command, position, speed_out, diverged_at, note, n_initial, True, columns.position
    )


def predict_k_step(
    model: Any,
    record: Any,
    k: int,
    *,
    target: str = "position",
    sampling_period: float | None = None,
    speed_time_constant: float | None = None,
    features: DynamicFeatures | None = None,
    divergence_bound: float | None = None,
) -> KStepPrediction:
    """Predict each sample ``k`` steps ahead from the measured state ``k`` samples earlier.

    Every start row ``s`` from ``max_lag`` to ``n - 1 - k`` begins a window at the measured state
    (position history and speed at ``s``), runs ``k`` steps on the model's own predictions with
    the measured commands, and predicts row ``s + k``. All windows run together, so the cost is
    ``k`` predict calls. ``k=1`` gives the one-step predictions.

    Parameters
    ----------
    model : regressor or Pipeline
        As in :func:`simulate_free_run`.
    record : pandas.DataFrame or array-like
        A record with the columns the features read.
    k : int
        Horizon in samples, at least 1.
    target, sampling_period, speed_time_constant, features, divergence_bound
        As in :func:`simulate_record`.

    Returns
    -------
    prediction : KStepPrediction

    Examples
    --------
    >>> import numpy as np, pandas as pd
    >>> from sklearn.linear_model import LinearRegression
    >>> from sklearn.pipeline import make_pipeline
    >>> from skgp_ehsi.dynamics import DynamicFeatures, make_one_step_data
    >>> t = np.arange(50) * 0.01
    >>> u = np.sin(2 * np.pi * t)
    >>> record = pd.DataFrame({"time": t, "command": u, "position": np.cumsum(0.01 * u)})
    >>> model = make_pipeline(DynamicFeatures(speed=None), LinearRegression())
    >>> model = model.fit(*make_one_step_data(record))
    >>> prediction = predict_k_step(model, record, k=5)
    >>> prediction.index[:3], len(prediction.position)
    (array([5, 6, 7]), 45)
    """
    if isinstance(k, bool) or not isinstance(k, int | np.integer) or k < 1:
        raise ValueError(f"k must be an int >= 1, got {k!r}.")
    plan, columns, speed, time = _prepare(
        model, record, features, sampling_period, speed_time_constant, target
    )
    max_lag = max(plan.position_lags, plan.command_lags)
    n = columns.position.shape[0]
    starts = np.arange(max_lag, n - k)
    if starts.size == 0:
        raise ValueError(f"The record has {n} rows, too few for k={k} after {max_lag} lag(s).")
    position = columns.position[starts[:, None] - np.arange(plan.position_lags + 1)]
    Q = plan.command_lags
    # Step j of the window from s reads the commands of sample s + j and its Q lags, current
    # first: (k, Q + 1, n_windows) views of the record's commands (s >= max_lag >= Q).
    lagged = sliding_window_view(columns.command, Q + 1)[:, ::-1]
    windows = sliding_window_view(lagged, starts.size, axis=0)[max_lag - Q : max_lag - Q + k]
    bound = default_bound(columns.position, divergence_bound)
    positions, steps = run_steps(plan, position, speed[starts], windows, bound, last_only=True)
    diverged = steps >= 0
    index = starts + k
    predicted = positions[-1]
    _warn_diverged(
        np.where(diverged, starts + steps + 1, -1), bound, time, ("the window", "windows")
    )
    note = (
        f"each window starts from the measured state: {max_lag + 1} position sample(s) up to "
        f"row index - {k}, and the speed there"
    )
    return KStepPrediction(
        k=int(k),
        index=index,
        time=time[index],
        position=predicted,
        measured=columns.position[index],
        diverged=diverged,
        initial_state_note=note,
    )
