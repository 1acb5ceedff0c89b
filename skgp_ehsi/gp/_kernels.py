"""The numba loops of the compiled engine, at module level so that numba's cache keeps them
between processes (a closure is compiled again in every process, about 8 s).

Imported only by :mod:`~skgp_ehsi.gp.compiled`, and only when numba is installed. The
constants below are frozen into the machine code; numba recompiles when this file changes.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .primitives import EXP_CLIP, PROTECTION_THRESHOLD

LANES = 256  # samples per block: a stack level is 2 KiB
# Operation codes (leaves are CONSTANT (-1) and features -(i + 2), as in a program's codes).
OPCODE_NAMES = ("add", "sub", "mul", "div", "inv", "neg", "square", "sqrt", "log", "exp", "sin",
                "cos", "tanh", "abs", "sat", "deadzone")
(_ADD, _SUB, _MUL, _DIV, _INV, _NEG, _SQUARE, _SQRT, _LOG, _EXP, _SIN, _COS, _TANH, _ABS, _SAT,
 _DEADZONE) = range(16)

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


@njit(inline="always")
def _saturate(v):  # pragma: no cover - compiled
    """np.clip(v, -1, 1): NaN stays NaN (both comparisons are false)."""
    return -1.0 if v < -1.0 else (1.0 if v > 1.0 else v)


def stack_rows(size: int, n_features: int) -> int:
    """Rows of the work array :func:`run` needs for programs of up to ``size`` nodes."""
    return n_features + size + 1


@njit(inline="always", nogil=True)
def copy_features(rows, first, n, work):  # pragma: no cover - compiled
    """Samples ``first:first + n`` of the features into the first rows of ``work``."""
    for f in range(rows.shape[0]):
        for k in range(n):
            work[f, k] = rows[f, first + k]


@njit(inline="always", nogil=True, error_model="numpy")
def _binary(op, first, second, into, n):  # pragma: no cover - compiled
    """``into[:n] = first op second`` for add, sub, mul and the protected div."""
    if op == _ADD:
        for k in range(n):
            into[k] = first[k] + second[k]
    elif op == _SUB:
        for k in range(n):
            into[k] = first[k] - second[k]
    elif op == _MUL:
        for k in range(n):
            into[k] = first[k] * second[k]
    else:
        for k in range(n):
            d = second[k]
            # "not |d| >= threshold": NaN counts as unsafe, as in numpy's
            into[k] = first[k] / d if abs(d) >= PROTECTION_THRESHOLD else 1.0


@njit(cache=True, nogil=True, error_model="numpy")
def run(ops, constants, begin, end, work, n_features, n, slots):  # pragma: no cover - compiled
    """One program (codes ``begin:end``) on ``n`` samples whose features are rows
    ``0:n_features`` of ``work`` (:func:`copy_features`); returns the row holding the result.

    The rows after the features are the stack: level ``L``'s value is computed into row
    ``n_features + L``, and ``slots[L]`` says which row holds it, a feature's own row for a
    feature leaf, which is read where it is instead of copied (a leaf in two is a feature).
    """
    top = 0
    for i in range(end - 1, begin - 1, -1):
        op = ops[i]
        if op == -1:
            row = n_features + top
            value = constants[i]
            for k in range(n):
                work[row, k] = value
            slots[top] = row
            top += 1
            continue
        if op < -1:
            slots[top] = -op - 2
            top += 1
            continue
        if op <= _DIV:
            # Binary: the first argument is on top, the second below it; the result goes to
            # the second's level (a feature's row is never written).
            a, b = slots[top - 1], slots[top - 2]
            out = n_features + top - 2
            slots[top - 2] = out
            # Where the result overwrites the second argument (out == b), one view stands for
            # both, so the compiler knows they are the same row: its overlap check between two
            # views of one row failed, and the loop ran scalar.
            first, into = work[a], work[out]
            if b == out:
                _binary(op, first, into, into, n)
            else:
                _binary(op, first, work[b], into, n)
            top -= 1
            continue
        # Unary: in place, on a copy of the argument if it is a feature's row (loops that
        # read and write one row vectorise; tanh's does not when the rows may overlap).
        a = n_features + top - 1
        feature = slots[top - 1]
        if feature != a:
            for k in range(n):
                work[a, k] = work[feature, k]
            slots[top - 1] = a
        if op == _INV:
            for k in range(n):
                d = work[a, k]
                work[a, k] = 1.0 / d if abs(d) >= PROTECTION_THRESHOLD else 1.0
        elif op == _NEG:
            for k in range(n):
                work[a, k] = -work[a, k]
        elif op == _SQUARE:
            for k in range(n):
                work[a, k] = work[a, k] * work[a, k]
        elif op == _SQRT:
            for k in range(n):
                work[a, k] = np.sqrt(abs(work[a, k]))
        elif op == _LOG:
            for k in range(n):
                m = abs(work[a, k])
                work[a, k] = np.log(m) if m >= PROTECTION_THRESHOLD else 0.0
        elif op == _EXP:
            for k in range(n):
                x = work[a, k]
                # "x > clip" keeps NaN, as np.minimum does.
                work[a, k] = np.exp(EXP_CLIP if x > EXP_CLIP else x)
        elif op == _SIN:
            for k in range(n):
                work[a, k] = np.sin(work[a, k])
        elif op == _COS:
            for k in range(n):
                work[a, k] = np.cos(work[a, k])
        elif op == _TANH:
            for k in range(n):
                work[a, k] = _tanh(work[a, k])
        elif op == _ABS:
            for k in range(n):
                work[a, k] = abs(work[a, k])
        elif op == _SAT:
            for k in range(n):
                work[a, k] = _saturate(work[a, k])
        else:
            for k in range(n):
                x = work[a, k]
                work[a, k] = x - _saturate(x)
    return slots[0]


@njit(cache=True, nogil=True, error_model="numpy")
def evaluate_block(ops, constants, starts, rows, out, stack):  # pragma: no cover - compiled
    """Every program on every sample into ``out``; ``stack`` has :func:`stack_rows` rows."""
    n_features, n_samples = rows.shape
    slots = np.empty(stack.shape[0], dtype=np.int64)
    # Sample block by sample block, every program on it: the block's features are copied
    # once for the whole population.
    for first in range(0, n_samples, LANES):
        n = min(LANES, n_samples - first)
        copy_features(rows, first, n, stack)
        for p in range(starts.size - 1):
            row = run(ops, constants, starts[p], starts[p + 1], stack, n_features, n, slots)
            for k in range(n):
                out[p, first + k] = stack[row, k]

@njit(cache=True, nogil=True, error_model="numpy")
def simulate_segments(ops, constants, size, intercept, slope, exogenous, y0, y_lags,
                      derivatives0, active, lower, upper, input_slots, lag_slot,
                      n_features, increment, continuous, dt, alpha, stop, hold, outputs,
                      diverged_at, stack):  # pragma: no cover - compiled
    """The stepping loop of :func:`skgp_ehsi.gp.simulation.step_segments` for a program, step
    for step; returns False when ``stop`` and a segment diverged."""
    horizon, n_segments = active.shape
    n_derivatives, n_lags = derivatives0.shape[0], y_lags.shape[0]
    y, lags, derivatives = y0.copy(), y_lags.copy(), derivatives0.copy()
    alive = np.ones(n_segments, dtype=np.bool_)
    rows = np.empty((n_features, n_segments))
    slots = np.empty(stack.shape[0], dtype=np.int64)
    following = np.empty(n_segments)
    updates = np.empty(n_derivatives)
    integrated = np.empty((n_derivatives, n_segments))  # a continuous model's new states
    n_stages = 4 if continuous else 0  # the Runge-Kutta stages' work arrays, made once
    base = np.empty((n_derivatives + 1, n_segments if continuous else 0))
    trial = np.empty_like(base)
    slopes = np.empty((n_stages, n_derivatives + 1, base.shape[1]))
    for j in range(horizon):
        # Element by element: a row assignment (rows[0] = y) makes numba compile its
        # shape-mismatch message, seconds of every first fit without a cache.
        for s in range(n_segments):
            rows[0, s] = y[s]
            for d in range(n_derivatives):
                rows[1 + d, s] = derivatives[d, s]
            for e in range(input_slots.size):
                rows[input_slots[e], s] = exogenous[j, e, s]
            for p in range(n_lags):
                rows[lag_slot + p, s] = lags[p, s]
        if continuous:
            _runge_kutta_step(ops, constants, size, intercept, slope, rows, y, derivatives, dt,
                              following, integrated, stack, slots, base, trial, slopes)
        else:
            _scaled_values(ops, constants, size, intercept, slope, rows, stack, slots,
                           following)
            if increment:
                for s in range(n_segments):
                    following[s] = y[s] + following[s]
        for s in range(n_segments):
            on = active[j, s] and alive[s]
            value = following[s]
            inside = value >= lower and value <= upper  # NaN is out too
            if on and hold and not inside:
                # np.fmin(np.fmax(value, lower), upper): NaN goes to the lower edge.
                following[s] = upper if value > upper else lower
                inside = True
            # Speed from the output, acceleration from the speed: the training filter. A
            # state that overflows ends the segment, as the output leaving the band does.
            old, new = y[s], following[s]
            finite = True
            for d in range(n_derivatives):
                if continuous:
                    updated = integrated[d, s]
                else:
                    updated = alpha * derivatives[d, s] + (1.0 - alpha) * ((new - old) / dt)
                old, new = derivatives[d, s], updated
                updates[d] = updated
                finite = finite and np.isfinite(updated)
            if on and not (inside and finite):
                if stop:
                    return False
                diverged_at[s] = j
                alive[s] = False
                on = False
            if on:
                for d in range(n_derivatives):
                    derivatives[d, s] = updates[d]
            else:
                following[s] = y[s]
            for p in range(n_lags - 1, 0, -1):
                lags[p, s] = lags[p - 1, s]
            if n_lags:
                lags[0, s] = y[s]
            y[s] = following[s]
            outputs[j, s] = following[s] if alive[s] else np.nan
    return True


@njit(inline="always", nogil=True, error_model="numpy")
def _scaled_values(ops, constants, size, intercept, slope, rows, stack, slots,
                   out):  # pragma: no cover - compiled
    """``intercept + slope * program`` on every column of ``rows``, into ``out``."""
    scaled = slope != 1.0 or intercept != 0.0
    for first in range(0, out.size, LANES):
        n = min(LANES, out.size - first)
        copy_features(rows, first, n, stack)
        row = run(ops, constants, 0, size, stack, rows.shape[0], n, slots)
        for k in range(n):
            change = stack[row, k]
            if scaled:
                change = intercept + slope * change
            out[first + k] = change


@njit(cache=True, nogil=True, error_model="numpy")
def _runge_kutta_step(ops, constants, size, intercept, slope, rows, y, derivatives, dt,
                      following, integrated, stack, slots, base, trial,
                      slopes):  # pragma: no cover - compiled
    """``skgp_ehsi.gp.simulation._runge_kutta_step``, the same operations in the same order:
    the state ``(y, y', ..., y^(n))`` one period on, the program giving ``y^(n+1)``;
    ``base``, ``trial`` and ``slopes`` are work arrays."""
    n_derivatives, n_segments = derivatives.shape
    n_states = n_derivatives + 1
    for s in range(n_segments):
        base[0, s] = y[s]
        for d in range(n_derivatives):
            base[1 + d, s] = derivatives[d, s]
    for stage in range(4):
        step = 0.0 if stage == 0 else (0.5 * dt if stage < 3 else dt)
        for i in range(n_states):
            for s in range(n_segments):
                value = base[i, s] if stage == 0 else base[i, s] + step * slopes[stage - 1, i, s]
                trial[i, s] = value
                rows[i, s] = value
        _scaled_values(ops, constants, size, intercept, slope, rows, stack, slots,
                       slopes[stage, n_derivatives])
        for i in range(n_derivatives):
            for s in range(n_segments):
                slopes[stage, i, s] = trial[i + 1, s]
    sixth = dt / 6.0
    for s in range(n_segments):
        for i in range(n_states):
            value = base[i, s] + sixth * (slopes[0, i, s] + 2.0 * slopes[1, i, s]
                                          + 2.0 * slopes[2, i, s] + slopes[3, i, s])
            if i == 0:
                following[s] = value
            else:
                integrated[i - 1, s] = value


# -- interval bounds (skgp_ehsi.gp.intervals.output_bounds, compiled) --------------------------
# The C library's sqrt, log, exp and tanh, as Python's math module calls them. Python's
# min(a, b) is a unless b < a, and max(a, b) is a unless b > a: with a NaN the
# argument order decides, so the helpers below keep it, and the bounds agree bit for bit.


@njit(inline="always")
def _min(a, b):  # pragma: no cover - compiled
    return b if b < a else a


@njit(inline="always")
def _max(a, b):  # pragma: no cover - compiled
    return b if b > a else a


@njit(inline="always")
def _product_bounds(a0, a1, b0, b1):  # pragma: no cover - compiled
    p0, p1, p2, p3 = a0 * b0, a0 * b1, a1 * b0, a1 * b1
    low = _min(_min(_min(p0, p1), p2), p3)
    high = _max(_max(_max(p0, p1), p2), p3)
    if np.isnan(low) or np.isnan(high):
        return -np.inf, np.inf
    return low, high


@njit(inline="always")
def _square_bounds(low, high):  # pragma: no cover - compiled
    if low <= 0.0 <= high:
        return 0.0, _max(low * low, high * high)
    return _checked(_min(low * low, high * high), _max(low * low, high * high))


@njit(inline="always")
def _magnitude_bounds(low, high):  # pragma: no cover - compiled
    if low <= 0.0 <= high:
        return 0.0, _max(-low, high)
    return _min(abs(low), abs(high)), _max(abs(low), abs(high))


@njit(inline="always")
def _quotient_bounds(a0, a1, low, high):  # pragma: no cover - compiled
    if high < PROTECTION_THRESHOLD and low > -PROTECTION_THRESHOLD:
        return 1.0, 1.0
    if low <= 0.0 <= high:
        return -np.inf, np.inf
    q0, q1 = _product_bounds(a0, a1, 1.0 / high, 1.0 / low)
    if low < PROTECTION_THRESHOLD and high > -PROTECTION_THRESHOLD:
        return _min(q0, 1.0), _max(q1, 1.0)
    return q0, q1


@njit(inline="always")
def _checked(low, high):  # pragma: no cover - compiled
    if np.isnan(low) or np.isnan(high):
        return -np.inf, np.inf
    return low, high


@njit(inline="always")
def _same_subtrees(ops, constants, a_start, a_end, b_start, b_end):  # pragma: no cover
    if a_end - a_start != b_end - b_start:
        return False
    for k in range(a_end - a_start):
        if ops[a_start + k] != ops[b_start + k]:
            return False
        if constants[a_start + k] != constants[b_start + k]:
            return False
    return True


@njit(cache=True, nogil=True, error_model="numpy")
def interval_bounds(ops, constants, lows, highs):  # pragma: no cover - compiled
    """``(low, high)`` of one program's output on the box, by the rules of gp.intervals."""
    n = ops.size
    low_stack, high_stack = np.empty(n), np.empty(n)
    starts, ends = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    top = 0
    for i in range(n - 1, -1, -1):
        op = ops[i]
        if op < 0:
            if op == -1:
                low, high = constants[i], constants[i]
            else:
                low, high = lows[-op - 2], highs[-op - 2]
            low_stack[top], high_stack[top] = low, high
            starts[top], ends[top] = i, i + 1
            top += 1
            continue
        a = top - 1  # the first argument is on top
        a0, a1 = low_stack[a], high_stack[a]
        finite = np.isfinite(a0) and np.isfinite(a1)
        if op <= _DIV:
            b = top - 2
            b0, b1 = low_stack[b], high_stack[b]
            end = ends[b]
            top -= 2
            if not (finite and np.isfinite(b0) and np.isfinite(b1)):
                low, high = -np.inf, np.inf
            elif op != _ADD and _same_subtrees(ops, constants, starts[a], ends[a], starts[b],
                                               ends[b]):
                if op == _SUB:
                    low, high = 0.0, 0.0
                elif op == _DIV:
                    low, high = 1.0, 1.0
                else:  # a * a
                    low, high = _square_bounds(a0, a1)
            elif op == _ADD:
                low, high = _checked(a0 + b0, a1 + b1)
            elif op == _SUB:
                low, high = _checked(a0 - b1, a1 - b0)
            elif op == _MUL:
                low, high = _product_bounds(a0, a1, b0, b1)
            else:
                low, high = _quotient_bounds(a0, a1, b0, b1)
        else:
            end = ends[a]
            top -= 1
            if not finite:
                low, high = -np.inf, np.inf
            elif op == _INV:
                low, high = _quotient_bounds(1.0, 1.0, a0, a1)
            elif op == _NEG:
                low, high = -a1, -a0
            elif op == _SQUARE:
                low, high = _square_bounds(a0, a1)
            elif op == _SQRT:
                m0, m1 = _magnitude_bounds(a0, a1)
                low, high = math.sqrt(m0), math.sqrt(m1)
            elif op == _LOG:
                m0, m1 = _magnitude_bounds(a0, a1)
                if m0 <= 0.0:
                    low, high = -np.inf, np.inf
                elif m1 < PROTECTION_THRESHOLD:
                    low, high = 0.0, 0.0
                else:
                    low, high = math.log(_max(m0, PROTECTION_THRESHOLD)), math.log(m1)
                    if m0 < PROTECTION_THRESHOLD:
                        low, high = _min(low, 0.0), _max(high, 0.0)
            elif op == _EXP:
                low, high = _checked(math.exp(_min(a0, EXP_CLIP)), math.exp(_min(a1, EXP_CLIP)))
            elif _SIN <= op <= _COS:
                low, high = -1.0, 1.0
            elif op == _TANH:
                low, high = _checked(math.tanh(a0), math.tanh(a1))
            elif op == _ABS:
                low, high = _magnitude_bounds(a0, a1)
            elif op == _SAT:
                low, high = _saturate(a0), _saturate(a1)
            else:
                low, high = a0 - _saturate(a0), a1 - _saturate(a1)
        low_stack[top], high_stack[top] = low, high
        starts[top], ends[top] = i, end
        top += 1
    return low_stack[0], high_stack[0]
