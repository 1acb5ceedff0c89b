"""Simulation of one-step models: the segments to run, the regressor layout, the stepping loop.

A candidate ``f`` predicts the next output (or its increment) from the current output, its
derivatives, the inputs and their lags. One-step error rewards ``y[k+1] ~ y[k]`` and says nothing
about stability; here the candidate is scored by the error of its own trajectories instead:

- **multiple shooting**: the records are cut into segments of ``horizon`` steps, each started
  from the measured state (output, its lags and its derivative states at the segment start);
- **free run**: one segment per record, from the record's first ``max_lag + 1`` samples.

All segments advance together: each step evaluates the program once on a (n_features,
n_segments) matrix, so a score costs ``horizon`` interpreter passes over ``n_segments`` samples,
not a Python loop per sample. Segments never cross record boundaries.

Derivatives (speed, acceleration) are not read from the record inside a segment: they are
recomputed from the simulated output with the *same* causal filter that produced the training
features (``derivative_step``, normally :func:`skgp_ehsi.dynamics.derivative.speed_step`; it is
passed in because ``gp/`` does not import the sklearn side of the package).

A trajectory that leaves the bounded band around the measured outputs, or turns non-finite, is
diverged; :mod:`~skgp_ehsi.gp.simulation_scoring` scores programs with this loop (a diverged
one gets ``inf``, the worst loss).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .codes import CONSTANT, feature_code
from .evaluate import evaluate
from .parallel import FitData
from .program import Program

__all__ = [
    "SimulationData",
    "SimulationLayout",
    "Trajectory",
    "constants_as_features",
    "filtered_derivatives",
    "make_simulation_data",
    "one_step_data",
    "output_band",
    "runge_kutta_step",
    "simulate",
    "step_segments",
]

@dataclass(frozen=True)
class SimulationLayout:
    """Meaning of the feature rows of a one-step model, shared by training and simulation.

    Rows, in order: the output ``y``; its ``n_derivatives`` filtered derivatives (speed, then
    acceleration); the ``n_inputs`` inputs; ``output_lags`` earlier outputs; then for each input
    its ``input_lags`` earlier values. Lags before a record's first sample repeat that sample.

    The model's value is the next output (``increment=False``) or its increment (``True``).
    With ``continuous`` it is a time derivative instead, of the output's highest derivative
    state: ``dy/dt = f`` without derivatives, ``d2y/dt2 = f`` with the speed, and so on. The
    derivative states are then the model's own (the speed is the integral of the
    acceleration, not a filtered difference), and each sampling period is integrated by the
    classical fourth-order Runge-Kutta method with the inputs and lags held over the period.
    """

    n_inputs: int
    output_lags: int = 0
    input_lags: int = 0
    n_derivatives: int = 0
    sampling_period: float = 1.0
    alpha: float = 0.0
    derivative_step: Callable | None = None
    increment: bool = True
    continuous: bool = False

    def __post_init__(self) -> None:
        if self.continuous and self.increment:
            raise ValueError("A continuous-time model gives a derivative, not an increment: "
                             "pass increment=False with continuous=True.")
        if self.n_derivatives and self.derivative_step is None and not self.continuous:
            raise ValueError("n_derivatives > 0 needs the derivative_step filter.")

    @property
    def value_at_rest(self) -> bool:
        """Is the model's value 0 where the output holds still (an increment, a derivative)?"""
        return self.increment or self.continuous

    @property
    def n_features(self) -> int:
        return 1 + self.n_derivatives + self.n_inputs * (1 + self.input_lags) + self.output_lags

    @property
    def max_lag(self) -> int:
        return max(self.output_lags, self.input_lags)

    @functools.cached_property  # read by every stepping-loop call, thousands of times a fit
    def input_slots(self) -> np.ndarray:
        """Rows of the inputs, current values first, then each input's lags."""
        current = 1 + self.n_derivatives + np.arange(self.n_inputs)
        first_lag = 1 + self.n_derivatives + self.n_inputs + self.output_lags
        lagged = first_lag + np.arange(self.n_inputs * self.input_lags)
        return np.concatenate([current, lagged]).astype(np.int64)

    @property
    def lag_slot(self) -> int:
        """Row of the first output lag (the output lags are the ``output_lags`` rows from it)."""
        return 1 + self.n_derivatives + self.n_inputs

    @property
    def state_slots(self) -> np.ndarray:
        """Rows a free run computes itself: the output, its derivatives and its lags (the
        other rows are the inputs and their lags, which the record gives)."""
        own = np.arange(1 + self.n_derivatives)
        return np.concatenate([own, self.lag_slot + np.arange(self.output_lags)]).astype(np.int64)


