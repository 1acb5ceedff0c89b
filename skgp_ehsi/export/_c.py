"""A self-contained C99 function of a model, for embedded controllers.

The generated code evaluates the tree node by node into ``const double`` temporaries, in the
interpreter's order and with each primitive's ``c_code`` template, so every protected rule and
threshold is the engine's own. Additions, products, quotients and square roots are then
bit-identical to ``predict`` (IEEE 754 rounds them exactly); ``exp``, ``log``, ``sin``, ``cos``
and ``tanh`` come from the target's ``libm`` and may differ from NumPy's in the last bit.
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Sequence
from typing import Any

from .._common.results import unique_name
from .._version import __version__
from ..gp.primitives import Primitive
from ..gp.program import CONSTANT
from ._common import resolve_model

__all__ = ["to_c"]

_C_KEYWORDS = frozenset((
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
    "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
    "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch", "typedef",
    "union", "unsigned", "void", "volatile", "while", "_Bool", "_Complex", "_Imaginary",
))
_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def _c_template(primitive: Primitive) -> str:
    if primitive.c_code is None:
        raise ValueError(
            f"Function {primitive.name!r} has no C code: pass c_code= to make_function, e.g. "
            f"make_function(..., c_code=\"my_{primitive.name}({{0}})\") with my_"
            f"{primitive.name} defined in your C sources."
        )
    return primitive.c_code


def _c_literal(value: float) -> str:
    # repr is the shortest text that reads back as the same double; C compilers round decimal
    # literals correctly, so the constant survives exactly.
    text = repr(float(value))
    return f"({text})" if text.startswith("-") else text


def _c_names(names: Sequence[str], function_name: str) -> list[str]:
    """Argument names that are valid, distinct C identifiers and clash with nothing generated."""
    result: list[str] = []
    for name in names:
        candidate = name if _C_IDENTIFIER.match(name) else re.sub(r"\W", "_", name.encode(
            "ascii", "backslashreplace").decode())
        if (
            not _C_IDENTIFIER.match(candidate)
            or candidate in _C_KEYWORDS
            or candidate.startswith("skgp_")
            or candidate in {function_name, "x", "X", "y", "i", "n_samples"}
        ):
            candidate = f"in_{candidate}"
        result.append(unique_name(candidate, result))
    return result


def _body(program, inputs: Sequence[str]) -> tuple[list[str], str]:
    """Statements and the returned expression, from the interpreter's reverse pass."""
    primitives = program.function_set.primitives
    templates = [_c_template(p) for p in primitives]
    statements: list[str] = []
    stack: list[str] = []
    for i in range(program.size - 1, -1, -1):
        code = int(program.codes[i])
        if code == CONSTANT:
            stack.append(_c_literal(program.constants[i]))
        elif code < 0:
            stack.append(inputs[-code - 2])
        else:
            args = [stack.pop() for _ in range(primitives[code].arity)]
            name = f"skgp_t{i}"
            statements.append(f"const double {name} = {templates[code].format(*args)};")
            stack.append(name)
    return statements, stack[0]


def _comment(lines: Sequence[str]) -> list[str]:
    out = ["/*"]
    for line in lines:
        wrapped = textwrap.wrap(line, 92, subsequent_indent="     ", break_on_hyphens=False,
                                break_long_words=False)
        # A name may hold "*/" (it would end the comment) or "/*" (-Wcomment): split both.
        out += [f" * {part}".rstrip().replace("*/", "* /").replace("/*", "/ *")
                for part in wrapped or [""]]
    return [*out, " */"]


def preamble(function_name: str, headers: Sequence[str] = ("math.h",)) -> list[str]:
    """The includes and the check that ``double`` is 64 bits, before the generated code."""
    return [*(f"#include <{h}>" for h in headers), "",
            "/* Fails to compile where double is not IEEE 754 binary64. */",
            f"typedef char {function_name}_needs_64_bit_double[sizeof(double) == 8 ? 1 : -1];",
            ""]


def _scaling_lines(model: Any) -> list[str]:
    if not getattr(model, "linear_scaling", False):
        return []
    # The estimator keeps the scaling apart from the evolved program f; older fits may not.
    scaling = getattr(model, "_linear_scaling", None)
    if scaling is None:
        return ["Linear scaling of the fit: included in y above."]
    _, intercept, slope = scaling
    return [f"Linear scaling of the fit, included in y above: y = a + b * f(x) with "
            f"a = {intercept!r}, b = {slope!r}."]


