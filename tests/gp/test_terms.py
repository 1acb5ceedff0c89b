"""Linear-in-parameters models: term splitting, least-squares weights, rewriting, pruning."""

import numpy as np
import pytest

from skgp_ehsi import GPRegressor
from skgp_ehsi.gp.evaluate import evaluate, feature_rows
from skgp_ehsi.gp.fitness import BUILTIN_METRICS
from skgp_ehsi.gp.parallel import FitData, ScoreSettings, basis_evaluator, score_batch
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.terms import (
    fit_weights,
    prune_terms,
    term_bases,
    weigh_terms,
    without_rounding_intercept,
)

FS = FunctionSet.from_names(["add", "sub", "mul", "div", "tanh"])
NAMES = ["x0", "x1", "x2"]


def _program(text):
    return parse(text, NAMES, FS)


def _bases(text, max_terms):
    program = _program(text)
    return [program.subtree(s).to_infix(NAMES) for s, _ in term_bases(program, max_terms)]


def _data(n=300, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (n, 3))
    return X, feature_rows(X)


@pytest.mark.parametrize(("text", "max_terms", "expected"), [
    ("x0 + 2 * x1 - tanh(x2)", 3, ["x0", "x1", "tanh(x2)"]),
    ("x0 + 2 * x1 - tanh(x2)", 2, ["x0 + 2.0 * x1", "tanh(x2)"]),
    ("x0 + 2 * x1 - tanh(x2)", 1, ["x0 + 2.0 * x1 - tanh(x2)"]),
    ("x1 * 0.5 + x0 * x2", 4, ["x1", "x0 * x2"]),  # a weight slot on either side
    ("x0 + x0 + x1", 3, ["x0", "x1"]),  # a repeated basis is one term
    ("x0 + tanh(0.5) + 3", 3, ["x0"]),  # constant terms go to the intercept
    ("tanh(x0 + x1)", 3, ["tanh(x0 + x1)"]),  # only the root's sums are split
])
def test_bases_are_the_subtrees_under_the_root_sums(text, max_terms, expected):
    assert _bases(text, max_terms) == expected


def test_weights_recover_a_linear_in_parameters_law_exactly():
    X, rows = _data()
    y = 0.3 + 1.5 * X[:, 0] - 2.0 * X[:, 1] * X[:, 2]
    program, prediction = weigh_terms(_program("x0 + x1 * x2"), 4,
                                      basis_evaluator(rows, "numpy"), y, np.ones_like(y))
    np.testing.assert_allclose(prediction, y, atol=1e-12)
    np.testing.assert_allclose(evaluate(program, rows), y, atol=1e-12)
    assert sorted(np.round(program.constants[program.codes == -1], 10)) == [-2.0, 0.3, 1.5]


def test_a_weighted_program_splits_into_the_same_terms_again():
    X, rows = _data()
    y = np.tanh(X[:, 0]) - 0.7 * X[:, 1] + 0.2 * X[:, 2] ** 2 + 1.0
    outputs = basis_evaluator(rows, "numpy")
    once, _ = weigh_terms(_program("tanh(x0) + x1 + x2 * x2 + x0 * x1"), 5, outputs, y,
                          np.ones_like(y))
    twice, _ = weigh_terms(once, 5, outputs, y, np.ones_like(y))
    np.testing.assert_array_equal(once.codes, twice.codes)
    np.testing.assert_allclose(once.constants, twice.constants, rtol=1e-9, atol=1e-12)


def test_weights_are_weighted_least_squares():
    rng = np.random.default_rng(1)
    outputs = rng.normal(size=(3, 200))
    y = rng.normal(size=200)
    weight = rng.uniform(0.1, 2.0, 200)
    intercept, weights = fit_weights(outputs, y, weight)
    design = np.column_stack([np.ones(200), outputs.T]) * np.sqrt(weight)[:, None]
    expected = np.linalg.lstsq(design, y * np.sqrt(weight), rcond=None)[0]
    np.testing.assert_allclose([intercept, *weights], expected, rtol=1e-9, atol=1e-12)


def test_a_basis_constant_on_the_data_gets_no_weight_and_leaves_the_model():
    X, rows = _data()
    y = 2.0 * X[:, 1]
    program, _ = weigh_terms(_program("x1 + tanh(x0 - x0)"), 3, basis_evaluator(rows, "numpy"),
                             y, np.ones_like(y))
    assert "tanh" not in program.to_infix(NAMES)
    np.testing.assert_allclose(evaluate(program, rows), y, atol=1e-12)


def test_a_basis_that_is_not_finite_makes_the_program_invalid():
    _, rows = _data()
    rows = rows.copy()
    rows[0, 5] = np.inf
    y = np.ones(rows.shape[1])
    assert weigh_terms(_program("x0 + x1"), 3, basis_evaluator(rows, "numpy"), y,
                       np.ones_like(y)) is None


@pytest.mark.parametrize(("scale", "kept"), [(1e-6, ["x0"]), (0.5, ["x0", "x1"])])
def test_pruning_drops_only_terms_that_do_not_earn_their_place(scale, kept):
    X, rows = _data()
    y = X[:, 0] + scale * X[:, 1]
    pruned = prune_terms(_program("x0 + x1"), 3, basis_evaluator(rows, "numpy"), y,
                         np.ones_like(y), tolerance=1e-4)
    assert _bases(pruned.to_infix(NAMES), 3) == kept


