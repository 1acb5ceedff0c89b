"""The compiled interpreter: many programs evaluated in one call, without a Python call per node.

An implementation of what :mod:`~skgp_ehsi.gp.evaluate` computes, for the built-in primitives,
with numba (the optional ``fast`` extra, imported only when this engine is asked for). Programs
in the flat prefix encoding are concatenated into one array of operation codes; one compiled
call evaluates a whole block of them, sample block by sample block (a stack of ``_LANES``
values per level stays in the L1 cache), with the protected rules of
:mod:`~skgp_ehsi.gp.primitives`; :func:`simulate_segments` runs a simulation-error fit's whole
stepping loop (:func:`skgp_ehsi.gp.simulation.simulate`) in one call. Floating-point faults
give non-finite values, as in the numpy engine, never a warning or an exception.

The numpy engine stays the reference: the arithmetic is the same IEEE operations in the same
order; ``tanh`` is a vectorisable approximation within 2 ulp of numpy's, and the other
transcendental functions are the C library's, which may differ from numpy's own in the last
bit (``tests/gp/test_compiled.py`` bounds the difference at 1e-12 relative, except where a
program amplifies those last bits, and checks the stepping loop bit for bit without them).
Programs with a custom primitive are left to the numpy engine by the caller
(:func:`compilable`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .primitives import BUILTIN_PRIMITIVES, EXP_CLIP, PROTECTION_THRESHOLD, FunctionSet
from .program import Program

__all__ = ["CompiledEvaluator", "compilable", "is_available", "simulate_segments"]

# Operation codes of the compiled interpreter; leaves are CONSTANT (-1) and features -(i + 2),
# as in a program's own codes.
_OPCODES = {name: k for k, name in enumerate(
    ("add", "sub", "mul", "div", "inv", "neg", "square", "sqrt", "log", "exp", "sin", "cos",
     "tanh", "abs"))}
_LANES = 256  # samples per block: a stack level is 2 KiB


def is_available() -> bool:
    """Is numba installed (the ``fast`` extra)?"""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def compilable(function_set: FunctionSet) -> bool:
    """Are all of ``function_set``'s primitives built-in ones the compiled engine knows?"""
    return all(BUILTIN_PRIMITIVES.get(p.name) == p and p.name in _OPCODES
               for p in function_set.primitives)


def _opcode_table(function_set: FunctionSet) -> np.ndarray:
    return np.array([_OPCODES[p.name] for p in function_set.primitives], dtype=np.int64)


_KERNEL = None


def _kernels():
    """The compiled loops (evaluation, simulation), built or loaded from numba's cache once."""
    global _KERNEL
    if _KERNEL is None:
        _KERNEL = _build_kernel()
    return _KERNEL


def _kernel():
    return _kernels()[0]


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


def _build_tanh():
    from numba import njit

    p0, p1, p2 = _TANH_P
    q0, q1, q2 = _TANH_Q
    e0, e1, e2 = _EXP_P
    f0, f1, f2, f3 = _EXP_Q
    high, low, log2e, small_limit, one_limit = (_LN2_HIGH, _LN2_LOW, _LOG2E, _TANH_SMALL,
                                                _TANH_ONE)
    powers = _POWERS_OF_HALF

    @njit(inline="always", error_model="numpy")
    def tanh(v):  # pragma: no cover - compiled
        a = abs(v)
        z = v * v
        small = v + v * z * (((p0 * z + p1) * z + p2) / (((z + q0) * z + q1) * z + q2))
        r = -2.0 * min(a, one_limit)
        k = np.floor(r * log2e + 0.5)
        f = r - k * high - k * low
        ff = f * f
        px = f * ((e0 * ff + e1) * ff + e2)
        e = (1.0 + 2.0 * (px / ((((f0 * ff + f1) * ff + f2) * ff + f3) - px))) * powers[int(-k)]
        large = (1.0 - e) / (1.0 + e) if a < one_limit else 1.0
        large = large if v >= 0 else -large
        w = small if a < small_limit else large
        return w if (a == a and a != 0.0) else v  # NaN stays NaN, -0.0 stays -0.0

    return tanh


