"""The compiled interpreter: many programs evaluated in one call, without a Python call per node.

An implementation of what :mod:`~skgp_ehsi.gp.evaluate` computes, for the built-in primitives,
with numba (the optional ``fast`` extra, imported only when this engine is asked for). Programs
in the flat prefix encoding are concatenated into one array of operation codes; one compiled
call evaluates a whole block of them, sample block by sample block (a stack of ``LANES``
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

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from .primitives import BUILTIN_PRIMITIVES, FunctionSet
from .program import Program

__all__ = ["CompiledEvaluator", "CompiledTape", "compilable", "is_available", "output_bounds",
           "score_rows", "simulate_segments", "sums_like_numpy", "term_ranges"]

# Operation codes of the compiled interpreter; leaves are CONSTANT (-1) and features -(i + 2),
# as in a program's own codes.
_OPCODES = {name: k for k, name in enumerate(
    ("add", "sub", "mul", "div", "inv", "neg", "square", "sqrt", "log", "exp", "sin", "cos",
     "tanh", "abs", "sat", "deadzone"))}  # the order of _kernels.OPCODE_NAMES (a test checks it)
_LANES = 256  # samples per block, _kernels.LANES


def is_available() -> bool:
    """Is numba installed (the ``fast`` extra)?"""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def compilable(function_set: FunctionSet) -> bool:
    """Are all of ``function_set``'s primitives built-in ones the compiled engine knows?"""
    return _known(function_set)[1] is not None


# Per function set, by identity: its opcode table, or None if it has a custom primitive. A fit
# holds one or two sets, so the cache stays small. Scoring and simulation ask once per program;
# comparing every primitive each time took a fifth as long as the evaluation kernel (cProfile).
_TABLES: dict[int, tuple[FunctionSet, np.ndarray | None]] = {}
_MAX_TABLES = 64


def _known(function_set: FunctionSet) -> tuple[FunctionSet, np.ndarray | None]:
    entry = _TABLES.get(id(function_set))
    if entry is None or entry[0] is not function_set:
        usable = all(BUILTIN_PRIMITIVES.get(p.name) == p and p.name in _OPCODES
                     for p in function_set.primitives)
        if len(_TABLES) >= _MAX_TABLES:
            _TABLES.clear()
        entry = (function_set, np.array([_OPCODES[p.name] for p in function_set.primitives],
                                        dtype=np.int64) if usable else None)
        _TABLES[id(function_set)] = entry
    return entry


def _opcode_table(function_set: FunctionSet) -> np.ndarray:
    """The compiled opcode of each of ``function_set``'s primitives, by its code."""
    table = _known(function_set)[1]
    if table is None:
        raise ValueError("The compiled engine evaluates built-in primitives only; "
                         "this function set has a custom one.")
    return table


def _stack_rows(size: int, n_features: int) -> int:
    return _kernels()[3](size, n_features)  # the work array of _kernels.run


def _operations(program: Program) -> np.ndarray:
    """One program's node codes as compiled opcodes (leaves keep their codes)."""
    codes = program.codes.astype(np.int64)
    functions = codes >= 0
    codes[functions] = _opcode_table(program.function_set)[codes[functions]]
    return codes


@functools.cache
def _kernels():
    """The compiled loops (evaluation, simulation); numba compiles or loads them on first call."""
    from . import _kernels

    return (_kernels.evaluate_block, _kernels.simulate_segments, _kernels.interval_bounds,
            _kernels.stack_rows)


@functools.cache
def _tape_kernels():
    """The compiled forward and reverse passes of :class:`CompiledTape`."""
    from . import _tape_kernels

    return (_tape_kernels.tape_structure, _tape_kernels.tape_forward,
            _tape_kernels.tape_jacobian, _tape_kernels.levenberg_marquardt)


def _kernel():
    return _kernels()[0]


@functools.cache
def _score_kernels():
    from . import _score_kernels

    return _score_kernels


