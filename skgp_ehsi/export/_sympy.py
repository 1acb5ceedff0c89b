"""sympy and LaTeX views of a model.

By default the protected operators are written as the plain functions they protect (``a / b``
rather than ``Piecewise((a / b, |b| >= 1e-6), (1, True))``), which is what a reader wants and
what simplification can work with; the expression then equals the model wherever no protection
is active. ``protected=True`` keeps every rule, so the expression equals the model everywhere.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .._extras import install_hint
from ..gp.primitives import BUILTIN_PRIMITIVES, Primitive
from ..gp.program import CONSTANT
from ._common import resolve_model

__all__ = ["to_latex", "to_sympy"]

_INSTALL = install_hint("sympy")


def _import_sympy():
    try:
        import sympy
    except ImportError as exc:
        raise ImportError(
            f"Exporting to sympy or LaTeX needs the optional dependency sympy: {_INSTALL}"
        ) from exc
    return sympy


def _plain_builtins(sp) -> dict[str, Any]:
    # The mathematical function each built-in protects; sqrt and log keep |a| because the
    # engine's versions are defined on |a| everywhere, not only near an edge.
    def saturate(a):
        return sp.Min(sp.Max(a, -1), 1)

    return {
        "add": lambda a, b: a + b,
        "sub": lambda a, b: a - b,
        "mul": lambda a, b: a * b,
        "div": lambda a, b: a / b,
        "inv": lambda a: 1 / a,
        "neg": lambda a: -a,
        "square": lambda a: a**2,
        "sqrt": lambda a: sp.sqrt(sp.Abs(a)),
        "log": lambda a: sp.log(sp.Abs(a)),
        "exp": sp.exp,
        "sin": sp.sin,
        "cos": sp.cos,
        "tanh": sp.tanh,
        "abs": sp.Abs,
        "sat": saturate,
        "deadzone": lambda a: a - saturate(a),
    }


def _from_template(sp, primitive: Primitive):
    """A builder from the primitive's sympy template (parsed once with placeholder symbols)."""
    if primitive.sympy is None:
        # Unknown to sympy: an undefined function of that name keeps the structure readable.
        return sp.Function(primitive.name)
    placeholders = [sp.Dummy(f"a{i}") for i in range(primitive.arity)]
    template = sp.sympify(
        primitive.sympy.format(*(f"_skgp_arg{i}" for i in range(primitive.arity))),
        locals={f"_skgp_arg{i}": p for i, p in enumerate(placeholders)},
    )

    def build(*args):
        return template.xreplace(dict(zip(placeholders, args, strict=True)))

    return build


def _builders(sp, function_set, protected: bool) -> list:
    plain = _plain_builtins(sp)
    builders = []
    for primitive in function_set.primitives:
        # A user's primitive may reuse a built-in name; only the built-in itself is mapped.
        builtin = BUILTIN_PRIMITIVES.get(primitive.name) == primitive
        if builtin and not protected:
            builders.append(plain[primitive.name])
        else:
            builders.append(_from_template(sp, primitive))
    return builders


def to_sympy(
    model: Any,
    simplify: bool = True,
    *,
    feature_names: Sequence[str] | None = None,
    protected: bool = False,
):
    """The model as a sympy expression.

    Parameters
    ----------
    model : GPRegressor, GPSystemIdentifier, Program or str
        A fitted estimator (its ``program_``, linear scaling included; for an identifier the
        first output's one-step model of the regressors ``feature_names_[0]``), a program, or infix
        text such as ``"x0 * tanh(x1)"`` (written with ``feature_names`` when given).
    simplify : bool, default=True
        Run :func:`sympy.simplify` (slow for trees of hundreds of nodes; then pass False).
    feature_names : sequence of str, optional
        Symbol names of the inputs; default the names used in ``expression_``.
    protected : bool, default=False
        Keep the protected rules (as ``Piecewise`` and ``Min``), so that the expression equals
        the model for every input. By default ``div`` is ``a/b``, ``log`` is ``log(|a|)``,
        ``exp`` is unclipped, and so on; the expression then equals the model wherever no
        protection is active.

    Returns
    -------
    expression : sympy.Expr
        Its symbols are real (``sympy.Symbol(name, real=True)``); constants keep their full
        double precision.

    Raises
    ------
    ImportError
        Without sympy: ``pip install "skgp_ehsi[sympy]"``.

    Examples
    --------
    >>> to_sympy("x0 * x1 + x1 * x0 + tanh(x1)")
    2*x0*x1 + tanh(x1)
    >>> to_sympy("x0 / x1", simplify=False, protected=True)
    Piecewise((x0/x1, Abs(x1) >= 1.0e-6), (1, True))
    """
    sp = _import_sympy()
    resolved = resolve_model(model, feature_names)
    program = resolved.program
    symbols = [sp.Symbol(name, real=True) for name in resolved.names]
    builders = _builders(sp, program.function_set, protected)
    arities = program.function_set.arities
    stack: list = []
    # The interpreter's reverse pass over the prefix codes, building sympy nodes.
    for i in range(program.size - 1, -1, -1):
        code = int(program.codes[i])
        if code == CONSTANT:
            stack.append(sp.Float(float(program.constants[i]), precision=53))
        elif code < 0:
            stack.append(symbols[-code - 2])
        else:
            args = [stack.pop() for _ in range(int(arities[code]))]
            stack.append(builders[code](*args))
    expression = stack[0]
    return sp.simplify(expression) if simplify else expression


def to_latex(
    model: Any,
    simplify: bool = True,
    *,
    feature_names: Sequence[str] | None = None,
    protected: bool = False,
    precision: int | None = None,
) -> str:
    """The model as a LaTeX formula (without surrounding ``$``).

    Parameters
    ----------
    model, simplify, feature_names, protected
        As in :func:`to_sympy`.
    precision : int, optional
        Significant digits of the constants. The default prints each constant with the
        shortest digits that give back the same double, so the formula loses nothing.

    Returns
    -------
    latex : str

    Examples
    --------
    >>> print(to_latex("0.1 * x1 + 0.25 * tanh(x0)"))
    0.1 x_{1} + 0.25 \\tanh{\\left(x_{0} \\right)}
    >>> print(to_latex("1.23456789e-5 * x0", precision=3))
    1.23 \\cdot 10^{-5} x_{0}
    """
    sp = _import_sympy()
    expression = to_sympy(model, simplify, feature_names=feature_names, protected=protected)
    # A cleaned name may start or end with "_" ("1st" becomes "_1st", "lambda" "lambda_"),
    # which LaTeX reads as a subscript of nothing (and sympy "lambda_" as a Greek letter):
    # such names are written as the text they are.
    literal = {symbol: r"\mathit{" + symbol.name.replace("_", r"\_") + "}"
               for symbol in expression.free_symbols
               if symbol.name.startswith("_") or symbol.name.endswith("_")}
    return _float_printer(sp, precision, literal).doprint(expression)


def _float_printer(sp, precision: int | None, symbol_names: dict | None = None):
    from sympy.printing.latex import LatexPrinter

    class _Printer(LatexPrinter):
        def _print_Float(self, expr):
            value = float(expr)
            text = repr(value) if precision is None else f"{value:.{precision}g}"
            mantissa, _, exponent = text.partition("e")
            if not exponent:
                return mantissa
            return rf"{mantissa} \cdot 10^{{{int(exponent)}}}"

    return _Printer({"symbol_names": symbol_names or {}})
