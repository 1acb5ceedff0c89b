"""The function library: each primitive's kernel, protected rule, derivative and export names.

Every kernel is closed over the reals: it returns a finite value for any finite input, except
where the result itself overflows (a product, a square, or a huge numerator over a divisor just
above the protection threshold), which the fitness catches. Protected rules follow
gplearn's conventions where they exist so that results are comparable:

============  =====================================  ========================================
name          value                                  protection
============  =====================================  ========================================
add, sub,     a + b, a - b, a * b                    none
mul
div           a / b                                  1 where ``|b| < 1e-6``
inv           1 / a                                  1 where ``|a| < 1e-6``
neg           -a                                     none
square        a * a                                  none
sqrt          ``sqrt(|a|)``                          absolute value of the argument
log           ``log(|a|)``                           0 where ``|a| < 1e-6``
exp           exp(min(a, 50))                        argument clipped at 50
sin, cos      sin(a), cos(a)                         none
tanh          tanh(a)                                none
abs           ``|a|``                                none
sat           ``min(max(a, -1), 1)``: saturation     none
deadzone      ``a - sat(a)``: 0 on [-1, 1]           none
============  =====================================  ========================================

``sat`` and ``deadzone`` have unit knees; constants scale them, so that ``c * sat(k * x)`` is
a saturation at ``±c`` reached at ``|x| = 1/k``, and ``deadzone(k * x) / k`` a dead zone of
half-width ``1/k``. A smooth sign (friction) is ``tanh(k * x)`` with a fitted ``k``.
"""

from __future__ import annotations

import keyword
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "BUILTIN_PRIMITIVES",
    "DEFAULT_FUNCTION_SET",
    "FunctionSet",
    "Primitive",
    "make_function",
    "on_arrays",
]

PROTECTION_THRESHOLD = 1e-6
EXP_CLIP = 50.0


@dataclass(frozen=True, eq=False)
class Primitive:
    """One function of the library.

    Parameters
    ----------
    name : str
        Identifier used in expressions, e.g. ``"tanh"``.
    arity : int
        Number of arguments.
    function : callable
        Vectorised kernel taking ``arity`` arrays (or scalars) and returning an array.
    symbol : str or None
        Infix operator (``"+"``, ``"-"``, ``"*"``, ``"/"``) for binary primitives printed infix.
    derivative : callable or None
        ``derivative(*args, out)`` returning one partial derivative per argument; used by the
        constant optimiser. None means finite differences are used instead.
    sympy : str or None
        Expression template for export, arguments as ``{0}``, ``{1}``, in sympy syntax.
    c_code : str or None
        Expression template in C99 (``math.h``), arguments as ``{0}``, ``{1}``.
    protection : str
        Human-readable protected rule, for documentation and export comments.
    """

    name: str
    arity: int
    function: Callable[..., np.ndarray]
    symbol: str | None = None
    derivative: Callable[..., tuple] | None = None
    sympy: str | None = None
    c_code: str | None = None
    protection: str = "none"

    def __call__(self, *args):
        return self.function(*args)

    def __repr__(self) -> str:
        return f"Primitive({self.name!r}, arity={self.arity})"

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, Primitive)
            and self.name == other.name
            and self.arity == other.arity
            and self.function is other.function
        )

    def __hash__(self) -> int:
        return hash((self.name, self.arity))


# Kernels are module-level functions, not lambdas, so that programs pickle for joblib workers.
def _protected_div(a, b):
    safe = np.abs(b) >= PROTECTION_THRESHOLD
    return np.where(safe, np.divide(a, np.where(safe, b, 1.0)), 1.0)


def _protected_inv(a):
    return _protected_div(1.0, a)


def _protected_sqrt(a):
    return np.sqrt(np.abs(a))


def _protected_log(a):
    magnitude = np.abs(a)
    safe = magnitude >= PROTECTION_THRESHOLD
    return np.where(safe, np.log(np.where(safe, magnitude, 1.0)), 0.0)


def _clipped_exp(a):
    return np.exp(np.minimum(a, EXP_CLIP))


