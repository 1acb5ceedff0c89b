import numpy as np
import pytest

from skgp_ehsi.gp.constants import optimize_constants
from skgp_ehsi.gp.evaluate import evaluate, feature_rows
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, FunctionSet, make_function

ALL = FunctionSet(tuple(BUILTIN_PRIMITIVES.values()))


@pytest.mark.parametrize(
    "engine", ["numpy", pytest.param("compiled", marks=pytest.mark.needs_numba)])
def test_recovers_tiny_and_nonlinear_constants(engine):
    # SYSID note 2: the command's coefficient can be a millionth of the output's range.
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (200, 2))
    y = 2e-6 * X[:, 1] + np.tanh(3.0 * X[:, 0])
    start = parse("0.5 * x1 + tanh(1.0 * x0)", function_set=ALL)
    rows = feature_rows(X)
    program, a, b = optimize_constants(start, rows, y, np.ones(200), 0.0, 1.0, True, 50,
                                       engine)
    fitted = a + b * evaluate(program, rows)
    assert np.max(np.abs(fitted - y)) < 1e-9


@pytest.mark.parametrize(
    "engine", ["numpy", pytest.param("compiled", marks=pytest.mark.needs_numba)])
def test_fits_the_knees_of_a_saturation_and_a_dead_zone(engine):
    # The knees are constants: c * sat(k * x) saturates at c from |x| = 1/k on, and
    # d * deadzone(m * x) = d m (x - clip(x, -1/m, 1/m)).
    rng = np.random.default_rng(3)
    X = rng.uniform(-2, 2, (300, 2))
    y = 0.8 * np.clip(1.5 * X[:, 0], -1, 1) + 0.5 * (X[:, 1] - np.clip(X[:, 1], -0.7, 0.7))
    start = parse("1.0 * sat(1.2 * x0) + 0.4 * deadzone(1.0 * x1)", function_set=ALL)
    program, _a, _b = optimize_constants(start, feature_rows(X), y, np.ones(300), 0.0, 1.0,
                                         False, 60, engine)
    c, k, d, m = program.constants[program.codes == -1]
    np.testing.assert_allclose([c, k, d * m, m], [0.8, 1.5, 0.5, 1 / 0.7], rtol=1e-8)


def test_without_linear_scaling_only_constants_move():
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (100, 1))
    y = 0.3 + 1.7 * X[:, 0]
    program, a, b = optimize_constants(
        parse("0.0 + 1.0 * x0", function_set=ALL), feature_rows(X), y, np.ones(100), 0.0, 1.0,
        False, 30,
    )
    assert (a, b) == (0.0, 1.0)
    np.testing.assert_allclose(program.constants[program.codes == -1], [0.3, 1.7], atol=1e-9)


def _softsign(a):
    return a / (1.0 + np.abs(a))


def test_custom_primitive_without_derivative_uses_finite_differences():
    softsign = make_function(_softsign, "softsign", 1)
    fs = FunctionSet((*ALL.primitives, softsign))
    rng = np.random.default_rng(2)
    X = rng.uniform(-2, 2, (100, 1))
    y = _softsign(2.5 * X[:, 0])
    start = parse("softsign(1.0 * x0)", function_set=fs)
    for engine in ("numpy", "compiled"):  # a custom primitive stays with the numpy tape
        program, _a, _b = optimize_constants(start, feature_rows(X), y, np.ones(100), 0.0,
                                           1.0, False, 50, engine)
        assert program.constants[program.codes == -1][0] == pytest.approx(2.5, rel=1e-4)


def test_no_constants_means_nothing_to_do():
    X = np.ones((5, 1))
    assert optimize_constants(parse("x0"), feature_rows(X), np.ones(5), np.ones(5),
                              0.0, 1.0, True, 10) is None


def test_long_records_are_fitted_on_a_bounded_strided_subsample():
    from skgp_ehsi.gp.constants import MAX_FIT_SAMPLES, fit_rows

    assert fit_rows(100) == slice(None, None, 1)
    for n in (MAX_FIT_SAMPLES + 1, 10 * MAX_FIT_SAMPLES, 1_000_003):
        assert np.arange(n)[fit_rows(n)].size <= MAX_FIT_SAMPLES
    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (3 * MAX_FIT_SAMPLES, 1))
    y = 0.25 + np.tanh(1.7 * X[:, 0])
    program, a, b = optimize_constants(parse("tanh(1.0 * x0)", function_set=ALL),
                                       feature_rows(X), y, np.ones(y.size), 0.0, 1.0, True, 30)
    assert program.constants[program.codes == -1][0] == pytest.approx(1.7, rel=1e-6)
    assert (a, b) == (pytest.approx(0.25, abs=1e-6), pytest.approx(1.0, rel=1e-6))


@pytest.mark.needs_numba
@pytest.mark.parametrize("n_samples", [300, 9000])  # 9000: fitted on a strided subsample
@pytest.mark.parametrize("scaling", [True, False])
def test_both_engines_fit_the_same_constants(n_samples, scaling):
    rng = np.random.default_rng(5)
    X = rng.uniform(-2, 2, (n_samples, 2))
    y = 0.4 + 1.5 * np.tanh(0.8 * X[:, 0] - 0.3) * X[:, 1] / (2.0 + X[:, 0] * X[:, 0])
    weights = rng.uniform(0.5, 2.0, n_samples)
    start = parse("0.1 + 1.0 * tanh(1.0 * x0 - 0.1) * x1 / (1.5 + x0 * x0)", function_set=ALL)
    fits = [optimize_constants(start, feature_rows(X), y, weights, 0.0, 1.0, scaling, 40,
                               engine) for engine in ("numpy", "compiled")]
    (numpy_program, *numpy_scaling), (compiled_program, *compiled_scaling) = fits
    np.testing.assert_allclose(compiled_program.constants, numpy_program.constants, rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(compiled_scaling, numpy_scaling, rtol=1e-9, atol=1e-12)
    fitted = numpy_scaling[0] + numpy_scaling[1] * evaluate(numpy_program, feature_rows(X))
    assert np.max(np.abs(fitted - y)) < 1e-8  # the truth is in reach: both found it


@pytest.mark.parametrize(
    "engine", ["numpy", pytest.param("compiled", marks=pytest.mark.needs_numba)])
def test_edge_cases_of_the_fit(engine):
    X = np.linspace(-1, 1, 50)[:, None]
    rows, y, weights = feature_rows(X), 3.0 + 0.0 * X[:, 0], np.ones(50)
    constant = parse("1.0", function_set=ALL)  # the root itself is the constant
    program, a, b = optimize_constants(constant, rows, y, weights, 0.0, 1.0, False, 10, engine)
    assert program.constants[0] == pytest.approx(3.0) and (a, b) == (0.0, 1.0)
    start = parse("0.5 * x0", function_set=ALL)
    program, a, b = optimize_constants(start, rows, y, weights, 0.2, 0.7, True, 1, engine)
    assert (program.constants[1], a, b) == (0.5, 0.2, 0.7)  # one evaluation: the start
    overflowing = parse("1e300 * x0 * 1e300", function_set=ALL)  # no finite start cost
    program, _, _ = optimize_constants(overflowing, rows, y, weights, 0.0, 1.0, False, 10,
                                       engine)
    np.testing.assert_array_equal(program.constants, overflowing.constants)
