"""Interval arithmetic over the box of the training inputs: does a program have a pole there?

A protected division returns 1 where its denominator is within 1e-6 of zero, so a program like
``sin(x0) / cos(x0)`` evaluates to finite numbers on every training sample and may fit them
well, yet between the samples it runs off to +-inf wherever ``cos(x0)`` crosses zero; a test
point near ``pi/2`` then gets a prediction of millions. Keijzer (2003), "Improving symbolic
regression with interval arithmetic and linear scaling" (EuroGP), proposed checking every
program by interval arithmetic on the range of each input seen in training and rejecting those
whose output bounds are not finite. :func:`output_bounds` is that check.

The bounds are conservative (each input varies independently, and repeated subtrees are
treated as unrelated except for ``a * a``, ``a - a`` and ``a / a``), so a bounded program may
be flagged; a program that is not flagged stays within its bounds on the whole box (up to
rounding in the last digit). Anything computed from an unbounded subtree is unbounded, and
the protected values (1 for ``div``, 0 for ``log``) are part of the bounds wherever an argument
reaches into the protected band. Primitives without an interval rule (custom functions) make
the bounds unknown, and :func:`output_bounds` returns None.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import lru_cache

import numpy as np

from .primitives import BUILTIN_PRIMITIVES, EXP_CLIP, PROTECTION_THRESHOLD
from .program import CONSTANT, Program

__all__ = ["INTERVAL_RULES", "is_bounded", "output_bounds"]

Interval = tuple[float, float]
_UNBOUNDED = (-math.inf, math.inf)


def _checked(low: float, high: float) -> Interval:
    if math.isnan(low) or math.isnan(high):
        return _UNBOUNDED
    return low, high


def _mul(a: Interval, b: Interval) -> Interval:
    if a == _UNBOUNDED or b == _UNBOUNDED:
        return _UNBOUNDED
    products = [a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]]
    return _checked(min(products), max(products))


def _square(a: Interval) -> Interval:
    low, high = a
    if low <= 0.0 <= high:
        return 0.0, max(low * low, high * high)
    return _checked(min(low * low, high * high), max(low * low, high * high))


def _magnitude(a: Interval) -> Interval:
    low, high = a
    if low <= 0.0 <= high:
        return 0.0, max(-low, high)
    return min(abs(low), abs(high)), max(abs(low), abs(high))


def _join(a: Interval, value: float) -> Interval:
    return min(a[0], value), max(a[1], value)


def _in_band(low: float, high: float) -> bool:
    """Does ``[low, high]`` reach into the protected band ``|x| < PROTECTION_THRESHOLD``?"""
    return low < PROTECTION_THRESHOLD and high > -PROTECTION_THRESHOLD


def _div(a: Interval, b: Interval) -> Interval:
    low, high = b
    if high < PROTECTION_THRESHOLD and low > -PROTECTION_THRESHOLD:
        return 1.0, 1.0  # always inside the protected band
    if low <= 0.0 <= high:
        return _UNBOUNDED  # the denominator crosses zero: a pole inside the box
    quotient = _mul(a, (1.0 / high, 1.0 / low))
    # Where the denominator dips into the protected band the value is 1.
    return _join(quotient, 1.0) if _in_band(low, high) else quotient


def _log(a: Interval) -> Interval:
    low, high = _magnitude(a)
    if low <= 0.0:
        return _UNBOUNDED  # log of a range through zero: a pole inside the box
    if high < PROTECTION_THRESHOLD:
        return 0.0, 0.0  # always inside the protected band
    logs = (math.log(max(low, PROTECTION_THRESHOLD)), math.log(high))
    return _join(logs, 0.0) if low < PROTECTION_THRESHOLD else logs


def _saturate(value: float) -> float:
    return min(max(value, -1.0), 1.0)


def _monotone(function: Callable[[float], float]) -> Callable[[Interval], Interval]:
    def rule(a: Interval) -> Interval:
        return _checked(function(a[0]), function(a[1]))

    return rule


def _exp(value: float) -> float:
    return math.exp(min(value, EXP_CLIP))


#: Interval rule of each built-in primitive, by name: (arity, rule).
INTERVAL_RULES: dict[str, Callable[..., Interval]] = {
    "add": lambda a, b: _checked(a[0] + b[0], a[1] + b[1]),
    "sub": lambda a, b: _checked(a[0] - b[1], a[1] - b[0]),
    "mul": _mul,
    "div": _div,
    "inv": lambda a: _div((1.0, 1.0), a),
    "neg": lambda a: (-a[1], -a[0]),
    "square": _square,
    "sqrt": lambda a: tuple(math.sqrt(v) for v in _magnitude(a)),
    "log": _log,
    "exp": _monotone(_exp),
    "sin": lambda a: (-1.0, 1.0),
    "cos": lambda a: (-1.0, 1.0),
    "tanh": _monotone(math.tanh),
    "abs": _magnitude,
    "sat": _monotone(_saturate),
    "deadzone": _monotone(lambda v: v - _saturate(v)),
}

# Binary rules for two identical arguments, where independent intervals would lose everything.
_SAME_ARGUMENTS = {
    "mul": _square,
    "sub": lambda a: (0.0, 0.0),
    "div": lambda a: (1.0, 1.0),  # a / a is 1, and so is the protected value
}


def output_bounds(program: Program, lows: np.ndarray, highs: np.ndarray) -> Interval | None:
    """Bounds of ``program``'s output when input ``i`` ranges over ``[lows[i], highs[i]]``.

    Parameters
    ----------
    program : Program
    lows, highs : ndarray of shape (n_features,)
        The box, usually the smallest and largest training value of each input.

    Returns
    -------
    bounds : (float, float) or None
        ``(low, high)``, infinite where the program has a pole or overflows on the box; None
        if a primitive has no interval rule.

    Examples
    --------
    >>> import numpy as np
    >>> from skgp_ehsi.gp.parse import parse
    >>> box = np.array([-3.0, 0.5]), np.array([3.0, 2.0])
    >>> output_bounds(parse("x0 * x0 + x1"), *box)
    (0.5, 11.0)
    >>> output_bounds(parse("x1 / x0"), *box)
    (-inf, inf)
    """
    names, rules = _rules(program.function_set)
    codes = program.codes.tolist()
    arities = program.arities().tolist()
    constants = program.constants.tolist()
    stack: list[tuple[Interval, int, int]] = []  # (interval, start, end) of each subtree
    for i in range(len(codes) - 1, -1, -1):
        code = codes[i]
        if code == CONSTANT:
            value = constants[i]
            stack.append(((value, value), i, i + 1))
            continue
        if code < 0:
            feature = -code - 2
            stack.append(((float(lows[feature]), float(highs[feature])), i, i + 1))
            continue
        rule = rules[code]
        if rule is None:
            return None
        args = [stack.pop() for _ in range(arities[i])]
        end = args[-1][2] if args else i + 1
        if not all(math.isfinite(arg[0][0]) and math.isfinite(arg[0][1]) for arg in args):
            # An unbounded argument stays unbounded (Keijzer's rule): exp or tanh of a pole
            # jumps between the samples as badly as the pole itself, and sin(inf) is NaN.
            interval = _UNBOUNDED
        elif len(args) == 2 and names[code] in _SAME_ARGUMENTS and _same(codes, constants, args):
            interval = _SAME_ARGUMENTS[names[code]](args[0][0])
        else:
            interval = rule(*(arg[0] for arg in args))
        stack.append((interval, i, end))
    return stack[0][0]


@lru_cache(maxsize=64)
def _rules(function_set) -> tuple[list[str], list]:
    """Names and interval rules by code; a custom primitive (even one reusing a built-in
    name) has no rule. Built-ins are recognised by equality, not identity: one that was
    pickled (to a joblib worker, into a saved estimator) is a new object."""
    primitives = function_set.primitives
    rules = [
        INTERVAL_RULES.get(p.name) if BUILTIN_PRIMITIVES.get(p.name) == p else None
        for p in primitives
    ]
    return [p.name for p in primitives], rules


def is_bounded(program: Program, lows: np.ndarray, highs: np.ndarray,
               engine: str = "numpy") -> bool:
    """False if interval arithmetic finds a pole or an overflow on the box; True otherwise
    (also when a custom primitive leaves the bounds unknown). ``engine="compiled"`` computes
    the same bounds in one compiled call (:func:`skgp_ehsi.gp.compiled.output_bounds`) where
    the function set allows it."""
    if engine == "compiled":
        from . import compiled

        if compiled.compilable(program.function_set):
            low, high = compiled.output_bounds(program, lows, highs)
            return math.isfinite(low) and math.isfinite(high)
    bounds = output_bounds(program, lows, highs)
    return bounds is None or (math.isfinite(bounds[0]) and math.isfinite(bounds[1]))


def _same(codes: list, constants: list, args) -> bool:
    """Are the two argument subtrees the same expression (codes and constants)?"""
    (_, a_start, a_end), (_, b_start, b_end) = args
    return (
        a_end - a_start == b_end - b_start
        and codes[a_start:a_end] == codes[b_start:b_end]
        and constants[a_start:a_end] == constants[b_start:b_end]
    )