@dataclass(frozen=True)
class Trajectory:
    """One record: output ``y`` (N,), its derivative states (n_derivatives, N), inputs (m, N)."""

    y: np.ndarray
    derivatives: np.ndarray
    inputs: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.y.size)

    def take(self, rows) -> Trajectory:
        """The record at sample ``rows`` (a slice or an index array), states kept aligned."""
        return Trajectory(self.y[rows], self.derivatives[:, rows], self.inputs[:, rows])


def _exogenous(trajectory: Trajectory, times: np.ndarray, layout: SimulationLayout) -> np.ndarray:
    """Input rows (current, then each input's lags) at record rows ``times``, edge-padded."""
    u = trajectory.inputs
    lags = np.maximum(times[None, :] - np.arange(1, layout.input_lags + 1)[:, None], 0)
    lagged = u[:, lags].reshape(layout.n_inputs * layout.input_lags, times.size)
    return np.concatenate([u[:, times], lagged], axis=0)


def _state(trajectory: Trajectory, times: np.ndarray, layout: SimulationLayout):
    """Measured output, output lags (P, n) and derivative states at record rows ``times``."""
    y = trajectory.y
    lags = np.maximum(times[None, :] - np.arange(1, layout.output_lags + 1)[:, None], 0)
    return y[times], y[lags], trajectory.derivatives[:, times]


def one_step_data(trajectories: Sequence[Trajectory], layout: SimulationLayout) -> FitData:
    """The one-step regression problem of the records: rows ``k`` paired with ``k + 1``.

    The target is ``y[k+1] - y[k]`` when ``layout.increment`` (the increment keeps the trivial
    ``y[k+1] = y[k]`` from dominating at fast sampling), else ``y[k+1]``; for a
    ``continuous`` layout, the forward difference of the highest derivative state over the
    sampling period (of ``y`` itself without derivatives), the Euler estimate of the
    derivative the model gives. Pairs never span two records, and start at ``k = max_lag``,
    where every lag is measured (as the simulations do).
    """
    blocks, targets = [], []
    for trajectory in trajectories:
        times = np.arange(layout.max_lag, trajectory.n_samples - 1)
        y, lags, derivatives = _state(trajectory, times, layout)
        rows = np.empty((layout.n_features, times.size))
        rows[0] = y
        rows[1 : 1 + layout.n_derivatives] = derivatives
        rows[layout.input_slots] = _exogenous(trajectory, times, layout)
        rows[layout.lag_slot : layout.lag_slot + layout.output_lags] = lags
        blocks.append(rows)
        following = trajectory.y[times + 1]
        if layout.continuous:
            highest = (trajectory.derivatives[layout.n_derivatives - 1]
                       if layout.n_derivatives else trajectory.y)
            targets.append((highest[times + 1] - highest[times]) / layout.sampling_period)
        else:
            targets.append(following - y if layout.increment else following)
    rows = np.ascontiguousarray(np.concatenate(blocks, axis=1))
    y = np.concatenate(targets)
    return FitData(rows, y, np.ones_like(y))


@dataclass(frozen=True)
class SimulationData:
    """Segments to simulate, all advanced together; built by :func:`make_simulation_data`.

    Shapes: ``exogenous`` (horizon, n_input_rows, S); ``y0`` (S,), ``y_lags`` (P, S) and
    ``derivatives0`` (n_derivatives, S) the measured start states; ``target`` and ``active``
    (horizon, S), ``active`` False after a segment's last step. Outputs outside
    ``[lower, upper]`` count as diverged.
    """

    layout: SimulationLayout
    exogenous: np.ndarray
    y0: np.ndarray
    y_lags: np.ndarray
    derivatives0: np.ndarray
    target: np.ndarray
    active: np.ndarray
    lower: float
    upper: float
    segment_record: np.ndarray
    segment_start: np.ndarray
    one_step_weight: float = 0.0

    @property
    def n_segments(self) -> int:
        return int(self.y0.size)

    @property
    def horizon(self) -> int:
        return int(self.active.shape[0])

    @property
    def n_steps(self) -> int:
        return int(self.active.sum())


