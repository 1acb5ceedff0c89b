"""The numba loops of the compiled constant fit: a program's forward pass kept node by node and
the reverse pass of its derivatives in the constants (what :class:`~skgp_ehsi.gp.evaluate.Tape`
does with one numpy call per node).

Imported only by :mod:`~skgp_ehsi.gp.compiled`, and only when numba is installed. The
operation codes and the protected rules are those of :mod:`~skgp_ehsi.gp._kernels`; the
partial derivatives are those of :mod:`~skgp_ehsi.gp.primitives` (``_d_*``), each computed
with the same operations in the same order.

Numba's cache checks only this file's time stamp, while the machine code also holds
``_kernels._tanh`` and the thresholds of ``primitives``: whoever changes those must touch
this file too (the tests compare this tape's outputs with the compiled evaluator's, bit for
bit, and catch a stale cache).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ._kernels import (
    _ABS,
    _ADD,
    _COS,
    _DIV,
    _EXP,
    _INV,
    _LOG,
    _MUL,
    _NEG,
    _SAT,
    _SIN,
    _SQRT,
    _SQUARE,
    _SUB,
    _TANH,
    _binary,
    _saturate,
    _tanh,
)
from .primitives import EXP_CLIP, PROTECTION_THRESHOLD


@njit(cache=True, nogil=True)
def tape_structure(ops, children, depends):  # pragma: no cover - compiled
    """Fill ``children`` (n, 2; -1 where absent) and ``depends`` (does the node's value
    depend on a constant?) from prefix codes."""
    n = ops.size
    stack = np.empty(n, dtype=np.int64)
    top = 0
    for i in range(n - 1, -1, -1):
        op = ops[i]
        children[i, 0] = -1
        children[i, 1] = -1
        if op < 0:
            depends[i] = op == -1
        elif op <= _DIV:
            # The first argument is on top, the second below it.
            children[i, 0] = stack[top - 1]
            children[i, 1] = stack[top - 2]
            depends[i] = depends[children[i, 0]] or depends[children[i, 1]]
            top -= 2
        else:
            children[i, 0] = stack[top - 1]
            depends[i] = depends[children[i, 0]]
            top -= 1
        stack[top] = i
        top += 1


@njit(cache=True, nogil=True, error_model="numpy")
def tape_forward(ops, constants, children, depends, every_node, rows,
                 values):  # pragma: no cover - compiled
    """Node values (n, n_samples) into ``values``: every node, or only those that depend on a
    constant (the others keep their values from the first pass). Each loop runs over rows
    of ``values`` as 1-D arrays, which the compiler vectorises."""
    m = values.shape[1]
    for i in range(ops.size - 1, -1, -1):
        if not (every_node or depends[i]):
            continue
        op = ops[i]
        out = values[i]
        if op == -1:
            c = constants[i]
            for k in range(m):
                out[k] = c
            continue
        if op < -1:
            feature = rows[-op - 2]
            for k in range(m):
                out[k] = feature[k]
            continue
        x = values[children[i, 0]]
        if op <= _DIV:
            _binary(op, x, values[children[i, 1]], out, m)
        elif op == _INV:
            for k in range(m):
                d = x[k]
                out[k] = 1.0 / d if abs(d) >= PROTECTION_THRESHOLD else 1.0
        elif op == _NEG:
            for k in range(m):
                out[k] = -x[k]
        elif op == _SQUARE:
            for k in range(m):
                out[k] = x[k] * x[k]
        elif op == _SQRT:
            for k in range(m):
                out[k] = np.sqrt(abs(x[k]))
        elif op == _LOG:
            for k in range(m):
                magnitude = abs(x[k])
                out[k] = np.log(magnitude) if magnitude >= PROTECTION_THRESHOLD else 0.0
        elif op == _EXP:
            for k in range(m):
                v = x[k]
                out[k] = np.exp(EXP_CLIP if v > EXP_CLIP else v)
        elif op == _SIN:
            for k in range(m):
                out[k] = np.sin(x[k])
        elif op == _COS:
            for k in range(m):
                out[k] = np.cos(x[k])
        elif op == _TANH:
            for k in range(m):
                out[k] = _tanh(x[k])
        elif op == _ABS:
            for k in range(m):
                out[k] = abs(x[k])
        elif op == _SAT:
            for k in range(m):
                out[k] = _saturate(x[k])
        else:
            for k in range(m):
                out[k] = x[k] - _saturate(x[k])


@njit(inline="always")
def _sign(x):  # pragma: no cover - compiled
    """np.sign: NaN stays NaN, and both zeros give +0.0."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return x if x != x else 0.0


