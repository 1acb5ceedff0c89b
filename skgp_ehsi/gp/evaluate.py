"""The interpreter: the one place that turns programs into outputs (the hot path).

Evaluation is a single reverse pass over the prefix codes with a stack. Every intermediate result
is written into a work buffer of an :class:`Evaluator`'s pool and buffers go back to the pool as
soon as they are consumed, so one evaluation holds at most ``depth + 1`` buffers: memory is of
order ``max_depth x n_samples`` per worker, and a long run allocates almost nothing. Built-in
primitives run as in-place kernels (``out=``) that give the same numbers as their definitions in
:mod:`~skgp_ehsi.gp.primitives`; custom primitives are called as they are. Constants stay Python
floats until an operation broadcasts them. Floating-point faults (overflow, 0/0) are silenced
here and surface as non-finite outputs, which the fitness ranks worst.

The Jacobian with respect to the constants, for the constant optimiser, is computed in reverse
mode (one forward pass that keeps every node's value, one backward pass of adjoints), so its cost
does not grow with the number of constants.
"""

from __future__ import annotations

import threading

import numpy as np

from . import primitives as _p
from .program import CONSTANT, Program

__all__ = [
    "Evaluator",
    "Tape",
    "evaluate",
    "evaluate_with_jacobian",
    "feature_rows",
]

_SCALAR, _BORROWED, _OWNED = 0, 1, 2  # what a stack entry is: float, view of X, pool buffer
_ON_FLOATS, _BY_KERNEL, _BY_FUNCTION = 0, 1, 2  # how a Tape computes a node


def feature_rows(X: np.ndarray) -> np.ndarray:
    """``X`` (n_samples, n_features) as contiguous feature rows, the layout evaluation reads."""
    return np.ascontiguousarray(np.asarray(X, dtype=np.float64).T)


