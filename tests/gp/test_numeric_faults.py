"""Numeric faults: protected operators at their edges, non-finite programs ranked worst,
diverging simulations stopped and reported, and no floating-point warning leaking out."""

import warnings

import numpy as np
import pytest

from skgp_ehsi import GPRegressor
from skgp_ehsi.dynamics import SimulationDivergedWarning, simulate_free_run
from skgp_ehsi.gp.evaluate import evaluate
from skgp_ehsi.gp.fitness import BUILTIN_METRICS, score_output
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, FunctionSet
from skgp_ehsi.gp.selection import elite_indices, roulette_probabilities

ALL = FunctionSet(tuple(BUILTIN_PRIMITIVES.values()))
TINY = 5e-324  # the smallest subnormal
HUGE = 1.7e308  # next to the largest double
FINITE_EDGES = [0.0, -0.0, TINY, -TINY, 1e-7, -1e-7, -1.0, -2.5, 1e300, -1e300, HUGE, -HUGE]
EDGES = np.array([*FINITE_EDGES, np.inf, -np.inf, np.nan])
# Kernels whose result can leave the floats for finite arguments (e.g. 1e300 * 1e300).
OVERFLOWING = {"add", "sub", "mul", "square"}


def _grid(arity):
    """Every combination of edge values for ``arity`` arguments, as feature rows."""
    mesh = np.meshgrid(*[EDGES] * arity, indexing="ij")
    return np.stack([m.ravel() for m in mesh])


@pytest.mark.parametrize("name", sorted(BUILTIN_PRIMITIVES))
def test_every_primitive_at_every_edge_through_the_interpreter(name):
    primitive = BUILTIN_PRIMITIVES[name]
    rows = _grid(primitive.arity)
    args = ", ".join(f"x{k}" for k in range(primitive.arity))
    program = parse(f"{name}({args})", function_set=ALL)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning (overflow, invalid) may leak
        out = evaluate(program, rows)
    assert out.shape == (rows.shape[1],) and out.dtype == np.float64
    finite_args = np.all(np.isfinite(rows), axis=0)
    if name not in OVERFLOWING:
        assert np.all(np.isfinite(out[finite_args])), name  # closed over the finite floats


# (name, arguments, expected): the protected rules exactly at and around their thresholds.
PROTECTED = [
    ("div", (3.0, 0.0), 1.0),
    ("div", (3.0, -0.0), 1.0),
    ("div", (3.0, TINY), 1.0),
    ("div", (3.0, -9.99e-7), 1.0),
    ("div", (3.0, 1e-6), 3e6),  # the threshold itself is safe
    ("div", (-1e300, 1e-6), -1e300 / 1e-6),
    ("div", (HUGE, 1e-6), np.inf),  # a true overflow stays visible to the fitness
    ("div", (3.0, np.inf), 0.0),
    ("div", (3.0, np.nan), 1.0),  # NaN fails the |b| >= 1e-6 test, so the rule applies
    ("div", (np.nan, 2.0), np.nan),
    ("inv", (0.0,), 1.0),
    ("inv", (-TINY,), 1.0),
    ("inv", (-4.0,), -0.25),
    ("inv", (np.inf,), 0.0),
    ("log", (0.0,), 0.0),
    ("log", (-TINY,), 0.0),
    ("log", (-1.0,), 0.0),
    ("log", (-np.e,), np.log(np.e)),  # 1.0, or one ulp below where numpy has its own log
    ("log", (1e300,), np.log(1e300)),
    ("log", (np.inf,), np.inf),
    ("log", (np.nan,), 0.0),  # as gplearn: NaN fails the threshold test
    ("sqrt", (-4.0,), 2.0),
    ("sqrt", (-0.0,), 0.0),
    ("sqrt", (-np.inf,), np.inf),
    ("sqrt", (np.nan,), np.nan),
    ("exp", (50.0,), np.exp(50.0)),
    ("exp", (1e300,), np.exp(50.0)),
    ("exp", (np.inf,), np.exp(50.0)),
    ("exp", (-np.inf,), 0.0),
    ("exp", (np.nan,), np.nan),
    ("tanh", (-np.inf,), -1.0),
    ("sin", (np.inf,), np.nan),
    ("cos", (HUGE,), np.cos(HUGE)),
    ("abs", (-np.inf,), np.inf),
    ("sat", (-np.inf,), -1.0),
    ("sat", (0.25,), 0.25),
    ("sat", (np.nan,), np.nan),
    ("deadzone", (-np.inf,), -np.inf),
    ("deadzone", (0.75,), 0.0),
    ("deadzone", (-3.5,), -2.5),
    ("deadzone", (np.nan,), np.nan),
    ("neg", (-0.0,), 0.0),
    ("square", (1e200,), np.inf),
    ("mul", (-1e300, 1e300), -np.inf),
]


