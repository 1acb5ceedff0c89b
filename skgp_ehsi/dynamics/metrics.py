"""Errors of a simulated or predicted output against the measured one.

Three figures in common use: the paper's RMS error (Eq. 3), a normalised RMS error that compares
records of different units, and MATLAB's ``compare`` fit percentage. Each refuses inputs that
would make the figure meaningless (different lengths, nothing to compare, NaN) instead of
returning NaN.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["fit_percent", "nrmse", "rms_error"]


def _check_pair(y_true: Any, y_pred: Any) -> tuple[np.ndarray, np.ndarray]:
    a = np.asarray(y_true, dtype=float)
    b = np.asarray(y_pred, dtype=float)
    # Column vectors are what many regressors return; anything wider is ambiguous.
    a = a.ravel() if a.ndim == 2 and a.shape[1] == 1 else a
    b = b.ravel() if b.ndim == 2 and b.shape[1] == 1 else b
    for name, values in (("y_true", a), ("y_pred", b)):
        if values.ndim != 1:
            raise ValueError(f"{name} must be 1-D, got shape {values.shape}.")
    if a.shape != b.shape:
        raise ValueError(
            f"y_true and y_pred differ in length: {a.shape[0]} and {b.shape[0]} samples."
        )
    if a.size == 0:
        raise ValueError("y_true and y_pred are empty.")
    for name, values in (("y_true", a), ("y_pred", b)):
        bad = ~np.isfinite(values)
        if bad.any():
            raise ValueError(
                f"{name} holds {values[bad][0]} at sample {int(np.flatnonzero(bad)[0])} "
                f"({int(bad.sum())} non-finite value(s)); a diverged simulation must be cut "
                "before it is scored."
            )
    return a, b


def _rms(a: np.ndarray, b: np.ndarray) -> float:
    # Eq. 3, once: nrmse must stay rms_error over a spread.
    return float(np.sqrt(np.mean((a - b) ** 2)))


def rms_error(y_true: Any, y_pred: Any) -> float:
    """Root-mean-square error, the paper's Eq. 3: ``sqrt(mean((y - yhat) ** 2))``.

    Parameters
    ----------
    y_true : array-like of shape (n_samples,)
        Measured output.
    y_pred : array-like of shape (n_samples,)
        Simulated or predicted output.

    Returns
    -------
    error : float
        In the units of ``y``.

    Raises
    ------
    ValueError
        If the inputs differ in length, are empty, or hold NaN or infinite values.

    Examples
    --------
    >>> rms_error([0.0, 1.0, 2.0], [0.0, 1.0, 5.0])
    1.7320508075688772
    """
    a, b = _check_pair(y_true, y_pred)
    return _rms(a, b)


def nrmse(y_true: Any, y_pred: Any, *, normalization: str = "std") -> float:
    """RMS error divided by the spread of the measured output.

    Parameters
    ----------
    y_true : array-like of shape (n_samples,)
        Measured output.
    y_pred : array-like of shape (n_samples,)
        Simulated or predicted output.
    normalization : {"std", "range"}, default="std"
        ``"std"`` divides by the population standard deviation of ``y_true`` (ddof=0), so that
        predicting the mean of ``y_true`` scores 1 and ``fit_percent = 100 (1 - nrmse)``.
        ``"range"`` divides by ``max(y_true) - min(y_true)``.

    Returns
    -------
    error : float
        Dimensionless.

    Raises
    ------
    ValueError
        If the inputs differ in length, are empty or hold NaN or infinite values, or if
        ``y_true`` is constant (its spread is zero).

    Examples
    --------
    >>> nrmse([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0, 5.0], normalization="range")
    0.3333333333333333
    """
    a, b = _check_pair(y_true, y_pred)
    if normalization == "std":
        scale = float(np.std(a))
    elif normalization == "range":
        scale = float(np.ptp(a))
    else:
        raise ValueError(f"normalization must be 'std' or 'range', got {normalization!r}.")
    if scale == 0.0:
        raise ValueError(f"y_true is constant, so its {normalization} is 0 and cannot normalise.")
    return _rms(a, b) / scale


def fit_percent(y_true: Any, y_pred: Any) -> float:
    """Fit in percent, ``100 (1 - ||y - yhat|| / ||y - mean(y)||)``, as MATLAB's ``compare``.

    100 is a perfect fit, 0 is as good as the constant ``mean(y)``, and a diverging model goes
    unboundedly negative.

    Parameters
    ----------
    y_true : array-like of shape (n_samples,)
        Measured output.
    y_pred : array-like of shape (n_samples,)
        Simulated or predicted output.

    Returns
    -------
    fit : float

    Raises
    ------
    ValueError
        If the inputs differ in length, are empty or hold NaN or infinite values, or if
        ``y_true`` is constant.

    Examples
    --------
    >>> fit_percent([0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 2.0, 3.0])
    100.0
    >>> fit_percent([0.0, 1.0, 2.0, 3.0], [1.5, 1.5, 1.5, 1.5])
    0.0
    """
    a, b = _check_pair(y_true, y_pred)
    spread = float(np.linalg.norm(a - a.mean()))
    if spread == 0.0:
        raise ValueError("y_true is constant, so the fit percentage is undefined.")
    return float(100.0 * (1.0 - np.linalg.norm(a - b) / spread))
