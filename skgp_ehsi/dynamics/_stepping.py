"""Free run and k-step prediction of any fitted scikit-learn model, on the engine's loop.

A model (a regressor, or a ``Pipeline`` that starts with :class:`DynamicFeatures`) is resolved
once into a :class:`Plan`: its predictor and the feature settings it was trained with. The
trajectories then advance in :func:`skgp_ehsi.gp.simulation.step_segments`, the stepping
loop that scores and simulates GP programs, so the feature rows, the speed filter and the
divergence rule are the same for every model; each step costs one ``predict`` call whatever
the number of trajectories, and no DataFrame is built in the loop. A GP model
(:class:`~skgp_ehsi.GPRegressor`, the main job's equations) hands its program over instead
(``_stepping_program``), and the loop steps the program itself, in one compiled call where
the model's engine is the compiled one.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view
from sklearn.linear_model import LinearRegression
from sklearn.pipeline import Pipeline
from sklearn.utils.validation import check_is_fitted

from ..gp.program import Program
from ..gp.simulation import SimulationData, simulate, step_segments
from .derivative import filter_coefficient, speed_step
from .features import DynamicFeatures, feature_layout, feature_names

# The divergence bound of a free run outside fitting (this module's, and
# GPSystemIdentifier.predict's), as a multiple of the largest measured (or initial)
# |output|: far beyond anything a stable model reaches, yet far below float overflow.
BOUND_FACTOR = 1e3


class Plan(NamedTuple):
    """What a simulation needs to know about the model, resolved once."""

    predict: Callable[[np.ndarray], np.ndarray]
    speed: str | None
    position_lags: int
    command_lags: int
    sampling_period: float
    alpha: float
    increment: bool
    silence_names: bool
    #: The model's own program, where the model offers it (``_stepping_program``): the loop
    #: then steps it on ``engine`` without a ``predict`` call per step.
    program: Program | None = None
    engine: str = "numpy"


def resolve_plan(model, features, sampling_period, speed_time_constant, target) -> Plan:
    """Split ``model`` into its feature settings and the predictor, and check they agree.

    The sampling period and the speed time constant may come from the features or from the
    caller, but never differently from both: a simulation whose speed filter differs from the
    training one feeds the model features it has never seen.
    """
    if target not in ("position", "increment"):
        raise ValueError(f"target must be 'position' or 'increment', got {target!r}.")
    regressor = model
    if isinstance(model, Pipeline) and isinstance(model.steps[0][1], DynamicFeatures):
        if len(model.steps) < 2:
            raise ValueError("The pipeline holds only DynamicFeatures; it needs a regressor.")
        if features is not None and features is not model.steps[0][1]:
            raise ValueError("features is read from the pipeline's first step; do not pass it.")
        features = model.steps[0][1]
        check_is_fitted(features)
        # The rest of the pipeline works on the feature vectors the simulator maintains.
        regressor = model.steps[1][1] if len(model.steps) == 2 else model[1:]
    elif features is None:
        features = DynamicFeatures()
    elif not isinstance(features, DynamicFeatures):
        raise TypeError(f"features must be a DynamicFeatures, got {type(features).__name__}.")
    else:
        features._validate_params()
    if not hasattr(regressor, "predict"):
        raise TypeError(f"The model ({type(regressor).__name__}) has no predict method.")
    if hasattr(regressor, "fit"):
        check_is_fitted(regressor)

    names = feature_names(
        speed=features.speed,
        position_lags=features.position_lags,
        command_lags=features.command_lags,
    )
    n_in = getattr(regressor, "n_features_in_", None)
    if n_in is not None and n_in != len(names):
        raise ValueError(
            f"The model was fitted on {n_in} features but the simulated feature vector has "
            f"{len(names)} ({', '.join(names)}); pass the DynamicFeatures it was trained with "
            "as features=, or a Pipeline starting with it."
        )
    names_in = getattr(regressor, "feature_names_in_", None)
    if names_in is not None and list(names_in) != names:
        raise ValueError(
            f"The model was fitted on features {list(names_in)}, but the simulator builds "
            f"{names}; their order and meaning must match."
        )

    dt_features = features.sampling_period
    if dt_features is None:
        dt_features = getattr(features, "sampling_period_", None)
    if (
        sampling_period is not None
        and dt_features is not None
        and not np.isclose(sampling_period, dt_features, rtol=1e-6, atol=0.0)
    ):
        raise ValueError(
            f"sampling_period={sampling_period!r} conflicts with the features' {dt_features!r}."
        )
    dt = sampling_period if sampling_period is not None else dt_features
    if dt is None and features.speed is None:
        dt = 1.0  # without speed the period only scales the time axis, which then counts samples
    elif dt is None:
        raise ValueError(
            "The sampling period is unknown: pass sampling_period=, or features fitted on a "
            "record with a time column."
        )

    tau = features.speed_time_constant
    if speed_time_constant is not None and speed_time_constant != tau:
        # A measured speed did not shape the features, so it may be declared here instead.
        if tau is not None or features.speed == "derived":
            raise ValueError(
                f"speed_time_constant={speed_time_constant!r} conflicts with the features' "
                f"{tau!r}; the simulation must filter its speed as the training data was."
            )
        tau = speed_time_constant

    def predict(X: np.ndarray) -> np.ndarray:
        y = np.asarray(regressor.predict(X), dtype=float)
        if y.size != X.shape[0]:
            raise ValueError(f"The model returned {y.size} values for {X.shape[0]} rows.")
        return y.reshape(-1)

    linear = _linear_predictor(regressor)
    # A GP model can hand over its program, whose features are the simulator's rows in order:
    # the same values as its predict, without the input checks of a call per step.
    hook = getattr(regressor, "_stepping_program", None)
    program, engine = hook() if callable(hook) else (None, "numpy")

    return Plan(
        predict=predict if linear is None else linear,
        speed=features.speed,
        position_lags=features.position_lags,
        command_lags=features.command_lags,
        sampling_period=float(dt),
        alpha=filter_coefficient(float(dt), tau),
        increment=target == "increment",
        silence_names=names_in is not None,
        program=program,
        engine=engine,
    )


def _linear_predictor(regressor) -> Callable[[np.ndarray], np.ndarray] | None:
    """``X @ coef_ + intercept_`` for a fitted scikit-learn linear model of one output whose
    ``predict`` and decision function are :class:`~sklearn.linear_model.LinearRegression`'s
    own (Lars, LassoLars and LassoCV inherit both; in scikit-learn 1.9 Ridge, Lasso and
    ElasticNet have their own ``predict`` or decision function and take the general path),
    else None.

    That ``predict`` validates its input on every call, which costs far more than the product
    on the few rows of one step (an ARX model stepped 3,000 times spent 1.2 ms per step in it);
    the simulator builds every row itself, so the check is already done. Same arithmetic, so
    the same trajectory.
    """
    kind = type(regressor)
    if (kind.predict is not LinearRegression.predict
            or getattr(kind, "_decision_function", None)
            is not LinearRegression._decision_function):
        return None
    coef, intercept = getattr(regressor, "coef_", None), getattr(regressor, "intercept_", None)
    if not isinstance(coef, np.ndarray) or coef.ndim != 1 or intercept is None:
        return None
    return lambda X: X @ coef + intercept


def run_steps(plan: Plan, position: np.ndarray, speed: np.ndarray, commands: np.ndarray,
              bound: float, last_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Step every trajectory ``len(commands)`` times on the model, in the engine's loop.

    ``position`` (B, position_lags + 1) holds each trajectory's current and earlier
    positions, ``speed`` (B,) its current speed, ``commands`` (n_steps, command_lags + 1, B)
    the current and lagged commands of each step (a strided view will do). The loop is
    :func:`skgp_ehsi.gp.simulation.step_segments`, the one that scores and simulates GP
    programs, with the band ``[-bound, bound]``. Returns the positions (n_steps, B), NaN from
    a trajectory's divergence on (with ``last_only``, the last step's alone, (1, B)), and each
    trajectory's diverging step (-1 if none).
    """
    n_traj = position.shape[0]
    has_speed = plan.speed is not None
    layout = feature_layout(speed=plan.speed, position_lags=plan.position_lags,
                            command_lags=plan.command_lags,
                            sampling_period=plan.sampling_period, alpha=plan.alpha,
                            increment=plan.increment)
    n_steps = commands.shape[0]
    segments = SimulationData(
        layout, commands, position[:, 0].copy(), position[:, 1:].T.copy(),
        speed[None, :].copy() if has_speed else np.empty((0, n_traj)),
        np.broadcast_to(np.nan, (n_steps, n_traj)), np.broadcast_to(True, (n_steps, n_traj)),
        -float(bound), float(bound), np.zeros(n_traj, dtype=int), np.zeros(n_traj, dtype=int),
    )

    if plan.program is not None and not last_only:
        return simulate(plan.program, 0.0, 1.0, segments, stop_on_divergence=False,
                        engine=plan.engine)

    def predict(rows: np.ndarray) -> np.ndarray:
        # The model reads samples as rows, in DynamicFeatures' columns: the layout's order.
        return plan.predict(np.ascontiguousarray(rows.T))

    with warnings.catch_warnings():
        if plan.silence_names:
            # The model knows the feature names; the simulator checked them once, up front.
            warnings.filterwarnings("ignore", message="X does not have valid feature names")
        # A GPRegressor warns of non-finite predictions; here they are divergence, which the
        # loop detects and reports once, as SimulationDivergedWarning.
        warnings.filterwarnings("ignore", message=r"\d+ of \d+ predictions are not finite")
        return step_segments(predict, segments, stop_on_divergence=False, last_only=last_only)


