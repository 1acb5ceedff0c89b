"""The flat tree encoding: a program is prefix-ordered node codes plus a constants array.

Codes: ``0 .. n_functions-1`` are primitives of the :class:`FunctionSet`; ``CONSTANT`` (-1) is
a numeric constant whose value sits at the same position of ``constants``; ``-2 - i`` is input
feature ``i``. Prefix order makes every subtree a contiguous slice, so crossover and mutation are
array splices, and evaluation is one reverse pass.

Depth counts levels with the root at level 1, as in Bamshad et al. (2015).
"""

from __future__ import annotations

import numpy as np

from .codes import CONSTANT, feature_code, feature_index
from .primitives import FunctionSet
from .printing import to_infix

# CONSTANT and feature_code live in gp.codes; they are re-exported here, where most readers
# of programs look for them.
__all__ = ["CONSTANT", "Program", "feature_code"]


class Program:
    """An immutable expression tree.

    Parameters
    ----------
    codes : array-like of int
        Node codes in prefix order.
    constants : array-like of float
        Same length as ``codes``; the value of each ``CONSTANT`` node (others are ignored and
        stored as 0).
    function_set : FunctionSet
        The primitives the codes refer to.

    Attributes
    ----------
    size : int
        Number of nodes (kept, not computed: evolution asks for it many times a generation).

    Examples
    --------
    >>> from skgp_ehsi.gp.primitives import FunctionSet
    >>> fs = FunctionSet.from_names(["add", "mul", "tanh"])
    >>> p = Program([0, -2, 2, -3], [0, 0, 0, 0], fs)   # add(x0, tanh(x1))
    >>> str(p), p.size, p.depth
    ('x0 + tanh(x1)', 4, 3)
    """

    __slots__ = (
        "_arities", "_arity_list", "_depth", "_depth_list", "_depths", "_functions", "_hash",
        "_key", "_terminals", "codes", "constants", "function_set", "size",
    )

    def __init__(self, codes, constants, function_set: FunctionSet, *, validate: bool = True):
        if validate:
            codes = np.array(codes, dtype=np.int32)
            constants = np.array(constants, dtype=np.float64)
            _check_encoding(codes, constants, function_set)
            constants = np.where(codes == CONSTANT, constants, 0.0)
        else:
            # Trusted callers (variation, splicing) pass fresh arrays, or a program's own
            # read-only ones, whose non-constant nodes already hold 0: no copy needed.
            codes = np.asarray(codes, dtype=np.int32)
            constants = np.asarray(constants, dtype=np.float64)
        codes.flags.writeable = False
        constants.flags.writeable = False
        self.codes = codes
        self.constants = constants
        self.function_set = function_set
        self.size = int(codes.size)
        # Structure is computed on first use and kept: programs are immutable, and a parent is
        # asked for its arities and depths by every child that variation makes from it.
        self._arities: np.ndarray | None = None
        self._arity_list: list[int] | None = None
        self._depths: np.ndarray | None = None
        self._depth_list: list[int] | None = None
        self._functions: np.ndarray | None = None
        self._terminals: np.ndarray | None = None
        self._depth: int | None = None
        self._hash: int | None = None
        self._key: tuple[bytes, bytes] | None = None

    # -- structure ---------------------------------------------------------------------------
    def arities(self) -> np.ndarray:
        """Arity of every node (0 for terminals); read-only."""
        if self._arities is None:
            arities = np.zeros(self.codes.size, dtype=np.int64)
            is_function = self.codes >= 0
            arities[is_function] = self.function_set.arities[self.codes[is_function]]
            arities.flags.writeable = False
            self._arities = arities
        return self._arities

    def function_nodes(self) -> np.ndarray:
        """Positions of the function nodes, ascending; read-only."""
        if self._functions is None:
            self._functions = np.flatnonzero(self.codes >= 0)
            self._functions.flags.writeable = False
        return self._functions

    def terminal_nodes(self) -> np.ndarray:
        """Positions of the leaves (inputs and constants), ascending; read-only."""
        if self._terminals is None:
            self._terminals = np.flatnonzero(self.codes < 0)
            self._terminals.flags.writeable = False
        return self._terminals

    def arity_list(self) -> list[int]:
        """:meth:`arities` as a list, for the per-node walks of variation."""
        if self._arity_list is None:
            self._arity_list = self.arities().tolist()
        return self._arity_list

    def subtree_end(self, start: int) -> int:
        """Index one past the last node of the subtree rooted at ``start``."""
        # Each node fills one open slot and opens ``arity`` new ones; the subtree ends when no
        # slot is open. A plain loop over a cached list: a typical subtree has a few nodes,
        # and three numpy calls on the whole tail cost several times more (breeding runs this
        # twice per crossover).
        arities = self.arity_list()
        open_slots, end = 1, start
        while open_slots:
            open_slots += arities[end] - 1
            end += 1
        return end

    def node_depths(self) -> np.ndarray:
        """Level of every node, root = 1; read-only."""
        if self._depths is None:
            depths: list[int] = []
            levels: list[int] = []  # level of the children of each open function
            expected: list[int] = []  # children that function still expects
            for arity in self.arities().tolist():
                level = levels[-1] if levels else 1
                depths.append(level)
                if levels:
                    expected[-1] -= 1
                    if expected[-1] == 0:
                        levels.pop()
                        expected.pop()
                if arity:
                    levels.append(level + 1)
                    expected.append(arity)
            array = np.array(depths, dtype=np.int64)
            array.flags.writeable = False
            self._depths = array
        return self._depths

    def depth_list(self) -> list[int]:
        """:meth:`node_depths` as a list, for the per-node lookups of variation."""
        if self._depth_list is None:
            self._depth_list = self.node_depths().tolist()
        return self._depth_list

    def depth_outside(self, start: int, end: int) -> int:
        """Deepest level among the nodes outside ``start:end`` (0 if there are none)."""
        depths = self.depth_list()
        return max(max(depths[:start], default=0), max(depths[end:], default=0))

    @property
    def depth(self) -> int:
        """Number of levels, root = level 1."""
        if self._depth is None:
            self._depth = int(self.node_depths().max())
        return self._depth

    def features_used(self) -> set[int]:
        """Indices of the input features that appear."""
        return {feature_index(int(c)) for c in self.codes if c <= -2}

    @property
    def n_constants(self) -> int:
        """Number of constant nodes."""
        return int(np.count_nonzero(self.codes == CONSTANT))

    # -- new programs from this one -------------------------------------------------------------
    def subtree(self, start: int) -> Program:
        end = self.subtree_end(start)
        return Program(
            self.codes[start:end], self.constants[start:end], self.function_set, validate=False
        )

    def replace_subtree(self, start: int, donor: Program) -> Program:
        """A new program with the subtree at ``start`` replaced by ``donor``."""
        return self.replace_slice(start, self.subtree_end(start), donor.codes, donor.constants)

    def replace_slice(
        self,
        start: int,
        end: int,
        codes: np.ndarray,
        constants: np.ndarray,
        donor_depths: np.ndarray | None = None,
        donor_arities: list[int] | None = None,
    ) -> Program:
        """A new program with nodes ``start:end`` (a whole subtree) replaced by a subtree given
        as its ``codes`` and ``constants``; nothing is checked.

        ``donor_depths``, the levels of the donor's nodes in the tree it came from, and
        ``donor_arities``, their arities, let the child's levels and arities be spliced from
        the parents' instead of recomputed node by node.
        """
        child = Program(
            np.concatenate([self.codes[:start], codes, self.codes[end:]]),
            np.concatenate([self.constants[:start], constants, self.constants[end:]]),
            self.function_set, validate=False,
        )
        if donor_depths is not None and self._depths is not None:
            depths = self._depths
            shift = int(depths[start]) - int(donor_depths[0])
            spliced = np.concatenate([depths[:start], donor_depths + shift, depths[end:]])
            spliced.flags.writeable = False
            child._depths = spliced
        if donor_arities is not None and self._arity_list is not None:
            arities = self._arity_list
            child._arity_list = arities[:start] + donor_arities + arities[end:]
        return child

    def with_constants(self, values: np.ndarray) -> Program:
        """A new program whose constant nodes take ``values``, in prefix order."""
        constants = self.constants.copy()
        constants[self.codes == CONSTANT] = values
        return Program(self.codes, constants, self.function_set, validate=False)

    # -- text --------------------------------------------------------------------------------
    def to_infix(self, feature_names=None, precision: int | None = None) -> str:
        """Infix text; ``parse(program.to_infix(names), names)`` rebuilds the same program.

        Parameters
        ----------
        feature_names : sequence of str, optional
            Names of the inputs; default ``x0, x1, ...``.
        precision : int, optional
            Significant digits of constants. The default prints each constant exactly (the
            shortest text that round-trips), so the text parses back to the same program.
        """
        return to_infix(self, feature_names, precision)

    def __str__(self) -> str:
        return self.to_infix()

    def __repr__(self) -> str:
        return f"Program({self.to_infix()!r})"

    # -- identity: used for fitness caching and de-duplication ---------------------------------
    def key(self) -> tuple[bytes, bytes]:
        # Kept: the fitness caches compare programs by key many times per generation.
        if self._key is None:
            self._key = (self.codes.tobytes(), self.constants.tobytes())
        return self._key

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, Program)
            and (self.function_set is other.function_set
                 or self.function_set == other.function_set)
            and self.key() == other.key()
        )

    def __hash__(self) -> int:
        if self._hash is None:
            self._hash = hash(self.key())
        return self._hash

    def __getstate__(self):
        return self.codes, self.constants, self.function_set

    def __setstate__(self, state) -> None:
        codes, constants, function_set = state
        self.__init__(codes, constants, function_set)


def _check_encoding(codes: np.ndarray, constants: np.ndarray, function_set: FunctionSet) -> None:
    if codes.ndim != 1 or codes.size == 0:
        raise ValueError("A program needs at least one node (1-D codes).")
    if constants.shape != codes.shape:
        raise ValueError(
            f"codes and constants differ in length: {codes.size} and {constants.size}."
        )
    if codes.max() >= len(function_set):
        raise ValueError(f"Function code {int(codes.max())} is outside the function set.")
    is_constant = codes == CONSTANT
    if not np.all(np.isfinite(constants[is_constant])):
        raise ValueError("Program constants must be finite.")
    arities = np.zeros(codes.size, dtype=np.int64)
    is_function = codes >= 0
    arities[is_function] = function_set.arities[codes[is_function]]
    pending = np.cumsum(arities - 1)
    # A valid prefix tree closes exactly at its last node and never before.
    if pending[-1] != -1 or np.any(pending[:-1] < 0):
        raise ValueError("codes do not form one complete prefix-order tree.")