def test_a_nested_weighted_sum_is_reported_as_one_flat_sum_at_least_as_close():
    # Crossover nests weighted sums in terms; with every sum split, the report is flat.
    X, rows = _data()
    rng = np.random.default_rng(1)
    y = X[:, 0] - 0.5 * np.tanh(X[:, 1]) + 0.2 * X[:, 2] * X[:, 0] + 0.01 * rng.normal(size=300)
    nested = _program("0.3 + 0.9 * x0 + 1.1 * (-0.4 * tanh(x1) + 0.2 * (x2 * x0 + 0.1 * x1))")
    assert len(term_bases(nested, 2)) == 2
    bases = basis_evaluator(rows, "numpy")
    flat = prune_terms(nested, None, bases, y, np.ones_like(y), tolerance=0.0)
    assert sorted(_bases(flat.to_infix(NAMES), 1 + flat.size)) == ["tanh(x1)", "x0", "x1",
                                                                    "x2 * x0"]
    sse = [float(np.sum((evaluate(p, rows) - y) ** 2)) for p in (nested, flat)]
    assert sse[1] <= sse[0]


def test_term_scoring_returns_the_rewritten_program_and_its_loss():
    X, rows = _data()
    y = 1.0 + X[:, 0] - 3.0 * np.tanh(X[:, 2])
    data = FitData(rows, y, np.ones_like(y))
    settings = ScoreSettings(BUILTIN_METRICS["sse"], True, 10, "numpy", max_terms=3)
    [(program, loss, intercept, slope)] = score_batch([_program("x0 + tanh(x2)")], data,
                                                      settings, optimize=False)
    assert loss < 1e-20 and (intercept, slope) == (0.0, 1.0)
    np.testing.assert_allclose(evaluate(program, rows), y, atol=1e-12)


def test_term_models_need_add_and_mul():
    X, _ = _data(50)
    with pytest.raises(ValueError, match=r"max_terms=3 .*needs add and mul"):
        GPRegressor(max_terms=3, function_set=("add", "sub", "tanh"), generations=1,
                    population_size=10).fit(X, X[:, 0])


def test_a_term_model_fit_is_reproducible_and_prints_its_weights():
    X, _ = _data(200)
    y = 1.5 * X[:, 0] - X[:, 1] * np.tanh(2 * X[:, 2]) + 0.3
    settings = dict(max_terms=4, population_size=60, generations=6, random_state=3)
    first = GPRegressor(**settings).fit(X, y)
    second = GPRegressor(**settings).fit(X, y)
    assert first.expression_ == second.expression_
    assert first.score(X, y) > 0.9


def test_terms_that_cancel_each_other_make_the_program_invalid():
    X, rows = _data()
    y = X[:, 1]  # reachable only as 5e5 * (1 + 1e-6 x1)^2 - 5e5: a cancellation
    outputs = basis_evaluator(rows, "numpy")
    fragile = _program("(1 + 0.000001 * x1) * (1 + 0.000001 * x1)")
    assert weigh_terms(fragile, 3, outputs, y, np.ones_like(y)) is None
    assert weigh_terms(_program("x1 * 1.5"), 3, outputs, y, np.ones_like(y)) is not None


def test_a_constant_far_beyond_the_data_scale_makes_the_program_invalid():
    X, rows = _data()
    y = np.tanh(X[:, 0])
    outputs = basis_evaluator(rows, "numpy")
    assert weigh_terms(_program("tanh(1e26 * x0) + x1"), 3, outputs, y, np.ones_like(y)) is None
    assert weigh_terms(_program("tanh(1e5 * x0) + x1"), 3, outputs, y, np.ones_like(y))


def test_an_intercept_at_rounding_level_leaves_the_reported_model():
    rows = np.random.default_rng(0).uniform(-2, 2, (2, 50))
    exact = parse("3.7e-19 + (-0.1 * x0 + 0.2 * x1)")
    assert str(without_rounding_intercept(exact, rows)) == "-0.1 * x0 + 0.2 * x1"
    drift = parse("1e-9 + (-0.1 * x0 + 0.2 * x1)")  # small, but no rounding of 0.1 and 0.2
    assert without_rounding_intercept(drift, rows) is drift
    for untouched in ("-0.1 * x0 + 3.7e-19", "3.7e-19 * x0", "3.7e-19"):
        program = parse(untouched)
        assert without_rounding_intercept(program, rows) is program



def test_the_pruning_budget_is_a_share_of_the_reference_spread():
    rng = np.random.default_rng(0)
    rows = rng.uniform(-1, 1, (2, 200))
    y = 100 * rows[0] + 1e-3 * rows[1]  # the x1 term is 1e-10 of y's spread
    program = _program("x0 + x1")
    pruned = prune_terms(program, None, basis_evaluator(rows, "numpy"), y, np.ones(200))
    assert "x1" not in pruned.to_infix(NAMES)
    kept = prune_terms(program, None, basis_evaluator(rows, "numpy"), y, np.ones(200),
                       reference=1e-3 * rows[1])  # a spread the x1 term explains all of
    assert "x1" in kept.to_infix(NAMES)
