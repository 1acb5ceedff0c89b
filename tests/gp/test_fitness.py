import numpy as np
import pytest

from skgp_ehsi.gp.fitness import BUILTIN_METRICS, linear_scaling, make_fitness, score_output


def test_metric_values():
    y, y_pred, w = np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, 5.0]), np.ones(3)
    assert BUILTIN_METRICS["sse"].loss(y, y_pred, w) == 4.0
    assert BUILTIN_METRICS["mse"].loss(y, y_pred, w) == pytest.approx(4 / 3)
    assert BUILTIN_METRICS["mae"].loss(y, y_pred, w) == pytest.approx(2 / 3)
    assert BUILTIN_METRICS["r2"].loss(y, y_pred, w) == pytest.approx(4 / 2)


def test_weights_equal_repetition():
    y, y_pred = np.array([1.0, 2.0]), np.array([0.0, 0.0])
    weighted = BUILTIN_METRICS["mse"].loss(y, y_pred, np.array([2.0, 1.0]))
    repeated = BUILTIN_METRICS["mse"].loss(np.array([1.0, 1.0, 2.0]), np.zeros(3), np.ones(3))
    assert weighted == pytest.approx(repeated)


def test_linear_scaling_recovers_affine_map():
    f = np.linspace(-1, 1, 20)
    a, b = linear_scaling(f, 3.0 - 2.0 * f, np.ones(20))
    assert a == pytest.approx(3.0) and b == pytest.approx(-2.0)
    assert linear_scaling(np.ones(5), np.arange(5.0), np.ones(5)) == (2.0, 0.0)


def test_non_finite_output_scores_worst():
    y = np.ones(3)
    for output in (np.array([1.0, np.nan, 2.0]), np.array([np.inf, 1.0, 1.0])):
        loss, _, _ = score_output(output, y, np.ones(3), BUILTIN_METRICS["sse"], True)
        assert loss == np.inf
    huge = np.array([1e200, -1e200, 0.0])
    loss, _, _ = score_output(huge, y, np.ones(3), BUILTIN_METRICS["sse"], False)
    assert loss == np.inf


def _max_error(y, y_pred, w):
    return np.max(np.abs(y - y_pred))


def _bad(y, y_pred, w):
    return np.array([1.0, 2.0])


def test_make_fitness():
    fitness = make_fitness(_max_error, greater_is_better=False)
    assert fitness.name == "_max_error"
    score = make_fitness(_max_error, greater_is_better=True)
    assert score.loss(np.zeros(2), np.ones(2), np.ones(2)) == -1.0
    with pytest.raises(ValueError, match="one finite number"):
        make_fitness(_bad, greater_is_better=False)
    with pytest.raises(TypeError, match="greater_is_better"):
        make_fitness(_max_error, greater_is_better="no")


def test_block_scoring_gives_the_general_numbers():
    from skgp_ehsi.gp.fitness import Target, score_block

    rng = np.random.default_rng(6)
    # Lengths on both sides of numpy's unrolled (8) and pairwise (128) summation blocks and
    # of its 8,192-element buffer: a row sum must match the 1-D sum in every regime.
    for n in (1, 7, 50, 9000):
        y = rng.normal(size=n)
        outputs = np.array([rng.normal(size=n), np.full(n, 3.0), np.r_[np.nan, np.ones(n - 1)],
                            np.r_[np.inf, np.ones(n - 1)], np.full(n, 1e200),
                            1e-300 * rng.normal(size=n), 2.0 + 0.5 * y, np.full(n, -1e308)])
        for weights in (np.ones(n), rng.uniform(0.5, 2.0, n)):
            target = Target(y, weights)
            scratch = (np.empty((8, n)), np.empty((8, n)))
            for name in ("sse", "mse", "rmse", "r2", "mae"):
                for scaling in (True, False):
                    expected = [score_output(output, y, weights, BUILTIN_METRICS[name], scaling)
                                for output in outputs]
                    # Each row's score is the same whatever block it is scored in.
                    for rows in (slice(None), slice(2, 7), slice(6, 7)):
                        got = score_block(outputs[rows], target, BUILTIN_METRICS[name],
                                          scaling, scratch)
                        assert got == expected[rows], (n, name, scaling, rows)


def test_a_pickled_builtin_metric_keeps_the_fast_block_path(monkeypatch):
    # A joblib worker scores with an unpickled copy of the Fitness: it must still be
    # recognised as built-in, or every parallel batch takes the per-row general path.
    import pickle

    from skgp_ehsi.gp import fitness as fitness_module
    from skgp_ehsi.gp.fitness import Target, score_block

    rng = np.random.default_rng(0)
    y = rng.normal(size=40)
    outputs = rng.normal(size=(3, 40))
    copy = pickle.loads(pickle.dumps(BUILTIN_METRICS["mse"]))
    assert copy is not BUILTIN_METRICS["mse"]
    expected = [score_output(row, y, np.ones(40), copy, True) for row in outputs]

    def general_path(*args):
        raise AssertionError("the general path was taken")

    monkeypatch.setattr(fitness_module, "score_output", general_path)
    scratch = (np.empty((3, 40)), np.empty((3, 40)))
    assert score_block(outputs, Target(y, np.ones(40)), copy, True, scratch) == expected
