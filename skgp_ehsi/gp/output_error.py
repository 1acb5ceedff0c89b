"""Output-error refinement: a program's constants fitted by its simulation error.

One-step least squares (linear scaling, term weights, constant fitting) minimises the error of
predicting one step from measured values. A model is used in free run, fed its own outputs,
where a small bias integrates into drift and a slightly wrong pole into a wrong time constant.
:func:`refine_by_simulation` adjusts every constant of the program (for a term model, its
weights and intercept among them) by Levenberg-Marquardt on the simulated-minus-measured
outputs of :func:`~skgp_ehsi.gp.simulation.simulate`, with a Jacobian by forward differences
(one extra simulation per constant). A step is kept only if the simulation error falls and no
segment diverges, so the result is never worse than the start on the data it was refined on.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .lsq import ForwardDifferences, levenberg_marquardt
from .program import Program
from .simulation import SimulationData, simulate

__all__ = ["refine_by_simulation", "simulation_residuals", "simulation_sse"]


def simulation_residuals(program: Program, data: SimulationData, engine: str = "numpy",
                         intercept: float = 0.0, slope: float = 1.0) -> np.ndarray | None:
    """Simulated minus measured outputs of ``intercept + slope * program`` over the active
    steps; None if a segment diverges."""
    result = simulate(program, intercept, slope, data, engine=engine)
    if result is None:
        return None
    return result[0][data.active] - data.target[data.active]


def _sse(residual: np.ndarray | None) -> float:
    return np.inf if residual is None else float(np.sum(residual * residual))


def simulation_sse(program: Program, data: SimulationData, engine: str = "numpy") -> float:
    """Sum of squared simulation errors over the active steps; ``inf`` if a segment diverges."""
    return _sse(simulation_residuals(program, data, engine))


def refine_by_simulation(
    program: Program, data: SimulationData, *, n_iter: int = 10, engine: str = "numpy",
    admissible: Callable[[Program], bool] | None = None,
) -> tuple[Program, float]:
    """``program`` with its constants refined for the simulation error, and that error (SSE).

    Parameters
    ----------
    program : Program
        The whole model (any scaling already folded in).
    data : SimulationData
        The segments or free runs to fit.
    n_iter : int, default=10
        Trial steps of :func:`~skgp_ehsi.gp.lsq.levenberg_marquardt`, one simulation each;
        the start and each accepted step also cost one simulation per constant (the
        forward-difference Jacobian).
    engine : {"numpy", "compiled"}, default="numpy"
    admissible : callable or None, default=None
        ``admissible(program)`` must hold at every step kept (a step where it does not is
        rejected like a diverged one), for example "no pole outside the unit circle". Not
        asked of a start where it fails: that start is refined without it.

    Returns
    -------
    program, sse : Program, float
        The start itself (and its error, maybe ``inf``) when it diverges or has no constant.
    """
    mask = program.codes == -1
    if not mask.any():
        return program, simulation_sse(program, data, engine)
    if admissible is not None and not admissible(program):
        admissible = None
    differences = ForwardDifferences(
        lambda theta: simulation_residuals(program.with_constants(theta), data, engine), 1e-7,
        1e-3, None if admissible is None else lambda theta: admissible(
            program.with_constants(theta)))
    theta = levenberg_marquardt(differences.residual, differences.jacobian,
                                program.constants[mask].copy(), n_iter + 1,
                                relative_tolerance=1e-10)
    return program.with_constants(theta), differences.best_cost
