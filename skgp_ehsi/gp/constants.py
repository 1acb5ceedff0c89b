"""Local search on a program's numeric constants: Levenberg-Marquardt least squares.

The residual is ``sqrt(w) (a + b f(x; c) - y)``; with linear scaling ``a`` and ``b`` are fitted
together with the constants ``c``, otherwise only ``c``. The Jacobian comes from reverse-mode
differentiation of the tree (:meth:`~skgp_ehsi.gp.evaluate.Tape.jacobian`, one backward
pass whatever the number of constants) or, for custom primitives without a derivative, from
forward differences. It is computed only at accepted steps: a rejected trial costs one forward
pass. The fit works on at most ``MAX_FIT_SAMPLES`` evenly strided samples. Least squares is the
local search whatever the fitness metric; the caller keeps the result only if the metric's loss
on all samples improves. With ``engine="compiled"`` the same solver, step for step, runs on
:class:`~skgp_ehsi.gp.compiled.CompiledTape` in one numba call (its sums in another order).

Why not ``scipy.optimize.least_squares``: its MINPACK ``lm`` path returned different constants
for identical inputs depending on what the process had run before (seen on ill-conditioned
programs, where the answer hinges on the last bits), which broke "same seed, same model". This
small solver uses only numpy's deterministic reductions and LAPACK solves of a few unknowns,
and it skips scipy's per-call overhead, which dominated the profile for small programs.
"""

from __future__ import annotations

import numpy as np

from .compiled import CompiledTape, compilable
from .evaluate import Evaluator, Tape
from .lsq import INITIAL_DAMPING, levenberg_marquardt
from .program import CONSTANT, Program

__all__ = ["MAX_FIT_SAMPLES", "fit_rows", "optimize_constants"]

_FD_STEP = 1.4901161193847656e-08  # sqrt(machine epsilon)
# Stop once a step gains less than this share of the cost: later steps only polish digits that
# the linear scaling and the next generation's selection do not see.
_RELATIVE_TOLERANCE = 1e-8
#: Largest number of samples a constant fit works on (evenly strided beyond that).
MAX_FIT_SAMPLES = 8192


def fit_rows(n_samples: int) -> slice:
    """Evenly strided samples on which the constants are fitted: all of them up to
    ``MAX_FIT_SAMPLES``. The fit is deterministic, and its cost (and the memory of the
    Jacobian tape, of order ``size x samples``) stays bounded on very long records; the caller
    keeps the fitted constants only if the loss on every sample improves."""
    return slice(None, None, max(1, -(-n_samples // MAX_FIT_SAMPLES)))


def optimize_constants(
    program: Program,
    rows: np.ndarray,
    y: np.ndarray,
    sample_weight: np.ndarray,
    intercept: float,
    slope: float,
    use_linear_scaling: bool,
    max_nfev: int,
    engine: str = "numpy",
) -> tuple[Program, float, float] | None:
    """Fitted ``(program, intercept, slope)``, or None if the program has no constants.

    Parameters
    ----------
    program : Program
        Its constants are the starting point.
    rows : ndarray of shape (n_features, n_samples)
        Inputs (see :func:`~skgp_ehsi.gp.evaluate.feature_rows`).
    y, sample_weight : ndarray of shape (n_samples,)
        Target and weights.
    intercept, slope : float
        Start of the linear-scaling terms (used only if ``use_linear_scaling``).
    use_linear_scaling : bool
        Fit ``a + b f`` rather than ``f``.
    max_nfev : int
        Budget of residual evaluations.
    engine : {"numpy", "compiled"}
        Which tape computes the outputs and the Jacobian: :class:`~skgp_ehsi.gp.evaluate.Tape`
        or, for programs of built-in primitives, :class:`~skgp_ehsi.gp.compiled.CompiledTape`.

    Returns
    -------
    tuple or None
    """
    if program.n_constants == 0:
        return None
    subset = fit_rows(y.size)
    # Plain contiguous copies (np.asarray drops joblib's np.memmap subclass, slow per call).
    y, sample_weight = np.asarray(y)[subset], np.asarray(sample_weight)[subset]
    rows = np.ascontiguousarray(np.asarray(rows)[:, subset])
    root_w = np.sqrt(sample_weight)
    start_constants = program.constants[program.codes == CONSTANT]
    start = (
        np.concatenate([[intercept, slope], start_constants])
        if use_linear_scaling
        else start_constants.copy()
    )
    if engine == "compiled" and compilable(program.function_set):
        theta = CompiledTape(program, rows).fit(
            y, root_w, start, use_linear_scaling, max_nfev, INITIAL_DAMPING,
            _RELATIVE_TOLERANCE)
    else:
        theta = _fit_on_tape(Tape(program, Evaluator(rows)), y, root_w, start,
                             use_linear_scaling, max_nfev)
    a, b, constants = _split(theta, use_linear_scaling)
    if not np.all(np.isfinite(theta)):
        return None
    return program.with_constants(constants), float(a), float(b)


def _split(theta: np.ndarray, use_linear_scaling: bool) -> tuple:
    """``(a, b, constants)`` of a parameter vector: ``(a, b, c...)`` with linear scaling,
    else the constants alone with ``a = 0, b = 1``."""
    if use_linear_scaling:
        return theta[0], theta[1], theta[2:]
    return 0.0, 1.0, theta


def _fit_on_tape(tape: Tape, y: np.ndarray, root_w: np.ndarray, start: np.ndarray,
                 use_linear_scaling: bool, max_nfev: int) -> np.ndarray:
    """:func:`levenberg_marquardt` on the residual of the numpy tape's program."""
    n_samples = y.size
    last: dict = {}

    def output(constants):
        value = tape.forward(constants)
        # Only a constant subtree at the root gives a float; broadcast_to costs as much as a
        # small forward pass, so arrays skip it.
        return value if value.__class__ is np.ndarray else np.broadcast_to(value, (n_samples,))

    # residual() and jacobian() run inside the errstate that wraps the whole fit below.
    def residual(theta):
        a, b, constants = _split(theta, use_linear_scaling)
        f = output(constants)
        last["output"] = f
        return root_w * (a + b * f - y)

    def jacobian(theta):
        _, b, constants = _split(theta, use_linear_scaling)
        f = last["output"]
        if not tape.analytic:
            f = f.copy()  # the difference quotients below overwrite the tape's output
        J = np.empty((theta.size, n_samples))
        if tape.analytic:
            d_constants = tape.jacobian()
        else:
            d_constants = np.empty((constants.size, n_samples))
            for k in range(constants.size):
                shifted = constants.copy()
                step = _FD_STEP * max(1.0, abs(shifted[k]))
                shifted[k] += step
                d_constants[k] = (output(shifted) - f) / step
            tape.forward(constants)  # leave the tape at theta
        offset = 2 if use_linear_scaling else 0
        if use_linear_scaling:
            J[0], J[1] = root_w, root_w * f
        np.multiply(d_constants, b * root_w, out=J[offset:])
        # A non-finite Jacobian would poison the solve; zero rows just stop those moves. A
        # finite sum means every entry is finite, which is nearly always so: one pass, no copy.
        if np.isfinite(np.add.reduce(J, axis=None)):
            return J
        return np.where(np.isfinite(J), J, 0.0)

    with np.errstate(all="ignore"):
        return levenberg_marquardt(residual, jacobian, start, max_nfev,
                                   relative_tolerance=_RELATIVE_TOLERANCE)
