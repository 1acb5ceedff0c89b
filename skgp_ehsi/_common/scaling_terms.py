"""Which linear-scaling terms the reported model keeps.

Evolution scores every program as ``a + b * f(x)`` with ``a, b`` fitted by least squares
(Keijzer 2003): the search then needs no constants for offset and gain. In the *reported*
equation those two terms are parameters like any other: on noisy data a program that is the
right law, ``x0 * x1``, comes back as ``-0.03 + 0.997 * (x0 * x1)``, two numbers fitted to the
noise. The reported model keeps a term only if the data support it by the Bayesian information
criterion, ``n ln(SSE / n) + k ln(n)`` for ``k`` scaling terms, among the four models with
both terms, the slope alone, the intercept alone, or neither. BIC, not a tuned threshold: a
term stays if it divides the residual sum of squares by at least ``n^(1/n)`` (4.5 % at 100
samples, 0.7 % at 1,000), so any real offset or gain is kept, and an exact law loses the
spurious ones.
"""

from __future__ import annotations

import numpy as np

__all__ = ["supported_scaling"]


def supported_scaling(
    output: np.ndarray,
    y: np.ndarray,
    sample_weight: np.ndarray,
    intercept: float,
    slope: float,
) -> tuple[float, float]:
    """``(intercept, slope)`` of the least-squares scaling the data support (see the module).

    Parameters
    ----------
    output : ndarray of shape (n_samples,)
        The unscaled program's output on the training inputs.
    y, sample_weight : ndarray of shape (n_samples,)
        The training target and weights.
    intercept, slope : float
        The fitted scaling (both terms).

    Returns
    -------
    intercept, slope : float
        The given ones, or 0.0 in place of an intercept and 1.0 in place of a slope the data
        do not support (the other term refitted alone).

    Examples
    --------
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> f = rng.uniform(-1, 1, 200)
    >>> y = f + 0.01 * rng.normal(size=200)
    >>> a, b = np.polyfit(f, y, 1)[::-1]
    >>> supported_scaling(f, y, np.ones(200), a, b)
    (0.0, 1.0)
    >>> supported_scaling(f, 2.0 * y + 1.0, np.ones(200), 1.0, 2.0)
    (1.0, 2.0)
    """
    if slope == 0.0 or (intercept == 0.0 and slope == 1.0):
        return intercept, slope  # a constant model, or no scaling at all
    w = sample_weight
    n = int(np.count_nonzero(w > 0))
    if n < 2:
        return intercept, slope
    with np.errstate(all="ignore"):
        ff, fy = np.sum(w * output * output), np.sum(w * output * y)
        slope_alone = fy / ff if ff > 0 else 1.0
        intercept_alone = np.sum(w * (y - output)) / np.sum(w)
        candidates = [  # (intercept, slope, number of scaling terms), fewer terms first
            (0.0, 1.0, 0),
            (0.0, float(slope_alone), 1),
            (float(intercept_alone), 1.0, 1),
            (float(intercept), float(slope), 2),
        ]
        # Residuals at the rounding level of y count as zero, so that exact fits tie and the
        # penalty decides.
        floor = 1e-30 * float(np.sum(w * y * y)) + np.finfo(float).tiny
        scores = []
        for a, b, k in candidates:
            residual = y - (a + b * output)
            sse = float(np.sum(w * residual * residual))
            finite = np.isfinite(sse) and np.isfinite(a) and np.isfinite(b)
            scores.append(n * np.log(max(sse, floor) / n) + k * np.log(n) if finite else np.inf)
    best = int(np.argmin(scores))  # the first of equal scores: the fewer terms
    if not np.isfinite(scores[best]):
        return intercept, slope
    return candidates[best][0], candidates[best][1]