def filtered_speed(positions: np.ndarray, position0: np.ndarray, speed0: np.ndarray,
                   plan: Plan) -> np.ndarray:
    """The speed along simulated ``positions`` (n_steps, B) that follow ``position0`` (B,),
    where the speed was ``speed0`` (B,), by the training filter: bit for bit what the stepping
    loop computes inside it when the speed is a feature, and NaN where the position is."""
    speeds = np.empty_like(positions)
    position, speed = position0, speed0
    with np.errstate(all="ignore"):
        for j in range(positions.shape[0]):
            speed = speed_step(speed, position, positions[j], plan.sampling_period, plan.alpha)
            speeds[j], position = speed, positions[j]
    return speeds


def default_bound(reference: np.ndarray, divergence_bound: float | None) -> float:
    """The given bound, else ``BOUND_FACTOR`` times the largest ``|reference|`` (or 1)."""
    if divergence_bound is not None:
        if not divergence_bound > 0:
            raise ValueError(f"divergence_bound must be > 0, got {divergence_bound!r}.")
        return float(divergence_bound)
    scale = float(np.max(np.abs(reference))) if reference.size else 0.0
    return BOUND_FACTOR * (scale if scale > 0 else 1.0)


def free_run(plan, command, history, speed_history, bound):
    """Core of the free run on (B, N) commands and (B, H) initial positions and speeds."""
    n_samples = command.shape[1]
    H, P, Q = history.shape[1], plan.position_lags, plan.command_lags
    # Edge padding before the first sample, as DynamicFeatures does: at rest before the start.
    padded = np.concatenate([np.repeat(history[:, :1], P, axis=1), history], axis=1)
    position = padded[:, ::-1][:, : P + 1].copy()
    speed = speed_history[:, -1].copy()
    cmd = np.concatenate([np.repeat(command[:, :1], Q, axis=1), command], axis=1)
    # Step j reads the commands of sample H - 1 + j and its Q lags: windows of the padded
    # commands, current first, as (n_steps, Q + 1, B) views.
    windows = sliding_window_view(cmd, Q + 1, axis=1)[:, H - 1 : n_samples - 1, ::-1]
    steps, diverged_at = run_steps(plan, position, speed, windows.transpose(1, 2, 0), bound)
    speeds = filtered_speed(steps, position[:, 0], speed, plan)
    if plan.speed is None:
        # A model that does not read the speed never sees it overflow; the result reports it,
        # so a speed that does (a step beyond float range over a tiny period) is divergence
        # there too, as it is in the loop for a model that reads it.
        overflow = np.isfinite(steps) & ~np.isfinite(speeds)
        for b in np.flatnonzero(overflow.any(axis=0)):
            first = int(np.argmax(overflow[:, b]))
            steps[first:, b] = speeds[first:, b] = np.nan
            diverged_at[b] = first
    out_position = np.concatenate([history, steps.T], axis=1)
    out_speed = np.concatenate([speed_history, speeds.T], axis=1)
    return out_position, out_speed, np.where(diverged_at >= 0, diverged_at + H, -1)
