"""The compiled block scorer gives numpy's numbers, to the bit."""

import numpy as np
import pytest

from skgp_ehsi.gp.fitness import BUILTIN_METRICS, Target, score_block

pytestmark = pytest.mark.needs_numba

# Up to 8,192: with numpy 1.24.4 longer sums differ (where sums_like_numpy() then
# turns the kernel off; the scores below still match, through numpy's path).
LENGTHS = [*range(1, 140), 255, 256, 257, 1000, 1023, 2000, 4097, 8192]


@pytest.mark.parametrize("n", LENGTHS)
def test_the_pairwise_sum_is_numpys(n):
    from skgp_ehsi.gp._score_kernels import pairwise_sum

    rng = np.random.default_rng(n)
    for _ in range(3):
        values = rng.normal(size=n + 5) * 10.0 ** rng.integers(-12, 13, n + 5)
        assert pairwise_sum(values, 5, n) == np.add.reduce(values[5:])


def _block(rng, n_rows, n):
    outputs = rng.normal(size=(n_rows, n)) * rng.uniform(1e-3, 1e3, (n_rows, 1))
    outputs[0] = 2.5  # constant: the degenerate scaling
    outputs[1, n // 2] = np.nan  # goes to score_output
    outputs[2] = 1e200 * rng.normal(size=n)  # squares overflow
    outputs[3, 0] = np.inf
    return np.ascontiguousarray(outputs)


@pytest.mark.parametrize("metric", ["sse", "mse", "rmse", "r2"])
@pytest.mark.parametrize("linear_scaling", [True, False])
@pytest.mark.parametrize("n", [5, 128, 300, 2000, 20_001])
def test_compiled_scores_are_numpys(metric, linear_scaling, n):
    rng = np.random.default_rng(n)
    y = rng.normal(size=n) * 3.0 + 1.0
    outputs = _block(rng, 12, n)
    target = Target(y, np.ones(n))
    scratch = (np.empty_like(outputs), np.empty_like(outputs))
    expected = score_block(outputs, target, BUILTIN_METRICS[metric], linear_scaling, scratch)
    got = score_block(outputs, target, BUILTIN_METRICS[metric], linear_scaling, scratch,
                      compiled=True)
    np.testing.assert_array_equal(np.array(got), np.array(expected))
    assert np.isinf(got[1][0]) and np.isfinite(got[4][0])