class Evaluator:
    """Evaluates programs on fixed feature rows, reusing a pool of work buffers.

    Parameters
    ----------
    rows : ndarray of shape (n_features, n_samples)
        Inputs as returned by :func:`feature_rows`.

    Notes
    -----
    Not thread-safe: each worker makes its own. An array returned by :meth:`output` comes out of
    the pool and belongs to the caller, who may hand it back with :meth:`release`.

    Examples
    --------
    >>> import numpy as np
    >>> from skgp_ehsi.gp.parse import parse
    >>> evaluator = Evaluator(feature_rows(np.array([[1.0, 2.0], [3.0, 4.0]])))
    >>> evaluator.output(parse("x0 * x1 + 1.5"))
    array([ 3.5, 13.5])
    """

    def __init__(self, rows: np.ndarray):
        self.rows = rows
        # A plain ndarray view: joblib hands workers large arrays as np.memmap, a subclass
        # whose hooks run on every ufunc call and made parallel scoring 2-3x slower per node.
        plain = np.asarray(rows)
        self.n_samples = int(plain.shape[1])
        self._features = [plain[i] for i in range(plain.shape[0])]
        self._free: list[np.ndarray] = []
        self._scratch = np.empty(self.n_samples)
        self._mask = np.empty(self.n_samples, dtype=bool)
        self._tables: dict = {}
        builtin = _p.BUILTIN_PRIMITIVES
        self._fast = {
            builtin["div"].function: self._div,
            builtin["inv"].function: self._inv,
            builtin["sqrt"].function: self._sqrt,
            builtin["log"].function: self._log,
            builtin["exp"].function: self._exp,
            builtin["square"].function: self._square,
        }

    # -- buffers -----------------------------------------------------------------------------
    def buffer(self) -> np.ndarray:
        """A work array of ``n_samples`` floats from the pool (contents undefined)."""
        return self._free.pop() if self._free else np.empty(self.n_samples)

    def release(self, array: np.ndarray) -> None:
        """Give an array obtained from this evaluator back to the pool."""
        self._free.append(array)

    # -- in-place kernels with the protected rules of primitives.py ----------------------------
    def _unsafe(self, b) -> np.ndarray:
        # "not |b| >= threshold", so NaN counts as unsafe exactly as in the reference kernels.
        np.abs(b, self._scratch)
        np.greater_equal(self._scratch, _p.PROTECTION_THRESHOLD, self._mask)
        return np.logical_not(self._mask, self._mask)

    def _div(self, a, b, out):
        if b.__class__ is float:
            if abs(b) >= _p.PROTECTION_THRESHOLD:
                return np.divide(a, b, out)
            out.fill(1.0)
            return out
        unsafe = self._unsafe(b)
        np.divide(a, b, out)
        np.copyto(out, 1.0, where=unsafe)
        return out

    def _inv(self, a, out):
        return self._div(1.0, a, out)

    def _sqrt(self, a, out):
        np.abs(a, out)
        return np.sqrt(out, out)

    def _log(self, a, out):
        np.abs(a, out)
        np.greater_equal(out, _p.PROTECTION_THRESHOLD, self._mask)
        np.logical_not(self._mask, self._mask)
        np.log(out, out)
        np.copyto(out, 0.0, where=self._mask)
        return out

    def _exp(self, a, out):
        np.minimum(a, _p.EXP_CLIP, out=out)
        return np.exp(out, out)

    def _square(self, a, out):
        return np.multiply(a, a, out)

    def _table(self, function_set) -> list:
        """Per code: ``(arity, in-place kernel or None, reference function)``."""
        table = self._tables.get(id(function_set))
        if table is None or table[0] is not function_set:
            rows = []
            for primitive in function_set.primitives:
                function = _p.on_arrays(primitive.function)
                if isinstance(function, np.ufunc) and function.nin == primitive.arity:
                    kernel = function  # ufuncs take ``out``, as the in-place kernels below do
                else:
                    kernel = self._fast.get(function)
                rows.append((primitive.arity, kernel, function))
            table = (function_set, rows)
            self._tables[id(function_set)] = table
        return table[1]

    # -- evaluation --------------------------------------------------------------------------
    def _custom(self, function, args) -> np.ndarray:
        out = self.buffer()
        # Copied into a pool buffer: a user's function may return one of its inputs.
        np.copyto(out, np.broadcast_to(np.asarray(function(*args), dtype=np.float64), out.shape))
        return out

    def _run(self, program: Program):
        """The root's value and kind (scalar, borrowed feature row, or owned buffer)."""
        codes = program.codes.tolist()
        constants = program.constants
        table = self._table(program.function_set)
        features = self._features
        stack: list = []
        kinds: list[int] = []
        push, pop, kpush, kpop = stack.append, stack.pop, kinds.append, kinds.pop
        release = self._free.append
        for i in range(len(codes) - 1, -1, -1):
            code = codes[i]
            if code == CONSTANT:
                push(float(constants[i]))
                kpush(_SCALAR)
                continue
            if code < 0:
                push(features[-code - 2])
                kpush(_BORROWED)
                continue
            arity, kernel, function = table[code]
            if arity == 2:
                a, ka = pop(), kpop()
                b, kb = stack[-1], kinds[-1]
                if ka == _SCALAR and kb == _SCALAR:
                    stack[-1] = float(function(a, b))
                    continue
                if kernel is None:
                    out = self._custom(function, (a, b))
                else:
                    out = a if ka == _OWNED else b if kb == _OWNED else self.buffer()
                    kernel(a, b, out=out)
                if ka == _OWNED and out is not a:
                    release(a)
                if kb == _OWNED and out is not b:
                    release(b)
                stack[-1] = out
                kinds[-1] = _OWNED
            elif arity == 1:
                a, ka = stack[-1], kinds[-1]
                if ka == _SCALAR:
                    stack[-1] = float(function(a))
                    continue
                if kernel is None:
                    out = self._custom(function, (a,))
                    if ka == _OWNED:
                        release(a)
                else:
                    out = a if ka == _OWNED else self.buffer()
                    kernel(a, out=out)
                stack[-1] = out
                kinds[-1] = _OWNED
            else:
                args = [pop() for _ in range(arity)]
                arg_kinds = [kpop() for _ in range(arity)]
                if all(k == _SCALAR for k in arg_kinds):
                    push(float(function(*args)))
                    kpush(_SCALAR)
                    continue
                push(self._custom(function, args))
                kpush(_OWNED)
                for arg, kind in zip(args, arg_kinds, strict=True):
                    if kind == _OWNED:
                        release(arg)
        return stack[0], kinds[0]

    def output(self, program: Program) -> np.ndarray:
        """Output of ``program``, shape (n_samples,); it may hold inf or NaN."""
        with np.errstate(all="ignore"):
            return self.output_unguarded(program)

    def output_unguarded(self, program: Program) -> np.ndarray:
        """:meth:`output` for a caller that already holds ``np.errstate(all="ignore")``
        (entering it costs about as much as a small node)."""
        value, kind = self._run(program)
        if kind == _OWNED:
            return value
        out = self.buffer()
        # A constant program broadcasts; a bare feature is copied, never a view into X.
        np.copyto(out, value)
        return out


