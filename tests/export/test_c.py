"""The C export (export/_c.py): C99 that compiles under -Werror and computes as predict does on
every protected edge, exact constants, the engine's threshold, valid identifiers for any
input names, and clear errors."""

import ctypes
import re
import subprocess

import numpy as np
import pandas as pd
import pytest
from _c_compiler import compile_c
from _export_programs import ALL_BUILTINS, MIXED, PRIMITIVE_PROGRAMS
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgp_ehsi import GPRegressor, make_function, parse
from skgp_ehsi.export import to_c, to_latex
from skgp_ehsi.gp.evaluate import evaluate, feature_rows
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, PROTECTION_THRESHOLD, FunctionSet


def _close(actual, expected, rtol=1e-12):
    actual, expected = np.asarray(actual), np.asarray(expected)
    finite = np.isfinite(expected)
    np.testing.assert_array_equal(np.isfinite(actual), finite)
    # Same infinities and NaNs where the engine is not finite.
    np.testing.assert_array_equal(actual[~finite], expected[~finite])
    scale = max(1.0, float(np.abs(expected[finite]).max(initial=0.0)))
    np.testing.assert_allclose(actual[finite], expected[finite], rtol=rtol, atol=rtol * scale)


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


def test_c_export_compiles_and_predicts_as_predict(tmp_path, fitted, edge_data, predict_quietly,
                                                   cube_kernel):
    model, X = fitted
    cube = make_function(cube_kernel, "cube", 1, c_code="(({0}) * ({0}) * ({0}))")
    custom_set = FunctionSet((*ALL_BUILTINS.primitives, cube))
    programs = {f"p_{name}": parse(text) for name, text in PRIMITIVE_PROGRAMS.items()}
    programs["p_mixed"] = parse(MIXED)
    programs["p_custom"] = parse("cube(x0) / x1", function_set=custom_set)
    programs["p_constant"] = parse("-2.5")
    # inf * 0 is NaN inside the tree; the engine's exp (and the C one) must propagate it.
    programs["p_nan"] = parse("exp(square(x0) * x1)")
    # And the dead zone's middle branch: NaN, not 0 (a sensor fault must not read as rest).
    programs["p_nan_deadzone"] = parse("deadzone(square(x0) * x1) + sat(square(x0) * x1)")
    sources = [to_c(model, "fitted", batch=True),
               to_c(model, "fitted_scalar", arguments="scalar", batch=True),
               # static inline, as in a header, called from a function of the library
               to_c(model, "fitted_static", static=True),
               "double call_static(const double *x) { return fitted_static(x); }"]
    sources += [to_c(p, name, feature_names=["x0", "x1", "x2"], batch=True)
                for name, p in programs.items()]
    lib = compile_c(tmp_path, "\n".join(sources))

    X_edge = edge_data
    with np.errstate(all="ignore"):
        for name, program in programs.items():
            expected = evaluate(program, feature_rows(X_edge))
            _close(_c_batch(lib, name, X_edge), expected)
    frame = pd.DataFrame(X_edge, columns=X.columns)
    expected = predict_quietly(model, frame)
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


def test_c_export_errors(cube_kernel):
    no_c = make_function(cube_kernel, "cube", 1)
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
    # "lambda", cleaned to "lambda_", printed as a Greek lambda with an empty subscript.
    keyword = pd.DataFrame({"lambda": rng.normal(size=50)})
    named = GPRegressor(population_size=20, generations=2, random_state=0)
    latex = to_latex(named.fit(keyword, 2 * keyword["lambda"]))
    assert r"\mathit{lambda\_}" in latex and r"\lambda" not in latex
