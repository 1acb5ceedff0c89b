import ctypes
import pickle
import re
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pandas as pd
import pytest
import sympy
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgp_ehsi import GPRegressor, make_function, parse
from skgp_ehsi.export import to_c, to_latex, to_numpy_function, to_sympy
from skgp_ehsi.gp.evaluate import evaluate, feature_rows
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, PROTECTION_THRESHOLD, FunctionSet

# One program per built-in primitive, each reading its inputs directly so that the data below
# reach every protected edge.
PRIMITIVE_PROGRAMS = {
    "add": "x0 + x1",
    "sub": "x0 - x1",
    "mul": "x0 * x1",
    "div": "x0 / x1",
    "inv": "inv(x1)",
    "neg": "-x0",
    "square": "square(x0)",
    "sqrt": "sqrt(x0)",
    "log": "log(x1)",
    "exp": "exp(x0)",
    "sin": "sin(x0)",
    "cos": "cos(x1)",
    "tanh": "tanh(x0)",
    "abs": "abs(x1)",
    "sat": "sat(3 * x0)",
    "deadzone": "deadzone(x1 + 1.5)",
}
MIXED = "0.3 * exp(x0) / (x1 - 0.5) + log(x2 * x0) - sqrt(x1) * tanh(x2) + cos(-x2)"
ALL_BUILTINS = FunctionSet(tuple(BUILTIN_PRIMITIVES.values()))


def test_every_builtin_primitive_has_a_program_here():
    assert set(PRIMITIVE_PROGRAMS) == set(BUILTIN_PRIMITIVES)


def _edge_data():
    """Random inputs plus zeros, values at and below the protection threshold, negatives
    (sqrt, log), large values (exp clip, overflow) and a NaN made inside the tree."""
    t = PROTECTION_THRESHOLD
    edges = [0.0, -0.0, t / 10, -t / 10, t, -t, t * (1 - 1e-15), -3.7, -1e-3, 49.9, 50.0,
             51.0, 700.0, -700.0, 1e200, -1e200]
    rng = np.random.default_rng(7)
    n_random = 40
    columns = []
    for shift in range(3):
        column = np.concatenate([np.roll(edges, shift), rng.normal(0, 2, n_random)])
        columns.append(column)
    X = np.column_stack(columns)
    # Every pairing of an edge in x0 with an edge in x1 as well.
    pairs = np.array([(a, b, 1.0) for a in edges for b in edges])
    return np.vstack([X, pairs])


def _smooth_data():
    """Inputs away from every protection edge: positive, moderate, clear of thresholds."""
    rng = np.random.default_rng(8)
    return rng.uniform(0.5, 2.0, size=(60, 3))


def _close(actual, expected, rtol=1e-12):
    actual, expected = np.asarray(actual), np.asarray(expected)
    finite = np.isfinite(expected)
    np.testing.assert_array_equal(np.isfinite(actual), finite)
    # Same infinities and NaNs where the engine is not finite.
    np.testing.assert_array_equal(actual[~finite], expected[~finite])
    scale = max(1.0, float(np.abs(expected[finite]).max(initial=0.0)))
    np.testing.assert_allclose(actual[finite], expected[finite], rtol=rtol, atol=rtol * scale)


@pytest.fixture(scope="module")
def fitted():
    rng = np.random.default_rng(3)
    X = pd.DataFrame(rng.uniform(-2, 2, size=(150, 3)), columns=["position", "speed", "cmd"])
    y = X["position"] * np.tanh(X["cmd"]) + 0.3 * X["speed"] ** 2
    model = GPRegressor(population_size=60, generations=6, function_set=tuple(BUILTIN_PRIMITIVES),
                        random_state=2).fit(X, y)
    return model, X


def _predict(model, X):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # non-finite predictions on edge data are expected
        return model.predict(X)


@pytest.fixture(scope="module")
def identified():
    from skgp_ehsi import GPSystemIdentifier

    rng = np.random.default_rng(0)
    u = rng.uniform(-1, 1, 300)
    y = np.zeros(300)
    for k in range(299):
        y[k + 1] = 0.9 * y[k] + 0.1 * np.tanh(u[k])
    return GPSystemIdentifier(population_size=40, generations=3, random_state=0,
                              function_set=("add", "mul", "tanh")).fit(u.reshape(-1, 1), y)