_local = threading.local()


def _evaluator_for(rows: np.ndarray) -> Evaluator:
    # Callers such as the free-run simulator evaluate again and again on one rows array (whose
    # values they overwrite in place): keep that array's evaluator, one per thread, so the
    # kernel table and scratch arrays are built once.
    evaluator = getattr(_local, "evaluator", None)
    if evaluator is None or evaluator.rows is not rows:
        evaluator = Evaluator(rows)
        _local.evaluator = evaluator
    return evaluator


def evaluate(program: Program, rows: np.ndarray) -> np.ndarray:
    """Output of ``program`` on feature rows ``rows`` (n_features, n_samples).

    Returns a new float array of shape (n_samples,); it may hold inf or NaN.
    """
    return _evaluator_for(rows).output(program)


class Tape:
    """A program's forward pass kept node by node, for derivatives in its constants.

    The constant optimiser changes only the constants, so the values of constant-free subtrees
    are computed once here and every :meth:`forward` recomputes only the nodes that depend on a
    constant. :meth:`jacobian` is one reverse pass of adjoints (each node has one parent, so
    each adjoint is a single product), whatever the number of constants. Memory is of order
    ``size x n_samples``; the optimiser works on a bounded subsample.

    Parameters
    ----------
    program : Program
    evaluator : Evaluator
        Supplies the rows and the in-place kernels.
    """

    def __init__(self, program: Program, evaluator: Evaluator):
        self.program = program
        self.n_samples = evaluator.n_samples
        codes = program.codes.tolist()
        table = evaluator._table(program.function_set)
        n = len(codes)
        self.positions = np.flatnonzero(program.codes == CONSTANT).tolist()
        self._row_of = {position: row for row, position in enumerate(self.positions)}
        self.children: list = [()] * n
        self.depends = [False] * n  # does the node's value depend on a constant?
        reads_input = [False] * n  # is the node's value an array (an input below it)?
        self.values: list = [None] * n
        depends, children, constants = self.depends, self.children, program.constants
        stack: list[int] = []
        pop = stack.pop
        for i in range(n - 1, -1, -1):
            code = codes[i]
            if code == CONSTANT:
                self.values[i], depends[i] = float(constants[i]), True
            elif code < 0:
                self.values[i] = evaluator._features[-code - 2]
                reads_input[i] = True
            else:
                arity = table[code][0]
                # Unrolled for the usual arities: this walk runs once per constant fit.
                if arity == 2:
                    first = pop()
                    second = pop()
                    children[i] = (first, second)
                    depends[i] = depends[first] or depends[second]
                    reads_input[i] = reads_input[first] or reads_input[second]
                elif arity == 1:
                    first = pop()
                    children[i] = (first,)
                    depends[i] = depends[first]
                    reads_input[i] = reads_input[first]
                else:
                    kids = tuple(pop() for _ in range(arity))
                    children[i] = kids
                    depends[i] = any(depends[k] for k in kids)
                    reads_input[i] = any(reads_input[k] for k in kids)
            stack.append(i)
        # Function nodes in evaluation order (children first), each with how it runs: on
        # floats (no input below it), by a kernel into the node's own array (which every
        # forward pass overwrites in place: no allocation per node and pass), or by a custom
        # function. Whether a value is a float is a matter of structure, so it is decided here
        # once rather than tested at every pass.
        steps = []
        for i in range(n - 1, -1, -1):
            if codes[i] < 0:
                continue
            arity, kernel, function = table[codes[i]]
            if not reads_input[i]:
                mode, out = _ON_FLOATS, None
            elif kernel is not None:
                mode, out = _BY_KERNEL, np.empty(self.n_samples)
            else:
                mode, out = _BY_FUNCTION, None
            steps.append((i, arity, mode, kernel, function, self.children[i], out))
        self._varying = [step for step in steps if self.depends[step[0]]]
        self.derivatives = [
            program.function_set.primitives[c].derivative if c >= 0 else None for c in codes
        ]
        self.analytic = all(self.derivatives[step[0]] is not None for step in self._varying)
        with np.errstate(all="ignore"):
            self._run([step for step in steps if not self.depends[step[0]]])
            self._run(self._varying)

    def _run(self, steps) -> None:
        values = self.values
        for i, arity, mode, kernel, function, kids, out in steps:
            if arity == 2:
                if mode == _BY_KERNEL:
                    values[i] = kernel(values[kids[0]], values[kids[1]], out=out)
                elif mode == _ON_FLOATS:
                    values[i] = float(function(values[kids[0]], values[kids[1]]))
                else:
                    values[i] = self._custom(function, (values[kids[0]], values[kids[1]]))
            elif arity == 1:
                if mode == _BY_KERNEL:
                    values[i] = kernel(values[kids[0]], out=out)
                elif mode == _ON_FLOATS:
                    values[i] = float(function(values[kids[0]]))
                else:
                    values[i] = self._custom(function, (values[kids[0]],))
            else:
                args = [values[k] for k in kids]
                if mode == _ON_FLOATS:
                    values[i] = float(function(*args))
                else:
                    values[i] = self._custom(function, args)

    def _custom(self, function, args) -> np.ndarray:
        out = np.empty(self.n_samples)
        np.copyto(out, np.broadcast_to(np.asarray(function(*args), dtype=np.float64), out.shape))
        return out

    def forward(self, constants: np.ndarray):
        """The output (float or array) with ``constants`` (prefix order) in place.

        The array is the tape's own and the next call overwrites it: copy it to keep it.

        Floating-point faults are not silenced here: call it under
        ``np.errstate(all="ignore")``, as the constant optimiser does once per fit.
        """
        for position, value in zip(self.positions, constants.tolist(), strict=True):
            self.values[position] = value
        self._run(self._varying)
        return self.values[0]

    def jacobian(self) -> np.ndarray:
        """``d output / d constant`` at the last :meth:`forward`, shape (n_constants,
        n_samples): one row per constant. NaN if a primitive on the way has no derivative."""
        rows = np.empty((len(self.positions), self.n_samples))
        if not self.analytic:
            rows.fill(np.nan)
            return rows
        values, depends, row_of = self.values, self.depends, self._row_of
        adjoint: dict[int, object] = {0: 1.0}
        written = [False] * len(self.positions)
        with np.errstate(all="ignore"):
            # Prefix order visits every parent before its children, so adjoints are final. A
            # constant's adjoint is written straight into its row.
            for i, *_, kids, _ in reversed(self._varying):
                upstream = adjoint.pop(i, None)
                if upstream is None:
                    continue
                derivative = self.derivatives[i]
                if len(kids) == 1:
                    partials = derivative(values[kids[0]], values[i])
                elif len(kids) == 2:
                    partials = derivative(values[kids[0]], values[kids[1]], values[i])
                else:
                    partials = derivative(*(values[k] for k in kids), values[i])
                for kid, partial in zip(kids, partials, strict=True):
                    if not depends[kid]:
                        continue
                    row = row_of.get(kid)
                    if row is None:
                        # Through a sum the adjoint passes unchanged: x * 1.0 is x, bit for
                        # bit, so the product and its array are skipped.
                        adjoint[kid] = (upstream if partial.__class__ is float and partial == 1.0
                                        else upstream * partial)
                    else:
                        np.multiply(upstream, partial, out=rows[row])
                        written[row] = True
        for row, position in enumerate(self.positions):
            if not written[row]:
                # No path to the root (the root constant itself gets its adjoint 1).
                rows[row] = adjoint.get(position, 0.0)
        return rows


def evaluate_with_jacobian(program: Program, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Output and Jacobian with respect to the program's constants (reverse mode).

    Returns ``(output, jacobian)`` with shapes (n_samples,) and (n_samples, n_constants); the
    columns follow the prefix order of the constant nodes. Primitives without a derivative
    make the Jacobian NaN, and callers fall back to finite differences. The tape holds every
    node's value (see :class:`Tape`).
    """
    tape = Tape(program, Evaluator(rows))
    output = np.empty(tape.n_samples)
    np.copyto(output, tape.values[0])
    return output, tape.jacobian().T.copy()
