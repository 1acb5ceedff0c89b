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
"""

from __future__ import annotations

import numpy as np

from .primitives import BUILTIN_PRIMITIVES
from .program import CONSTANT, Program

__all__ = ["simplify"]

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
    simplified = _simplify(node, program.function_set)
    codes: list[int] = []
    constants: list[float] = []
    _write(simplified, codes, constants)
    if len(codes) == program.size:
        return program
    return Program(np.array(codes, dtype=np.int32), np.array(constants), program.function_set,
                   validate=False)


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
            value = float(primitive.function(*(child[1] for child in children)))
        if np.isfinite(value):
            return _constant(value)
    name = primitive.name
    # Equality, not identity: a program back from a joblib worker holds unpickled copies.
    if len(children) != 2 or BUILTIN_PRIMITIVES.get(name) != primitive:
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
