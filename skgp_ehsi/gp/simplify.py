"""Shorter text for a reported program, with the same outputs on every finite input.

Evolution leaves dead weight in its programs: ``tanh(1.35674e+15)``, ``(0.5378 - 0.3574)``,
``(cmd - (cmd - cmd))``, a chain of ``- -0.0924 - -0.0924``. :func:`simplify` removes what can be
removed without changing a single output bit on finite inputs:

- a subtree without inputs becomes the constant it evaluates to (computed by the primitive's
  own function on floats, exactly as :mod:`~skgp_ehsi.gp.evaluate` computes it, and kept only
  when finite);
- ``a + 0``, ``0 + a``, ``a - 0``, ``a * 1``, ``1 * a`` and ``a / 1`` become ``a``;
- ``a - a`` and ``a * 0`` become ``0``, ``a / a`` becomes ``1`` (the protected division's
  value at 0 too): the same output wherever ``a`` is finite (an intermediate overflow to
  infinity would have made them NaN).

Nothing is approximated: a term that is merely small, like ``7e-18 * x2``, stays.

:func:`merge_constants` goes one step further, at the price of rounding: a chain of constant
factors or offsets becomes one constant (``2.2e24 * x / -2.3e23`` becomes ``-9.52 * x``,
``x / 4`` becomes ``0.25 * x``) and like terms are collected wherever they stand in one sum
(``x * -1 + 4.7 * x`` becomes ``3.7 * x``, ``-9.5 * (x0 * x1) + tanh(x1) + x0 * x1`` becomes
``-8.5 * (x0 * x1) + tanh(x1)``), which changes outputs in their last bits. Its caller
(:mod:`~skgp_ehsi.gp.pruning`) checks the error before it keeps the result.
"""

from __future__ import annotations

import numpy as np

from .primitives import BUILTIN_PRIMITIVES, PROTECTION_THRESHOLD, on_arrays
from .program import CONSTANT, Program

__all__ = ["affine_parts", "merge_constants", "simplify"]

# A node: (code, constant, children); leaves have no children.
_Node = tuple[int, float, tuple]


def simplify(program: Program) -> Program:
    """``program`` with constant subtrees folded and exact identities applied.

    Parameters
    ----------
    program : Program

    Returns
    -------
    Program
        Never larger; the same object when nothing changed.

    Examples
    --------
    >>> from skgp_ehsi.gp.parse import parse
    >>> str(simplify(parse("x0 - (x1 - x1) + tanh(1e15) * (0.5 - 0.25)")))
    'x0 + 0.25'
    >>> str(simplify(parse("x0 * 1.0 + 0.0")))
    'x0'
    """
    node, _ = _read(program, 0)
    simplified = _program(_simplify(node, program.function_set), program.function_set)
    return program if simplified.size == program.size else simplified


def merge_constants(program: Program) -> Program:
    """``program`` with each chain of constant factors, and of constant offsets, made one
    constant; a division by a constant becomes a product; like terms (``k1 * a + ... + k2 *
    a``) are collected anywhere in a sum, and its constants become one offset. Outputs change
    by rounding (and a term whose weights cancel goes, as :func:`simplify`'s ``a * 0``); where
    a chain held large terms that cancel, collecting them also removes the cancellation's
    rounding error, which can be larger (``x0 - 1e15 + (x1 + 1e15)`` becomes ``x0 + x1``).
    The result is simplified (:func:`simplify`) and never larger than ``program``.

    Parameters
    ----------
    program : Program

    Returns
    -------
    Program
        The same object when nothing changed (or the built-in ``add`` or ``mul`` is not in
        its function set).

    Examples
    --------
    >>> from skgp_ehsi.gp.parse import parse
    >>> str(merge_constants(parse("2.5e24 * (x0 * x1) / -1.25e24 + (x0 - 0.5 + 2.0)")))
    '-2.0 * (x0 * x1) + (x0 + 1.5)'
    >>> str(merge_constants(parse("(x0 * 4.0) * (0.5 * tanh(x1))")))
    '2.0 * (x0 * tanh(x1))'
    >>> str(merge_constants(parse("x1 - 9.5 * (x0 * x1) + 1.0 + (x0 * x1 - 0.5)")))
    'x1 - 8.5 * (x0 * x1) + 0.5'
    """
    function_set = program.function_set
    if _builtin_code(function_set, "add") is None or _builtin_code(function_set, "mul") is None:
        return program
    folded = simplify(program)  # constant subtrees folded first: each chain holds leaves
    merged = folded
    # Until nothing changes: a merge can leave a constant subtree or a like term for the next.
    # Each pass that changes something is one of at most as many as there are nodes.
    for _ in range(program.size):
        node, _ = _read(merged, 0)
        rewritten = _merge(node, function_set)
        if rewritten == node:
            break
        merged = simplify(_program(rewritten, function_set))
    return folded if merged.size > folded.size else merged


