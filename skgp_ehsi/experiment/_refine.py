"""Output-error refinement: refit a program's constants to its simulation error.

GP fits constants one step ahead (a linear least-squares problem with linear scaling, a small
nonlinear one otherwise), but a one-step model whose constants minimise the one-step error can
drift in simulation: the error it makes each step is fed back. System identification's answer
is the output-error fit (Ljung, *System Identification*, ch. 7): keep the model structure, and
choose its parameters so that the *simulated* output matches the measured one. This module does
that for an increment model ``p[k+1] = p[k] + f(p[k], v[k], u[k])`` with the speed ``v``
re-derived from the simulated position by the training filter.

The simulation error is measured by multiple shooting: the record is cut into segments of
``horizon`` samples, each started from the measured state; a horizon as long as the record is
the full free run. A trajectory that leaves a band around the measured range is held at the
band edge, which keeps residuals finite (large) for the optimiser instead of NaN.

Two engines step the model, as in the GP engine: where numba is installed and the program has
built-in primitives only, the stepping loop of :func:`skgp_ehsi.gp.simulation.simulate` in
one compiled call per parameter vector; otherwise a numpy loop in which every segment and
every finite-difference perturbation of the constants advance together, one vectorised
evaluation per time step. They agree to rounding (the compiled ``tanh`` and the speed filter's
operation order differ in the last bits), so a refit may end a few ulps apart between them.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import least_squares
from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

from ..dynamics.derivative import speed_step
from ..gp import compiled
from ..gp.program import CONSTANT, Program
from ..gp.simulation import SimulationData, SimulationLayout, simulate

__all__ = ["RefinementProblem", "compile_program", "refine_program"]


def compile_program(program: Program) -> Callable[[np.ndarray, list], np.ndarray]:
    """The program as one nested call ``f(rows, constants)``, built once per program.

    ``rows[j]`` is feature ``j`` and ``constants[i]`` the ``i``-th constant node in prefix
    order, each a scalar or an array (one column per parameter vector). The simulation calls
    the program once per time step on tiny arrays, so walking the prefix code each time (stack
    pushes and pops, one Python step per node) would cost more than the arithmetic itself.
    """
    codes = program.codes
    primitives = program.function_set.primitives
    position = 0
    n_constants = 0

    # Nested closures, one per node, instead of generated source text: nothing is ever
    # eval'ed, and the per-step cost is one Python call per node with no stack bookkeeping.
    def build() -> Callable:
        nonlocal position, n_constants
        code = int(codes[position])
        position += 1
        if code == CONSTANT:
            index = n_constants
            n_constants += 1
            return lambda r, c: c[index]
        if code < 0:
            feature = -code - 2
            return lambda r, c: r[feature]
        function = primitives[code].function
        children = [build() for _ in range(primitives[code].arity)]
        if len(children) == 1:
            (only,) = children
            return lambda r, c: function(only(r, c))
        if len(children) == 2:
            first, second = children
            return lambda r, c: function(first(r, c), second(r, c))
        return lambda r, c: function(*(child(r, c) for child in children))

    return build()


class RefinementProblem:
    """A record prepared for multiple-shooting simulation of increment models.

    Parameters
    ----------
    position, speed, command : ndarray of shape (n_samples,)
        The training record's signals (speed as the one-step features read it).
    sampling_period : float
        Seconds per sample.
    alpha : float
        Pole of the speed filter, :func:`~skgp_ehsi.dynamics.filter_coefficient`.
    horizon : int
        Samples per shooting segment; ``n_samples - 1`` or more is one free run of the whole
        record from its first measured state.
    engine : {"auto", "numpy", "compiled"}, default="auto"
        What steps the model: "auto" is the compiled loop where numba is installed and the
        program's primitives are built-in ones, numpy otherwise.
    """

    def __init__(self, position, speed, command, sampling_period, alpha, horizon,
                 engine="auto"):
        if engine not in ("auto", "numpy", "compiled"):
            raise ValueError(f"engine must be 'auto', 'numpy' or 'compiled', got {engine!r}.")
        if engine == "compiled" and not compiled.is_available():
            raise ImportError("engine='compiled' needs numba (the optional 'fast' extra).")
        self.engine = engine
        position, speed, command = (np.asarray(a, dtype=float) for a in (position, speed, command))
        n = position.size
        self.horizon = int(min(horizon, n - 1))
        self.starts = np.arange(0, n - self.horizon, self.horizon)
        self.position, self.speed, self.command = position, speed, command
        self.sampling_period, self.alpha = float(sampling_period), float(alpha)
        spread = float(np.ptp(position)) or 1.0
        self.band = (float(position.min()) - spread, float(position.max()) + spread)
        steps = self.starts[:, None] + np.arange(1, self.horizon + 1)
        self.measured = position[steps]  # (n_segments, horizon)
        self.commands = command[steps - 1]

    def _uses_compiled(self, program: Program) -> bool:
        if self.engine == "numpy":
            return False
        usable = compiled.is_available() and compiled.compilable(program.function_set)
        if self.engine == "compiled" and not usable:
            raise ValueError("The compiled engine evaluates built-in primitives only; "
                             "this function set has a custom one.")
        return usable

    def _segments(self) -> SimulationData:
        """The segments as :func:`~skgp_ehsi.gp.simulation.simulate` reads them: position,
        its filtered speed and the command (the features x1, x2, x3)."""
        n_segments = self.starts.size
        layout = SimulationLayout(n_inputs=1, n_derivatives=1,
                                  sampling_period=self.sampling_period, alpha=self.alpha,
                                  derivative_step=speed_step)
        return SimulationData(
            layout, np.ascontiguousarray(self.commands.T[:, None, :]),
            self.position[self.starts], np.empty((0, n_segments)),
            self.speed[self.starts][None, :], self.measured.T,
            np.ones((self.horizon, n_segments), dtype=bool), *self.band,
            np.zeros(n_segments, dtype=int), self.starts,
        )

    def simulate(self, program: Program, thetas: np.ndarray) -> np.ndarray:
        """Positions of every segment for every parameter vector: (n_thetas, n_segments, h)."""
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        n_thetas, n_segments = thetas.shape[0], self.starts.size
        if self._uses_compiled(program):
            segments = self._segments()
            runs = [simulate(program.with_constants(theta), 0.0, 1.0, segments,
                             stop_on_divergence=False, hold_at_band=True, engine="compiled")[0]
                    for theta in thetas]
            return np.stack([run.T for run in runs])
        width = n_thetas * n_segments
        f = compile_program(program)
        # Column order: theta-major, then segment.
        constants = [np.repeat(column, n_segments) for column in thetas.T]
        commands = np.tile(self.commands.T, (1, n_thetas))  # (horizon, width)
        p = np.tile(self.position[self.starts], n_thetas)
        v = np.tile(self.speed[self.starts], n_thetas)
        low, high = self.band
        keep, gain = self.alpha, (1.0 - self.alpha) / self.sampling_period
        out = np.empty((self.horizon, width))
        with np.errstate(all="ignore"):
            for step in range(self.horizon):
                nxt = p + np.broadcast_to(f((p, v, commands[step]), constants), (width,))
                # Outside the band (or NaN: fmax drops it) the trajectory is held at the edge:
                # a large but finite residual that tells the optimiser "worse", where NaN
                # would stop it.
                nxt = np.fmin(np.fmax(nxt, low), high)
                v = keep * v + gain * (nxt - p)
                p = nxt
                out[step] = p
        return out.T.reshape(n_thetas, n_segments, self.horizon)

    def residuals(self, program: Program, thetas: np.ndarray) -> np.ndarray:
        """Simulated minus measured, flattened per parameter vector: (n_thetas, n_residuals)."""
        thetas = np.atleast_2d(thetas)
        return (self.simulate(program, thetas) - self.measured).reshape(thetas.shape[0], -1)

    def rms(self, program: Program) -> float:
        """RMS simulation error of the program with its own constants."""
        theta = program.constants[program.codes == CONSTANT].astype(float)
        residual = self.residuals(program, theta[None, :])[0]
        return float(np.sqrt(np.mean(residual**2)))


def refine_program(program: Program, problem: RefinementProblem, max_nfev: int = 30) -> Program:
    """The program with its constants refitted to the multiple-shooting error.

    Parameters
    ----------
    program : Program
        An increment model ``f(x1, x2, x3)``.
    problem : RefinementProblem
        The record and horizon to fit on.
    max_nfev : int, default=30
        Residual evaluations of the least-squares fit (each also yields the Jacobian); 0
        returns the program unchanged.

    Returns
    -------
    program : Program
        The refitted program, or the input program unchanged when it has no constants or when
        the fit does not lower the error.
    """
    start = program.constants[program.codes == CONSTANT].astype(float)
    if start.size == 0 or max_nfev == 0:
        return program
    # Relative steps: constants span many decades (1e-4 gains beside 1e3 slopes).
    steps = 1e-6 * np.maximum(np.abs(start), 1e-8)
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}

    def evaluate(theta):
        # The perturbed trajectories ride along in the same vectorised pass as the nominal
        # one, nearly for free, so each residual evaluation also stores its Jacobian, which
        # least_squares asks for at the same point right after.
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            batch = problem.residuals(program, np.vstack([theta, theta + np.diag(steps)]))
            cache[key] = batch[0], ((batch[1:] - batch[0]) / steps[:, None]).T
        return cache[key]

    initial = evaluate(start)[0]
    # One BLAS thread, as in a joblib worker, wherever this runs: the SVDs of this small
    # Jacobian gain nothing from threads, whose spinning made a serial main job 4x slower on
    # a loaded machine.
    with threadpool_limits(limits=1, user_api="blas"):
        fit = least_squares(lambda t: evaluate(t)[0], start, jac=lambda t: evaluate(t)[1],
                            method="trf", x_scale="jac", max_nfev=max_nfev)
    if not np.all(np.isfinite(fit.x)) or fit.cost >= 0.5 * float(initial @ initial):
        return program
    return program.with_constants(fit.x)
