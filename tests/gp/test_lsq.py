"""The engine's one least-squares solver and its forward-difference Jacobians."""

import numpy as np

from skgp_ehsi.gp.lsq import ForwardDifferences, levenberg_marquardt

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