def affine_parts(program: Program) -> tuple[float, float, Program]:
    """``(offset, gain, core)`` with ``program = offset + gain * core``: the constant offsets
    and factors around the root (``c + a``, ``a - c``, ``c - a``, ``c * a``) taken out.

    A reported ``intercept + slope * program`` absorbs them, so that it shows one constant
    where it would show two (``-0.24 + (x0 / x1 + 0.34)`` is ``0.1 + x0 / x1``); outputs change
    by rounding. A program without such a root is returned as ``(0.0, 1.0, program)``.

    Parameters
    ----------
    program : Program

    Returns
    -------
    tuple of (float, float, Program)

    Examples
    --------
    >>> from skgp_ehsi.gp.parse import parse
    >>> offset, gain, core = affine_parts(parse("2.0 * (0.5 - x0 / x1)"))
    >>> offset, gain, str(core)
    (1.0, -2.0, 'x0 / x1')
    """
    function_set = program.function_set
    offset, gain = 0.0, 1.0  # program = offset + gain * node
    root = node = _read(program, 0)[0]
    while node[2]:
        name = _builtin_name(node[0], function_set)
        left, right = node[2] if len(node[2]) == 2 else (None, None)
        if name in ("add", "mul", "sub") and _is_constant(right) and not _is_constant(left):
            constant, node = right[1], left
            if name == "mul":
                gain *= constant
            else:
                offset += gain * (constant if name == "add" else -constant)
        elif name in ("add", "mul", "sub") and _is_constant(left) and not _is_constant(right):
            constant, node = left[1], right
            if name == "mul":
                gain *= constant
            else:
                offset += gain * constant
                gain = -gain if name == "sub" else gain
        else:
            break
    if node is root or not (np.isfinite(offset) and np.isfinite(gain)) or gain == 0.0:
        return 0.0, 1.0, program
    return offset, gain, _program(node, function_set)


def _program(node: _Node, function_set) -> Program:
    codes: list[int] = []
    constants: list[float] = []
    _write(node, codes, constants)
    return Program(np.array(codes, dtype=np.int32), np.array(constants), function_set,
                   validate=False)


def _builtin_code(function_set, name: str) -> int | None:
    """The code of the built-in primitive ``name`` in ``function_set``; None if it is absent
    or a custom primitive took its name."""
    if name not in function_set.names:
        return None
    code = function_set.code(name)
    return code if _builtin_name(code, function_set) == name else None


def _builtin_name(code: int, function_set) -> str | None:
    """The name of a built-in primitive, None for a custom one."""
    primitive = function_set[code]
    # Equality, not identity: a program back from a joblib worker holds unpickled copies.
    return primitive.name if BUILTIN_PRIMITIVES.get(primitive.name) == primitive else None


def _gain(node: _Node, function_set) -> tuple[float, _Node, int, bool]:
    """``(k, core, n, divides)`` with ``node = k * core``, ``n`` the constants in ``k`` and
    ``divides`` whether one of them divides."""
    code, _, children = node
    name = _builtin_name(code, function_set) if children else None
    if name == "mul":
        left, right = children
        if _is_constant(left) or _is_constant(right):
            factor, other = (left[1], right) if _is_constant(left) else (right[1], left)
            k, core, n, divides = _gain(other, function_set)
            return factor * k, core, n + 1, divides
        (k_left, core_left, n_left, div_left), (k_right, core_right, n_right, div_right) = (
            _gain(left, function_set), _gain(right, function_set))
        if n_left + n_right:
            return (k_left * k_right, (code, 0.0, (core_left, core_right)), n_left + n_right,
                    div_left or div_right)
    elif name == "div" and _is_constant(children[1]):
        divisor = children[1][1]
        if abs(divisor) >= PROTECTION_THRESHOLD:
            k, core, n, _ = _gain(children[0], function_set)
            return k / divisor, core, n + 1, True
    return 1.0, node, 0, False


def _offset(node: _Node, function_set) -> tuple[float, _Node, int]:
    """``(k, core, n)`` with ``node = core + k`` and ``n`` the constants in ``k``."""
    code, _, children = node
    name = _builtin_name(code, function_set) if children else None
    if name in ("add", "sub"):
        left, right = children
        sign = 1.0 if name == "add" else -1.0
        if _is_constant(right):
            k, core, n = _offset(left, function_set)
            return k + sign * right[1], core, n + 1
        if name == "add" and _is_constant(left):
            k, core, n = _offset(right, function_set)
            return left[1] + k, core, n + 1
    return 0.0, node, 0


def _merge(node: _Node, function_set) -> _Node:
    code, _, children = node
    if not children:
        return node
    node = (code, 0.0, tuple(_merge(child, function_set) for child in children))
    if _builtin_name(code, function_set) in ("add", "sub"):
        collected = _collect_sum(node, function_set)
        if collected is not None:
            return collected
    k, core, n, divides = _gain(node, function_set)
    if (n >= 2 or divides) and np.isfinite(k):
        return (function_set.code("mul"), 0.0, (_constant(float(k)), core))
    k, core, n = _offset(node, function_set)
    if n >= 2 and np.isfinite(k):
        return (function_set.code("add"), 0.0, (core, _constant(float(k))))
    return node


