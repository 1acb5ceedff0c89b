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

import numpy as np

from .program import Program
from .simulation import SimulationData, simulate

__all__ = ["refine_by_simulation", "simulation_sse"]


def _residuals(program: Program, data: SimulationData, engine: str) -> np.ndarray | None:
    result = simulate(program, 0.0, 1.0, data, engine=engine)
    if result is None:
        return None
    return result[0][data.active] - data.target[data.active]


def _sse(residual: np.ndarray | None) -> float:
    return np.inf if residual is None else float(np.sum(residual * residual))


def simulation_sse(program: Program, data: SimulationData, engine: str = "numpy") -> float:
    """Sum of squared simulation errors over the active steps; ``inf`` if a segment diverges."""
    return _sse(_residuals(program, data, engine))


def refine_by_simulation(
    program: Program, data: SimulationData, *, n_iter: int = 10, engine: str = "numpy",
) -> tuple[Program, float]:
    """``program`` with its constants refined for the simulation error, and that error (SSE).

    Parameters
    ----------
    program : Program
        The whole model (any scaling already folded in).
    data : SimulationData
        The segments or free runs to fit.
    n_iter : int, default=10
        Levenberg-Marquardt iterations; each costs one simulation per constant plus one.
    engine : {"numpy", "compiled"}, default="numpy"

    Returns
    -------
    program, sse : Program, float
        The start itself (and its error, maybe ``inf``) when it diverges or has no constant.
    """
    mask = program.codes == -1
    theta = program.constants[mask].copy()
    residual = _residuals(program, data, engine)
    cost = _sse(residual)
    if residual is None or theta.size == 0:
        return program, cost
    damping = 1e-3
    for _ in range(n_iter):
        jacobian = np.empty((residual.size, theta.size))
        for k in range(theta.size):
            step = 1e-7 * max(abs(theta[k]), 1e-3)
            shifted = theta.copy()
            shifted[k] += step
            moved = _residuals(program.with_constants(shifted), data, engine)
            if moved is None:  # the model sits at the edge of divergence: stop where it is
                return program.with_constants(theta), cost
            jacobian[:, k] = (moved - residual) / step
        normal = np.einsum("ij,ik->jk", jacobian, jacobian)
        gradient = np.einsum("ij,i->j", jacobian, residual)
        scale = np.diag(normal).copy()
        scale[~(scale > 0)] = 1.0
        improved = False
        while damping < 1e8:
            try:
                delta = np.linalg.solve(normal + damping * np.diag(scale), -gradient)
            except np.linalg.LinAlgError:
                break
            trial = theta + delta
            moved = (_residuals(program.with_constants(trial), data, engine)
                     if np.all(np.isfinite(trial)) else None)
            trial_cost = _sse(moved)
            if trial_cost < cost:
                relative = (cost - trial_cost) / max(cost, 1e-300)
                theta, residual, cost = trial, moved, trial_cost
                damping = max(damping / 3.0, 1e-9)
                improved = relative > 1e-10
                break
            damping *= 10.0
        if not improved:
            break
    return program.with_constants(theta), cost
