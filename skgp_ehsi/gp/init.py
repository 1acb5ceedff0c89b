"""Random initial programs: ramped half-and-half, the paper's depth bounds, the all-inputs rule.

Bamshad et al. (2015) start from trees of 3 to 10 levels whose first two levels are binary
functions (so that a 3-level tree already combines four terminals), and require every input to
appear in every initial tree. ``grow`` picks function or terminal at each node below the depth
drawn for the tree; ``full`` uses functions until that depth.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .primitives import FunctionSet
from .program import CONSTANT, Program, feature_code

__all__ = ["TerminalSpec", "initial_population", "random_terminal", "random_tree"]

BINARY_TOP_LEVELS = 2
MAX_FEATURE_REPAIRS = 20


class TerminalSpec:
    """What a leaf can be: one of ``n_features`` inputs or, if ``const_range``, a constant."""

    def __init__(self, n_features: int, const_range: tuple[float, float] | None):
        self.n_features = n_features
        self.const_range = const_range
        self.n_choices = n_features + (const_range is not None)


def random_terminal(rng: np.random.Generator, terminals: TerminalSpec) -> tuple[int, float]:
    """``(code, constant)`` of a random leaf, inputs and 'a constant' equally likely."""
    choice = int(rng.integers(terminals.n_choices))
    if choice < terminals.n_features:
        return feature_code(choice), 0.0
    low, high = terminals.const_range
    return CONSTANT, float(rng.uniform(low, high))


def random_tree(
    rng: np.random.Generator,
    depth: int,
    method: str,
    function_set: FunctionSet,
    terminals: TerminalSpec,
    binary_top_levels: int = BINARY_TOP_LEVELS,
    *,
    compiled: bool = False,
) -> Program:
    """A random program of at most ``depth`` levels (exactly ``depth`` for ``method='full'``).

    The top ``binary_top_levels`` levels are binary functions when the tree is deep enough
    and the function set has binary functions. ``compiled`` draws the same tree in one numba
    call (:mod:`~skgp_ehsi.gp.compiled_variation`; numba must be installed).
    """
    if depth < 1:
        raise ValueError(f"depth must be >= 1, got {depth}.")
    binary = function_set.codes_of_arity(2)
    n_functions = len(function_set)
    p_function = n_functions / (n_functions + terminals.n_choices)
    if compiled:
        from .compiled_variation import random_tree_arrays

        codes, constants = random_tree_arrays(rng, depth, method == "full", binary,
                                              function_set, terminals, p_function,
                                              binary_top_levels)
        return Program(codes, constants, function_set, validate=False)
    codes: list[int] = []
    constants: list[float] = []
    pending = [1]  # levels of nodes still to generate, depth-first
    while pending:
        level = pending.pop()
        force_binary = level <= binary_top_levels and depth > binary_top_levels and binary.size
        if force_binary:
            code = int(rng.choice(binary))
        elif level < depth and (method == "full" or rng.random() < p_function):
            code = int(rng.integers(n_functions))
        else:
            code, constant = random_terminal(rng, terminals)
            codes.append(code)
            constants.append(constant)
            continue
        codes.append(code)
        constants.append(0.0)
        pending.extend([level + 1] * int(function_set.arities[code]))
    return Program(codes, constants, function_set, validate=False)


def _add_missing_features(
    rng: np.random.Generator, program: Program, n_features: int
) -> Program | None:
    """Put each missing input on a leaf whose loss removes no input; None if impossible."""
    codes = program.codes.copy()
    constants = program.constants.copy()
    counts = np.bincount(-codes[codes <= -2] - 2, minlength=n_features)
    for feature in np.flatnonzero(counts == 0):
        leaves = np.flatnonzero(codes < 0)
        replaceable = [
            i for i in leaves if codes[i] == CONSTANT or counts[-codes[i] - 2] > 1
        ]
        if not replaceable:
            return None
        leaf = int(rng.choice(replaceable))
        if codes[leaf] != CONSTANT:
            counts[-codes[leaf] - 2] -= 1
        codes[leaf] = feature_code(int(feature))
        constants[leaf] = 0.0
        counts[feature] += 1
    return Program(codes, constants, program.function_set, validate=False)


def _with_all_features(rng, program, depth, high, max_depth, function_set, terminals):
    for _ in range(MAX_FEATURE_REPAIRS):
        repaired = _add_missing_features(rng, program, terminals.n_features)
        if repaired is not None:
            return repaired
        # Too few leaves: a deeper full tree has more of them.
        depth = min(high, depth + 1)
        program = random_tree(rng, depth, "full", function_set, terminals)
    binary_codes = function_set.codes_of_arity(2)
    needed = 1 + int(np.ceil(np.log2(max(terminals.n_features, 1))))
    if binary_codes.size == 0 or needed > max_depth:
        raise ValueError(
            f"require_all_features=True cannot be met: no tree of up to {max_depth} levels "
            f"with this function set has {terminals.n_features} leaves. Add binary functions, "
            "raise max_depth, or set require_all_features=False."
        )
    binary = FunctionSet(tuple(function_set[c] for c in binary_codes))
    tree = random_tree(rng, max(needed, depth), "full", binary, terminals)
    # Map the binary-only codes back to the full function set.
    codes = tree.codes.copy()
    is_function = codes >= 0
    codes[is_function] = [function_set.code(binary[c].name) for c in codes[is_function]]
    wide = Program(codes, tree.constants, function_set, validate=False)
    return _add_missing_features(rng, wide, terminals.n_features)


def initial_population(
    rng: np.random.Generator,
    size: int,
    depth_range: tuple[int, int],
    function_set: FunctionSet,
    terminals: TerminalSpec,
    require_all_features: bool = True,
    seeds: Sequence[Program] = (),
    max_depth: int | None = None,
    *,
    compiled: bool = False,
) -> list[Program]:
    """Generation 0: the ``seeds`` first, then ramped half-and-half random trees
    (``compiled``: drawn by numba, the same trees).

    With more inputs than a tree of ``depth_range[1]`` levels has leaves, the all-inputs rule
    makes the tree as deep as it must be (up to ``max_depth``) with binary functions only.

    Raises
    ------
    ValueError
        If ``require_all_features`` cannot be met even by a full binary tree of ``max_depth``
        levels, or the function set has no binary function to make one.
    """
    low, high = depth_range
    population = list(seeds)[:size]
    index = 0
    while len(population) < size:
        depth = int(rng.integers(low, high + 1))
        method = "grow" if index % 2 == 0 else "full"
        index += 1
        program = random_tree(rng, depth, method, function_set, terminals, compiled=compiled)
        for _ in range(MAX_FEATURE_REPAIRS):
            # 'grow' may stop above the drawn depth; the lower bound is a promise, so redraw.
            if program.depth >= low:
                break
            program = random_tree(rng, depth, method, function_set, terminals, compiled=compiled)
        else:
            program = random_tree(rng, depth, "full", function_set, terminals, compiled=compiled)
        if require_all_features and terminals.n_features:
            program = _with_all_features(
                rng, program, depth, high, max_depth or high, function_set, terminals
            )
        population.append(program)
    return population
