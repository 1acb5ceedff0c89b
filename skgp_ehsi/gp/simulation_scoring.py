"""Simulation-error scoring: a generation's programs scored by their own trajectories.

:func:`simulation_loss` runs a scaled program on the segments of
:class:`~skgp_ehsi.gp.simulation.SimulationData` (:func:`~skgp_ehsi.gp.simulation.simulate`)
and compares the outputs with the measured ones; a diverged run loses (``inf``).
:class:`SimulationScorer` is the drop-in for :class:`~skgp_ehsi.gp.parallel.Scorer` that
evolution calls: it fits the one-step scaling, term weights and constants (cheap, well posed
least squares), refines the scaling by the simulation error where it optimises, and returns the
simulation loss, optionally blended with the one-step loss, serially or in joblib batches.
"""

from __future__ import annotations

import itertools

import numpy as np
from joblib import Parallel, delayed

from .evaluate import evaluate
from .fitness import Fitness, linear_scaling
from .lsq import ForwardDifferences, levenberg_marquardt
from .output_error import simulation_residuals
from .parallel import FitData, ScoreSettings, basis_evaluator, n_workers, programs_to_score
from .program import Program
from .simulation import SimulationData, simulate
from .terms import weigh_terms

__all__ = ["SimulationScorer", "refine_scaling", "simulation_loss"]

# Below this many node-steps per call the scorer stays serial: workers cost more than they save.
_MIN_PARALLEL_WORK = 2_000_000


def simulation_loss(
    program: Program, intercept: float, slope: float, data: SimulationData, fitness: Fitness,
    engine: str = "numpy",
) -> float:
    """The fitness loss of the simulated against the measured outputs; ``inf`` if diverged."""
    result = simulate(program, intercept, slope, data, engine=engine)
    if result is None:
        return np.inf
    outputs = result[0][data.active]
    target = data.target[data.active]
    return fitness.loss(target, outputs, np.ones_like(target))


def refine_scaling(
    program: Program, intercept: float, slope: float, data: SimulationData, n_iter: int = 3,
    engine: str = "numpy",
) -> tuple[float, float]:
    """``(a, b)`` improved for the *simulation* error (:mod:`~skgp_ehsi.gp.lsq`).

    One-step least squares leaves a small bias in ``a``, which a simulation integrates into
    drift (an integrator amplifies bias). ``n_iter`` trial steps at most; the Jacobian is by
    forward differences, two extra simulations at the start and at each accepted step; a step
    is kept only if the sum of squared simulation errors falls. Returns the start when the
    program diverges there.
    """
    differences = ForwardDifferences(
        lambda theta: simulation_residuals(program, data, engine, theta[0], theta[1]), 1e-6,
        np.array([1e-6, 1e-3]))
    theta = levenberg_marquardt(differences.residual, differences.jacobian,
                                np.array([intercept, slope], dtype=float), n_iter + 1,
                                relative_tolerance=0.0)
    return float(theta[0]), float(theta[1])


def _reference_losses(data: FitData, simulation: SimulationData, fitness: Fitness):
    """Losses of persistence (``y[k+1] = y[k]``), the scale that makes the two blendable."""
    rows = simulation.active
    held = np.broadcast_to(simulation.y0, simulation.target.shape)[rows]
    sim = fitness.loss(simulation.target[rows], held, np.ones(held.size))
    still = np.zeros_like(data.y) if simulation.layout.value_at_rest else data.rows[0]
    one = fitness.loss(data.y, still, data.sample_weight)
    return (sim if np.isfinite(sim) and sim > 0 else 1.0), (
        one if np.isfinite(one) and one > 0 else 1.0)


def _score_batch(
    programs: list[Program],
    data: FitData,
    settings: ScoreSettings,
    simulation: SimulationData,
    optimize: bool,
    starts: list[tuple[float, float]] | None,
) -> list[tuple[Program, float, float, float]]:
    weight = simulation.one_step_weight
    if weight:
        sim_scale, one_scale = _reference_losses(data, simulation, settings.fitness)
    results = []
    terms = settings.max_terms > 1
    bases = basis_evaluator(data.rows, settings.engine) if terms else None
    for program, failed in programs_to_score(programs, data, settings, optimize, starts):
        if failed is not None:
            results.append(failed)
            continue
        if terms:
            # The weights are the one-step least-squares ones, written into the program.
            weighed = weigh_terms(program, settings.max_terms, bases, data.y,
                                  data.sample_weight)
            if weighed is None:
                results.append((program, np.inf, 0.0, 1.0))
                continue
            program, output = weighed
        else:
            output = evaluate(program, data.rows)
        if not np.all(np.isfinite(output)):
            results.append((program, np.inf, 0.0, 1.0))
            continue
        # The scaling is the one-step least-squares one; only the loss comes from simulating.
        intercept, slope = (
            linear_scaling(output, data.y, data.sample_weight)
            if settings.linear_scaling and not terms
            else (0.0, 1.0)
        )
        if optimize and (settings.linear_scaling or terms):
            intercept, slope = refine_scaling(program, intercept, slope, simulation,
                                              engine=settings.engine)
        loss = simulation_loss(program, intercept, slope, simulation, settings.fitness,
                               settings.engine)
        if weight and np.isfinite(loss):
            with np.errstate(all="ignore"):
                one_step = settings.fitness.loss(
                    data.y, intercept + slope * output, data.sample_weight
                )
            # Both relative to persistence, so the weight means the same on any data.
            loss = (1.0 - weight) * loss / sim_scale + weight * one_step / one_scale
        results.append((program, loss, intercept, slope))
    return results


class SimulationScorer:
    """Scores programs by simulation error; a drop-in for :class:`~skgp_ehsi.gp.parallel.Scorer`.

    ``data`` is the one-step problem (:func:`one_step_data`), used for linear scaling and
    constant fitting; ``simulation`` the segments the loss is computed on. Pass
    ``functools.partial(SimulationScorer, simulation=...)`` as ``scorer_factory`` to
    :func:`~skgp_ehsi.gp.evolution.evolve`.
    """

    def __init__(
        self,
        data: FitData,
        settings: ScoreSettings,
        n_jobs: int | None = None,
        *,
        simulation: SimulationData,
    ):
        self.data = data
        self.settings = settings
        self.n_jobs = n_jobs
        self.simulation = simulation
        self._parallel: Parallel | None = None

    def __call__(
        self,
        programs: list[Program],
        optimize: bool = False,
        starts: list[tuple[float, float]] | None = None,
    ) -> list[tuple[Program, float, float, float]]:
        workers = n_workers(self.n_jobs)
        samples = self.data.n_samples * (self.settings.max_nfev if optimize else 1)
        work = sum(p.size for p in programs) * (samples + self.simulation.n_steps)
        if workers == 1 or len(programs) < 2 * workers or work < _MIN_PARALLEL_WORK:
            return _score_batch(
                programs, self.data, self.settings, self.simulation, optimize, starts
            )
        if self._parallel is None:
            self._parallel = Parallel(n_jobs=self.n_jobs)
        n_batches = min(len(programs), 4 * workers)
        bounds = np.linspace(0, len(programs), n_batches + 1).astype(int)
        batches = self._parallel(
            delayed(_score_batch)(
                programs[lo:hi], self.data, self.settings, self.simulation, optimize,
                None if starts is None else starts[lo:hi],
            )
            for lo, hi in itertools.pairwise(bounds)
            if hi > lo
        )
        return [result for batch in batches for result in batch]
