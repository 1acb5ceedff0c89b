"""The numba loops of compiled breeding: subtree crossover over a generation's flat arrays,
and random trees.

They draw from the run's own ``numpy.random.Generator`` (numba reads and advances the same bit
generator) in exactly the order :func:`skgp_ehsi.gp.variation.crossover` and
:func:`skgp_ehsi.gp.init.random_tree` do, so a program is the same, to the bit, on either
engine; ``tests/gp/test_compiled_variation.py`` checks it. At module level so that numba's
cache keeps them between interpreters.
"""

from __future__ import annotations

import numpy as np
from numba import njit

CROSSOVER = 0
REPRODUCTION = 4  # the operation index of plain copying in ``evolution._breed``


@njit(cache=True, nogil=True)
def _structure(codes, begin, end, code_arities, arities, depths, functions,
               terminals):  # pragma: no cover - compiled
    """Arities and levels of one program's nodes; the counts of function and terminal nodes."""
    n_functions = n_terminals = 0
    top = -1
    levels = depths[end - begin:]  # scratch: the stack of open functions' child levels ...
    expected = arities[end - begin:]  # ... and of the children each still expects
    for i in range(end - begin):
        code = codes[begin + i]
        arity = code_arities[code] if code >= 0 else 0
        level = levels[top] if top >= 0 else 1
        arities[i] = arity
        depths[i] = level
        if top >= 0:
            expected[top] -= 1
            if expected[top] == 0:
                top -= 1
        if arity:
            top += 1
            levels[top] = level + 1
            expected[top] = arity
            functions[n_functions] = i
            n_functions += 1
        else:
            terminals[n_terminals] = i
            n_terminals += 1
    return n_functions, n_terminals


@njit(cache=True, nogil=True)
def _random_node(rng, functions, n_functions, terminals, n_terminals,
                 p_function):  # pragma: no cover - compiled
    # The draws of variation._random_node, in its order and with its short-circuits.
    if n_functions and (n_terminals == 0 or rng.random() < p_function):
        return functions[rng.integers(0, n_functions)]
    return terminals[rng.integers(0, n_terminals)]


@njit(cache=True, nogil=True)
def subtree_end(arities, start):  # pragma: no cover - compiled
    """One past the last node of the subtree rooted at ``start`` (``Program.subtree_end``)."""
    open_slots, end = 1, start
    while open_slots:
        open_slots += arities[end] - 1
        end += 1
    return end


@njit(cache=True, nogil=True)
def _max(values, begin, end):  # pragma: no cover - compiled
    best = 0
    for i in range(begin, end):
        best = max(best, values[i])
    return best