def _square(a):
    return np.multiply(a, a)


def _saturate(a):
    return np.clip(a, -1.0, 1.0)  # NaN stays NaN


def _dead_zone(a):
    return np.subtract(a, _saturate(a))


def _d_add(a, b, out):
    return 1.0, 1.0


def _d_sub(a, b, out):
    return 1.0, -1.0


def _d_mul(a, b, out):
    return b, a


def _d_div(a, b, out):
    safe = np.abs(b) >= PROTECTION_THRESHOLD
    b_safe = np.where(safe, b, 1.0)
    return np.where(safe, 1.0 / b_safe, 0.0), np.where(safe, -out / b_safe, 0.0)


def _d_inv(a, out):
    safe = np.abs(a) >= PROTECTION_THRESHOLD
    return (np.where(safe, -out * out, 0.0),)


def _d_neg(a, out):
    return (-1.0,)


def _d_square(a, out):
    return (2.0 * a,)


def _d_sqrt(a, out):
    safe = out > 0
    return (np.where(safe, np.sign(a) * 0.5 / np.where(safe, out, 1.0), 0.0),)


def _d_log(a, out):
    safe = np.abs(a) >= PROTECTION_THRESHOLD
    return (np.where(safe, 1.0 / np.where(safe, a, 1.0), 0.0),)


def _d_exp(a, out):
    return (np.where(a < EXP_CLIP, out, 0.0),)


def _d_sin(a, out):
    return (np.cos(a),)


def _d_cos(a, out):
    return (-np.sin(a),)


def _d_tanh(a, out):
    return (1.0 - out * out,)


def _d_abs(a, out):
    return (np.sign(a),)


def _d_saturate(a, out):
    return (np.where(np.abs(a) < 1.0, 1.0, 0.0),)


def _d_dead_zone(a, out):
    return (np.where(np.abs(a) > 1.0, 1.0, 0.0),)


_THRESHOLD = f"{PROTECTION_THRESHOLD:g}"

BUILTIN_PRIMITIVES: dict[str, Primitive] = {
    p.name: p
    for p in (
        Primitive("add", 2, np.add, "+", _d_add, "({0} + {1})", "({0} + {1})"),
        Primitive("sub", 2, np.subtract, "-", _d_sub, "({0} - {1})", "({0} - {1})"),
        Primitive("mul", 2, np.multiply, "*", _d_mul, "({0}*{1})", "({0} * {1})"),
        Primitive(
            "div", 2, _protected_div, "/", _d_div,
            f"Piecewise(({{0}}/{{1}}, Abs({{1}}) >= {_THRESHOLD}), (1, True))",
            f"(fabs({{1}}) >= {_THRESHOLD} ? ({{0}}) / ({{1}}) : 1.0)",
            f"1 where |b| < {_THRESHOLD}",
        ),
        Primitive(
            "inv", 1, _protected_inv, None, _d_inv,
            f"Piecewise((1/{{0}}, Abs({{0}}) >= {_THRESHOLD}), (1, True))",
            f"(fabs({{0}}) >= {_THRESHOLD} ? 1.0 / ({{0}}) : 1.0)",
            f"1 where |a| < {_THRESHOLD}",
        ),
        Primitive("neg", 1, np.negative, None, _d_neg, "(-{0})", "(-({0}))"),
        Primitive("square", 1, _square, None, _d_square, "({0})**2", "(({0}) * ({0}))"),
        Primitive(
            "sqrt", 1, _protected_sqrt, None, _d_sqrt, "sqrt(Abs({0}))", "sqrt(fabs({0}))",
            "sqrt of |a|",
        ),
        Primitive(
            "log", 1, _protected_log, None, _d_log,
            f"Piecewise((log(Abs({{0}})), Abs({{0}}) >= {_THRESHOLD}), (0, True))",
            f"(fabs({{0}}) >= {_THRESHOLD} ? log(fabs({{0}})) : 0.0)",
            f"log of |a|; 0 where |a| < {_THRESHOLD}",
        ),
        Primitive(
            "exp", 1, _clipped_exp, None, _d_exp, f"exp(Min({{0}}, {EXP_CLIP:g}))",
            # Not fmin: C's fmin(NaN, 50) is 50, where the engine's np.minimum gives NaN.
            f"exp(({{0}}) > {EXP_CLIP!r} ? {EXP_CLIP!r} : ({{0}}))",
            f"argument clipped at {EXP_CLIP:g}",
        ),
        Primitive("sin", 1, np.sin, None, _d_sin, "sin({0})", "sin({0})"),
        Primitive("cos", 1, np.cos, None, _d_cos, "cos({0})", "cos({0})"),
        Primitive("tanh", 1, np.tanh, None, _d_tanh, "tanh({0})", "tanh({0})"),
        Primitive("abs", 1, np.abs, None, _d_abs, "Abs({0})", "fabs({0})"),
        # The C templates are ternaries, not fmin/fmax, which drop a NaN that numpy keeps.
        Primitive("sat", 1, _saturate, None, _d_saturate, "Min(Max({0}, -1), 1)",
                  "(({0}) < -1.0 ? -1.0 : (({0}) > 1.0 ? 1.0 : ({0})))"),
        Primitive("deadzone", 1, _dead_zone, None, _d_dead_zone,
                  "({0} - Min(Max({0}, -1), 1))",
                  # a - a, not 0.0: NaN stays NaN, as in the engine's a - clip(a, -1, 1).
                  "(({0}) < -1.0 ? ({0}) + 1.0 : (({0}) > 1.0 ? ({0}) - 1.0 : ({0}) - ({0})))"),
    )
}