@njit(inline="always")
def _unary_partial(op, x, v):  # pragma: no cover - compiled
    """The derivative of a unary primitive (other than neg, square and tanh) at ``x``, whose
    value there is ``v``."""
    if op == _INV:
        return -v * v if abs(x) >= PROTECTION_THRESHOLD else 0.0
    if op == _SQRT:
        return _sign(x) * 0.5 / v if v > 0 else 0.0
    if op == _LOG:
        return 1.0 / x if abs(x) >= PROTECTION_THRESHOLD else 0.0
    if op == _EXP:
        return v if x < EXP_CLIP else 0.0
    if op == _SIN:
        return np.cos(x)
    if op == _COS:
        return -np.sin(x)
    if op == _ABS:
        return _sign(x)
    if op == _SAT:
        return 1.0 if abs(x) < 1.0 else 0.0
    return 1.0 if abs(x) > 1.0 else 0.0


@njit(inline="always")
def _scaled_into(into, upstream, factor, m):  # pragma: no cover - compiled
    for k in range(m):
        into[k] = upstream[k] * factor


@njit(cache=True, nogil=True, error_model="numpy")
def tape_jacobian(ops, children, depends, constant_rows, values, adjoint, out,
                  first_row):  # pragma: no cover - compiled
    """``d output / d constant`` into rows ``first_row..`` of ``out`` (one row per constant,
    n_samples columns), one reverse pass:
    prefix order visits every parent before its children, and each node has one parent, so
    each adjoint is one product. ``adjoint`` (n, n_samples) is scratch."""
    m = values.shape[1]
    for k in range(m):
        adjoint[0, k] = 1.0
    for i in range(ops.size):
        if not depends[i]:
            continue
        op = ops[i]
        if op == -1:
            row = constant_rows[i]
            for k in range(m):
                out[first_row + row, k] = adjoint[i, k]
            continue
        a, b = children[i, 0], children[i, 1]
        left = depends[a]
        right = b >= 0 and depends[b]
        # Row views and one store per loop: loops the compiler vectorises (with the two
        # stores and both tests inside, it did not).
        upstream = adjoint[i]
        if op in (_ADD, _SUB):
            if left:
                _scaled_into(adjoint[a], upstream, 1.0, m)
            if right:
                _scaled_into(adjoint[b], upstream, 1.0 if op == _ADD else -1.0, m)
        elif op == _MUL:
            if left:
                _binary(_MUL, upstream, values[b], adjoint[a], m)
            if right:
                _binary(_MUL, upstream, values[a], adjoint[b], m)
        elif op == _DIV:
            d, quotient = values[b], values[i]
            if left:
                into = adjoint[a]
                for k in range(m):
                    into[k] = upstream[k] * (1.0 / d[k] if abs(d[k]) >= PROTECTION_THRESHOLD
                                             else 0.0)
            if right:
                into = adjoint[b]
                for k in range(m):
                    into[k] = upstream[k] * (-quotient[k] / d[k]
                                             if abs(d[k]) >= PROTECTION_THRESHOLD else 0.0)
        else:
            x, v, into = values[a], values[i], adjoint[a]
            if op == _NEG:
                _scaled_into(into, upstream, -1.0, m)
            elif op == _SQUARE:
                for k in range(m):
                    into[k] = upstream[k] * (2.0 * x[k])
            elif op == _TANH:
                for k in range(m):
                    into[k] = upstream[k] * (1.0 - v[k] * v[k])
            else:
                for k in range(m):
                    into[k] = upstream[k] * _unary_partial(op, x[k], v[k])


@njit(cache=True, nogil=True, error_model="numpy")
def _residual(ops, constants, children, depends, positions, rows, y, root_w, theta, offset,
              values, r):  # pragma: no cover - compiled
    """``r = sqrt(w) (a + b f(x; c) - y)`` at ``theta``; returns ``|r|^2``."""
    for j in range(positions.size):
        constants[positions[j]] = theta[offset + j]
    tape_forward(ops, constants, children, depends, False, rows, values)
    a = theta[0] if offset else 0.0
    b = theta[1] if offset else 1.0
    output = values[0]
    for k in range(y.size):
        r[k] = root_w[k] * (a + b * output[k] - y[k])
    return _dot(r, r)


@njit(cache=True, nogil=True, error_model="numpy")
def _jacobian(ops, children, depends, constant_rows, root_w, theta, offset, values, adjoint,
              J):  # pragma: no cover - compiled
    """``dr/dtheta`` (one row per parameter) at the last forward pass; non-finite entries
    are zero, so that they stop those moves rather than poison the solve."""
    b = theta[1] if offset else 1.0
    tape_jacobian(ops, children, depends, constant_rows, values, adjoint, J, offset)
    m = root_w.size
    if offset:
        output = values[0]
        for k in range(m):
            J[0, k] = root_w[k]
            J[1, k] = root_w[k] * output[k]
    # Row by row (the samples contiguous), so that the loops vectorise.
    for j in range(offset, J.shape[0]):
        row = J[j]
        for k in range(m):
            row[k] = row[k] * (b * root_w[k])
    for j in range(J.shape[0]):
        row = J[j]
        for k in range(m):
            if not np.isfinite(row[k]):
                row[k] = 0.0