def _signed_terms(node: _Node, function_set, sign: float = 1.0) -> list[tuple[float, _Node]]:
    """The terms of the sum chain at ``node``, each with its sign: ``a - (b + c)`` and ``a +
    -1 * (b + c)`` give ``(1, a), (-1, b), (-1, c)``."""
    code, _, children = node
    name = _builtin_name(code, function_set) if children else None
    if name not in ("add", "sub"):
        k, core, _, _ = _gain(node, function_set)
        # A sign is exact to distribute over a nested sum, and costs no node where the
        # negated terms can be subtracted.
        if (abs(k) == 1.0 and core is not node and core[2]
                and _builtin_name(core[0], function_set) in ("add", "sub")
                and _builtin_code(function_set, "sub") is not None):
            return _signed_terms(core, function_set, sign * k)
        return [(sign, node)]
    left, right = children
    return (_signed_terms(left, function_set, sign)
            + _signed_terms(right, function_set, sign if name == "add" else -sign))


def _collect_sum(node: _Node, function_set) -> _Node | None:
    """The sum chain at ``node`` with its like terms collected (``k1 * a + ... + k2 * a`` is
    ``(k1 + k2) * a``, wherever the two stand in the chain) and its constants made one
    offset at the end; None when it has neither two like terms nor two constants."""
    weights: dict[_Node, float] = {}  # by core, in the order of first appearance
    offset, n_constants, repeated = 0.0, 0, False
    for sign, term in _signed_terms(node, function_set):
        if _is_constant(term):
            offset, n_constants = offset + sign * term[1], n_constants + 1
            continue
        k, core, _, _ = _gain(term, function_set)
        repeated |= core in weights
        weights[core] = weights.get(core, 0.0) + sign * k
    if not (repeated or n_constants >= 2) or not weights:
        return None
    if not (np.isfinite(offset) and all(np.isfinite(k) for k in weights.values())):
        return None
    # A weight of 0 drops its term, as simplify's a * 0 (the same output where a is finite).
    weights = {core: k for core, k in weights.items() if k != 0.0}
    if not weights:
        return _constant(float(offset))
    subtract = _builtin_code(function_set, "sub")
    multiply = function_set.code("mul")
    total: _Node | None = None
    if n_constants and offset != 0.0 and subtract is not None and next(iter(weights.values())) < 0:
        total, offset = _constant(offset), 0.0  # 2 - x, rather than -1 * x + 2
    for core, k in weights.items():
        negative = total is not None and k < 0 and subtract is not None
        k = -k if negative else k
        term = core if k == 1.0 else (multiply, 0.0, (_constant(float(k)), core))
        if total is None:
            total = term
        else:
            total = (subtract if negative else function_set.code("add"), 0.0, (total, term))
    if offset != 0.0:
        total = (function_set.code("add"), 0.0, (total, _constant(float(offset))))
    return total


def _read(program: Program, start: int) -> tuple[_Node, int]:
    code = int(program.codes[start])
    arity = program.arity_list()[start]
    children, position = [], start + 1
    for _ in range(arity):
        child, position = _read(program, position)
        children.append(child)
    return (code, float(program.constants[start]), tuple(children)), position


def _write(node: _Node, codes: list[int], constants: list[float]) -> None:
    code, constant, children = node
    codes.append(code)
    constants.append(constant if code == CONSTANT else 0.0)
    for child in children:
        _write(child, codes, constants)


def _constant(value: float) -> _Node:
    return (CONSTANT, value, ())


def _is_constant(node: _Node, value: float | None = None) -> bool:
    return node[0] == CONSTANT and (value is None or node[1] == value)


def _simplify(node: _Node, function_set) -> _Node:
    code, _, children = node
    if not children:
        return node
    children = tuple(_simplify(child, function_set) for child in children)
    primitive = function_set[code]
    if all(_is_constant(child) for child in children):
        with np.errstate(all="ignore"):
            value = float(on_arrays(primitive.function)(*(child[1] for child in children)))
        if np.isfinite(value):
            return _constant(value)
    name = _builtin_name(code, function_set)
    if len(children) != 2 or name is None:
        return (code, 0.0, children)
    left, right = children
    if name == "add":
        if _is_constant(right, 0.0):
            return left
        if _is_constant(left, 0.0):
            return right
    elif name == "sub":
        if _is_constant(right, 0.0):
            return left
        if left == right:
            return _constant(0.0)
    elif name == "mul":
        if _is_constant(right, 1.0):
            return left
        if _is_constant(left, 1.0):
            return right
        if _is_constant(left, 0.0) or _is_constant(right, 0.0):
            return _constant(0.0)
    elif name == "div":
        if _is_constant(right, 1.0):
            return left
        if left == right:  # x / x is 1 for finite x != 0, and the protected value at 0
            return _constant(1.0)
    return (code, 0.0, children)
