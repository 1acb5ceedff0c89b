"""The numba loop of :func:`skgp_ehsi.gp.terms.term_bases`: a program's terms found in one call.

It splits and strips the same node ranges in the same order as the Python function, which stays
the reference (``tests/gp/test_term_kernels.py`` compares the two on random programs); the
duplicates are dropped by the caller. At module level so that numba's cache keeps it between
interpreters.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._breeding_kernels import subtree_end

_CONSTANT = -1  # program.CONSTANT


@njit(inline="always")
def _stripped(codes, arities, start, end, mul, div):  # pragma: no cover - compiled
    """The range without the constant factors and divisors at its top."""
    while (codes[start] == mul or codes[start] == div) and end - start > 2:
        middle = subtree_end(arities, start + 1)
        if codes[start] == mul and codes[start + 1] == _CONSTANT:
            start = middle
        elif codes[middle] == _CONSTANT and middle + 1 == end:
            start, end = start + 1, middle
        else:
            break
    return start, end


@njit(cache=True, nogil=True)
def term_ranges(codes, arities, add, sub, mul, div, max_terms):  # pragma: no cover - compiled
    """``(starts, ends)`` of the terms that hold a feature, in prefix order (repeats kept)."""
    n = codes.size
    features_before = np.zeros(n + 1, dtype=np.int64)
    for i in range(n):
        features_before[i + 1] = features_before[i] + (1 if codes[i] <= -2 else 0)
    starts = np.empty(n, dtype=np.int64)
    ends = np.empty(n, dtype=np.int64)
    starts[0], ends[0] = _stripped(codes, arities, 0, n, mul, div)
    n_terms = 1
    n_with_features = 1 if features_before[ends[0]] > features_before[starts[0]] else 0
    while n_with_features < max_terms:
        k = 0
        while k < n_terms and codes[starts[k]] != add and codes[starts[k]] != sub:
            k += 1
        if k == n_terms:
            break
        start, end = starts[k], ends[k]
        middle = subtree_end(arities, start + 1)
        left_start, left_end = _stripped(codes, arities, start + 1, middle, mul, div)
        right_start, right_end = _stripped(codes, arities, middle, end, mul, div)
        for j in range(n_terms, k + 1, -1):  # room for the right half after the left one
            starts[j], ends[j] = starts[j - 1], ends[j - 1]
        starts[k], ends[k] = left_start, left_end
        starts[k + 1], ends[k + 1] = right_start, right_end
        n_terms += 1
        n_with_features += ((features_before[left_end] > features_before[left_start])
                            + (features_before[right_end] > features_before[right_start]) - 1)
    kept = 0
    for k in range(n_terms):
        if features_before[ends[k]] > features_before[starts[k]]:
            starts[kept], ends[kept] = starts[k], ends[k]
            kept += 1
    return starts[:kept], ends[:kept]
