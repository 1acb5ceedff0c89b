"""The package's least-squares solvers: Levenberg-Marquardt with fixed damping factors, and a
trust-region Gauss-Newton method with an exact subproblem.

:func:`levenberg_marquardt` serves every local search inside evolution, thousands of times a
fit: the one-step constant fit (:mod:`~skgp_ehsi.gp.constants`, with the analytic Jacobian of
the tree; a compiled twin runs it step for step in :mod:`~skgp_ehsi.gp._tape_kernels`), the
refinement of the scaling terms by the simulation error
(:func:`~skgp_ehsi.gp.simulation_scoring.refine_scaling`) and of every constant by the free-run
error (:func:`~skgp_ehsi.gp.output_error.refine_by_simulation`). Its damping moves by fixed
factors, cheap and good enough where the budget is a few steps.

:func:`trust_region` serves the main job's output-error refit of its few candidates
(:mod:`skgp_ehsi.experiment`), whose models are stiff (``tanh(767 x2)``) and partly redundant
(singular values of 1e-7 beside 1): it controls a trust-region radius by how well the
quadratic model predicted each step, and solves each step's subproblem exactly from a
singular value decomposition. It is the method of scipy's ``least_squares(method="trf",
x_scale="jac")`` without bounds (Moré, "The Levenberg-Marquardt algorithm: implementation and
theory", 1978; Moré & Sorensen, "Computing a trust region step", 1983), step for step, so the
refit keeps its measured behaviour; the fixed damping factors stalled on those models (2 of 8
refits 1.2-1.3x worse), and a gain-ratio damping (Nielsen 1999) missed a preregistered
criterion of the main job.

Simulations have no analytic derivative: :class:`ForwardDifferences` makes the residual and
Jacobian pair from a residual function that may fail (a diverged run, None), which the
solvers see as an infinite cost, so that no step into divergence is ever accepted.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.linalg import svd

__all__ = ["INITIAL_DAMPING", "ForwardDifferences", "levenberg_marquardt", "trust_region"]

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


#: Relative tolerances of :func:`trust_region` on the cost, the step and the gradient.
TRUST_REGION_TOLERANCE = 1e-8
_EPSILON = np.finfo(float).eps


def trust_region(
    residual: Callable[[np.ndarray], np.ndarray],
    jacobian: Callable[[np.ndarray], np.ndarray],
    start: np.ndarray,
    max_nfev: int,
    *,
    tolerance: float = TRUST_REGION_TOLERANCE,
) -> tuple[np.ndarray, float]:
    """Minimise ``|r(theta)|^2`` from ``start`` within ``max_nfev`` residual evaluations, by
    trust-region Gauss-Newton steps in coordinates scaled by the Jacobian's column norms.

    ``residual`` and ``jacobian`` are as for :func:`levenberg_marquardt` (the Jacobian one
    row per parameter, asked for at ``start`` and at accepted steps only, right after the
    residual of the same ``theta``; None ends the search there). Each iteration solves
    ``min |J h + r|`` over steps within the radius exactly: the Gauss-Newton step when it
    fits and ``J`` has full rank, otherwise the boundary step whose multiplier a safeguarded
    Newton iteration finds (:func:`_constrained_step`). The radius shrinks to a quarter of
    the step when the cost fell by less than a quarter of what the quadratic model
    predicted, and doubles after a good step that reached it. A non-finite trial shrinks the
    radius and is not accepted. The search stops when the largest gradient entry falls
    below ``tolerance`` (absolute, as scipy's ``gtol``; a non-finite gradient stops it too,
    where scipy raises), or when the cost's decrease or the step falls below ``tolerance``
    relative to the cost or to ``theta`` (as ``ftol`` and ``xtol``).

    Returns ``(theta, cost)``: the last accepted point and its ``|r|^2`` (``start`` and its
    cost when nothing improved, or when the start is not finite).
    """
    theta = np.asarray(start, dtype=float).copy()
    r = residual(theta)
    half_cost = 0.5 * np.dot(r, r)
    if not np.isfinite(half_cost):
        return theta, 2.0 * half_cost
    J = jacobian(theta)
    if J is None:
        return theta, 2.0 * half_cost
    J = J.T  # (residuals, parameters), as the subproblem reads it
    gradient = J.T.dot(r)
    column_norms = np.sum(J**2, axis=0) ** 0.5
    column_norms[column_norms == 0] = 1
    radius = np.linalg.norm(theta * column_norms)
    radius = 1.0 if radius == 0 else radius
    multiplier, nfev = 0.0, 1
    while np.linalg.norm(gradient, ord=np.inf) >= tolerance and nfev < max_nfev:
        scale = 1 / column_norms
        scaled_jacobian = J * scale
        scaled_gradient = scale * gradient
        U, singular, Vt = svd(scaled_jacobian, full_matrices=False)
        projected = U.T.dot(r)
        reduction, stop = -1.0, False
        while reduction <= 0 and nfev < max_nfev:
            scaled_step, multiplier = _constrained_step(
                J.shape, projected, singular, Vt.T, radius, multiplier)
            product = scaled_jacobian.dot(scaled_step)
            predicted = -(0.5 * np.dot(product, product) + np.dot(scaled_step, scaled_gradient))
            step = scale * scaled_step
            trial = theta + step
            trial_r = residual(trial)
            nfev += 1
            step_length = np.linalg.norm(scaled_step)
            if not np.all(np.isfinite(trial_r)):
                radius = 0.25 * step_length
                continue
            trial_half_cost = 0.5 * np.dot(trial_r, trial_r)
            reduction = half_cost - trial_half_cost
            new_radius, quality = _updated_radius(radius, reduction, predicted, step_length)
            stop = _converged(reduction, half_cost, np.linalg.norm(step),
                              np.linalg.norm(theta), quality, tolerance)
            if stop:
                break
            multiplier *= radius / new_radius
            radius = new_radius
        if reduction > 0:
            theta, r, half_cost = trial, trial_r, trial_half_cost
            J = jacobian(theta)
            if J is None:
                break
            J = J.T
            gradient = J.T.dot(r)
            # The scale never shrinks, so a column that once mattered keeps its weight.
            column_norms = np.maximum(np.sum(J**2, axis=0) ** 0.5, column_norms)
        if stop:
            break
    return theta, 2.0 * half_cost


def _constrained_step(shape, projected, singular, V, radius, multiplier):
    """``(h, multiplier)``: the minimiser of ``|J h + r|`` with ``|h| <= radius`` from the
    singular value decomposition ``J = U diag(singular) V'`` and ``projected = U' r``.

    The Gauss-Newton step when ``J`` has full rank and the step fits; otherwise the step of
    ``(J'J + multiplier I) h = -J'r`` whose length is the radius (to 1 %), the multiplier
    found by Newton's method on ``|h(multiplier)| - radius`` within bounds that keep it safe,
    from the previous multiplier; the step is then scaled onto the boundary."""
    n_residuals, n_parameters = shape
    weighted = singular * projected
    full_rank = (n_residuals >= n_parameters
                 and singular[-1] > _EPSILON * n_residuals * singular[0])
    if full_rank:
        step = -V.dot(projected / singular)
        if np.linalg.norm(step) <= radius:
            return step, 0.0

    def excess(value):
        """``|h(value)| - radius`` and its derivative in ``value``."""
        denominator = singular**2 + value
        length = np.linalg.norm(weighted / denominator)
        return length - radius, -np.sum(weighted**2 / denominator**3) / length

    upper = np.linalg.norm(weighted) / radius
    if full_rank:
        gap, slope = excess(0.0)
        lower = -gap / slope
    else:
        lower = 0.0

    def fallback():
        return max(0.001 * upper, (lower * upper) ** 0.5)

    if not full_rank and multiplier == 0:
        multiplier = fallback()
    for _ in range(10):
        if multiplier < lower or multiplier > upper:
            multiplier = fallback()
        gap, slope = excess(multiplier)
        if gap < 0:
            upper = multiplier
        newton = gap / slope
        lower = max(lower, multiplier - newton)
        multiplier -= (gap + radius) * newton / radius
        if np.abs(gap) < 0.01 * radius:
            break
    step = -V.dot(weighted / (singular**2 + multiplier))
    step *= radius / np.linalg.norm(step)
    return step, multiplier


def _updated_radius(radius, reduction, predicted, step_length):
    """``(radius, quality)`` after a step: quality is the actual over the predicted
    reduction; a quarter of the step below 0.25, twice the radius above 0.75 when the step
    reached the boundary."""
    if predicted > 0:
        quality = reduction / predicted
    elif predicted == reduction == 0:
        quality = 1
    else:
        quality = 0
    if quality < 0.25:
        radius = 0.25 * step_length
    elif quality > 0.75 and step_length > 0.95 * radius:
        radius *= 2.0
    return radius, quality


def _converged(reduction, half_cost, step_norm, theta_norm, quality, tolerance):
    """The cost fell by less than ``tolerance`` of itself on a good step, or the step is
    below ``tolerance`` of ``theta``."""
    cost_settled = reduction < tolerance * half_cost and quality > 0.25
    return bool(cost_settled or step_norm < tolerance * (tolerance + theta_norm))


class ForwardDifferences:
    """``residual`` and ``jacobian`` for :func:`levenberg_marquardt` from ``function(theta)``,
    which returns the residual vector or None (a diverged simulation).

    The Jacobian's column ``k`` is ``(function(theta + h_k e_k) - r) / h_k`` with
    ``h_k = relative_step * max(|theta_k|, floor_k)``; it is None (the search stops) when a
    shifted run fails, because the start then sits at the edge of divergence. ``best_cost``
    is the lowest cost seen, which is that of the ``theta`` the solver returns.
    ``admissible(theta)``, if given, must hold at every point the solver steps to (a point
    where it does not counts as diverged, so the step is rejected); the Jacobian's shifted
    points are not asked, so a start on the edge still moves.
    """

    def __init__(self, function: Callable[[np.ndarray], np.ndarray | None],
                 relative_step: float, floor,
                 admissible: Callable[[np.ndarray], bool] | None = None) -> None:
        self.function = function
        self.relative_step = relative_step
        self.floor = floor
        self.admissible = admissible
        self.best_cost = np.inf
        self._last: np.ndarray | None = None

    def residual(self, theta: np.ndarray) -> np.ndarray:
        usable = np.all(np.isfinite(theta)) and (self.admissible is None
                                                 or self.admissible(theta))
        r = self.function(theta) if usable else None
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
