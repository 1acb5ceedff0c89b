"""Linear models of an identified system around an operating point, and its equilibria.

A :class:`~skgp_ehsi.GPSystemIdentifier` model steps ``y[k+1] = y[k] + f(r[k])`` (or
``y[k+1] = f(r[k])``), where the regressors ``r`` are the output, its filtered derivatives, the
inputs and their lags (:class:`~skgp_ehsi.gp.simulation.SimulationLayout`). Its state is
``x = (y, derivatives, output lags, input lags)``: the derivative filter and the lag shifts
are linear, so the only nonlinear part of the state equation is ``f``. :func:`linearize`
takes the exact gradient of ``f`` at the operating point (reverse mode through the program,
:func:`~skgp_ehsi.gp.evaluate.evaluate_with_jacobian`, with each regressor read as a
constant) and assembles the discrete-time state space ``x+ = A x + B u``, ``y = C x``
around it. :func:`equilibria` finds the outputs at which a constant input holds the system at
rest (every lag equal, derivatives 0): the roots of ``f`` (or of ``f - y``) on a grid of
outputs, refined by Brent's method.

A continuous-time model (``target="derivative"``) gives the highest derivative of the output,
and its discrete-time map is the Runge-Kutta step over one sampling period
(:func:`~skgp_ehsi.gp.simulation.runge_kutta_step`). :func:`linearize` then differentiates
that step exactly, stage by stage: at an equilibrium, where every stage sits at the rest
point, ``A`` of the output and its derivatives is ``I + hJ + (hJ)^2/2 + (hJ)^3/6 +
(hJ)^4/24`` of the continuous-time Jacobian ``J``, fourth-order close to ``exp(hJ)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..gp.evaluate import evaluate, evaluate_with_jacobian
from ..gp.program import CONSTANT, Program
from ..gp.simulation import SimulationLayout, filtered_derivatives, runge_kutta_step

__all__ = ["Linearization", "equilibria", "linearize", "operating_point",
           "state_and_input_names", "state_layout", "state_update"]

_GRID_POINTS = 4001


@dataclass(frozen=True)
class Linearization:
    """``x[k+1] = A x[k] + B u[k]``, ``y[k] = C x[k] + D u[k]`` in deviations from the
    operating point ``(state, inputs)``, with sampling period ``dt``.

    Attributes
    ----------
    A, B, C, D : ndarray
        Shapes (n, n), (n, m), (1, n), (1, m).
    dt : float
        Sampling period [s] (1 when the model was fitted per sample).
    state_names, input_names : list of str
        The states (the output, its derivatives, the output lags, the input lags) and inputs.
    output : float
        The operating output.
    inputs : ndarray of shape (m,)
        The operating inputs.
    is_equilibrium : bool
        True when the operating point is at rest (every lag equal, derivatives 0, the model's
        step returning the same output).
    state : ndarray of shape (n,) or None
        The operating point's state, in the order of ``state_names`` (the start of a loop
        closed around :func:`state_update`).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    state_names: list[str]
    input_names: list[str]
    output: float
    inputs: np.ndarray
    is_equilibrium: bool = field(default=True)
    state: np.ndarray | None = None

    @property
    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A`` (discrete time), by decreasing magnitude."""
        poles = np.linalg.eigvals(self.A)
        return poles[np.argsort(-np.abs(poles), kind="stable")]

    @property
    def is_stable(self) -> bool:
        """All poles strictly inside the unit circle."""
        return bool(np.all(np.abs(self.poles) < 1.0))

    @property
    def static_gain(self) -> np.ndarray:
        """``dy/du`` at rest for each input, ``C (I - A)^-1 B + D``; inf where a pole is 1."""
        identity = np.eye(self.A.shape[0])
        try:
            solved = np.linalg.solve(identity - self.A, self.B)
        except np.linalg.LinAlgError:
            return np.full(self.B.shape[1], np.inf)
        return (self.C @ solved + self.D)[0]

    def pole_table(self):
        """One row per pole: the pole, its continuous-time equivalent ``s = ln(z) / dt``,
        time constant ``-1 / Re(s)`` [s], natural frequency ``|s|`` [rad/s] and damping
        ``-Re(s) / |s|``; a pole at 0 (a pure delay) has no continuous equivalent (NaN)."""
        import pandas as pd

        # Whole columns of one dtype each: pandas 2.0 cannot infer a column from rows that
        # mix real and complex values.
        poles = np.asarray(self.poles, dtype=complex)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(poles != 0, np.log(np.where(poles != 0, poles, 1.0)) / self.dt,
                         complex(np.nan, np.nan))
            time_constant = np.where(s.real != 0, -1.0 / s.real, np.inf)
            damping = -s.real / np.abs(s)
        return pd.DataFrame({"pole": self.poles, "magnitude": np.abs(poles), "s": s,
                             "time_constant": time_constant, "natural_frequency": np.abs(s),
                             "damping": damping})

    def frequency_response(self, frequencies: np.ndarray, input: int = 0) -> np.ndarray:
        """Complex gain from input ``input`` to the output at ``frequencies`` [rad/s] (below
        the Nyquist frequency ``pi / dt``)."""
        z = np.exp(1j * np.asarray(frequencies, dtype=float) * self.dt)
        identity = np.eye(self.A.shape[0])
        b, c, d = self.B[:, input], self.C[0], self.D[0, input]
        return np.array([c @ np.linalg.solve(zk * identity - self.A, b) + d for zk in z])

    def bandwidth(self, input: int = 0) -> float:
        """The lowest frequency [rad/s] at which the gain from input ``input`` falls to
        ``1/sqrt(2)`` of its static gain (-3 dB); NaN when the static gain is not finite
        (an integrator) or 0, or when the gain stays above that up to the Nyquist
        frequency."""
        from scipy.optimize import brentq

        static = abs(self.static_gain[input])
        if not np.isfinite(static) or static == 0.0:
            return np.nan
        nyquist = np.pi / self.dt
        grid = np.logspace(np.log10(1e-6 * nyquist), np.log10(nyquist), 600)
        below = np.abs(self.frequency_response(grid, input)) < static / np.sqrt(2.0)
        if not below.any():
            return np.nan
        k = int(np.argmax(below))
        if k == 0:
            return float(grid[0])

        def excess(w: float) -> float:
            return abs(self.frequency_response([w], input)[0]) - static / np.sqrt(2.0)

        return float(brentq(excess, grid[k - 1], grid[k], xtol=1e-12 * grid[k]))

    def to_dlti(self, input: int | None = None):
        """:class:`scipy.signal.StateSpace` (discrete, ``dt``) of every input, or of one."""
        from scipy import signal

        columns = slice(None) if input is None else slice(input, input + 1)
        return signal.StateSpace(self.A, self.B[:, columns], self.C, self.D[:, columns],
                                 dt=self.dt)

    def to_control(self):
        """python-control ``StateSpace`` (discrete, ``dt``) with the state, input and output
        names (the optional ``control`` extra)."""
        try:
            import control
        except ImportError as error:
            from .._extras import install_hint

            raise ImportError(f"to_control needs python-control: {install_hint('control')}"
                              ) from error
        return control.ss(self.A, self.B, self.C, self.D, self.dt, states=self.state_names,
                          inputs=self.input_names, outputs=["y"])


def state_layout(layout: SimulationLayout):
    """Regressor row of each state and input: the output, its derivatives, the output lags and
    the input lags are states; the current inputs are inputs."""
    n_derivatives, m = layout.n_derivatives, layout.n_inputs
    output_lag_rows = list(range(layout.lag_slot, layout.lag_slot + layout.output_lags))
    first_input_lag = layout.lag_slot + layout.output_lags
    input_lag_rows = list(range(first_input_lag, first_input_lag + m * layout.input_lags))
    state_rows = [0, *range(1, 1 + n_derivatives), *output_lag_rows, *input_lag_rows]
    input_rows = list(range(1 + n_derivatives, 1 + n_derivatives + m))
    return state_rows, input_rows


def state_and_input_names(layout: SimulationLayout,
                          regressor_names: Sequence[str]) -> tuple[list[str], list[str]]:
    """Names of the states and inputs of :func:`linearize` and :func:`state_update`."""
    state_rows, input_rows = state_layout(layout)
    return [regressor_names[r] for r in state_rows], [regressor_names[r] for r in input_rows]


def _regressors(layout: SimulationLayout, output: np.ndarray, inputs: np.ndarray) -> np.ndarray:
    """Rows (n_features, n) of the resting states at ``output`` (n,) under ``inputs`` (m,)."""
    rows = np.zeros((layout.n_features, output.size))  # derivatives 0: at rest
    rows[0] = output
    rows[layout.lag_slot:layout.lag_slot + layout.output_lags] = output
    for i, row in enumerate(state_layout(layout)[1]):
        rows[row] = inputs[i]
        first = layout.lag_slot + layout.output_lags + i * layout.input_lags
        rows[first:first + layout.input_lags] = inputs[i]
    return rows


def _step_residual(program: Program, layout: SimulationLayout, output: np.ndarray,
                   inputs: np.ndarray) -> np.ndarray:
    """How far one step moves the resting state at each ``output``: 0 at an equilibrium."""
    with np.errstate(all="ignore"):
        value = np.broadcast_to(evaluate(program, _regressors(layout, output, inputs)),
                                output.shape)
    return value if layout.value_at_rest else value - output


def equilibria(program: Program, layout: SimulationLayout, inputs: Sequence[float],
               search: tuple[float, float]) -> np.ndarray:
    """Outputs at which the constant ``inputs`` hold the model at rest, within ``search``.

    The step's residual is evaluated on a grid of outputs over ``search``; every sign change
    (and every grid point where it is exactly 0) is refined by Brent's method to machine
    precision. Equilibria closer together than the grid's spacing may be missed.
    """
    from scipy.optimize import brentq

    inputs = np.asarray(inputs, dtype=float).reshape(layout.n_inputs)
    grid = np.linspace(search[0], search[1], _GRID_POINTS)
    residual = _step_residual(program, layout, grid, inputs)
    finite = np.isfinite(residual)
    roots = list(grid[finite & (residual == 0.0)])
    changes = np.flatnonzero(finite[:-1] & finite[1:]
                             & (np.sign(residual[:-1]) * np.sign(residual[1:]) < 0))

    def scalar(y: float) -> float:
        return float(_step_residual(program, layout, np.array([y]), inputs)[0])

    for k in changes.tolist():
        roots.append(brentq(scalar, grid[k], grid[k + 1], xtol=1e-14,
                            rtol=4 * np.finfo(float).eps))
    return np.unique(np.array(roots, dtype=float))


def _gradient(program: Program, point: np.ndarray) -> np.ndarray:
    """``df/dr`` at the regressors ``point`` (n_features,): each feature leaf becomes a
    constant, and reverse mode differentiates by the constants; a feature's partials add."""
    codes = program.codes.copy()
    constants = program.constants.copy()
    features = np.flatnonzero(codes <= -2)
    index = -codes[features] - 2
    codes[features], constants[features] = CONSTANT, point[index]
    as_constants = Program(codes, constants, program.function_set)
    with np.errstate(all="ignore"):
        _, jacobian = evaluate_with_jacobian(as_constants, np.zeros((point.size, 1)))
    constant_nodes = np.flatnonzero(codes == CONSTANT)
    column_of = {int(node): k for k, node in enumerate(constant_nodes)}
    gradient = np.zeros(point.size)
    for node, feature in zip(features.tolist(), index.tolist(), strict=True):
        gradient[feature] += jacobian[0, column_of[node]]
    return gradient


