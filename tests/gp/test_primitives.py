import numpy as np
import pytest

from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, FunctionSet, make_function

EDGES = np.array([0.0, -0.0, 1e-12, -1e-12, 1e-7, -1e-7, 1.0, -1.0, 49.0, 51.0, 1e300, -1e300])


@pytest.mark.parametrize("name", sorted(BUILTIN_PRIMITIVES))
def test_builtin_is_closed_at_its_edges(name):
    primitive = BUILTIN_PRIMITIVES[name]
    args = [EDGES] * primitive.arity
    with np.errstate(over="ignore"):  # e.g. 1e300 * 1e300 overflows by design; fitness catches it
        out = primitive(*args)
    assert out.shape == EDGES.shape
    if name not in {"add", "sub", "mul", "square", "exp"}:
        assert np.all(np.isfinite(out)), name


def test_protected_rules():
    p = BUILTIN_PRIMITIVES
    assert p["div"](np.array([3.0]), np.array([1e-9]))[0] == 1.0
    assert p["div"](np.array([3.0]), np.array([2.0]))[0] == 1.5
    assert p["inv"](np.array([0.0]))[0] == 1.0
    assert p["log"](np.array([0.0]))[0] == 0.0
    assert p["log"](np.array([-np.e]))[0] == pytest.approx(1.0)
    assert p["sqrt"](np.array([-4.0]))[0] == 2.0
    assert p["exp"](np.array([1000.0]))[0] == pytest.approx(np.exp(50.0))


@pytest.mark.parametrize("name", sorted(BUILTIN_PRIMITIVES))
def test_derivatives_match_finite_differences(name):
    primitive = BUILTIN_PRIMITIVES[name]
    rng = np.random.default_rng(0)
    args = [rng.uniform(0.5, 2.0, 20) * rng.choice([-1, 1], 20) for _ in range(primitive.arity)]
    out = primitive(*args)
    partials = primitive.derivative(*args, out)
    for k in range(primitive.arity):
        shifted = [a.copy() for a in args]
        shifted[k] = shifted[k] + 1e-7
        numeric = (primitive(*shifted) - out) / 1e-7
        np.testing.assert_allclose(np.broadcast_to(partials[k], out.shape), numeric,
                                   rtol=1e-4, atol=1e-4)


def _cube(a):
    return a * a * a


def _bad_log(a):
    return np.log(a)


def _scalar(a):
    return 1.0


def test_make_function_accepts_a_closed_vectorised_function():
    cube = make_function(_cube, "cube", 1)
    assert cube.arity == 1 and cube(np.array([2.0]))[0] == 8.0


def _complex_sqrt(a):
    return np.sqrt(a + 0j)


@pytest.mark.parametrize(
    ("function", "name", "arity", "message"),
    [
        (_bad_log, "badlog", 1, "non-finite"),
        (_scalar, "scalar", 1, "shape"),
        (_cube, "not a name", 1, "identifier"),
        (_cube, "cube", 0, "arity"),
        (_cube, "cube", 2, "failed"),
        ("nope", "cube", 1, "callable"),
        (_complex_sqrt, "csqrt", 1, "must return real numbers, got dtype complex128"),
        (_cube, "x0", 1, "'x0' is how expressions name a feature"),
    ],
)
def test_make_function_rejects_bad_functions(function, name, arity, message):
    with pytest.raises((ValueError, TypeError), match=message):
        make_function(function, name, arity)


def test_function_set_errors_name_the_problem():
    with pytest.raises(ValueError, match="Unknown function 'tan'"):
        FunctionSet.from_names(["add", "tan"])
    with pytest.raises(ValueError, match="repeated"):
        FunctionSet.from_names(["add", "add"])
    with pytest.raises(ValueError, match="at least one"):
        FunctionSet.from_names([])


def _clip_in_place(a):  # uses array methods: it needs the arrays make_function promises
    out = a.copy()
    out[out > 1] = 1
    out[out < -1] = -1
    return out


def _times_into(a, b):
    out = np.empty_like(a)
    out[...] = a * b
    return out


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_a_custom_function_gets_arrays_on_constant_subtrees_too(engine):
    from skgp_ehsi import GPRegressor
    from skgp_ehsi.gp.evaluate import evaluate, feature_rows
    from skgp_ehsi.gp.parse import parse
    from skgp_ehsi.gp.simplify import simplify

    clip, times = make_function(_clip_in_place, "clip", 1), make_function(_times_into, "mul2", 2)
    functions = FunctionSet((*FunctionSet.from_names(["add", "mul"]).primitives, clip, times))
    program = parse("clip(2.0) + mul2(x0, 3.0) + mul2(clip(x0), 0.5)", ["x0"], functions)
    x = np.linspace(-2, 2, 9)
    np.testing.assert_array_equal(evaluate(program, feature_rows(x[:, None])),
                                  1.0 + 3.0 * x + 0.5 * np.clip(x, -1, 1))
    assert str(simplify(program)).startswith("1.0 + ")
    rng = np.random.default_rng(0)
    X = rng.uniform(-2, 2, (100, 2))
    for seed in range(3):  # evolution and constant fitting on both, as the review found them
        GPRegressor(population_size=30, generations=3, random_state=seed, engine=engine,
                    function_set=("add", "mul", clip, times)).fit(X, np.clip(X[:, 0], -1, 1))


def test_builtin_functions_and_ufuncs_are_called_as_they_are():
    from skgp_ehsi.gp.primitives import on_arrays

    assert on_arrays(np.cbrt) is np.cbrt  # a custom ufunc keeps the in-place kernel path
    assert on_arrays(BUILTIN_PRIMITIVES["sat"].function) is BUILTIN_PRIMITIVES["sat"].function
    wrapped = on_arrays(_clip_in_place)
    assert wrapped(3.0) == 1.0 and wrapped(np.array([-3.0, 0.5])).tolist() == [-1.0, 0.5]