def _build_kernel():
    from numba import njit

    _tanh = _build_tanh()
    threshold, clip, lanes = PROTECTION_THRESHOLD, EXP_CLIP, _LANES
    add, sub, mul, div, inv, neg, square, sqrt, log, exp, sin, cos, tanh, _ = range(14)  # abs last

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
            if op <= div:
                # Binary: the first argument is on top, the second below it.
                a, b = top - 1, top - 2
                if op == add:
                    for k in range(n):
                        stack[b, k] = stack[a, k] + stack[b, k]
                elif op == sub:
                    for k in range(n):
                        stack[b, k] = stack[a, k] - stack[b, k]
                elif op == mul:
                    for k in range(n):
                        stack[b, k] = stack[a, k] * stack[b, k]
                else:
                    for k in range(n):
                        d = stack[b, k]
                        # "not |d| >= threshold": NaN counts as unsafe, as in numpy's
                        stack[b, k] = stack[a, k] / d if abs(d) >= threshold else 1.0
                top -= 1
                continue
            a = top - 1
            if op == inv:
                for k in range(n):
                    d = stack[a, k]
                    stack[a, k] = 1.0 / d if abs(d) >= threshold else 1.0
            elif op == neg:
                for k in range(n):
                    stack[a, k] = -stack[a, k]
            elif op == square:
                for k in range(n):
                    stack[a, k] = stack[a, k] * stack[a, k]
            elif op == sqrt:
                for k in range(n):
                    stack[a, k] = np.sqrt(abs(stack[a, k]))
            elif op == log:
                for k in range(n):
                    m = abs(stack[a, k])
                    stack[a, k] = np.log(m) if m >= threshold else 0.0
            elif op == exp:
                for k in range(n):
                    x = stack[a, k]
                    # "x > clip" keeps NaN, as np.minimum does.
                    stack[a, k] = np.exp(clip if x > clip else x)
            elif op == sin:
                for k in range(n):
                    stack[a, k] = np.sin(stack[a, k])
            elif op == cos:
                for k in range(n):
                    stack[a, k] = np.cos(stack[a, k])
            elif op == tanh:
                for k in range(n):
                    stack[a, k] = _tanh(stack[a, k])
            else:
                for k in range(n):
                    stack[a, k] = abs(stack[a, k])

    @njit(cache=True, nogil=True, error_model="numpy")
    def evaluate_block(ops, constants, starts, rows, out, stack):  # pragma: no cover - compiled
        n_samples = rows.shape[1]
        for p in range(starts.size - 1):
            for first in range(0, n_samples, lanes):
                n = min(lanes, n_samples - first)
                run(ops, constants, starts[p], starts[p + 1], rows, first, n, stack)
                for k in range(n):
                    out[p, first + k] = stack[0, k]

    @njit(cache=True, nogil=True, error_model="numpy")
    def simulate_segments(ops, constants, size, intercept, slope, exogenous, y0, y_lags,
                          derivatives0, active, lower, upper, input_slots, lag_slot,
                          n_features, increment, dt, alpha, stop, outputs, diverged_at,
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
            for first in range(0, n_segments, lanes):
                n = min(lanes, n_segments - first)
                run(ops, constants, 0, size, rows, first, n, stack)
                for k in range(n):
                    change = stack[0, k]
                    if scaled:
                        change = intercept + slope * change
                    following[first + k] = y[first + k] + change if increment else change
            for s in range(n_segments):
                on = active[j, s] and alive[s]
                value = following[s]
                if on and not (value >= lower and value <= upper):  # NaN is out too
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

    return evaluate_block, simulate_segments


class CompiledEvaluator:
    """Evaluates blocks of programs on fixed feature rows in one compiled call each.

    Parameters
    ----------
    rows : ndarray of shape (n_features, n_samples)
        Inputs as returned by :func:`~skgp_ehsi.gp.evaluate.feature_rows`.

    Raises
    ------
    ImportError
        If numba is not installed, naming the extra that brings it.
    """

    def __init__(self, rows: np.ndarray):
        if not is_available():
            raise ImportError("The compiled engine needs numba (the optional 'fast' extra).")
        self.rows = np.ascontiguousarray(np.asarray(rows, dtype=np.float64))
        self._tables: dict = {}
        self._stack = np.empty((0, _LANES))

    def outputs_into(self, programs: Sequence[Program], out: np.ndarray) -> np.ndarray:
        """Write each program's output into the matching row of ``out``; return ``out``.

        Every program's function set must be :func:`compilable`.
        """
        ops, constants, starts = self._encode(programs)
        # A reverse pass over prefix codes holds at most depth + 1 values (with a margin).
        levels = max((p.depth for p in programs), default=1) + 2
        if self._stack.shape[0] < levels:
            self._stack = np.empty((levels, _LANES))
        _kernel()(ops, constants, starts, self.rows, out, self._stack)
        return out

    def output(self, program: Program) -> np.ndarray:
        """One program's output, a new array."""
        return self.outputs_into([program], np.empty((1, self.rows.shape[1])))[0]

    def _encode(self, programs: Sequence[Program]):
        """One array of operation codes and one of constants for all ``programs``."""
        starts = np.zeros(len(programs) + 1, dtype=np.int64)
        np.cumsum([p.size for p in programs], out=starts[1:])
        codes = np.concatenate([p.codes for p in programs]).astype(np.int64)
        # A program's constants array holds 0 at every node that is not a constant.
        constants = np.concatenate([p.constants for p in programs])
        sets = {id(p.function_set): p.function_set for p in programs}
        functions = codes >= 0
        if len(sets) == 1:  # the usual case: one population, one library
            table = self._table(next(iter(sets.values())))
            ops = np.where(functions, table[np.where(functions, codes, 0)], codes)
        else:
            ops = codes.copy()
            for program, start in zip(programs, starts.tolist(), strict=False):
                block = ops[start:start + program.size]
                mask = block >= 0
                block[mask] = self._table(program.function_set)[block[mask]]
        return ops, constants, starts

    def _table(self, function_set: FunctionSet) -> np.ndarray:
        table = self._tables.get(id(function_set))
        if table is None or table[0] is not function_set:
            if not compilable(function_set):
                raise ValueError("The compiled engine evaluates built-in primitives only; "
                                 "this function set has a custom one.")
            table = (function_set, _opcode_table(function_set))
            self._tables[id(function_set)] = table
        return table[1]


def simulate_segments(program: Program, intercept: float, slope: float, data: Any,
                      stop_on_divergence: bool) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`skgp_ehsi.gp.simulation.simulate` in one compiled call (its layout's derivative
    filter must be :func:`~skgp_ehsi.dynamics.derivative.speed_step`'s recursion,
    ``alpha * v + (1 - alpha) * ((new - old) / dt)``)."""
    layout = data.layout
    evaluator = CompiledEvaluator(np.empty((layout.n_features, 1)))
    ops, constants, _ = evaluator._encode([program])
    horizon, n_segments = data.active.shape
    outputs = np.full((horizon, n_segments), np.nan)
    diverged_at = np.full(n_segments, -1, dtype=np.int64)
    stack = np.empty((program.depth + 2, _LANES))
    finished = _kernels()[1](
        ops, constants, program.size, float(intercept), float(slope), data.exogenous,
        data.y0, data.y_lags, data.derivatives0, data.active, data.lower, data.upper,
        np.asarray(layout._input_slots, dtype=np.int64), int(layout._lag_slot),
        int(layout.n_features), bool(layout.increment), float(layout.sampling_period),
        float(layout.alpha), bool(stop_on_divergence), outputs, diverged_at, stack)
    return (outputs, diverged_at) if finished else None
