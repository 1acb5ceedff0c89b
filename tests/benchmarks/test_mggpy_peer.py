"""The mggpy peer's free run, on a stand-in for an mggpy model (mggpy itself is not needed)."""

from types import SimpleNamespace

import numpy as np

from benchmarks.mggpy_peer import _free_run


def _first_order(a, b, c=0.0):
    # mggpy's terms map the windows (y[k-lag..k-1], u[k-lag..k]) to series; the last value
    # counts: here y[k-1] and u[k].
    return SimpleNamespace(lagMax=2, funcs=[lambda y, u: y, lambda y, u: u],
                           theta=np.array([[c], [a], [b]]))


def test_the_free_run_follows_the_models_recursion_from_the_given_outputs():
    u = np.random.default_rng(0).normal(size=30)
    y = _free_run(_first_order(0.8, 0.5, 0.1), u, np.array([9.0, 1.0, 2.0]), bound=1e6)
    expected = [1.0, 2.0]
    for k in range(2, 30):
        expected.append(0.1 + 0.8 * expected[-1] + 0.5 * u[k])
    np.testing.assert_allclose(y, expected, rtol=1e-12)


def test_a_diverging_run_is_nan_from_where_it_leaves_the_bound():
    y = _free_run(_first_order(3.0, 0.0), np.zeros(40), np.array([1.0, 1.0]), bound=1e3)
    assert np.isfinite(y[:8]).all() and np.isnan(y[8:]).all()  # 3^7 = 2187 > 1e3