@pytest.mark.parametrize(("name", "args", "expected"), PROTECTED,
                         ids=[f"{n}{a}" for n, a, _ in PROTECTED])
def test_protected_rule_at_the_edge(name, args, expected):
    # A finite result from finite arguments must come without any floating-point fault: the
    # protection avoids the bad operation rather than computing it and masking the warning.
    clean = np.isfinite(expected) and np.all(np.isfinite(args))
    with np.errstate(all="raise" if clean else "ignore"):
        out = BUILTIN_PRIMITIVES[name](*[np.array([a]) for a in args])
    np.testing.assert_array_equal(out, [expected])


OVERFLOW = "square(square(square(square(exp(x0)))))"  # e^800: inf once exp clips at 50
NAN = "sin(" + OVERFLOW + ")"  # sin(inf) is NaN


@pytest.mark.parametrize("text", [OVERFLOW, NAN])
@pytest.mark.parametrize("metric", sorted(BUILTIN_METRICS))
def test_inf_or_nan_output_gets_the_worst_loss(text, metric):
    rows = np.full((1, 5), 60.0)
    out = evaluate(parse(text, function_set=ALL), rows)
    assert not np.any(np.isfinite(out))
    for scaling in (True, False):
        loss, _, _ = score_output(out, np.ones(5), np.ones(5), BUILTIN_METRICS[metric], scaling)
        assert loss == np.inf


def test_invalid_programs_are_never_selected_as_best_or_elite():
    losses = np.array([np.inf, 2.0, np.nan, 1.0, np.inf])
    clean = np.where(np.isfinite(losses), losses, np.inf)
    assert list(elite_indices(clean, 2)) == [3, 1]
    probabilities = roulette_probabilities(clean)
    assert probabilities[[0, 2, 4]].tolist() == [0.0, 0.0, 0.0]
    assert probabilities.sum() == pytest.approx(1.0)


def test_a_fit_with_overflowing_programs_keeps_a_finite_best_and_leaks_no_warning():
    rng = np.random.default_rng(3)
    X = rng.uniform(55, 65, (80, 2))  # exp(x0) is clipped at 50 everywhere
    y = np.tanh(X[:, 1] - 60)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        model = GPRegressor(population_size=30, generations=3, random_state=0,
                            function_set=("add", "mul", "exp", "square", "sin", "tanh"),
                            seed_programs=[OVERFLOW, NAN]).fit(X, y)
    assert model.history_["n_invalid"].iloc[0] >= 2  # the two seeds at least
    assert np.isfinite(model.best_error_)
    assert np.all(np.isfinite(model.predict(X)))


def test_diverging_gp_model_simulation_stops_and_says_so_once():
    # A one-step GP model whose free run squares a large state: inf within a few steps.
    rng = np.random.default_rng(4)
    X = rng.uniform(-1, 1, (60, 3))
    model = GPRegressor(population_size=10, generations=1, random_state=0,
                        seed_programs=["x0 * x0 * 1e100"], linear_scaling=False,
                        const_optimization_share=0.0).fit(X, X[:, 0] ** 2 * 1e100)
    assert model.expression_ == "x0 * x0 * 1e+100"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = simulate_free_run(model, np.zeros(20), 0.5, sampling_period=0.01,
                                   divergence_bound=1e308)
    assert result.diverged and result.diverged_at == 3
    assert np.all(np.isfinite(result.position))  # kept up to the diverging sample
    assert [w.category for w in caught] == [SimulationDivergedWarning]
    assert "Simulation diverged in the run, first at sample 3" in str(caught[0].message)