@functools.cache
def sums_like_numpy() -> bool:
    """Does :func:`score_rows`'s pairwise sum give ``np.add.reduce``'s bits with this numpy?
    Checked once per process, on lengths around its block boundaries and beyond 8,192 values
    (with numpy 1.24.4 the sums of 8,193 and more values differ: there the answer is no)."""
    kernels = _score_kernels()
    rng = np.random.default_rng(0)
    # Several arrays per length, of widely spread magnitudes: one sum in another order can
    # still round to the same bits (with numpy 1.24.4 about a third of them did).
    for n in (1, 7, 8, 9, 127, 128, 129, 255, 256, 257, 1000, 2001, 8193, 9000, 16385,
              20001):
        for _ in range(4):
            values = rng.normal(size=n) * 10.0 ** rng.integers(-12, 13, n)
            if kernels.pairwise_sum(values, 0, n) != np.add.reduce(values):
                return False
    return True


def score_rows(outputs: np.ndarray, target: Any, metric: str, linear_scaling: bool
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(losses, intercepts, slopes, row sums)`` of the rows of ``outputs`` against the
    :class:`~skgp_ehsi.gp.fitness.Target` ``target`` for a built-in ``metric`` ("sse", "mse",
    "rmse" or "r2") with unit weights: :func:`skgp_ehsi.gp.fitness.score_block`'s numbers."""
    kernels = _score_kernels()
    n_rows = outputs.shape[0]
    values, intercepts, slopes, totals = (np.empty(n_rows) for _ in range(4))
    kernels.score_rows(
        outputs, n_rows, np.ascontiguousarray(target.y, dtype=np.float64),
        np.ascontiguousarray(target.centred_y, dtype=np.float64), float(target.total_weight),
        float(target.mean_y), float(target.r2_total), bool(linear_scaling),
        {"sse": kernels.SSE, "mse": kernels.MSE, "rmse": kernels.RMSE, "r2": kernels.R2}[metric],
        values, intercepts, slopes, totals, np.empty(outputs.shape[1]))
    return values, intercepts, slopes, totals


@functools.cache
def _term_kernel():
    from ._term_kernels import term_ranges

    return term_ranges


def term_ranges(codes: np.ndarray, arities: np.ndarray, add: int, sub: int, mul: int,
                div: int, max_terms: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`skgp_ehsi.gp._term_kernels.term_ranges`, compiled or loaded on first call."""
    return _term_kernel()(codes, arities, add, sub, mul, div, max_terms)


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
        self._stack = np.empty((0, _LANES))

    def outputs_into(self, programs: Sequence[Program], out: np.ndarray) -> np.ndarray:
        """Write each program's output into the matching row of ``out``; return ``out``.

        Every program's function set must be :func:`compilable`.
        """
        ops, constants, starts = self._encode(programs)
        # A reverse pass over prefix codes holds at most one value per leaf: size bounds the
        # stack without the per-node walk that depth costs on every new program.
        levels = _stack_rows(max((p.size for p in programs), default=1), self.rows.shape[0])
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
            table = _opcode_table(next(iter(sets.values())))
            ops = np.where(functions, table[np.where(functions, codes, 0)], codes)
        else:
            ops = codes.copy()
            for program, start in zip(programs, starts.tolist(), strict=False):
                block = ops[start:start + program.size]
                mask = block >= 0
                block[mask] = _opcode_table(program.function_set)[block[mask]]
        return ops, constants, starts


def simulate_segments(program: Program, intercept: float, slope: float, data: Any,
                      stop_on_divergence: bool, hold_at_band: bool = False,
                      ) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`skgp_ehsi.gp.simulation.simulate` in one compiled call (its layout's derivative
    filter must be :func:`~skgp_ehsi.dynamics.derivative.speed_step`'s recursion,
    ``alpha * v + (1 - alpha) * ((new - old) / dt)``)."""
    layout = data.layout
    ops, constants = _operations(program), program.constants
    horizon, n_segments = data.active.shape
    outputs = np.full((horizon, n_segments), np.nan)
    diverged_at = np.full(n_segments, -1, dtype=np.int64)
    stack = np.empty((_stack_rows(program.size, int(layout.n_features)), _LANES))
    finished = _kernels()[1](
        ops, constants, program.size, float(intercept), float(slope), data.exogenous,
        data.y0, data.y_lags, data.derivatives0, data.active, data.lower, data.upper,
        layout.input_slots, int(layout.lag_slot),
        int(layout.n_features), bool(layout.increment), bool(layout.continuous),
        float(layout.sampling_period),
        float(layout.alpha), bool(stop_on_divergence), bool(hold_at_band), outputs, diverged_at,
        stack)
    return (outputs, diverged_at) if finished else None


def output_bounds(program: Program, lows: np.ndarray, highs: np.ndarray) -> tuple[float, float]:
    """:func:`skgp_ehsi.gp.intervals.output_bounds` in one compiled call, the same bounds bit
    for bit (the same IEEE operations, the C library's functions as Python's ``math`` calls
    them); the program's function set must be :func:`compilable`."""
    low, high = _kernels()[2](_operations(program), program.constants,
                              np.asarray(lows, dtype=np.float64),
                              np.asarray(highs, dtype=np.float64))
    return float(low), float(high)


class CompiledTape:
    """:class:`~skgp_ehsi.gp.evaluate.Tape` in compiled loops: a program's node values on
    fixed rows, recomputed only where they depend on a constant, and their derivatives in
    the constants by one reverse pass. The same interface (``forward``, ``jacobian``,
    ``analytic``); ``tanh`` is the compiled engine's, so the values are those of
    :class:`CompiledEvaluator`. The program's function set must be :func:`compilable`.

    Parameters
    ----------
    program : Program
    rows : ndarray of shape (n_features, n_samples)
    """

    analytic = True

    def __init__(self, program: Program, rows: np.ndarray):
        structure, forward, self._reverse, self._fit = _tape_kernels()
        self._forward = forward
        self._ops = _operations(program)
        self._constants = program.constants.astype(np.float64)
        n = program.size
        self._children = np.empty((n, 2), dtype=np.int64)
        self._depends = np.empty(n, dtype=np.bool_)
        structure(self._ops, self._children, self._depends)
        self._positions = np.flatnonzero(self._ops == -1)
        self._constant_rows = np.full(n, -1, dtype=np.int64)
        self._constant_rows[self._positions] = np.arange(self._positions.size)
        self._rows = np.ascontiguousarray(rows, dtype=np.float64)
        self.n_samples = self._rows.shape[1]
        self._values = np.empty((n, self.n_samples))
        self._adjoint = np.empty((n, self.n_samples))
        forward(self._ops, self._constants, self._children, self._depends, True, self._rows,
                self._values)

    def forward(self, constants: np.ndarray) -> np.ndarray:
        """The output with ``constants`` (prefix order) in place; the array is the tape's own
        and the next call overwrites it."""
        self._constants[self._positions] = constants
        self._forward(self._ops, self._constants, self._children, self._depends, False,
                      self._rows, self._values)
        return self._values[0]

    def jacobian(self) -> np.ndarray:
        """``d output / d constant`` at the last :meth:`forward`, shape (n_constants,
        n_samples)."""
        rows = np.empty((self._positions.size, self.n_samples))
        self._reverse(self._ops, self._children, self._depends, self._constant_rows,
                      self._values, self._adjoint, rows, 0)
        return rows

    def fit(self, y: np.ndarray, root_w: np.ndarray, start: np.ndarray,
            use_linear_scaling: bool, max_nfev: int, initial_damping: float,
            relative_tolerance: float) -> np.ndarray:
        """:func:`skgp_ehsi.gp.lsq.levenberg_marquardt` on ``sqrt(w) (a + b f - y)`` in
        one compiled call: ``theta`` is ``(a, b, constants...)`` with linear scaling, else the
        constants. Returns the best ``theta`` visited; the tape is left at the last trial, so
        call :meth:`forward` before reading it again."""
        return self._fit(self._ops, self._constants, self._children, self._depends,
                         self._constant_rows, self._positions, self._rows,
                         np.ascontiguousarray(y, dtype=np.float64),
                         np.ascontiguousarray(root_w, dtype=np.float64),
                         np.asarray(start, dtype=np.float64), 2 if use_linear_scaling else 0,
                         int(max_nfev), float(initial_damping), float(relative_tolerance),
                         self._values, self._adjoint)