DEFAULT_FUNCTION_SET = ("add", "sub", "mul", "div", "tanh")
_BUILTIN_FUNCTIONS = frozenset(primitive.function for primitive in BUILTIN_PRIMITIVES.values())


def on_arrays(function: Callable[..., np.ndarray]) -> Callable[..., object]:
    """``function`` called as :func:`make_function` promises a custom primitive: with float
    arrays of one shape. The engine calls primitives on floats where a subtree holds only
    constants, and on a float beside an array; a custom function then gets them as arrays
    (a float back for floats). Built-in functions and ufuncs, which take both, are returned
    as they are (a ufunc keeps the evaluator's in-place kernel path).
    """
    if isinstance(function, np.ufunc) or function in _BUILTIN_FUNCTIONS:
        return function

    def called_on_arrays(*args):
        if all(np.ndim(a) == 0 for a in args):
            out = function(*(np.full(1, a, dtype=np.float64) for a in args))
            return float(np.asarray(out, dtype=np.float64).reshape(-1)[0])
        shape = np.broadcast_shapes(*(np.shape(a) for a in args))
        return function(*(a if np.shape(a) == shape
                          else np.full(shape, a, dtype=np.float64) for a in args))

    return called_on_arrays


def make_function(
    function: Callable[..., np.ndarray],
    name: str,
    arity: int,
    *,
    derivative: Callable[..., tuple] | None = None,
    sympy: str | None = None,
    c_code: str | None = None,
    protection: str = "user-defined",
) -> Primitive:
    """Make a custom primitive, validated once here rather than during evolution.

    The function must be vectorised: given ``arity`` float arrays of one shape it returns a
    float array of that shape. It must also be closed: finite output for zeros, negative and
    large inputs, because evolution feeds it anything. Use a protected rule (as ``div`` does)
    where the mathematical function is undefined.

    Parameters
    ----------
    function : callable
        Module-level function (so that it pickles), taking ``arity`` arrays.
    name : str
        Identifier used in expressions; must not be a Python keyword.
    arity : int
        Number of arguments, at least 1.
    derivative : callable, optional
        ``derivative(*args, out)`` returning a tuple of partial derivatives; without it the
        constant optimiser falls back to finite differences for programs using this primitive.
    sympy, c_code : str, optional
        Export templates with ``{0}``, ``{1}`` placeholders.
    protection : str
        Description of the protected rule, for documentation.

    Returns
    -------
    Primitive

    Examples
    --------
    >>> import numpy as np
    >>> def cube(a):
    ...     return a * a * a
    >>> make_function(cube, "cube", 1)
    Primitive('cube', arity=1)
    """
    if not callable(function):
        raise TypeError(f"function must be callable, got {type(function).__name__}.")
    if not isinstance(name, str) or not name.isidentifier() or keyword.iskeyword(name):
        raise ValueError(f"name must be a valid identifier, got {name!r}.")
    if re.fullmatch(r"x\d+", name):
        raise ValueError(f"name {name!r} is how expressions name a feature; choose another.")
    if isinstance(arity, bool) or not isinstance(arity, int | np.integer) or arity < 1:
        raise ValueError(f"arity must be an integer >= 1, got {arity!r}.")
    arity = int(arity)
    probes = {
        "random values": [np.linspace(-3.0, 4.0, 10) + k for k in range(arity)],
        "zeros": [np.zeros(10)] * arity,
        "negative values": [-np.linspace(1.0, 10.0, 10)] * arity,
        "large values": [np.full(10, 1e6)] * arity,
    }
    for label, args in probes.items():
        try:
            with np.errstate(all="ignore"):
                out = function(*args)
        except Exception as exc:  # the user's code: report whatever it raised
            raise ValueError(
                f"function {name!r} failed on {label} with {arity} argument(s): {exc!r}."
            ) from exc
        out = np.asarray(out)
        if out.shape != (10,):
            raise ValueError(
                f"function {name!r} must return an array of the input shape (10,) for "
                f"{arity} input array(s) of shape (10,); got shape {out.shape}."
            )
        if not np.issubdtype(out.dtype, np.number) or np.iscomplexobj(out):
            raise ValueError(
                f"function {name!r} must return real numbers, got dtype {out.dtype}."
            )
        if not np.all(np.isfinite(out)):
            raise ValueError(
                f"function {name!r} returns non-finite values for {label}; protect it "
                "(for instance return 1 where a denominator is near zero, as 'div' does)."
            )
    return Primitive(
        name, arity, function, None, derivative, sympy, c_code, protection
    )


