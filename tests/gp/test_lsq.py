"""The package's least-squares solvers (Levenberg-Marquardt and the trust region) and the
forward-difference Jacobians."""

import numpy as np
import pytest
from scipy.optimize import least_squares

from skgp_ehsi.gp.lsq import ForwardDifferences, levenberg_marquardt, trust_region

X = np.linspace(-1, 1, 30)
Y = np.exp(0.7 * X)


def test_jacobian_only_at_accepted_steps():
    calls = {"residual": 0, "jacobian": 0}

    def residual(theta):
        calls["residual"] += 1
        return np.exp(theta[0] * X) - Y

    def jacobian(theta):
        calls["jacobian"] += 1
        return (X * np.exp(theta[0] * X))[None, :]

    theta = levenberg_marquardt(residual, jacobian, np.array([5.0]), 12,
                                relative_tolerance=1e-8)
    assert abs(theta[0] - 0.7) < 1e-6
    assert calls["residual"] <= 12 and calls["jacobian"] < calls["residual"]


def test_forward_differences_fit_as_the_analytic_jacobian_does():
    differences = ForwardDifferences(lambda theta: np.exp(theta[0] * X) - Y, 1e-7, 1e-3)
    theta = levenberg_marquardt(differences.residual, differences.jacobian, np.array([2.0]),
                                30, relative_tolerance=1e-12)
    assert abs(theta[0] - 0.7) < 1e-7
    assert differences.best_cost == float(np.sum((np.exp(theta[0] * X) - Y) ** 2))


def test_a_diverged_trial_is_never_accepted():
    # The "simulation" diverges beyond theta = 1; the least-squares optimum (2) lies there.
    def run(theta):
        return None if theta[0] > 1.0 else theta * np.ones(3) - 2.0

    differences = ForwardDifferences(run, 1e-7, 1e-3)
    theta = levenberg_marquardt(differences.residual, differences.jacobian, np.array([0.0]),
                                40, relative_tolerance=0.0)
    assert 0.0 < theta[0] <= 1.0
    assert np.isfinite(differences.best_cost)


def test_a_step_where_the_admissible_test_fails_is_rejected():
    # The optimum (1, 0) lies where admissible() fails; the search stops short of it.
    differences = ForwardDifferences(lambda theta: np.array([theta[0] - 1.0, 0.1 * theta[1]]),
                                     1e-7, 1e-3, admissible=lambda theta: theta[0] < 0.5)
    theta = levenberg_marquardt(differences.residual, differences.jacobian,
                                np.array([0.0, 1.0]), 60, relative_tolerance=0.0)
    assert 0.45 < theta[0] < 0.5 and abs(theta[1]) < 1.0
    assert differences.best_cost == float((theta[0] - 1.0) ** 2 + (0.1 * theta[1]) ** 2)


def test_a_start_at_the_edge_of_divergence_stays():
    # A shifted run diverges, so there is no Jacobian: the start comes back unchanged.
    def run(theta):
        return None if theta[0] > 1.0 else theta * np.ones(3) - 2.0

    differences = ForwardDifferences(run, 1e-3, 1.0)
    start = np.array([0.9999999])
    theta = levenberg_marquardt(differences.residual, differences.jacobian, start, 10,
                                relative_tolerance=0.0)
    np.testing.assert_array_equal(theta, start)


def test_a_diverged_start_comes_back_unchanged():
    differences = ForwardDifferences(lambda theta: None, 1e-7, 1e-3)
    theta = levenberg_marquardt(differences.residual, differences.jacobian, np.array([3.0]),
                                10, relative_tolerance=0.0)
    assert theta[0] == 3.0 and differences.best_cost == np.inf


# -- the trust region --------------------------------------------------------------------------

def _rosenbrock(theta):
    return np.array([10.0 * (theta[1] - theta[0] ** 2), 1.0 - theta[0]])


def _rosenbrock_jacobian(theta):
    return np.array([[-20.0 * theta[0], -1.0], [10.0, 0.0]])  # one row per parameter


def _stiff(theta):
    # A steep tanh beside a redundant pair of gains (a + b): a rank-deficient Jacobian.
    return theta[0] * np.tanh(theta[1] * X) + (theta[2] + theta[3]) * X - (
        0.3 * np.tanh(40.0 * X) + 0.5 * X)


def _stiff_jacobian(theta):
    slope = 1.0 - np.tanh(theta[1] * X) ** 2
    return np.vstack([np.tanh(theta[1] * X), theta[0] * X * slope, X, X])


