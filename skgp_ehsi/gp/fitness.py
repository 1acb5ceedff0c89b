"""Fitness: error metrics, linear scaling, and scoring of one program.

Every metric is turned into a *loss* to minimise. The built-in ``"r2"`` is scored as
``1 - R^2``; a user metric with ``greater_is_better=True`` is negated. A program whose output or
loss is not finite gets ``inf``, the worst loss, so it can never be selected as the best.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .compiled import score_rows, sums_like_numpy

__all__ = [
    "BUILTIN_METRICS",
    "Fitness",
    "Target",
    "linear_scaling",
    "make_fitness",
    "score_block",
    "score_output",
]


@dataclass(frozen=True)
class Fitness:
    """A metric ``function(y, y_pred, sample_weight) -> float`` and its direction."""

    name: str
    function: Callable[[np.ndarray, np.ndarray, np.ndarray], float]
    greater_is_better: bool = False

    def loss(self, y: np.ndarray, y_pred: np.ndarray, sample_weight: np.ndarray) -> float:
        with np.errstate(all="ignore"):
            value = float(self.function(y, y_pred, sample_weight))
        if not np.isfinite(value):
            return np.inf
        return -value if self.greater_is_better else value


# Reductions use np.sum, never BLAS dot products: BLAS may split a long sum over threads, and a
# worker limited to one thread would then round differently from the parent process.
def _sse(y, y_pred, w):
    residual = y - y_pred
    return np.sum(w * residual * residual)


def _mse(y, y_pred, w):
    return _sse(y, y_pred, w) / np.sum(w)


def _rmse(y, y_pred, w):
    return np.sqrt(_mse(y, y_pred, w))


def _mae(y, y_pred, w):
    return np.sum(w * np.abs(y - y_pred)) / np.sum(w)


def _one_minus_r2(y, y_pred, w):
    mean = np.sum(w * y) / np.sum(w)
    total = np.sum(w * (y - mean) ** 2)
    if total == 0:
        # Constant target: R^2 is undefined; score the raw error so a perfect fit still wins.
        return _sse(y, y_pred, w)
    return _sse(y, y_pred, w) / total


BUILTIN_METRICS: dict[str, Fitness] = {
    "sse": Fitness("sse", _sse),
    "mse": Fitness("mse", _mse),
    "rmse": Fitness("rmse", _rmse),
    "mae": Fitness("mae", _mae),
    "r2": Fitness("r2", _one_minus_r2),
}


def make_fitness(
    function: Callable[[np.ndarray, np.ndarray, np.ndarray], float],
    *,
    greater_is_better: bool,
    name: str | None = None,
) -> Fitness:
    """Make a custom fitness metric, checked once here.

    Parameters
    ----------
    function : callable
        ``function(y, y_pred, sample_weight)`` returning a float; a module-level function so
        that it pickles for parallel workers.
    greater_is_better : bool
        True for scores (like R^2), False for errors.
    name : str, optional
        Name shown in the history; default the function's name.

    Returns
    -------
    Fitness

    Examples
    --------
    >>> import numpy as np
    >>> def max_error(y, y_pred, w):
    ...     return np.max(np.abs(y - y_pred))
    >>> fitness = make_fitness(max_error, greater_is_better=False)
    >>> fitness.loss(np.array([1.0, 2.0]), np.array([1.5, 2.0]), np.ones(2))
    0.5
    """
    if not callable(function):
        raise TypeError(f"function must be callable, got {type(function).__name__}.")
    if not isinstance(greater_is_better, bool | np.bool_):
        raise TypeError(f"greater_is_better must be a bool, got {greater_is_better!r}.")
    name = name if name is not None else getattr(function, "__name__", "custom")
    y = np.linspace(0.0, 1.0, 8)
    try:
        value = function(y, y + 0.1, np.ones_like(y))
    except Exception as exc:  # the user's code: report whatever it raised
        raise ValueError(f"metric {name!r} failed on a test call: {exc!r}.") from exc
    if np.ndim(value) != 0 or not np.isfinite(float(value)):
        raise ValueError(
            f"metric {name!r} must return one finite number for (y, y_pred, sample_weight); "
            f"got {value!r}."
        )
    return Fitness(name, function, bool(greater_is_better))


def linear_scaling(
    output: np.ndarray, y: np.ndarray, sample_weight: np.ndarray
) -> tuple[float, float]:
    """Weighted least-squares ``a, b`` minimising ``sum w (y - a - b f)^2`` (Keijzer 2003).

    A constant output gets ``b = 0`` and ``a`` the weighted mean of ``y``.
    """
    total = np.sum(sample_weight)
    with np.errstate(all="ignore"):
        mean_f = np.sum(sample_weight * output) / total
        mean_y = np.sum(sample_weight * y) / total
        centred = output - mean_f
        variance = np.sum(sample_weight * centred * centred)
        if not np.isfinite(variance) or variance <= 1e-300 * max(1.0, mean_f * mean_f):
            return float(mean_y), 0.0
        slope = np.sum(sample_weight * centred * (y - mean_y)) / variance
        intercept = mean_y - slope * mean_f
    if not (np.isfinite(slope) and np.isfinite(intercept)):
        return float(mean_y), 0.0
    return float(intercept), float(slope)


def score_output(
    output: np.ndarray,
    y: np.ndarray,
    sample_weight: np.ndarray,
    fitness: Fitness,
    use_linear_scaling: bool,
) -> tuple[float, float, float]:
    """``(loss, intercept, slope)`` of one output; ``inf`` loss if anything is not finite."""
    if not np.all(np.isfinite(output)):
        return np.inf, 0.0, 1.0
    intercept, slope = (
        linear_scaling(output, y, sample_weight) if use_linear_scaling else (0.0, 1.0)
    )
    with np.errstate(all="ignore"):
        prediction = output if not use_linear_scaling else intercept + slope * output
    if not np.all(np.isfinite(prediction)):
        return np.inf, intercept, slope
    return fitness.loss(y, prediction, sample_weight), intercept, slope


class Target:
    """A fit's target with the statistics every scoring of it reuses.

    Parameters
    ----------
    y, sample_weight : ndarray of shape (n_samples,)
    """

    def __init__(self, y: np.ndarray, sample_weight: np.ndarray):
        # Plain ndarrays, not the np.memmap views joblib gives workers (slow per ufunc call).
        y, sample_weight = np.asarray(y), np.asarray(sample_weight)
        self.y = y
        self.sample_weight = sample_weight
        # With unit weights ``w * v`` is ``v`` bit for bit, so the fast path of
        # :func:`score_block` can drop the weights and still match :func:`score_output`.
        self.unit_weights = bool(np.all(sample_weight == 1.0))
        self.total_weight = np.sum(sample_weight)
        self.mean_y = np.sum(sample_weight * y) / self.total_weight
        self.centred_y = y - self.mean_y
        self.r2_total = np.sum(sample_weight * (y - self.mean_y) ** 2)


def score_block(
    outputs: np.ndarray,
    target: Target,
    fitness: Fitness,
    use_linear_scaling: bool,
    scratch: tuple[np.ndarray, np.ndarray],
    compiled: bool = False,
) -> list[tuple[float, float, float]]:
    """:func:`score_output` of every row of ``outputs``, in few numpy calls, same numbers.

    For the built-in metrics and unit weights each step runs once on the whole block: with
    2,000 samples the per-call overhead of numpy costs as much as the arithmetic, and a block of
    rows pays it once. Row reductions along the contiguous axis sum each row exactly as a 1-D
    sum does, so every row gets the bits :func:`score_output` gives it, whatever else is in the
    block. One sum per row stands in for the finiteness check (a finite sum means finite
    values); rows that fail it, and other metrics or weights, go to :func:`score_output`.

    Parameters
    ----------
    outputs : ndarray of shape (n_rows, n_samples)
        One program output per row, C-contiguous.
    target : Target
    fitness : Fitness
    use_linear_scaling : bool
    scratch : pair of ndarrays of shape (at least n_rows, n_samples)
        Work space, overwritten.
    compiled : bool, default=False
        Run the fast path's arithmetic in one numba call, row by row
        (:func:`skgp_ehsi.gp.compiled.score_rows`): the same operations and sums, so the same
        numbers, where :func:`skgp_ehsi.gp.compiled.sums_like_numpy` confirms it.

    Returns
    -------
    list of (loss, intercept, slope)
    """
    name = None if fitness.greater_is_better else _FAST_METRICS.get(fitness.function)
    if name is None or not target.unit_weights:
        return [
            score_output(row, target.y, target.sample_weight, fitness, use_linear_scaling)
            for row in outputs
        ]
    if compiled and sums_like_numpy():
        values, intercept, slope, totals = score_rows(outputs, target, name,
                                                      use_linear_scaling)
    else:
        values, intercept, slope, totals = _block_losses(outputs, target, name,
                                                         use_linear_scaling, scratch)
    finite_totals = np.isfinite(totals).tolist()
    results = []
    for row, value, a, b, ok in zip(outputs, values.tolist(), intercept.tolist(),
                                    slope.tolist(), finite_totals, strict=True):
        if not ok:
            results.append(
                score_output(row, target.y, target.sample_weight, fitness, use_linear_scaling)
            )
        else:
            results.append((value if np.isfinite(value) else np.inf, a, b))
    return results


def _block_losses(outputs, target, name, use_linear_scaling, scratch):
    """``(values, intercepts, slopes, row sums)`` of the block, in whole-block numpy calls."""
    n_rows = outputs.shape[0]
    first, second = scratch[0][:n_rows], scratch[1][:n_rows]
    with np.errstate(all="ignore"):
        totals = _sum(outputs, axis=1)
        if use_linear_scaling:
            mean_f = totals / target.total_weight
            centred = np.subtract(outputs, mean_f[:, None], out=first)
            variance = _sum(np.multiply(centred, centred, out=second), axis=1)
            covariance = _sum(np.multiply(centred, target.centred_y, out=second), axis=1)
            slope = covariance / variance
            intercept = target.mean_y - slope * mean_f
            degenerate = ~(np.isfinite(variance) & (variance > 1e-300 * np.maximum(
                1.0, mean_f * mean_f))) | ~(np.isfinite(slope) & np.isfinite(intercept))
            slope[degenerate], intercept[degenerate] = 0.0, target.mean_y
            prediction = np.multiply(outputs, slope[:, None], out=first)
            np.add(prediction, intercept[:, None], out=first)
        else:
            slope, intercept = np.ones(n_rows), np.zeros(n_rows)
            prediction = outputs
        residual = np.subtract(target.y, prediction, out=first)
        sse = _sum(np.multiply(residual, residual, out=first), axis=1)
        if name == "sse":
            values = sse
        elif name in ("mse", "rmse"):
            values = sse / target.total_weight
            if name == "rmse":
                values = np.sqrt(values)
        else:
            values = sse if target.r2_total == 0 else sse / target.r2_total
    return values, intercept, slope, totals


# Keyed by the metric's function, not by the Fitness object: a joblib worker receives an
# unpickled copy of the Fitness (another object) with the very same module-level function, and
# keying by identity sent every parallel batch down the slow general path.
_FAST_METRICS = {BUILTIN_METRICS[name].function: name for name in ("sse", "mse", "rmse", "r2")}
# np.sum on a 1-D float array is this very reduction (same pairwise summation, same bits),
# minus the dispatch layers that cost as much as the sum of 2,000 values.
_sum = np.add.reduce
