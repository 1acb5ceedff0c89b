"""Reading what GPSystemIdentifier is fitted on: one record or several, arrays or DataFrames.

Three call shapes are accepted, always turned into a list of records (never joined, so that no
lag, derivative or simulated segment crosses from one experiment into the next):

- ``fit(X, y)``: one experiment, ``X`` (n_samples, n_inputs) the inputs (commands and measured
  disturbances), ``y`` (n_samples,) or (n_samples, n_outputs) the measured outputs;
- ``fit([X1, X2, ...], [y1, y2, ...])``: several experiments as arrays;
- ``fit(records)``: a DataFrame or a list of DataFrames with a time column, the input columns
  and the output columns (and measured speed columns for ``speed="measured"``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.sparse as sp
from sklearn.utils.validation import validate_data

from .._common.results import expression_names
from ..dynamics import derive_speed, infer_sampling_period, validate_record
from ..dynamics._records import PERIOD_RTOL
from ..gp.simulation import Trajectory, make_simulation_data, simulate

__all__ = [
    "Records",
    "check_initial_output",
    "derivative_states",
    "free_run",
    "is_record_call",
    "is_record_list",
    "read_records",
    "regressor_names",
    "trajectory",
]



@dataclass
class Records:
    """Experiments as arrays: inputs (N, m), outputs (N, n_out) or None, speeds likewise."""

    inputs: list[np.ndarray]
    outputs: list[np.ndarray] | None
    speeds: list[np.ndarray] | None
    sampling_period: float | None
    one_dimensional: bool  # y was 1-D: predictions are 1-D too


def is_record_list(X) -> bool:
    """A list or tuple of records (DataFrames or 2-D arrays), as opposed to one 2-D array."""
    return isinstance(X, list | tuple) and len(X) > 0 and all(
        isinstance(x, pd.DataFrame) or (isinstance(x, np.ndarray) and x.ndim == 2) for x in X
    )


def record_columns(estimator):
    """The input, output and speed columns an estimator's settings name in its records."""
    inputs = list(estimator.inputs) if estimator.inputs is not None else ["command"]
    outputs = estimator.outputs if estimator.outputs is not None else ["position"]
    outputs = [outputs] if isinstance(outputs, str) else list(outputs)
    speeds = estimator.speed_columns
    if speeds is None:
        speeds = ["speed"] if len(outputs) == 1 else [f"{name}_speed" for name in outputs]
    speeds = [speeds] if isinstance(speeds, str) else list(speeds)
    if len(speeds) != len(outputs):
        raise ValueError(
            f"speed_columns names {len(speeds)} column(s) for {len(outputs)} output(s)."
        )
    leaked = [name for name in inputs if name in outputs or name in speeds]
    if leaked:
        # A free run would read the measured output through that input: a leak, not a model.
        raise ValueError(
            f"inputs {inputs} include the output or speed column(s) {leaked}: the model's "
            "free run would read the measured output, so its score would be a leak. Remove "
            "them from inputs (the output's past values are regressors already: output_lags)."
        )
    return inputs, outputs, speeds


def _read_frames(estimator, frames, *, reset: bool, need_outputs: bool) -> Records:
    inputs, outputs, speeds = record_columns(estimator)
    measured = estimator.speed == "measured"
    periods, u_list, y_list, v_list = [], [], [], []
    has_outputs = all(set(outputs) <= set(f.columns) for f in frames)
    if need_outputs and not has_outputs:
        missing = sorted(set(outputs) - set(frames[0].columns))
        raise ValueError(f"the records lack the output column(s) {missing}.")
    for k, frame in enumerate(frames):
        name = f"record {k}"
        time = estimator.time_column
        if time is not None and time not in frame.columns:
            if time != "time":  # a column named on purpose, absent: a typo, not "no time"
                raise ValueError(
                    f"time_column {time!r} is not a column of {name}; its columns: "
                    f"{', '.join(map(repr, frame.columns))}."
                )
            time = None
        required = inputs + (outputs if has_outputs else [])
        optional = speeds if measured else []
        checked = validate_record(
            frame, required_columns=required, optional_columns=optional, time_column=time,
            min_rows=1 if not need_outputs else 2, name=name,
        )
        if time is not None and len(frame) > 1:
            periods.append(infer_sampling_period(checked[time].to_numpy(), name=f"{name}: time"))
            fitted = getattr(estimator, "sampling_period_", None)
            if not reset and fitted and abs(periods[-1] - fitted) > PERIOD_RTOL * fitted:
                raise ValueError(
                    f"{name} is sampled every {periods[-1]:g} s, but the model was fitted at "
                    f"{fitted:g} s: its lags and derivatives would mean other times. Resample "
                    "the record first."
                )
        # The inputs go through sklearn's validation, which keeps n_features_in_ and the names.
        u = validate_data(estimator, checked[inputs], reset=reset and k == 0, dtype=np.float64)
        u_list.append(np.asarray(u))
        if has_outputs:
            y_list.append(checked[outputs].to_numpy())
            if measured:
                absent = [c for c in speeds if c not in checked.columns]
                if absent and need_outputs:
                    raise ValueError(
                        f"speed='measured' reads the column(s) {absent}, which {name} lacks; "
                        "use speed='derived' with the logger's speed_time_constant instead."
                    )
                v_list.append(checked[speeds].to_numpy() if not absent else None)
    period = periods[0] if periods else None
    for p in periods[1:]:
        if abs(p - period) > PERIOD_RTOL * period:
            raise ValueError(
                f"the records are sampled at different periods ({period:g} s and {p:g} s); "
                "resample them to one rate first."
            )
    return Records(
        u_list,
        y_list if has_outputs else None,
        v_list if has_outputs and measured else None,
        period,
        isinstance(estimator.outputs, str) or estimator.outputs is None,
    )


