import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from skgp_ehsi.gp.evaluate import evaluate, feature_rows
from skgp_ehsi.gp.fitness import BUILTIN_METRICS, score_output
from skgp_ehsi.gp.init import TerminalSpec, random_tree
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import DEFAULT_FUNCTION_SET, FunctionSet
from skgp_ehsi.gp.pruning import RELATIVE_PRUNE_TOLERANCE, prune_subtrees

SSE = BUILTIN_METRICS["sse"]


def _data(n=300, seed=0):
    X = np.random.default_rng(seed).uniform(-2, 2, (n, 3))
    return X, feature_rows(X), np.ones(n)


def _error(program, rows, y, w, linear_scaling=True):
    return score_output(evaluate(program, rows), y, w, SSE, linear_scaling)[0]


def test_dead_weight_goes_and_the_law_stays():
    X, rows, w = _data()
    y = 1.5 * X[:, 0] - X[:, 1] * np.tanh(2 * X[:, 2]) + 0.3
    bloated = parse("x0 / 0.5 * 0.75 - x1 * tanh(x2 * 2.0 + x1 / -1.05896e+111) "
                    "+ (x2 - x2 * 1e-09) * 3e-12")
    pruned = prune_subtrees(bloated, rows, y, w, linear_scaling=True)
    assert str(pruned) == "1.5 * x0 - x1 * tanh(x2 * 2.0)"
    assert _error(pruned, rows, y, w) < 1e-20


def test_offsets_and_gains_go_where_the_scaling_absorbs_them():
    X, rows, w = _data()
    y = 2.0 * X[:, 0] * X[:, 1] - 1.0
    pruned = prune_subtrees(parse("(x0 + -0.0244778) * x1 * 3.7 + 0.5"), rows,
                            2.0 * (X[:, 0] - 0.0244778) * X[:, 1] - 1.0, w,
                            linear_scaling=True)
    # The offset inside the product changes the error by more than the budget: it stays.
    assert str(pruned) == "(x0 + -0.0244778) * x1"
    assert str(prune_subtrees(parse("x0 * x1 * 3.7 + 0.5"), rows, y, w, True)) == "x0 * x1"


def test_without_linear_scaling_the_gain_is_part_of_the_model():
    X, rows, w = _data()
    y = 3.7 * X[:, 0]
    program = parse("3.7 * x0 + x1 * 1e-12")
    assert str(prune_subtrees(program, rows, y, w, linear_scaling=False)) == "3.7 * x0"
    assert str(prune_subtrees(program, rows, y, w, linear_scaling=True)) == "x0"


def test_a_term_worth_little_of_the_variance_stays_on_a_near_exact_fit():
    # The tanh terms carry about 1e-6 of the variance, below PRUNE_TOLERANCE, but far more
    # than the exact model's error: the relative bound keeps them.
    X, rows, w = _data()
    y = 0.98 * X[:, 0] + 0.002 * np.tanh(5 * X[:, 2]) - 0.003 * np.tanh(2 * X[:, 1])
    program = parse("0.98 * x0 + 0.002 * tanh(5.0 * x2) - 0.003 * tanh(2.0 * x1)")
    assert prune_subtrees(program, rows, y, w, linear_scaling=True) is program
    loose = prune_subtrees(program, rows, y, w, linear_scaling=True, relative_tolerance=np.inf)
    assert loose.size < program.size


def test_nothing_to_prune_returns_the_program_itself():
    X, rows, w = _data()
    y = X[:, 0] * np.tanh(X[:, 1])
    program = parse("x0 * tanh(x1)")
    assert prune_subtrees(program, rows, y, w, True) is program
    unfinite = parse("x0 / 0.0 * 1e308 * 1e308")  # the start error is not finite
    assert prune_subtrees(unfinite, rows, y, w, True) is unfinite


TERMINALS = TerminalSpec(3, (-5.0, 5.0))
FUNCTIONS = FunctionSet.from_names(DEFAULT_FUNCTION_SET)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), tolerance=st.sampled_from([1e-5, 1e-3, 0.1]))
def test_pruning_stays_within_its_budget_and_never_grows(seed, tolerance):
    rng = np.random.default_rng(seed)
    X, rows, w = _data(n=120, seed=seed % 1000)
    w = rng.uniform(0.5, 2.0, X.shape[0])
    program = random_tree(rng, int(rng.integers(2, 7)), "grow", FUNCTIONS, TERMINALS)
    y = evaluate(random_tree(rng, 4, "grow", FUNCTIONS, TERMINALS), rows)
    y = y + 0.01 * rng.normal(size=y.size)
    if not np.all(np.isfinite(y)) or np.ptp(y) == 0:
        return
    start = _error(program, rows, y, w)
    pruned = prune_subtrees(program, rows, y, w, True, tolerance=tolerance)
    assert pruned.size <= program.size
    if pruned is program:
        return
    total = float(np.sum(w * (y - np.sum(w * y) / np.sum(w)) ** 2))
    allowed = min(tolerance * total, RELATIVE_PRUNE_TOLERANCE * start)
    assert _error(pruned, rows, y, w) <= start + allowed * (1 + 1e-9) + 1e-300
