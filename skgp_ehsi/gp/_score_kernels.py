"""The numba loop of :func:`skgp_ehsi.gp.fitness.score_block`'s fast path: a block of program
outputs scored row by row while each row is in the cache, with numpy's own arithmetic.

numpy sums a contiguous float64 row pairwise (blocks of up to 128 values in eight running sums,
halves above that); :func:`pairwise_sum` is that summation, so every loss, intercept and slope
is the bits numpy's path gives. ``gp.compiled.score_rows`` checks the summation against numpy's
before using it. At module level so that numba's cache keeps it between interpreters.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SSE, MSE, RMSE, R2 = 0, 1, 2, 3


@njit(inline="always")
def _block_sum(a, start, n):  # pragma: no cover - compiled
    """numpy's sum of at most 128 values: eight running sums from eight values on."""
    if n < 8:
        total = 0.0
        for i in range(n):
            total += a[start + i]
        return total
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = 8
    while i < n - n % 8:
        k = start + i
        r0 += a[k]
        r1 += a[k + 1]
        r2 += a[k + 2]
        r3 += a[k + 3]
        r4 += a[k + 4]
        r5 += a[k + 5]
        r6 += a[k + 6]
        r7 += a[k + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        total += a[start + i]
        i += 1
    return total


@njit(cache=True, nogil=True)
def pairwise_sum(a, start, n):  # pragma: no cover - compiled
    """``np.add.reduce(a[start:start + n])``, summed in numpy's order: above 128 values, the
    sum of the two halves (the first a multiple of 8 long), each summed the same way.

    numpy recurses; this walks the same tree with a stack (numba's cache cannot hold a
    recursive function: loading its caller crashed)."""
    if n <= 128:
        return _block_sum(a, start, n)
    # Post-order: a range is split (pushing its sum, its right half, then its left half), a
    # block is summed onto the value stack, a pending sum adds the two values on top.
    starts = np.empty(128, dtype=np.int64)
    lengths = np.empty(128, dtype=np.int64)
    pending = np.empty(128, dtype=np.bool_)
    values = np.empty(128)
    top, n_values = 1, 0
    starts[0], lengths[0], pending[0] = start, n, False
    while top:
        top -= 1
        first, length = starts[top], lengths[top]
        if pending[top]:
            n_values -= 1
            values[n_values - 1] = values[n_values - 1] + values[n_values]
        elif length <= 128:
            values[n_values] = _block_sum(a, first, length)
            n_values += 1
        else:
            half = length // 2
            half -= half % 8
            starts[top], lengths[top], pending[top] = first, length, True
            starts[top + 1], lengths[top + 1], pending[top + 1] = first + half, length - half, False
            starts[top + 2], lengths[top + 2], pending[top + 2] = first, half, False
            top += 3
    return values[0]


@njit(cache=True, nogil=True, error_model="numpy")
def score_rows(outputs, n_rows, y, centred_y, total_weight, mean_y, r2_total, linear_scaling,
               metric, values, intercepts, slopes, totals, work):  # pragma: no cover
    """Loss, intercept, slope and sum of each of the first ``n_rows`` rows of ``outputs``, in
    the order of operations of ``score_block``'s numpy path; ``work`` holds one row."""
    n = outputs.shape[1]
    for p in range(n_rows):
        row = outputs[p]
        total = pairwise_sum(row, 0, n)
        totals[p] = total
        slope, intercept = 1.0, 0.0
        if linear_scaling:
            mean_f = total / total_weight
            for k in range(n):
                centred = row[k] - mean_f
                work[k] = centred * centred
            variance = pairwise_sum(work, 0, n)
            for k in range(n):
                work[k] = (row[k] - mean_f) * centred_y[k]
            covariance = pairwise_sum(work, 0, n)
            slope = covariance / variance
            intercept = mean_y - slope * mean_f
            square = mean_f * mean_f
            floor = square if (square > 1.0 or square != square) else 1.0  # np.maximum
            if not (math.isfinite(variance) and variance > 1e-300 * floor
                    and math.isfinite(slope) and math.isfinite(intercept)):
                slope, intercept = 0.0, mean_y
            for k in range(n):
                residual = y[k] - (row[k] * slope + intercept)
                work[k] = residual * residual
        else:
            for k in range(n):
                residual = y[k] - row[k]
                work[k] = residual * residual
        sse = pairwise_sum(work, 0, n)
        if metric == SSE:
            value = sse
        elif metric == MSE:
            value = sse / total_weight
        elif metric == RMSE:
            value = math.sqrt(sse / total_weight)
        else:
            value = sse if r2_total == 0 else sse / r2_total
        values[p], intercepts[p], slopes[p] = value, intercept, slope