def output_band(trajectories: Sequence[Trajectory], margin: float) -> tuple[float, float]:
    """``[min - margin * range, max + margin * range]`` of the measured outputs."""
    low = min(float(t.y.min()) for t in trajectories)
    high = max(float(t.y.max()) for t in trajectories)
    spread = high - low if high > low else max(abs(high), 1.0)
    return low - margin * spread, high + margin * spread


def make_simulation_data(
    trajectories: Sequence[Trajectory],
    layout: SimulationLayout,
    horizon: int | None = None,
    *,
    divergence_margin: float = 1.0,
    band: tuple[float, float] | None = None,
    one_step_weight: float = 0.0,
) -> SimulationData:
    """Cut records into segments of ``horizon`` steps (None: one free run per record).

    Segments start at ``max_lag``, ``max_lag + horizon``, ... of each record, from the measured
    state there, and never cross a record boundary (the last one of a record may be shorter).
    ``band`` overrides the divergence band, otherwise :func:`output_band` with
    ``divergence_margin``. ``one_step_weight`` blends the one-step error into the loss (see
    :class:`SimulationScorer`).
    """
    if not 0.0 <= one_step_weight < 1.0:
        raise ValueError(f"one_step_weight must be in [0, 1), got {one_step_weight!r}.")
    if horizon is not None and horizon < 1:
        raise ValueError(f"horizon must be >= 1 or None, got {horizon!r}.")
    starts, lengths, owners = [], [], []
    for r, trajectory in enumerate(trajectories):
        first, last = layout.max_lag, trajectory.n_samples - 1  # last row with a successor
        if last <= first:
            raise ValueError(
                f"record {r} has {trajectory.n_samples} samples; a simulation after "
                f"{layout.max_lag} lag(s) needs at least {layout.max_lag + 2}."
            )
        step = horizon if horizon is not None else last - first
        for s in range(first, last, step):
            starts.append(s)
            lengths.append(min(step, last - s))
            owners.append(r)
    starts, lengths, owners = np.array(starts), np.array(lengths), np.array(owners)
    n_steps = int(lengths.max())
    j = np.arange(n_steps)[:, None]
    active = j < lengths[None, :]
    # Past its end a segment repeats its last inputs; it is frozen there and never scored.
    times = starts[None, :] + np.minimum(j, lengths[None, :] - 1)
    exogenous = np.empty((n_steps, layout.n_inputs * (1 + layout.input_lags), starts.size))
    target = np.empty((n_steps, starts.size))
    y0, y_lags = np.empty(starts.size), np.empty((layout.output_lags, starts.size))
    derivatives0 = np.empty((layout.n_derivatives, starts.size))
    for r, trajectory in enumerate(trajectories):
        mine = np.flatnonzero(owners == r)
        if mine.size == 0:
            continue
        t = times[:, mine]
        exogenous[:, :, mine] = np.moveaxis(
            _exogenous(trajectory, t.ravel(), layout).reshape(-1, n_steps, mine.size), 0, 1
        )
        target[:, mine] = trajectory.y[t + 1]
        y0[mine], y_lags[:, mine], derivatives0[:, mine] = _state(trajectory, starts[mine], layout)
    lower, upper = band if band is not None else output_band(trajectories, divergence_margin)
    return SimulationData(
        layout, exogenous, y0, y_lags, derivatives0, target, active, float(lower), float(upper),
        owners, starts, float(one_step_weight),
    )


