"""The engine's one damped least-squares solver: Levenberg-Marquardt with Marquardt's scaling.

Every local search of the engine uses it (the main job's output-error refit,
:mod:`skgp_ehsi.experiment`, still uses scipy's trust-region solver): the one-step constant fit
(:mod:`~skgp_ehsi.gp.constants`, with the analytic Jacobian of the tree; a compiled twin runs
it step for step in :mod:`~skgp_ehsi.gp._tape_kernels`), the refinement of the scaling terms
by the simulation error (:func:`~skgp_ehsi.gp.simulation_scoring.refine_scaling`) and of every
constant by the free-run error (:func:`~skgp_ehsi.gp.output_error.refine_by_simulation`).
Simulations have no analytic derivative: :class:`ForwardDifferences` makes the residual and
Jacobian pair from a residual function that may fail (a diverged run, None), which the solver
sees as an infinite cost, so that no step into divergence is ever accepted.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["INITIAL_DAMPING", "ForwardDifferences", "levenberg_marquardt"]

#: Damping of the first step, relative to Marquardt's diagonal scaling.
INITIAL_DAMPING = 1e-3
_DIVERGED = np.array([np.inf])


def levenberg_marquardt(
    residual: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray | None],
    start: np.ndarray,
    max_nfev: int,
    *,
    relative_tolerance: float,
    initial_damping: float = INITIAL_DAMPING,
) -> np.ndarray:
    """Minimise ``|r(theta)|^2`` from ``start`` within ``max_nfev`` residual evaluations.

    ``residual(theta)`` returns ``r``; ``jacobian(theta)`` returns ``dr/dtheta`` transposed,
    one row per parameter (shape ``(theta.size, r.size)``, the layout whose inner loop is
    contiguous), and is only called at ``start`` and at accepted steps, right after
    ``residual`` of the same ``theta`` (so it may reuse that call's work); it may return None,
    which ends the search at that ``theta``. Marquardt's scaling by ``diag(J'J)`` makes the
    damping invariant to the scale of each parameter. Returns the best ``theta`` visited
    (``start`` if nothing improved). The search stops once an accepted step lowers the cost
    by at most ``relative_tolerance`` times the cost.
    """
    theta = np.asarray(start, dtype=float)
    r = residual(theta)
    cost = np.sum(r * r)
    if not np.isfinite(cost):
        return theta
    J = jacobian(theta)
    if J is None:
        return theta
    damping = initial_damping
    nfev = 1
    normal = gradient = scale = None
    while nfev < max_nfev:
        if normal is None:
            # J J' is the one product worth BLAS (p x p x n). dgemm splits its work over the
            # p x p outputs, never along n, so each entry is summed in the same order whatever
            # the thread count; the gradient (a matrix-vector product, which BLAS may split
            # along n) stays an einsum.
            normal = J @ J.T
            gradient = np.einsum("in,n->i", J, r)
            scale = np.diag(normal).copy()
            scale[scale <= 0] = 1.0
        try:
            system = normal.copy()
            system.flat[:: system.shape[0] + 1] += damping * scale  # + damping * diag(scale)
            step = np.linalg.solve(system, -gradient)
        except np.linalg.LinAlgError:
            damping *= 10.0
            nfev += 1
            continue
        trial = theta + step
        trial_r = residual(trial)
        nfev += 1
        trial_cost = np.sum(trial_r * trial_r)
        if np.isfinite(trial_cost) and trial_cost < cost:
            converged = cost - trial_cost <= relative_tolerance * cost
            theta, r, cost = trial, trial_r, trial_cost
            damping = max(damping / 3.0, 1e-12)
            if converged or nfev >= max_nfev:
                break  # no Jacobian is needed after the last accepted step
            J = jacobian(theta)
            if J is None:
                break
            normal = None
        else:
            damping *= 4.0
            if damping > 1e12:
                break
    return theta


class ForwardDifferences:
    """``residual`` and ``jacobian`` for :func:`levenberg_marquardt` from ``function(theta)``,
    which returns the residual vector or None (a diverged simulation).

    The Jacobian's column ``k`` is ``(function(theta + h_k e_k) - r) / h_k`` with
    ``h_k = relative_step * max(|theta_k|, floor_k)``; it is None (the search stops) when a
    shifted run fails, because the start then sits at the edge of divergence. ``best_cost``
    is the lowest cost seen, which is that of the ``theta`` the solver returns.
    """

    def __init__(self, function: Callable[[np.ndarray], np.ndarray | None],
                 relative_step: float, floor) -> None:
        self.function = function
        self.relative_step = relative_step
        self.floor = floor
        self.best_cost = np.inf
        self._last: np.ndarray | None = None

    def residual(self, theta: np.ndarray) -> np.ndarray:
        r = self.function(theta) if np.all(np.isfinite(theta)) else None
        r = _DIVERGED if r is None else r
        self._last = r
        cost = float(np.sum(r * r))
        if cost < self.best_cost:
            self.best_cost = cost
        return r

    def jacobian(self, theta: np.ndarray) -> np.ndarray | None:
        r = self._last  # the solver asks right after the residual at the same theta
        steps = self.relative_step * np.maximum(np.abs(theta), self.floor)
        J = np.empty((theta.size, r.size))
        for k in range(theta.size):
            shifted = theta.copy()
            shifted[k] += steps[k]
            moved = self.function(shifted)
            if moved is None:
                return None
            J[k] = (moved - r) / steps[k]
        return J