def test_the_trust_region_solves_rosenbrock_and_counts_its_evaluations():
    calls = {"residual": 0, "jacobian": 0}

    def residual(theta):
        calls["residual"] += 1
        return _rosenbrock(theta)

    def jacobian(theta):
        calls["jacobian"] += 1
        return _rosenbrock_jacobian(theta)

    theta, cost = trust_region(residual, jacobian, np.array([-1.2, 1.0]), 200)
    np.testing.assert_allclose(theta, [1.0, 1.0], atol=1e-8)
    assert cost == pytest.approx(float(np.sum(_rosenbrock(theta) ** 2)), rel=0, abs=0)
    assert calls["residual"] <= 200 and calls["jacobian"] <= calls["residual"]
    few, _ = trust_region(_rosenbrock, _rosenbrock_jacobian, np.array([-1.2, 1.0]), 3)
    assert np.all(np.isfinite(few)) and not np.allclose(few, [1.0, 1.0])


def _exponential(theta):
    return theta[0] * np.exp(theta[1] * X) - 2.0 * np.exp(0.7 * X)


def _exponential_jacobian(theta):
    return np.vstack([np.exp(theta[1] * X), theta[0] * X * np.exp(theta[1] * X)])


@pytest.mark.parametrize("problem, jacobian, start", [
    (_rosenbrock, _rosenbrock_jacobian, [-1.2, 1.0]),
    (_exponential, _exponential_jacobian, [0.5, 3.0]),
])
@pytest.mark.parametrize("max_nfev", [5, 30])
def test_the_trust_region_steps_as_scipys_trf_without_bounds(problem, jacobian, start,
                                                             max_nfev):
    # The same method (exact subproblem, Jacobian scaling, radius rules and tolerances): the
    # main job's refit moved from scipy to it with bit-identical results (the short main job,
    # seeds 0-2, and python -m benchmarks.headline, seeds 0-4; scipy 1.17.1). On these
    # well-conditioned problems the same steps give the same point to rounding, on any
    # scipy that runs this method; rank-deficient ones (the next test) hinge on last bits.
    start = np.array(start)
    calls = []

    def counted(theta):
        calls.append(theta)
        return problem(theta)

    ours, cost = trust_region(counted, jacobian, start, max_nfev)
    theirs = least_squares(problem, start, jac=lambda t: jacobian(t).T, method="trf",
                           x_scale="jac", max_nfev=max_nfev)
    np.testing.assert_allclose(ours, theirs.x, rtol=1e-10, atol=1e-12)
    assert cost == pytest.approx(2.0 * theirs.cost, rel=1e-10, abs=1e-14)
    assert len(calls) == theirs.nfev


@pytest.mark.parametrize("n_residuals", [30, 3])
def test_a_rank_deficient_or_underdetermined_fit_still_descends(n_residuals):
    # Two gains that only their sum identifies (a singular value of 0), and, with 3
    # residuals for 4 parameters, never full rank: every step is a boundary step.
    def residual(theta):
        return _stiff(theta)[:n_residuals]

    def jacobian(theta):
        return _stiff_jacobian(theta)[:, :n_residuals]

    start = np.array([1.0, 5.0, 0.2, 0.1])
    theta, cost = trust_region(residual, jacobian, start, 30)
    assert cost == float(np.dot(residual(theta), residual(theta)))
    assert cost < 0.01 * float(np.sum(residual(start) ** 2))


def test_a_jacobian_that_fails_ends_the_search_where_it_is():
    differences = ForwardDifferences(lambda t: None if t[0] > 0.75 else np.exp(t[0] * X) - Y,
                                     1e-3, 1e-3)
    theta, cost = trust_region(differences.residual, differences.jacobian,
                               np.array([0.7495]), 20)
    assert theta[0] == 0.7495 and cost == differences.best_cost


def test_the_trust_region_never_accepts_a_non_finite_trial():
    # Residuals are infinite beyond theta = 1, and the optimum (2) lies there.
    def residual(theta):
        return np.full(3, np.inf) if theta[0] > 1.0 else theta * np.ones(3) - 2.0

    theta, cost = trust_region(residual, lambda t: np.ones((1, 3)), np.array([0.0]), 40)
    assert theta[0] <= 1.0 and np.isfinite(cost)
    assert cost < 3 * 4.0  # it moved towards the edge


def test_the_trust_region_returns_a_non_finite_start_unchanged():
    theta, cost = trust_region(lambda t: np.array([np.nan, 1.0]), lambda t: np.ones((1, 2)),
                               np.array([0.5]), 10)
    assert theta[0] == 0.5 and not np.isfinite(cost)