def simulate(
    program: Program,
    intercept: float,
    slope: float,
    data: SimulationData,
    *,
    stop_on_divergence: bool = True,
    hold_at_band: bool = False,
    engine: str = "numpy",
    parameters: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Run all segments of ``data`` on the scaled program ``intercept + slope * program``.

    Returns ``(outputs, diverged_at)``: ``outputs`` (horizon, S) is the simulated ``y`` after
    each step (NaN from a segment's divergence on), ``diverged_at`` (S,) the step at which each
    segment left the band or turned non-finite (-1 if never). With ``stop_on_divergence`` the
    first divergence returns None at once, which is all a fitness needs. With
    ``hold_at_band`` an output outside the band is held at its nearest edge (NaN at the lower
    one) and the segment goes on, so no output leaves the band: an output-error optimiser gets
    a large but finite residual that says "worse" where NaN would stop it (only a derivative
    state that overflows still ends a segment, which a band from measured data rules out).
    ``engine="compiled"`` runs this whole loop in one call of
    :func:`~skgp_ehsi.gp.compiled.simulate_segments` where the program's primitives and the
    layout's derivative filter allow; otherwise, and
    with the numpy engine, it runs here.

    ``parameters`` (n_parameters, S), if given, are rows read after the layout's features
    (feature ``n_features + i`` is row ``i``, the same in every step): a program whose
    constants are such features (:func:`constants_as_features`) then steps one parameter
    vector per segment, so that many vectors advance in one vectorised pass (the finite
    differences of an output-error fit). Those runs are numpy's.
    """
    layout = data.layout
    if (engine == "compiled" and parameters is None
            and _compiled_simulation_applies(program, layout)):
        from .compiled import simulate_segments

        return simulate_segments(program, intercept, slope, data, stop_on_divergence,
                                 hold_at_band)

    def change_of(rows: np.ndarray) -> np.ndarray:
        change = evaluate(program, rows)
        if slope != 1.0 or intercept != 0.0:
            change = intercept + slope * change
        return change

    return step_segments(change_of, data, stop_on_divergence=stop_on_divergence,
                         hold_at_band=hold_at_band, parameters=parameters)


def step_segments(
    model: Callable[[np.ndarray], np.ndarray],
    data: SimulationData,
    *,
    stop_on_divergence: bool = True,
    hold_at_band: bool = False,
    parameters: np.ndarray | None = None,
    last_only: bool = False,
) -> tuple[np.ndarray, np.ndarray] | None:
    """The stepping loop: advance every segment of ``data`` on the one-step ``model``.

    ``model(rows)`` maps feature rows (n_features, n) in the layout of ``data`` to the ``n``
    next outputs (their increments, or a continuous layout's derivative: see
    :class:`SimulationLayout`); :func:`simulate` passes a program's evaluation,
    :mod:`skgp_ehsi.dynamics` a fitted scikit-learn model's ``predict``. Once a segment has
    diverged the model sees only the segments still running, and once none is left the loop
    ends. Returns ``(outputs, diverged_at)`` as :func:`simulate` does; its keywords mean the
    same. With ``last_only`` ``outputs`` holds the last step alone, shape (1, S): what a
    k-step prediction over many windows needs, in ``S`` values instead of ``horizon * S``.

    The divergence rule, the same in the compiled twin of this loop: an output that is not
    inside ``[data.lower, data.upper]`` (so NaN too), or a derivative state that turns
    non-finite (a speed that overflows on a tiny sampling period), ends the segment at that
    step; with ``hold_at_band`` the output is held at the band instead and only a
    non-finite derivative state can end it.
    """
    layout = data.layout
    n_derivatives, P, S = layout.n_derivatives, layout.output_lags, data.n_segments
    n_parameters = 0 if parameters is None else parameters.shape[0]
    rows = np.empty((layout.n_features + n_parameters, S))
    if n_parameters:
        rows[layout.n_features:] = parameters
    input_slots, lag_slot = layout.input_slots, layout.lag_slot
    y, lags, derivatives = data.y0.copy(), data.y_lags.copy(), data.derivatives0.copy()
    outputs = np.full((1 if last_only else data.horizon, S), np.nan)
    diverged_at = np.full(S, -1)
    alive = np.ones(S, dtype=bool)
    running = None  # every segment; the indices of those still running after a divergence
    dt = layout.sampling_period
    with np.errstate(all="ignore"):
        for j in range(data.horizon):
            rows[0] = y
            rows[1 : 1 + n_derivatives] = derivatives
            rows[input_slots] = data.exogenous[j]
            rows[lag_slot : lag_slot + P] = lags
            if layout.continuous:
                following, updates = runge_kutta_step(model, rows, running, y, derivatives, dt)
            else:
                following = _value(model, rows, running)
                if layout.increment:
                    following = y + following
            active = data.active[j] & alive
            if hold_at_band:
                # fmax before fmin: NaN goes to the lower edge, as the compiled loop does.
                held = np.fmin(np.fmax(following, data.lower), data.upper)
                following = np.where(active, held, following)
            if not layout.continuous:
                updates = filtered_derivatives(layout, derivatives, y, following)
            # "not inside" rather than "outside", so NaN counts as diverged too.
            bad = active & ~((following >= data.lower) & (following <= data.upper))
            if n_derivatives:
                bad |= active & ~np.isfinite(updates).all(axis=0)
            if bad.any():
                if stop_on_divergence:
                    return None
                diverged_at[bad] = j
                alive &= ~bad
                active &= ~bad
                running = np.flatnonzero(alive)
            following = np.where(active, following, y)
            derivatives = np.where(active, updates, derivatives)
            if P:
                lags[1:] = lags[:-1].copy()
                lags[0] = y
            y = following
            outputs[0 if last_only else j] = np.where(alive, following, np.nan)
            if running is not None and running.size == 0:
                break
    return outputs, diverged_at


def filtered_derivatives(layout: SimulationLayout, derivatives: np.ndarray, output: np.ndarray,
                         following: np.ndarray) -> np.ndarray:
    """A discrete-time model's derivative states (n_derivatives, S) after a step of the output
    from ``output`` to ``following`` (S,): the speed filtered from the output, the
    acceleration from the speed, by ``layout.derivative_step`` (the training filter)."""
    updates = np.empty(derivatives.shape)  # (n_derivatives, S), whatever shape f returned
    source_old, source_new = output, following
    for d in range(layout.n_derivatives):
        updates[d] = layout.derivative_step(derivatives[d], source_old, source_new,
                                            layout.sampling_period, layout.alpha)
        source_old, source_new = derivatives[d], updates[d]
    return updates


def _value(model: Callable[[np.ndarray], np.ndarray], rows: np.ndarray,
           running: np.ndarray | None) -> np.ndarray:
    """The model on every segment's rows, or on the running ones only (NaN for the rest)."""
    if running is None:
        return model(rows)
    value = np.full(rows.shape[1], np.nan)
    value[running] = model(rows[:, running])
    return value


def runge_kutta_step(
    model: Callable[[np.ndarray], np.ndarray],
    rows: np.ndarray,
    running: np.ndarray | None,
    y: np.ndarray,
    derivatives: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The output and its derivative states one period on, by the classical Runge-Kutta
    method: the state is ``(y, y', ..., y^(n))`` and the model gives ``y^(n+1)``; the inputs
    and lags in ``rows`` (n_features, S) are held over the period. ``y`` is (S,),
    ``derivatives`` (n, S); ``running`` lists the columns the model is evaluated on (None:
    all; the others give NaN). Returns ``(y, derivatives)`` one period on. Writes the
    stages' states into ``rows``."""
    n_derivatives = derivatives.shape[0]
    state = np.concatenate([y[None, :], derivatives])

    def slope(at: np.ndarray) -> np.ndarray:
        rows[: 1 + n_derivatives] = at
        return np.concatenate([at[1:], _value(model, rows, running)[None, :]])

    k1 = slope(state)
    k2 = slope(state + (0.5 * dt) * k1)
    k3 = slope(state + (0.5 * dt) * k2)
    k4 = slope(state + dt * k3)
    following = state + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return following[0], following[1:]


def constants_as_features(program: Program, first_feature: int) -> Program:
    """``program`` with its ``k``-th constant node (prefix order) read from feature
    ``first_feature + k`` instead, for :func:`simulate`'s ``parameters``.

    Examples
    --------
    >>> from skgp_ehsi.gp.parse import parse
    >>> from skgp_ehsi.gp.primitives import FunctionSet
    >>> program = parse("0.5 * x0 + 2.0", ["x0"], FunctionSet.from_names(["add", "mul"]))
    >>> str(constants_as_features(program, 1))
    'x1 * x0 + x2'
    """
    is_constant = program.codes == CONSTANT
    codes = program.codes.copy()
    codes[is_constant] = feature_code(first_feature + np.arange(int(is_constant.sum())))
    return Program(codes, np.zeros(codes.size), program.function_set)


def _compiled_simulation_applies(program: Program, layout: SimulationLayout) -> bool:
    """Can the compiled stepping loop run this: built-in primitives, and a derivative filter
    that is the filtered backward difference it implements?"""
    from .compiled import compilable

    if not compilable(program.function_set):
        return False
    return layout.continuous or not layout.n_derivatives or _is_filtered_difference(
        layout.derivative_step, layout.sampling_period, layout.alpha)


@functools.lru_cache(maxsize=16)
def _is_filtered_difference(step, dt: float, alpha: float) -> bool:
    # Checked by what the filter computes, not by its name: the engine does not import the
    # dynamics module that defines it. Once per filter and period, not once per simulation.
    v, old, new = np.random.default_rng(0).normal(size=(3, 64))
    expected = alpha * v + (1.0 - alpha) * ((new - old) / dt)
    return bool(np.array_equal(step(v, old, new, dt, alpha), expected))