def is_record_call(X, y) -> bool:
    """``fit(records)``: DataFrame record(s) holding inputs and outputs, and no ``y``."""
    return y is None and (
        isinstance(X, pd.DataFrame)
        or (is_record_list(X) and all(isinstance(x, pd.DataFrame) for x in X))
    )


def read_records(
    estimator, X, y=None, *, reset: bool, record_mode: bool, need_outputs: bool = True
) -> Records:
    """Records from any accepted call shape; sets ``n_features_in_`` when ``reset``.

    ``record_mode`` (the estimator was fitted on DataFrame records) reads DataFrames by the
    ``inputs``/``outputs`` columns; otherwise a DataFrame ``X`` holds only inputs.
    """
    if sp.issparse(X):
        # Before the record-list test, which would slice it row by row (scipy < 1.11 cannot).
        raise TypeError(
            f"{type(estimator).__name__} does not accept sparse input: a record is a dense "
            "time series; pass X.toarray()."
        )
    if isinstance(X, Mapping):
        names = ", ".join(repr(name) for name in list(X)[:3])
        raise TypeError(
            f"pass a DataFrame record or a list of them, not a {type(X).__name__} of records "
            f"({names}{', ...' if len(X) > 3 else ''}): e.g. records['train'], or a list "
            "of the training records."
        )
    if record_mode:
        if y is not None:
            raise ValueError(
                "the model was fitted on records, so pass records holding the output columns "
                "instead of y."
            )
        frames = [X] if isinstance(X, pd.DataFrame) else X
        if not (isinstance(frames, list | tuple) and frames
                and all(isinstance(f, pd.DataFrame) for f in frames)):
            raise TypeError(
                "the model was fitted on DataFrame records; pass a DataFrame or a list of them, "
                f"got {type(X).__name__}."
            )
        return _read_frames(estimator, list(frames), reset=reset, need_outputs=need_outputs)
    if estimator.speed == "measured" and need_outputs:
        raise ValueError(
            "speed='measured' reads a speed column, so pass DataFrame records (fit(records)); "
            "with arrays use speed='derived'."
        )
    if isinstance(X, list | tuple) and len(X) == 0:
        raise ValueError("X is an empty list: no record was given.")
    _refuse_the_clock_as_input(estimator, X)
    if is_record_list(X):
        if y is None and need_outputs:
            raise ValueError(
                "several records as arrays need their outputs: fit([X1, X2], [y1, y2])."
            )
        if y is not None and not isinstance(y, list | tuple) and (
                np.ndim(y) < 2 or len(y) != len(X)):
            raise ValueError(
                f"X is a list of {len(X)} record(s), so y must be a list of as many output "
                f"arrays, one per record (fit([X1, X2], [y1, y2])); got a "
                f"{type(y).__name__} of shape {np.shape(y)}."
            )
        ys = list(y) if y is not None else [None] * len(X)
        if len(ys) != len(X):
            raise ValueError(f"{len(X)} input records but {len(ys)} output records.")
        inputs, outputs, one_d = [], [], True
        for k, (Xk, yk) in enumerate(zip(X, ys, strict=True)):
            if yk is None:
                inputs.append(validate_data(estimator, Xk, reset=reset and k == 0))
                continue
            Xk, yk = validate_data(
                estimator, Xk, yk, reset=reset and k == 0, multi_output=True, y_numeric=True,
                dtype=np.float64,
            )
            one_d = one_d and yk.ndim == 1
            inputs.append(Xk)
            outputs.append(yk.reshape(yk.shape[0], -1))
        return Records(inputs, outputs or None, None, None, one_d)
    if y is None and need_outputs:
        # Same wording as scikit-learn's, which its estimator checks look for.
        raise ValueError(
            f"{type(estimator).__name__} requires y to be passed, but the target y is None."
        )
    if y is None:
        X = validate_data(estimator, X, reset=reset, dtype=np.float64)
        return Records([X], None, None, None, True)
    X, y = validate_data(
        estimator, X, y, reset=reset, multi_output=True, y_numeric=True, dtype=np.float64
    )
    return Records([X], [y.reshape(y.shape[0], -1)], None, None, y.ndim == 1)