@dataclass(frozen=True)
class FunctionSet:
    """The primitives available to one evolution, with their codes (positions).

    Examples
    --------
    >>> fs = FunctionSet.from_names(["add", "mul", "tanh"])
    >>> fs.names
    ('add', 'mul', 'tanh')
    >>> fs.code("tanh")
    2
    """

    primitives: tuple[Primitive, ...]
    arities: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not self.primitives:
            raise ValueError("function_set must contain at least one function.")
        names = [p.name for p in self.primitives]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ValueError(f"function_set names each function once; repeated: {duplicates}.")
        object.__setattr__(
            self, "arities", np.array([p.arity for p in self.primitives], dtype=np.int64)
        )

    @classmethod
    def from_names(cls, functions: Sequence[str | Primitive]) -> FunctionSet:
        """Build from built-in names and/or :class:`Primitive` objects."""
        if isinstance(functions, str | Primitive):
            functions = [functions]
        primitives = []
        for item in functions:
            if isinstance(item, Primitive):
                primitives.append(item)
            elif isinstance(item, str) and item in BUILTIN_PRIMITIVES:
                primitives.append(BUILTIN_PRIMITIVES[item])
            else:
                raise ValueError(
                    f"Unknown function {item!r} in function_set; built-in functions are "
                    f"{sorted(BUILTIN_PRIMITIVES)}, or pass a Primitive from make_function."
                )
        return cls(tuple(primitives))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.primitives)

    def code(self, name: str) -> int:
        """Position of the primitive called ``name``."""
        for i, p in enumerate(self.primitives):
            if p.name == name:
                return i
        raise KeyError(name)

    def __len__(self) -> int:
        return len(self.primitives)

    def __getitem__(self, code: int) -> Primitive:
        return self.primitives[code]

    def codes_of_arity(self, arity: int) -> np.ndarray:
        return np.flatnonzero(self.arities == arity)
