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

The model is stepped by the engine's simulation loop, :func:`skgp_ehsi.gp.simulation.simulate`,
the one that scores and refines :class:`~skgp_ehsi.GPSystemIdentifier`'s models: where numba is
installed and the program has built-in primitives only, compiled, one call per parameter
vector; otherwise in numpy, where every segment and every finite-difference perturbation of
the constants advance together (the constants enter as parameter rows,
:func:`~skgp_ehsi.gp.simulation.constants_as_features`), one vectorised evaluation per time
step. They agree to rounding (the compiled ``tanh`` differs in the last bits), so a refit may
end apart between them: the least-squares path amplifies the last bits.
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

from ..dynamics.derivative import speed_step
from ..gp import compiled
from ..gp.lsq import trust_region
from ..gp.program import CONSTANT, Program
from ..gp.simulation import (
    SimulationData,
    SimulationLayout,
    constants_as_features,
    simulate,
)

__all__ = ["RefinementProblem", "refine_program"]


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

    def _segments(self, copies: int) -> SimulationData:
        """The segments as :func:`~skgp_ehsi.gp.simulation.simulate` reads them (position,
        its filtered speed and the command: the features x1, x2, x3), all of them ``copies``
        times over."""
        n_segments = self.starts.size * copies
        layout = SimulationLayout(n_inputs=1, n_derivatives=1,
                                  sampling_period=self.sampling_period, alpha=self.alpha,
                                  derivative_step=speed_step)
        return SimulationData(
            layout, np.ascontiguousarray(np.tile(self.commands.T[:, None, :], copies)),
            np.tile(self.position[self.starts], copies), np.empty((0, n_segments)),
            np.tile(self.speed[self.starts], copies)[None, :], np.tile(self.measured.T, copies),
            np.ones((self.horizon, n_segments), dtype=bool), *self.band,
            np.zeros(n_segments, dtype=int), np.tile(self.starts, copies),
        )

    def simulate(self, program: Program, thetas: np.ndarray) -> np.ndarray:
        """Positions of every segment for every parameter vector: (n_thetas, n_segments, h).

        The engine's one stepping loop, :func:`~skgp_ehsi.gp.simulation.simulate`, with
        ``hold_at_band``: outside the band (or NaN) a trajectory is held at the edge, a large
        but finite residual that tells the optimiser "worse" where NaN would stop it (NaN
        remains after a speed overflow only; :meth:`residuals` holds it too). The
        compiled loop runs one parameter vector per call; numpy runs them all in one pass,
        each segment once per vector, the constants as parameter rows.
        """
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        if self._uses_compiled(program):
            segments = self._segments(1)
            runs = [simulate(program.with_constants(theta), 0.0, 1.0, segments,
                             stop_on_divergence=False, hold_at_band=True, engine="compiled")[0]
                    for theta in thetas]
            return np.stack([run.T for run in runs])
        n_thetas, n_segments = thetas.shape[0], self.starts.size
        segments = self._segments(n_thetas)
        lifted = constants_as_features(program, segments.layout.n_features)
        # Columns theta-major, then segment, as _segments tiles them.
        parameters = np.repeat(thetas.T, n_segments, axis=1)
        outputs = simulate(lifted, 0.0, 1.0, segments, stop_on_divergence=False,
                           hold_at_band=True, parameters=parameters)[0]
        return outputs.T.reshape(n_thetas, n_segments, self.horizon)

    def residuals(self, program: Program, thetas: np.ndarray) -> np.ndarray:
        """Simulated minus measured, flattened per parameter vector: (n_thetas, n_residuals).

        A segment ended by a speed that overflowed (the one divergence that holding at the
        band leaves) counts as held at the lower edge from there on, so that every residual
        stays finite."""
        thetas = np.atleast_2d(thetas)
        simulated = np.nan_to_num(self.simulate(program, thetas), nan=self.band[0])
        return (simulated - self.measured).reshape(thetas.shape[0], -1)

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
        # The perturbed trajectories are simulated in the same call as the nominal one, so
        # each residual evaluation also stores its Jacobian (one row per constant), which
        # the solver asks for at the same point right after.
        key = theta.tobytes()
        if key not in cache:
            cache.clear()
            batch = problem.residuals(program, np.vstack([theta, theta + np.diag(steps)]))
            cache[key] = batch[0], (batch[1:] - batch[0]) / steps[:, None]
        return cache[key]

    initial = evaluate(start)[0]
    # One BLAS thread, as in a joblib worker, wherever this runs: the SVDs of this small
    # Jacobian gain nothing from threads, whose spinning made a serial main job 4x slower on
    # a loaded machine.
    with threadpool_limits(limits=1, user_api="blas"):
        theta, cost = trust_region(lambda t: evaluate(t)[0], lambda t: evaluate(t)[1], start,
                                   max_nfev)
    if not np.all(np.isfinite(theta)) or cost >= float(initial @ initial):
        return program
    return program.with_constants(theta)