@njit(cache=True, nogil=True, error_model="numpy")
def _solve(system, rhs, out):  # pragma: no cover - compiled
    """``system @ out = rhs`` by Gaussian elimination with partial pivoting; False where a
    pivot is exactly zero, the case in which numpy's solve raises LinAlgError (LAPACK's gesv
    rounds differently, so near that case the two need not agree). Overwrites both."""
    p = rhs.size
    for col in range(p):
        pivot = col
        for row in range(col + 1, p):
            if abs(system[row, col]) > abs(system[pivot, col]):
                pivot = row
        if system[pivot, col] == 0.0:
            return False
        if pivot != col:
            for k in range(p):
                system[col, k], system[pivot, k] = system[pivot, k], system[col, k]
            rhs[col], rhs[pivot] = rhs[pivot], rhs[col]
        for row in range(col + 1, p):
            factor = system[row, col] / system[col, col]
            for k in range(col, p):
                system[row, k] -= factor * system[col, k]
            rhs[row] -= factor * rhs[col]
    for row in range(p - 1, -1, -1):
        total = rhs[row]
        for k in range(row + 1, p):
            total -= system[row, k] * out[k]
        out[row] = total / system[row, row]
    return True


@njit(inline="always")
def _dot(a, b):  # pragma: no cover - compiled
    """``sum a * b`` in four interleaved partial sums (samples k, k + 4, ...), added as
    ``(s0 + s1) + (s2 + s3)``: a fixed order, so the same bits on any machine, without the
    latency of one running sum."""
    m = a.size
    s0 = s1 = s2 = s3 = 0.0
    k = 0
    while k + 4 <= m:
        s0 += a[k] * b[k]
        s1 += a[k + 1] * b[k + 1]
        s2 += a[k + 2] * b[k + 2]
        s3 += a[k + 3] * b[k + 3]
        k += 4
    while k < m:
        s0 += a[k] * b[k]
        k += 1
    return (s0 + s1) + (s2 + s3)


@njit(cache=True, nogil=True, error_model="numpy")
def _normal_equations(J, r, normal, gradient):  # pragma: no cover - compiled
    """``normal = J J'`` and ``gradient = J r``."""
    p = J.shape[0]
    for i in range(p):
        row = J[i]
        for j in range(i, p):
            normal[i, j] = normal[j, i] = _dot(row, J[j])
        gradient[i] = _dot(row, r)


@njit(cache=True, nogil=True, error_model="numpy")
def levenberg_marquardt(ops, constants, children, depends, constant_rows, positions, rows, y,
                        root_w, start, offset, max_nfev, initial_damping, relative_tolerance,
                        values, adjoint):  # pragma: no cover - compiled
    """:func:`skgp_ehsi.gp.lsq.levenberg_marquardt` on the tape's residual, step for
    step (the same decisions; the sums in another order than numpy's, see :func:`_dot`).
    ``values`` must hold a full forward pass of the program (any constants): only the nodes
    that depend on a constant are recomputed. Returns the best ``theta`` visited; the tape is
    left at the last trial."""
    p, m = start.size, y.size
    theta, trial = start.copy(), np.empty(p)
    r, trial_r = np.empty(m), np.empty(m)
    J = np.empty((p, m))
    normal, system = np.empty((p, p)), np.empty((p, p))
    gradient, rhs, step, scale = np.empty(p), np.empty(p), np.empty(p), np.empty(p)
    cost = _residual(ops, constants, children, depends, positions, rows, y, root_w, theta,
                     offset, values, r)
    if not np.isfinite(cost):
        return theta
    _jacobian(ops, children, depends, constant_rows, root_w, theta, offset, values, adjoint, J)
    damping = initial_damping
    nfev = 1
    fresh = False  # are normal, gradient and scale those of the current J?
    while nfev < max_nfev:
        if not fresh:
            _normal_equations(J, r, normal, gradient)
            for i in range(p):
                scale[i] = 1.0 if normal[i, i] <= 0 else normal[i, i]  # NaN stays
            fresh = True
        for i in range(p):
            for j in range(p):
                system[i, j] = normal[i, j]
            system[i, i] += damping * scale[i]
            rhs[i] = -gradient[i]
        if not _solve(system, rhs, step):
            damping *= 10.0
            nfev += 1
            continue
        for i in range(p):
            trial[i] = theta[i] + step[i]
        trial_cost = _residual(ops, constants, children, depends, positions, rows, y, root_w,
                               trial, offset, values, trial_r)
        nfev += 1
        if np.isfinite(trial_cost) and trial_cost < cost:
            converged = cost - trial_cost <= relative_tolerance * cost
            theta, trial = trial, theta
            r, trial_r = trial_r, r
            cost = trial_cost
            damping = max(damping / 3.0, 1e-12)
            if converged or nfev >= max_nfev:
                break  # no Jacobian is needed after the last accepted step
            _jacobian(ops, children, depends, constant_rows, root_w, theta, offset, values,
                      adjoint, J)
            fresh = False
        else:
            damping *= 4.0
            if damping > 1e12:
                break
    return theta
