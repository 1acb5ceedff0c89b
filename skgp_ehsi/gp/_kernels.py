"""The numba loops of the compiled engine, at module level so that numba's cache keeps them
between processes (a closure is compiled again in every process, about 8 s).

Imported only by :mod:`~skgp_ehsi.gp.compiled`, and only when numba is installed. The
constants below are frozen into the machine code; numba recompiles when this file changes.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .primitives import EXP_CLIP, PROTECTION_THRESHOLD

LANES = 256  # samples per block: a stack level is 2 KiB
# Operation codes (leaves are CONSTANT (-1) and features -(i + 2), as in a program's codes).
OPCODE_NAMES = ("add", "sub", "mul", "div", "inv", "neg", "square", "sqrt", "log", "exp", "sin",
                "cos", "tanh", "abs")
_ADD, _SUB, _MUL, _DIV, _INV, _NEG, _SQUARE, _SQRT, _LOG, _EXP, _SIN, _COS, _TANH = range(13)

# tanh in arithmetic the compiler vectorises (the C library's is a call per value, about 15 ns
# on this project's machine, as slow as numpy's own without AVX-512). Below |x| = 0.625, the
# odd rational approximation of Cephes' tanh; above, (1 - e) / (1 + e) with e = exp(-2|x|)
# from Cephes' exp rational on the reduced argument and 2^k from a table; from |x| = 19.5 on,
# tanh is 1 to double precision. Relative error at most 4e-16 (2 ulp), measured against
# numpy's tanh over dense grids in tests/gp/test_compiled.py; NaN, the infinities and the
# signed zeros are kept.
_TANH_P = (-9.64399179425052238628e-1, -9.92877231001918586564e1, -1.61468768441708447952e3)
_TANH_Q = (1.12811678491632931402e2, 2.23548839060100448583e3, 4.84406305325125486048e3)
_EXP_P = (1.26177193074810590878e-4, 3.02994407707441961300e-2, 9.99999999999999999910e-1)
_EXP_Q = (3.00198505138664455042e-6, 2.52448340349684104192e-3, 2.27265548208155028766e-1,
          2.00000000000000000009e0)
_LN2_HIGH, _LN2_LOW = 6.93145751953125e-1, 1.42860682030941723212e-6
_LOG2E = 1.4426950408889634073599
_TANH_SMALL, _TANH_ONE = 0.625, 19.5
_POWERS_OF_HALF = np.array([2.0 ** -k for k in range(64)])
_P0, _P1, _P2 = _TANH_P
_Q0, _Q1, _Q2 = _TANH_Q
_E0, _E1, _E2 = _EXP_P
_F0, _F1, _F2, _F3 = _EXP_Q


@njit(inline="always", error_model="numpy")
def _tanh(v):  # pragma: no cover - compiled
    a = abs(v)
    z = v * v
    small = v + v * z * (((_P0 * z + _P1) * z + _P2) / (((z + _Q0) * z + _Q1) * z + _Q2))
    r = -2.0 * min(a, _TANH_ONE)
    k = np.floor(r * _LOG2E + 0.5)
    f = r - k * _LN2_HIGH - k * _LN2_LOW
    ff = f * f
    px = f * ((_E0 * ff + _E1) * ff + _E2)
    e = (1.0 + 2.0 * (px / ((((_F0 * ff + _F1) * ff + _F2) * ff + _F3) - px)))
    e *= _POWERS_OF_HALF[int(-k)]
    large = (1.0 - e) / (1.0 + e) if a < _TANH_ONE else 1.0
    large = large if v >= 0 else -large
    w = small if a < _TANH_SMALL else large
    return w if (a == a and a != 0.0) else v  # NaN stays NaN, -0.0 stays -0.0


@njit(inline="always", nogil=True, error_model="numpy")
def run(ops, constants, begin, end, rows, first, n, stack):  # pragma: no cover - compiled
    """One program (codes ``begin:end``) on samples ``first:first + n``; the result is
    left in ``stack[0, :n]``."""
    top = 0
    for i in range(end - 1, begin - 1, -1):
        op = ops[i]
        if op == -1:
            value = constants[i]
            for k in range(n):
                stack[top, k] = value
            top += 1
            continue
        if op < -1:
            feature = -op - 2
            for k in range(n):
                stack[top, k] = rows[feature, first + k]
            top += 1
            continue
        if op <= _DIV:
            # Binary: the first argument is on top, the second below it.
            a, b = top - 1, top - 2
            if op == _ADD:
                for k in range(n):
                    stack[b, k] = stack[a, k] + stack[b, k]
            elif op == _SUB:
                for k in range(n):
                    stack[b, k] = stack[a, k] - stack[b, k]
            elif op == _MUL:
                for k in range(n):
                    stack[b, k] = stack[a, k] * stack[b, k]
            else:
                for k in range(n):
                    d = stack[b, k]
                    # "not |d| >= threshold": NaN counts as unsafe, as in numpy's
                    stack[b, k] = stack[a, k] / d if abs(d) >= PROTECTION_THRESHOLD else 1.0
            top -= 1
            continue
        a = top - 1
        if op == _INV:
            for k in range(n):
                d = stack[a, k]
                stack[a, k] = 1.0 / d if abs(d) >= PROTECTION_THRESHOLD else 1.0
        elif op == _NEG:
            for k in range(n):
                stack[a, k] = -stack[a, k]
        elif op == _SQUARE:
            for k in range(n):
                stack[a, k] = stack[a, k] * stack[a, k]
        elif op == _SQRT:
            for k in range(n):
                stack[a, k] = np.sqrt(abs(stack[a, k]))
        elif op == _LOG:
            for k in range(n):
                m = abs(stack[a, k])
                stack[a, k] = np.log(m) if m >= PROTECTION_THRESHOLD else 0.0
        elif op == _EXP:
            for k in range(n):
                x = stack[a, k]
                # "x > clip" keeps NaN, as np.minimum does.
                stack[a, k] = np.exp(EXP_CLIP if x > EXP_CLIP else x)
        elif op == _SIN:
            for k in range(n):
                stack[a, k] = np.sin(stack[a, k])
        elif op == _COS:
            for k in range(n):
                stack[a, k] = np.cos(stack[a, k])
        elif op == _TANH:
            for k in range(n):
                stack[a, k] = _tanh(stack[a, k])
        else:
            for k in range(n):
                stack[a, k] = abs(stack[a, k])

@njit(cache=True, nogil=True, error_model="numpy")
def evaluate_block(ops, constants, starts, rows, out, stack):  # pragma: no cover - compiled
    n_samples = rows.shape[1]
    for p in range(starts.size - 1):
        for first in range(0, n_samples, LANES):
            n = min(LANES, n_samples - first)
            run(ops, constants, starts[p], starts[p + 1], rows, first, n, stack)
            for k in range(n):
                out[p, first + k] = stack[0, k]

@njit(cache=True, nogil=True, error_model="numpy")
def simulate_segments(ops, constants, size, intercept, slope, exogenous, y0, y_lags,
                      derivatives0, active, lower, upper, input_slots, lag_slot,
                      n_features, increment, dt, alpha, stop, hold, outputs, diverged_at,
                      stack):  # pragma: no cover - compiled
    """The stepping loop of :func:`skgp_ehsi.gp.simulation.simulate`, step for step;
    returns False when ``stop`` and a segment diverged."""
    horizon, n_segments = active.shape
    n_derivatives, n_lags = derivatives0.shape[0], y_lags.shape[0]
    y, lags, derivatives = y0.copy(), y_lags.copy(), derivatives0.copy()
    alive = np.ones(n_segments, dtype=np.bool_)
    rows = np.empty((n_features, n_segments))
    following = np.empty(n_segments)
    scaled = slope != 1.0 or intercept != 0.0
    for j in range(horizon):
        rows[0] = y
        for d in range(n_derivatives):
            rows[1 + d] = derivatives[d]
        for e in range(input_slots.size):
            rows[input_slots[e]] = exogenous[j, e]
        for p in range(n_lags):
            rows[lag_slot + p] = lags[p]
        for first in range(0, n_segments, LANES):
            n = min(LANES, n_segments - first)
            run(ops, constants, 0, size, rows, first, n, stack)
            for k in range(n):
                change = stack[0, k]
                if scaled:
                    change = intercept + slope * change
                following[first + k] = y[first + k] + change if increment else change
        for s in range(n_segments):
            on = active[j, s] and alive[s]
            value = following[s]
            if on and hold and not (value >= lower and value <= upper):
                # np.fmin(np.fmax(value, lower), upper): NaN goes to the lower edge.
                following[s] = upper if value > upper else lower
            elif on and not (value >= lower and value <= upper):  # NaN is out too
                if stop:
                    return False
                diverged_at[s] = j
                alive[s] = False
                on = False
            if not on:
                following[s] = y[s]
            # Speed from the output, acceleration from the speed: the training filter.
            old, new = y[s], following[s]
            for d in range(n_derivatives):
                updated = alpha * derivatives[d, s] + (1.0 - alpha) * ((new - old) / dt)
                old, new = derivatives[d, s], updated
                if on:
                    derivatives[d, s] = updated
            for p in range(n_lags - 1, 0, -1):
                lags[p, s] = lags[p - 1, s]
            if n_lags:
                lags[0, s] = y[s]
            y[s] = following[s]
            outputs[j, s] = following[s] if alive[s] else np.nan
    return True
