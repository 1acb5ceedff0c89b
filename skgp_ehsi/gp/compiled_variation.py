"""Compiled breeding: a generation's crossovers in one numba call, and random trees (the
``fast`` extra).

Subtree crossover is nine in ten of a generation's children, and in Python it cost about as
much as scoring them on the compiled engine. :class:`CompiledCrossovers` makes them over the
population's flat arrays instead, drawing from the run's generator exactly as
:func:`~skgp_ehsi.gp.variation.crossover` does: the children, and so the models, are the same
as the numpy engine's, to the bit. The rarer mutations stay in Python; the caller makes them
in their turn, between the compiled stretches, so the draws keep their order.
:func:`random_tree_arrays` does the same for :func:`~skgp_ehsi.gp.init.random_tree`, which
draws generation 0.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

from .init import TerminalSpec
from .primitives import FunctionSet
from .program import Program
from .variation import MAX_RETRIES, P_FUNCTION_NODE

__all__ = ["CompiledCrossovers", "random_tree_arrays"]


@functools.cache
def _kernels():
    from . import _breeding_kernels

    return _breeding_kernels


class CompiledCrossovers:
    """The crossovers and copies of one generation's children, made in compiled stretches.

    Parameters
    ----------
    programs : sequence of Program
        The population the parents are drawn from; all share one function set.
    parents : ndarray of int
        ``parents[2k]`` and ``parents[2k + 1]`` are child ``k``'s parents (the second is used by
        crossover only).
    operations : ndarray of int
        Child ``k``'s operation, as ``evolution._breed`` numbers them: 0 crossover, 1-3 the
        mutations (left to the caller), 4 reproduction.
    max_depth, max_size : int, int or None
        The limits of :func:`~skgp_ehsi.gp.variation.crossover`.
    """

    def __init__(self, programs: Sequence[Program], parents: np.ndarray,
                 operations: np.ndarray, max_depth: int, max_size: int | None):
        self._programs = programs
        self._function_set = programs[0].function_set
        self._arities = np.asarray(self._function_set.arities, dtype=np.int64)
        sizes = np.fromiter((p.size for p in programs), dtype=np.int64, count=len(programs))
        self._offsets = np.concatenate([[0], np.cumsum(sizes)])
        self._codes = np.concatenate([p.codes for p in programs])
        self._constants = np.concatenate([p.constants for p in programs])
        self._parents = np.ascontiguousarray(parents, dtype=np.int64)
        self._operations = np.ascontiguousarray(operations, dtype=np.int64)
        self._max_depth = int(max_depth)
        self._max_size = -1 if max_size is None else int(max_size)
        n_children = self._operations.size
        # A child is at most its two parents' sizes together (less the cut node).
        room = int(sizes[self._parents].sum()) if n_children else 0
        self._out_codes = np.empty(room, dtype=np.int32)
        self._out_constants = np.empty(room, dtype=np.float64)
        self._out_offsets = np.zeros(n_children + 1, dtype=np.int64)
        self._changed = np.zeros(n_children, dtype=bool)

    def make(self, rng: np.random.Generator, first: int) -> int:
        """Make children ``first, ...`` up to the next mutation; return that child's index
        (or the number of children)."""
        return int(_kernels().crossovers(
            rng, self._codes, self._constants, self._offsets,
            self._arities, self._parents, self._operations,
            first, self._max_depth, self._max_size, MAX_RETRIES, P_FUNCTION_NODE,
            self._out_codes, self._out_constants, self._out_offsets, self._changed,
        ))

    def skip(self, k: int) -> None:
        """Child ``k`` was made by the caller: the next stretch starts where this one ended."""
        self._out_offsets[k + 1] = self._out_offsets[k]

    def children(self, first: int, stop: int) -> list[Program]:
        """Children ``first, ..., stop - 1`` (made by :meth:`make`): each a new program, or its
        first parent unchanged."""
        # Read as lists once per stretch: numpy scalar indexing per child cost more than the
        # kernel that made the children.
        changed = self._changed[first:stop].tolist()
        offsets = self._out_offsets[first:stop + 1].tolist()
        parents = self._parents[2 * first:2 * stop:2].tolist()
        codes, constants, function_set = self._out_codes, self._out_constants, self._function_set
        return [
            Program(codes[offsets[j]:offsets[j + 1]], constants[offsets[j]:offsets[j + 1]],
                    function_set, validate=False)
            if changed[j] else self._programs[parents[j]]
            for j in range(stop - first)
        ]


def random_tree_arrays(rng: np.random.Generator, depth: int, full: bool, binary: np.ndarray,
                       function_set: FunctionSet, terminals: TerminalSpec, p_function: float,
                       binary_top_levels: int) -> tuple[np.ndarray, np.ndarray]:
    """``(codes, constants)`` of :func:`~skgp_ehsi.gp.init.random_tree`'s tree, drawn by numba
    from ``rng`` in the same order."""
    low, high = terminals.const_range or (0.0, 0.0)
    return _kernels().random_tree(
        rng, int(depth), bool(full), np.asarray(binary, dtype=np.int64), function_set.arities,
        int(terminals.n_features), float(low), float(high), terminals.const_range is not None,
        float(p_function), int(binary_top_levels))