def test_an_identifier_exports_its_one_step_model_of_the_regressors(identified):
    # Its program reads the regressors (y, y_speed, u0), not the one input u0 it was fitted
    # on: every exporter must name and order them as feature_names_[0] does.
    names = identified.feature_names_[0]
    used = {names[i] for i in identified.program_.features_used()}
    assert {str(s) for s in to_sympy(identified).free_symbols} == used
    regressors = np.random.default_rng(1).normal(size=(20, len(names)))
    np.testing.assert_array_equal(to_numpy_function(identified)(regressors),
                                  evaluate(identified.program_, feature_rows(regressors)))
    assert all(sympy.latex(sympy.Symbol(name)) in to_latex(identified) for name in used)
    with pytest.raises(ValueError, match="feature_names has 1 name"):
        to_sympy(identified, feature_names=["u0"])


# -- NumPy -----------------------------------------------------------------------------------
def test_numpy_function_equals_predict_exactly(fitted):
    model, X = fitted
    f = to_numpy_function(model)
    X_edge = pd.DataFrame(_edge_data(), columns=X.columns)
    np.testing.assert_array_equal(f(X_edge), _predict(model, X_edge))
    np.testing.assert_array_equal(f(X.to_numpy()), model.predict(X))
    # A DataFrame is read by name, whatever its column order.
    np.testing.assert_array_equal(f(X[X.columns[::-1]]), model.predict(X))
    assert f(X.to_numpy()[0]) == model.predict(X.iloc[:1])[0]
    np.testing.assert_array_equal(pickle.loads(pickle.dumps(f))(X.to_numpy()), f(X.to_numpy()))


@pytest.mark.parametrize("name", sorted(PRIMITIVE_PROGRAMS))
def test_numpy_function_of_each_primitive_equals_the_interpreter(name):
    program = parse(PRIMITIVE_PROGRAMS[name])
    X = _edge_data()[:, :2]
    with np.errstate(all="ignore"):
        f = to_numpy_function(program, feature_names=["x0", "x1"])
        np.testing.assert_array_equal(f(X),
                                      evaluate(program, feature_rows(X)))


def test_numpy_function_rejects_wrong_shapes():
    f = to_numpy_function("x0 + x1")
    with pytest.raises(ValueError, match=r"shape \(n_samples, 2\)"):
        f(np.ones((3, 3)))
    with pytest.raises(ValueError, match="lacks"):
        to_numpy_function("a + b", feature_names=["a", "b"])(pd.DataFrame({"a": [1.0]}))


# -- sympy and LaTeX -------------------------------------------------------------------------
def _lambdified(expression, names):
    symbols = [sympy.Symbol(n, real=True) for n in names]
    return sympy.lambdify(symbols, expression, modules="numpy")


@pytest.mark.parametrize("protected", [False, True])
@pytest.mark.parametrize("name", [*sorted(PRIMITIVE_PROGRAMS), "mixed"])
def test_sympy_equals_the_model_away_from_edges(name, protected):
    text = MIXED if name == "mixed" else PRIMITIVE_PROGRAMS[name]
    program = parse(text)
    X = _smooth_data()
    # sympy.simplify of nested Piecewise is slow and adds nothing to this check.
    expression = to_sympy(program, not protected, feature_names=["x0", "x1", "x2"],
                          protected=protected)
    with np.errstate(all="ignore"):
        values = np.broadcast_to(_lambdified(expression, ["x0", "x1", "x2"])(*X.T), len(X))
    np.testing.assert_allclose(values, evaluate(program, feature_rows(X)), rtol=1e-12)


@pytest.mark.parametrize("name", ["div", "inv", "log", "sqrt", "exp"])
def test_protected_sympy_equals_the_model_on_the_edges(name):
    program = parse(PRIMITIVE_PROGRAMS[name])
    X = _edge_data()[:, :2]
    X = X[np.all(np.abs(X) < 1e100, axis=1)]
    expression = to_sympy(program, feature_names=["x0", "x1"], protected=True)
    with np.errstate(all="ignore"):
        values = np.broadcast_to(_lambdified(expression, ["x0", "x1"])(*X.T), len(X))
        expected = evaluate(program, feature_rows(X))
    np.testing.assert_allclose(values, expected, rtol=1e-12)