def to_c(
    model: Any,
    function_name: str = "skgp_model",
    *,
    feature_names: Sequence[str] | None = None,
    arguments: str = "array",
    batch: bool = False,
    static: bool = False,
) -> str:
    """A self-contained C99 function computing the model, with the engine's protected operators.

    The code needs only ``<math.h>`` (link with ``-lm``) and computes in ``double``; it refuses
    to compile where ``double`` is not 64 bits (as on AVR). Do not build it with
    ``-ffast-math``, which assumes away the NaN and infinity handling the protections rely on.

    Parameters
    ----------
    model : GPRegressor, GPSystemIdentifier, Program or str
        A fitted estimator (its ``program_``, linear scaling included; for an identifier the
        first output's one-step model of the regressors ``feature_names_[0]``), a program, or infix
        text.
    function_name : str, default="skgp_model"
        Name of the C function; a C identifier.
    feature_names : sequence of str, optional
        Names of the inputs, in order; default the estimator's feature names (or
        ``x0, x1, ...``). They appear in the header comment and, with
        ``arguments="scalar"``, as the argument names (made valid C identifiers).
    arguments : {"array", "scalar"}, default="array"
        ``double f(const double *x)`` reading ``x[0] .. x[n_features - 1]``, or
        ``double f(double x0, double x1, ...)`` with one argument per input.
    batch : bool, default=False
        Also emit ``void <function_name>_batch(const double *X, size_t n_samples, double *y)``
        evaluating the rows of a row-major ``n_samples x n_features`` matrix.
    static : bool, default=False
        Declare the functions ``static inline`` so that the code can live in a header.

    Returns
    -------
    source : str
        C99 source: a comment stating the expression, the input order, the protected
        rules and the library version, then the function(s).

    Examples
    --------
    >>> print(to_c("0.5 * x0 / x1", "gain"))  # doctest: +ELLIPSIS
    /*
     * gain: generated by skgp_ehsi ... with skgp_ehsi.export.to_c.
    ...
    double gain(const double *x)
    {
        const double skgp_t1 = (0.5 * x[0]);
        const double skgp_t0 = (fabs(x[1]) >= 1e-06 ? (skgp_t1) / (x[1]) : 1.0);
        return skgp_t0;
    }
    <BLANKLINE>
    """

    if not isinstance(function_name, str) or not _C_IDENTIFIER.match(function_name) or (
        function_name in _C_KEYWORDS
    ):
        raise ValueError(f"function_name must be a C identifier, got {function_name!r}.")
    if arguments not in ("array", "scalar"):
        raise ValueError(f'arguments must be "array" or "scalar", got {arguments!r}.')
    resolved = resolve_model(model, feature_names)
    program, names = resolved.program, resolved.names
    n_features = len(names)
    c_names = _c_names(names, function_name)
    inputs = c_names if arguments == "scalar" else [f"x[{j}]" for j in range(n_features)]
    statements, result = _body(program, inputs)
    used = program.features_used()
    primitives = sorted({program.function_set[int(c)] for c in program.codes if c >= 0},
                        key=lambda p: p.name)
    rules = [f"{p.name}: {p.protection}" for p in primitives if p.protection != "none"]
    feature_lines = [
        f"{inputs[j] if arguments == 'array' else c_names[j]:<12} {resolved.raw_names[j]}"
        + ("" if j in used else "  (unused)")
        for j in range(n_features)
    ]
    header = _comment([
        f"{function_name}: generated by skgp_ehsi {__version__} with skgp_ehsi.export.to_c.",
        "",
        "y = " + program.to_infix(names),
        "",
        *_scaling_lines(model),
        "Inputs, in order:",
        *feature_lines,
        "Protected operators, as in skgp_ehsi.gp.primitives:",
        *(rules or ["(none used)"]),
        "Double precision throughout; do not compile with -ffast-math.",
    ])
    storage = "static inline " if static else ""
    if arguments == "array":
        signature = f"{storage}double {function_name}(const double *x)"
    else:
        params = ", ".join(f"double {name}" for name in c_names) or "void"
        signature = f"{storage}double {function_name}({params})"
    unused = (
        [f"(void){c_names[j]};" for j in range(n_features) if j not in used]
        if arguments == "scalar"
        else (["(void)x;"] if not used else [])
    )
    lines = [
        *header,
        *preamble(function_name, ("math.h", "stddef.h") if batch else ("math.h",)),
        signature,
        "{",
        *(f"    {s}" for s in (*unused, *statements)),
        f"    return {result};",
        "}",
    ]
    if batch:
        if arguments == "array":
            call = f"{function_name}(X + i * {n_features})"
        else:
            call = f"{function_name}(" + ", ".join(
                f"X[i * {n_features} + {j}]" for j in range(n_features)
            ) + ")"
        lines += [
            "",
            f"/* Row i of the row-major matrix X (n_samples x {n_features}) gives y[i]. */",
            f"{storage}void {function_name}_batch(const double *X, size_t n_samples, double *y)",
            "{",
            "    size_t i;",
            "    for (i = 0; i < n_samples; ++i) {",
            f"        y[i] = {call};",
            "    }",
            "}",
        ]
    return "\n".join(lines) + "\n"