def _runge_kutta_jacobian(program: Program, layout: SimulationLayout,
                          point: np.ndarray) -> np.ndarray:
    """``d(state one period on) / d(regressors)`` (1 + n_derivatives, n_features) of a
    continuous-time model's Runge-Kutta step from the regressors ``point``.

    The stages are those of :func:`~skgp_ehsi.gp.simulation.runge_kutta_step`; each stage's
    slope ``(y', ..., y^(n), f)`` is differentiated at its own point and chained through the
    stages before it, so the result is exact away from rest too."""
    n_states, dt = 1 + layout.n_derivatives, layout.sampling_period
    # d(y', ..., y^(n)) / d(regressors): each derivative state is the slope of the one before.
    shift = np.eye(n_states, layout.n_features, k=1)[:-1]

    def slope_and_jacobian(at: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(all="ignore"):
            value = float(np.broadcast_to(evaluate(program, at[:, None]), (1,))[0])
        return np.append(at[1:n_states], value), np.vstack([shift, _gradient(program, at)])

    total = np.zeros((n_states, layout.n_features))
    slope = jacobian = None
    for fraction, weight in ((0.0, 1.0), (0.5, 2.0), (0.5, 2.0), (1.0, 1.0)):
        at = point.copy()
        if slope is not None:
            at[:n_states] += fraction * dt * slope
        next_slope, moved = slope_and_jacobian(at)
        if jacobian is not None:
            # The stage's point moves with the regressors and, through the previous slope,
            # with everything that slope depends on.
            moved = moved + fraction * dt * moved[:, :n_states] @ jacobian
        slope, jacobian = next_slope, moved
        total += weight * jacobian
    return np.eye(n_states, layout.n_features) + (dt / 6.0) * total


def linearize(
    program: Program,
    layout: SimulationLayout,
    inputs: Sequence[float],
    output: float,
    regressor_names: Sequence[str],
) -> Linearization:
    """The state space of ``program`` at rest at ``output`` under constant ``inputs``.

    ``regressor_names`` (as ``feature_names_``) name the states and inputs. Raises ValueError
    if the gradient is not finite there (a primitive without a derivative, or a non-finite
    value). For a continuous-time layout the state space is that of the Runge-Kutta step
    over one sampling period (see the module's docstring).
    """
    inputs = np.asarray(inputs, dtype=float).reshape(layout.n_inputs)
    point = _regressors(layout, np.array([float(output)]), inputs)[:, 0]
    if layout.continuous:
        step = _runge_kutta_jacobian(program, layout, point)
    else:
        step = _gradient(program, point)[None, :]
    if not np.all(np.isfinite(step)):
        raise ValueError(f"The model's derivatives at output {output:g} and inputs "
                         f"{inputs.tolist()} are not finite, so it has no linearisation there.")
    state_rows, input_rows = state_layout(layout)
    n, m = len(state_rows), layout.n_inputs
    A, B = np.zeros((n, n)), np.zeros((n, m))
    # The output's step: y+ = y + f (increment), f (next output), or for a continuous-time
    # model the output and its derivative states after the Runge-Kutta step.
    A[: step.shape[0]] = step[:, state_rows]
    B[: step.shape[0]] = step[:, input_rows]
    if layout.increment:
        A[0, 0] += 1.0
    # The derivative filter: d_j+ = alpha d_j + (1 - alpha) (new_{j-1} - old_{j-1}) / dt,
    # where new/old of the first are the output's, of the next the previous derivative's.
    alpha, dt = layout.alpha, layout.sampling_period
    for j in range(step.shape[0], 1 + layout.n_derivatives):
        A[j] = (1.0 - alpha) / dt * A[j - 1]
        A[j, j - 1] -= (1.0 - alpha) / dt
        A[j, j] += alpha
        B[j] = (1.0 - alpha) / dt * B[j - 1]
    # The lags shift: y_lag1+ = y, y_lag(i)+ = y_lag(i-1); u_lag1+ = u, u_lag(i)+ = u_lag(i-1).
    first = 1 + layout.n_derivatives
    for i in range(layout.output_lags):
        A[first + i, 0 if i == 0 else first + i - 1] = 1.0
    first += layout.output_lags
    for e in range(m):
        for i in range(layout.input_lags):
            row = first + e * layout.input_lags + i
            if i == 0:
                B[row, e] = 1.0
            else:
                A[row, row - 1] = 1.0
    C = np.zeros((1, n))
    C[0, 0] = 1.0
    state_names, input_names = state_and_input_names(layout, regressor_names)
    residual = _step_residual(program, layout, np.array([float(output)]), inputs)[0]
    scale = max(1.0, abs(float(output)))
    return Linearization(
        A=A, B=B, C=C, D=np.zeros((1, m)), dt=float(dt),
        state_names=state_names, input_names=input_names,
        output=float(output), inputs=inputs,
        is_equilibrium=bool(abs(residual) <= 1e-9 * scale), state=point[state_rows],
    )


def operating_point(program: Program, layout: SimulationLayout, inputs: Sequence[float],
                    regressor_names: Sequence[str], search: tuple[float, float]) -> float:
    """The one stable equilibrium under ``inputs`` within ``search``; ValueError naming the
    equilibria found when there is none or more than one (the caller then picks one)."""
    found = equilibria(program, layout, inputs, search)
    stable = []
    for output in found.tolist():
        try:
            if linearize(program, layout, inputs, output, regressor_names).is_stable:
                stable.append(output)
        except ValueError:
            continue
    if len(stable) == 1:
        return stable[0]
    listed = ", ".join(f"{y:.6g}" for y in found.tolist()) or "none"
    raise ValueError(
        f"Under inputs {np.asarray(inputs, dtype=float).ravel().tolist()} the model has "
        f"{len(stable)} stable equilibria in [{search[0]:g}, {search[1]:g}] (equilibria: "
        f"{listed}), so none is the operating point by itself: pass y=, the output to "
        "linearise at, or search= a range that holds one stable equilibrium.")


def state_update(program: Program, layout: SimulationLayout, state: np.ndarray,
                 inputs: np.ndarray) -> np.ndarray:
    """One step of the model on the state of :func:`linearize`: ``x[k+1] = F(x[k], u[k])``.

    The nonlinear map that :func:`linearize` differentiates, for a loop closed around the
    model (a controller that reads ``x[0]``, the output, and sets the next input) or for
    python-control's ``NonlinearIOSystem``. ``state`` has one entry per state of
    ``Linearization.state_names``; it is not modified. A continuous-time model takes one
    Runge-Kutta step of the output and its derivatives, with the inputs and lags held.
    """
    state_rows, input_rows = state_layout(layout)
    state = np.asarray(state, dtype=float)
    row = np.zeros((layout.n_features, 1))
    row[state_rows, 0] = state
    row[input_rows, 0] = np.asarray(inputs, dtype=float).reshape(layout.n_inputs)
    following = state.copy()
    y = state[0]
    n_derivatives = layout.n_derivatives

    def model(rows: np.ndarray) -> np.ndarray:
        return np.broadcast_to(evaluate(program, rows), (rows.shape[1],))

    with np.errstate(all="ignore"):
        if layout.continuous:
            output, derivatives = runge_kutta_step(model, row.copy(), None, state[:1],
                                                   state[1:1 + n_derivatives, None],
                                                   layout.sampling_period)
            following[0], following[1:1 + n_derivatives] = output[0], derivatives[:, 0]
        else:
            value = float(model(row)[0])
            following[0] = y + value if layout.increment else value
            following[1:1 + n_derivatives] = filtered_derivatives(
                layout, state[1:1 + n_derivatives, None], state[:1], following[:1])[:, 0]
    first = 1 + layout.n_derivatives
    if layout.output_lags:
        following[first + 1:first + layout.output_lags] = state[first:first
                                                                 + layout.output_lags - 1]
        following[first] = y
    first += layout.output_lags
    for e in range(layout.n_inputs):
        start = first + e * layout.input_lags
        if layout.input_lags:
            following[start + 1:start + layout.input_lags] = state[start:start
                                                                   + layout.input_lags - 1]
            following[start] = row[input_rows[e], 0]
    return following