def test_sympy_of_a_fitted_model_equals_predict(fitted):
    model, X = fitted
    expression = to_sympy(model)
    assert {str(s) for s in expression.free_symbols} <= set(X.columns)
    values = _lambdified(expression, list(X.columns))(*X.to_numpy().T)
    np.testing.assert_allclose(np.broadcast_to(values, len(X)), model.predict(X), rtol=1e-9,
                               atol=1e-12)


def test_sympy_keeps_constants_exact_and_simplifies():
    value = 0.1234567890123456
    expression = to_sympy(f"{value!r} * x0 + x0 * x1 - x1 * x0")
    assert expression.free_symbols == {sympy.Symbol("x0", real=True)}
    assert float(expression.coeff(sympy.Symbol("x0", real=True))) == value
    text = "(x0 + 1.5) * (x0 - 1.5) - x0 * x0"
    assert to_sympy(text, simplify=False).free_symbols
    assert to_sympy(text) == -2.25


def test_sympy_names_a_custom_primitive_without_template():
    cube = make_function(_cube, "cube", 1)
    program = parse("cube(x0) + 1.0", function_set=FunctionSet((*ALL_BUILTINS.primitives, cube)))
    assert str(to_sympy(program)) == "cube(x0) + 1.0"


def _cube(a):
    return a * a * a


def test_latex_is_exact_by_default_and_rounds_on_request():
    text = to_latex("0.1234567890123456 * tanh(x0) + x1 / 7.0", feature_names=["x0", "x1"])
    assert "0.1234567890123456" in text and r"\tanh" in text
    assert "0.123 " in to_latex("0.1234567890123456 * x0", precision=3)
    assert to_latex("x0 / x1", simplify=False, protected=True).startswith(r"\begin{cases}")


def test_missing_sympy_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "sympy", None)
    with pytest.raises(ImportError, match=re.escape('pip install "skgp_ehsi[sympy]"')):
        to_sympy("x0")