def _refuse_the_clock_as_input(estimator, X) -> None:
    """A ``time_column`` among the inputs of ``fit(X, y)`` would become a regressor: a model
    of the clock, which changes when the record starts at another time."""
    time = estimator.time_column
    frames = X if is_record_list(X) else [X]
    if time is None or not any(isinstance(f, pd.DataFrame) and time in f.columns
                               for f in frames):
        return
    raise ValueError(
        f"X has the column {time!r}, the time_column: in fit(X, y) every column of X is an "
        "input, and a model of the clock depends on when a record starts. Pass the whole "
        "record instead (fit(records): a DataFrame with the time, input and output columns), "
        f"or drop the column {time!r} from X and give sampling_period, or set "
        "time_column=None to keep it as an input."
    )


def derivative_states(
    y: np.ndarray, speed: np.ndarray | None, n_derivatives: int, dt: float, tau: float | None
) -> np.ndarray:
    """Speed (measured, else derived) and acceleration (derived from the speed), (n_d, N)."""
    states = []
    if n_derivatives >= 1:
        states.append(speed if speed is not None else derive_speed(y, dt, tau))
    if n_derivatives >= 2:
        states.append(derive_speed(states[0], dt, tau))
    return np.array(states, dtype=float).reshape(n_derivatives, y.size)


def trajectory(u: np.ndarray, y: np.ndarray, speed, n_derivatives, dt, tau) -> Trajectory:
    return Trajectory(
        np.ascontiguousarray(y, dtype=float),
        derivative_states(y, speed, n_derivatives, dt, tau),
        np.ascontiguousarray(u.T, dtype=float),
    )


def regressor_names(
    input_names, output_name: str, n_derivatives: int, output_lags: int, input_lags: int
) -> list[str]:
    """Names of the model's regressors, in the layout of :class:`SimulationLayout`."""
    names = [output_name] + [f"{output_name}_{d}" for d in ("speed", "accel")[:n_derivatives]]
    names += list(input_names)
    names += [f"{output_name}_lag{j}" for j in range(1, output_lags + 1)]
    names += [f"{u}_lag{j}" for u in input_names for j in range(1, input_lags + 1)]
    return expression_names(names, len(names))


def free_run(programs, layout, u, initial, initial_speed, max_lag, tau, band):
    """Free run of each output's (scaled) program on inputs ``u`` (N, m).

    The initial state is the first ``max_lag + 1`` rows of ``initial`` (n_init, n_out), padded
    at the front with its first row when shorter, or 0 when None; the derivatives there are
    the measured ``initial_speed`` or derived from those samples. Returns the (N, n_out)
    outputs (NaN after a divergence) and the list of outputs that diverged.
    """
    n, start = u.shape[0], max_lag
    n_initial = min(start + 1, n)
    prediction = np.empty((n, len(programs)))
    diverged = []
    for o, program in enumerate(programs):
        history = np.zeros(start + 1)
        if initial is not None:
            given = np.asarray(initial[: start + 1, o], dtype=float)
            # Fewer initial samples than the lags need: at rest before the first one.
            history = np.concatenate([np.repeat(given[:1], start + 1 - given.size), given])
        y = np.zeros(n)
        y[:n_initial] = history[:n_initial]
        prediction[:n_initial, o] = y[:n_initial]
        if n <= start + 1:
            continue
        speed = None if initial_speed is None else initial_speed[: start + 1, o]
        head = derivative_states(
            y[: start + 1], speed, layout.n_derivatives, layout.sampling_period, tau
        )
        states = np.zeros((layout.n_derivatives, n))
        states[:, : start + 1] = head
        table = make_simulation_data(
            [Trajectory(y, states, np.ascontiguousarray(u.T))], layout, None, band=band
        )
        outputs, diverged_at = simulate(program, 0.0, 1.0, table, stop_on_divergence=False)
        prediction[start + 1 :, o] = outputs[:, 0]
        if diverged_at[0] >= 0:
            diverged.append(o)
    return prediction, diverged


def check_initial_output(initial_output, n_outputs: int, max_lag: int) -> np.ndarray:
    """``initial_output`` of a free run checked, as (n_initial, n_outputs)."""
    try:
        initial = np.asarray(initial_output, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"initial_output must be numbers: {exc}") from exc
    if initial.ndim == 1 and n_outputs == 1:
        initial = initial[:, None]
    if initial.ndim != 2 or initial.shape[1] != n_outputs or initial.shape[0] == 0:
        expected = "(n_initial,) or " * (n_outputs == 1)
        raise ValueError(
            f"initial_output must have shape {expected}(n_initial, {n_outputs}), "
            f"got {np.shape(initial_output)}."
        )
    if initial.shape[0] > max_lag + 1:
        raise ValueError(
            f"initial_output has {initial.shape[0]} samples, but the model starts from "
            f"max_lag_ + 1 = {max_lag + 1}: pass the outputs of the first "
            f"{max_lag + 1} sample(s)."
        )
    if not np.all(np.isfinite(initial)):
        raise ValueError("initial_output contains NaN or infinity.")
    return initial