@njit(cache=True, nogil=True)
def crossovers(rng, codes, constants, offsets, code_arities, parents, operations, first,
               max_depth, max_size, max_retries, p_function, out_codes, out_constants,
               out_offsets, changed):  # pragma: no cover - compiled
    """Make children ``first, first + 1, ...`` until one whose operation is a mutation.

    Child ``k`` of a crossover comes from programs ``parents[2k]`` and ``parents[2k + 1]`` of the
    population (``codes[offsets[i]:offsets[i + 1]]`` is program ``i``); it is written to
    ``out_codes[out_offsets[k]:out_offsets[k + 1]]`` with ``changed[k]`` set, or, when every
    try is refused or the operation is reproduction, nothing is written and ``changed[k]`` stays
    False. Returns the index of the first child left to the caller (a mutation), or the number
    of children.
    """
    longest = 0
    for i in range(offsets.size - 1):
        longest = max(longest, offsets[i + 1] - offsets[i])
    # Per-node arrays of the two parents, twice their longest size: the tail is the stack of
    # the level walk.
    scratch = 2 * longest
    parent_arities, parent_depths = np.empty(scratch, np.int64), np.empty(scratch, np.int64)
    other_arities, other_depths = np.empty(scratch, np.int64), np.empty(scratch, np.int64)
    parent_functions, parent_terminals = np.empty(longest, np.int64), np.empty(longest, np.int64)
    other_functions, other_terminals = np.empty(longest, np.int64), np.empty(longest, np.int64)
    n_children = operations.size
    position = out_offsets[first]
    k = first
    while k < n_children:
        operation = operations[k]
        if operation != CROSSOVER and operation != REPRODUCTION:
            return k
        out_offsets[k + 1] = position
        if operation == REPRODUCTION:
            k += 1
            continue
        parent, other = parents[2 * k], parents[2 * k + 1]
        p_begin, p_end = offsets[parent], offsets[parent + 1]
        o_begin, o_end = offsets[other], offsets[other + 1]
        p_size = p_end - p_begin
        p_functions, p_terminals = _structure(codes, p_begin, p_end, code_arities,
                                              parent_arities, parent_depths, parent_functions,
                                              parent_terminals)
        o_functions, o_terminals = _structure(codes, o_begin, o_end, code_arities,
                                              other_arities, other_depths, other_functions,
                                              other_terminals)
        p_depth = _max(parent_depths, 0, p_size)
        for _ in range(max_retries):
            start = _random_node(rng, parent_functions, p_functions, parent_terminals,
                                 p_terminals, p_function)
            end = subtree_end(parent_arities, start)
            donor_start = _random_node(rng, other_functions, o_functions, other_terminals,
                                       o_terminals, p_function)
            donor_end = subtree_end(other_arities, donor_start)
            donor_depth = (_max(other_depths, donor_start, donor_end)
                           - other_depths[donor_start] + 1)
            if parent_depths[start] - 1 + donor_depth > max_depth:
                continue
            if p_depth > max_depth and max(_max(parent_depths, 0, start),
                                           _max(parent_depths, end, p_size)) > max_depth:
                continue
            size = p_size - (end - start) + donor_end - donor_start
            if max_size >= 0 and size > max_size:
                continue
            at = position
            for i in range(start):
                out_codes[at] = codes[p_begin + i]
                out_constants[at] = constants[p_begin + i]
                at += 1
            for i in range(donor_start, donor_end):
                out_codes[at] = codes[o_begin + i]
                out_constants[at] = constants[o_begin + i]
                at += 1
            for i in range(end, p_size):
                out_codes[at] = codes[p_begin + i]
                out_constants[at] = constants[p_begin + i]
                at += 1
            position = at
            changed[k] = True
            break
        out_offsets[k + 1] = position
        k += 1
    return k


@njit(cache=True, nogil=True)
def _grown(values):  # pragma: no cover - compiled
    """``values`` with room for twice its entries, its own first (the rest are scratch)."""
    # Not np.empty(2 * n, values.dtype) and a slice copy: numba took about 3.5 s longer to
    # compile that, for each dtype, on every first fit without a cache.
    return np.concatenate((values, values))


@njit(cache=True, nogil=True)
def random_tree(rng, depth, full, binary, code_arities, n_features, constant_low,
                constant_high, has_constants, p_function,
                binary_top_levels):  # pragma: no cover - compiled
    """``(codes, constants)`` of :func:`skgp_ehsi.gp.init.random_tree`'s tree, drawn in its
    order: the same tree from the same generator state."""
    n_functions = code_arities.size
    n_choices = n_features + (1 if has_constants else 0)
    codes = np.empty(64, np.int32)
    constants = np.empty(64, np.float64)
    pending = np.empty(64, np.int64)  # levels of nodes still to generate, depth-first
    pending[0] = 1
    n_pending, size = 1, 0
    while n_pending:
        n_pending -= 1
        level = pending[n_pending]
        if size == codes.size:
            codes, constants = _grown(codes), _grown(constants)
        constant = 0.0
        if level <= binary_top_levels and depth > binary_top_levels and binary.size:
            code = binary[rng.integers(0, binary.size)]  # rng.choice(binary)'s draw
        elif level < depth and (full or rng.random() < p_function):
            code = rng.integers(0, n_functions)
        else:
            choice = rng.integers(0, n_choices)  # init.random_terminal
            if choice < n_features:
                code = -2 - choice
            else:
                code = -1
                constant = rng.uniform(constant_low, constant_high)
        codes[size] = code
        constants[size] = constant
        size += 1
        if code >= 0:
            for _ in range(code_arities[code]):
                if n_pending == pending.size:
                    pending = _grown(pending)
                pending[n_pending] = level + 1
                n_pending += 1
    return codes[:size].copy(), constants[:size].copy()