# -- C ---------------------------------------------------------------------------------------
def _compile(tmp_path, source):
    compiler = shutil.which("cc") or shutil.which("gcc")
    assert compiler is not None, "a C compiler (cc) is needed for the C export tests"
    src = tmp_path / "model.c"
    src.write_text(source)
    lib = tmp_path / "model.so"
    flags = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror",
             "-ffp-contract=off", "-fPIC", "-shared"]
    done = subprocess.run([compiler, *flags, str(src), "-o", str(lib), "-lm"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    return ctypes.CDLL(str(lib))


def _c_batch(lib, name, X):
    X = np.ascontiguousarray(X, dtype=np.float64)
    y = np.empty(X.shape[0])
    function = getattr(lib, f"{name}_batch")
    function.restype = None
    function.argtypes = [ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p]
    function(X.ctypes.data, X.shape[0], y.ctypes.data)
    return y


def _c_scalar(lib, name, X):
    function = getattr(lib, name)
    function.restype = ctypes.c_double
    function.argtypes = [ctypes.c_double] * X.shape[1]
    return np.array([function(*row) for row in X.tolist()])


def test_c_export_compiles_and_predicts_as_predict(tmp_path, fitted):
    model, X = fitted
    cube = make_function(_cube, "cube", 1, c_code="(({0}) * ({0}) * ({0}))")
    custom_set = FunctionSet((*ALL_BUILTINS.primitives, cube))
    programs = {f"p_{name}": parse(text) for name, text in PRIMITIVE_PROGRAMS.items()}
    programs["p_mixed"] = parse(MIXED)
    programs["p_custom"] = parse("cube(x0) / x1", function_set=custom_set)
    programs["p_constant"] = parse("-2.5")
    # inf * 0 is NaN inside the tree; the engine's exp (and the C one) must propagate it.
    programs["p_nan"] = parse("exp(square(x0) * x1)")
    sources = [to_c(model, "fitted", batch=True),
               to_c(model, "fitted_scalar", arguments="scalar", batch=True),
               # static inline, as in a header, called from a function of the library
               to_c(model, "fitted_static", static=True),
               "double call_static(const double *x) { return fitted_static(x); }"]
    sources += [to_c(p, name, feature_names=["x0", "x1", "x2"], batch=True)
                for name, p in programs.items()]
    lib = _compile(tmp_path, "\n".join(sources))

    X_edge = _edge_data()
    with np.errstate(all="ignore"):
        for name, program in programs.items():
            expected = evaluate(program, feature_rows(X_edge))
            _close(_c_batch(lib, name, X_edge), expected)
    frame = pd.DataFrame(X_edge, columns=X.columns)
    expected = _predict(model, frame)
    _close(_c_batch(lib, "fitted", X_edge), expected)
    _close(_c_scalar(lib, "fitted_scalar", X_edge), expected)
    _close(_c_batch(lib, "fitted", X.to_numpy()), model.predict(X))
    call_static = lib.call_static
    call_static.restype, call_static.argtypes = ctypes.c_double, [ctypes.c_void_p]
    row = np.ascontiguousarray(X_edge[-1])
    _close([call_static(row.ctypes.data)], expected[-1:])


def test_c_constants_round_trip_and_header_states_the_model(fitted):
    model, X = fitted
    source = to_c(model, "controller_model")
    assert "double controller_model(const double *x)" in source
    for j, name in enumerate(X.columns):
        assert re.search(rf"x\[{j}\]\s+{name}", source)
    assert "Linear scaling of the fit" in source and "skgp_ehsi 0.1.0" in source
    for value in model.program_.constants[model.program_.codes == -1]:
        assert repr(float(value)) in source
    literals = re.findall(r"(?<![\w.\[])(\d+\.\d*(?:e[-+]?\d+)?)", source.split("*/", 1)[1])
    assert literals and all(repr(float(text)) == text for text in literals)


def test_c_threshold_is_the_engines():
    for name in ("div", "inv", "log"):
        numbers = re.findall(r"\d+(?:\.\d*)?e-\d+", BUILTIN_PRIMITIVES[name].c_code)
        assert [float(n) for n in numbers] == [PROTECTION_THRESHOLD] * len(numbers)


def test_c_scalar_arguments_are_valid_identifiers():
    source = to_c("double + speed", arguments="scalar", feature_names=["double", "speed", "x"])
    assert "double skgp_model(double in_double, double speed, double in_x)" in source
    assert "(void)in_x;" in source


def test_c_export_errors():
    no_c = make_function(_cube, "cube", 1)
    program = parse("cube(x0)", function_set=FunctionSet((no_c,)))
    with pytest.raises(ValueError, match="c_code"):
        to_c(program)
    with pytest.raises(ValueError, match="C identifier"):
        to_c("x0", "not a name")
    with pytest.raises(ValueError, match="arguments"):
        to_c("x0", arguments="pointer")
    with pytest.raises(ValueError, match="not fitted"):
        to_c(GPRegressor())
    with pytest.raises(TypeError, match="Pipeline"):
        to_c(make_pipeline(StandardScaler(), GPRegressor()))
    with pytest.raises(ValueError, match="feature_names has 1"):
        to_c(parse("x0 + x1"), feature_names=["a"])


def test_hostile_names_compile_and_print(tmp_path):
    # "a/*b" opened a comment inside the C file's comment (an error under -Werror=comment);
    # "1st", cleaned to "_1st", was a LaTeX subscript of nothing.
    rng = np.random.default_rng(0)
    X = pd.DataFrame(rng.normal(size=(50, 2)), columns=["a/*b*/", "1st"])
    model = GPRegressor(population_size=20, generations=2, random_state=0)
    model.fit(X, 2 * X["a/*b*/"] + X["1st"])
    assert "_1st" in model.expression_
    (tmp_path / "model.c").write_text(to_c(model))
    completed = subprocess.run(
        ["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-c", str(tmp_path / "model.c"),
         "-o", str(tmp_path / "model.o")], capture_output=True, text=True, check=False)
    assert completed.returncode == 0, completed.stderr
    assert r"\mathit{\_1st}" in to_latex(model)
