"""Crossover and mutations. Each returns a new program and never alters its inputs.

An offspring deeper than ``max_depth`` (or, when given, larger than ``max_size`` nodes) is refused
and the operator retries with other nodes, up to ``max_retries`` times, as Bamshad et al. (2015)
describe for the depth; if every try is refused the parent is returned unchanged (the operation
degrades to reproduction).
"""

from __future__ import annotations

import numpy as np

from .init import TerminalSpec, random_terminal, random_tree
from .primitives import FunctionSet
from .program import Program

__all__ = ["crossover", "hoist_mutation", "point_mutation", "subtree_mutation"]

P_FUNCTION_NODE = 0.9  # Koza's bias: cut at a function node 90 % of the time
MUTATION_DEPTH = (1, 4)  # levels of the random subtree grafted by subtree mutation
MAX_RETRIES = 10


def _random_node(rng: np.random.Generator, program: Program) -> int:
    # ``array[rng.integers(size)]`` draws the same stream as ``rng.choice(array)``, without
    # choice's per-call overhead (this runs twice per crossover). ``int(rng.random() * size)``
    # would cost a third as much, but would change every model a seed has given so far.
    functions = program.function_nodes()
    if functions.size and (functions.size == program.size or rng.random() < P_FUNCTION_NODE):
        return int(functions[rng.integers(functions.size)])
    terminals = program.terminal_nodes()
    return int(terminals[rng.integers(terminals.size)])


def _fits(parent: Program, start: int, end: int, donor_size: int, max_size: int | None) -> bool:
    return max_size is None or parent.size - (end - start) + donor_size <= max_size


def _depth_fits(parent: Program, start: int, end: int, donor_depth: int, max_depth: int) -> bool:
    if parent.depth_list()[start] - 1 + donor_depth > max_depth:
        return False
    # The nodes outside the cut keep their levels, so they are within the limit whenever the
    # parent is; only a parent from before a lowered max_depth (warm start) needs the scan.
    return parent.depth <= max_depth or parent.depth_outside(start, end) <= max_depth


def _graft(
    rng: np.random.Generator,
    parent: Program,
    donor_source,
    max_depth: int,
    max_retries: int,
    max_size: int | None,
) -> Program:
    for _ in range(max_retries):
        start = _random_node(rng, parent)
        end = parent.subtree_end(start)
        donor = donor_source()
        if _depth_fits(parent, start, end, donor.depth, max_depth) and _fits(
            parent, start, end, donor.size, max_size
        ):
            return parent.replace_subtree(start, donor)
    return parent


def crossover(
    rng: np.random.Generator,
    parent: Program,
    other: Program,
    max_depth: int,
    max_retries: int = MAX_RETRIES,
    max_size: int | None = None,
) -> Program:
    """Subtree crossover: a random subtree of ``parent`` replaced by one of ``other``."""
    other_depths = other.depth_list()
    for _ in range(max_retries):
        start = _random_node(rng, parent)
        end = parent.subtree_end(start)
        donor_start = _random_node(rng, other)
        donor_end = other.subtree_end(donor_start)
        # The donor's depth from the other parent's cached levels: no program is built for a
        # donor that turns out too deep.
        donor_depth = max(other_depths[donor_start:donor_end]) - other_depths[donor_start] + 1
        if _depth_fits(parent, start, end, donor_depth, max_depth) and _fits(
            parent, start, end, donor_end - donor_start, max_size
        ):
            return parent.replace_slice(
                start, end, other.codes[donor_start:donor_end],
                other.constants[donor_start:donor_end],
                other.node_depths()[donor_start:donor_end],
                other.arity_list()[donor_start:donor_end],
            )
    return parent


def subtree_mutation(
    rng: np.random.Generator,
    parent: Program,
    function_set: FunctionSet,
    terminals: TerminalSpec,
    max_depth: int,
    max_retries: int = MAX_RETRIES,
    max_size: int | None = None,
) -> Program:
    """A random subtree of ``parent`` replaced by a new random 'grow' subtree."""

    def donor() -> Program:
        depth = int(rng.integers(MUTATION_DEPTH[0], MUTATION_DEPTH[1] + 1))
        return random_tree(rng, depth, "grow", function_set, terminals, binary_top_levels=0)

    return _graft(rng, parent, donor, max_depth, max_retries, max_size)


def point_mutation(
    rng: np.random.Generator,
    parent: Program,
    terminals: TerminalSpec,
    p_replace: float = 0.05,
) -> Program:
    """Each node, with probability ``p_replace``, replaced by a node of the same arity.

    Size and depth never change, so no depth check is needed.
    """
    codes = parent.codes.copy()
    constants = parent.constants.copy()
    arities = parent.function_set.arities
    for i in np.flatnonzero(rng.random(parent.size) < p_replace):
        if codes[i] >= 0:
            codes[i] = int(rng.choice(parent.function_set.codes_of_arity(int(arities[codes[i]]))))
        else:
            codes[i], constants[i] = random_terminal(rng, terminals)
    return Program(codes, constants, parent.function_set, validate=False)


def hoist_mutation(rng: np.random.Generator, parent: Program) -> Program:
    """A random subtree replaced by one of its own subtrees: shrinks bloated programs."""
    start = _random_node(rng, parent)
    subtree = parent.subtree(start)
    return parent.replace_subtree(start, subtree.subtree(_random_node(rng, subtree)))
