"""Input checks of the estimators beyond scikit-learn's, with messages that name the problem.

scikit-learn's ``validate_data`` does the work (shapes, NaN/inf, sample counts, feature names).
What it leaves vague is explained here: which column holds text, which names repeat, and a
target whose scale makes every error overflow (which would otherwise end a long fit with no
finite program at all).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd
from sklearn.utils.validation import _check_sample_weight, validate_data

from ..gp.fitness import Fitness

__all__ = ["check_error_is_finite", "validate_fit_input", "validate_predict_input"]


def _first_non_numeric(values: Any) -> tuple[Any, int, Any, int] | None:
    """``(column, row, value, count)`` of the first cell that is not a number, or None."""
    if isinstance(values, pd.Series):
        frame = values.to_frame()
    elif isinstance(values, pd.DataFrame):
        frame = values
    else:
        array = np.asarray(values, dtype=object)
        if array.ndim not in (1, 2):
            return None
        frame = pd.DataFrame(array.reshape(array.shape[0], -1))
    for k, column in enumerate(frame.columns):
        series = frame.iloc[:, k]
        if pd.api.types.is_datetime64_any_dtype(series.dtype) or (
                pd.api.types.is_timedelta64_dtype(series.dtype)):
            # pd.to_numeric would turn these into nanosecond counts; numpy refuses them.
            return column, 0, series.iloc[0], int(series.notna().sum())
        if pd.api.types.is_numeric_dtype(series.dtype):
            continue
        # Numbers written as text ("1.5") convert, as scikit-learn converts them.
        converted = pd.to_numeric(series, errors="coerce")
        offending = (converted.isna() & series.notna()).to_numpy()
        if offending.any():
            row = int(np.flatnonzero(offending)[0])
            return column, row, series.iloc[row], int(offending.sum())
    return None


# numpy's TypeError for dates and times in a float array (numpy >= 1.25; () before, where
# the TypeError says "could not be promoted").
_DTYPE_PROMOTION_ERROR = getattr(getattr(np, "exceptions", None), "DTypePromotionError", ())


def _is_conversion_error(exc: Exception) -> bool:
    """Did converting to float64 fail on text or on dates? (Other TypeErrors, such as
    scikit-learn's for objects that are no numbers at all, keep their own message.)"""
    return isinstance(exc, _DTYPE_PROMOTION_ERROR) or any(
        text in str(exc) for text in ("could not convert", "could not be promoted"))


def _explained(**inputs: Any) -> ValueError | None:
    """A message naming the first non-numeric cell of ``inputs``, or None if none is found."""
    for name, values in inputs.items():
        found = _first_non_numeric(values)
        if found is None:
            continue
        column, row, value, count = found
        if name == "X":
            return ValueError(
                f"X must be numeric, but column {column!r}, row {row} holds {value!r} ({count} "
                "non-numeric value(s) in that column); convert or drop the column, e.g. with a "
                "ColumnTransformer."
            )
        return ValueError(
            f"{name} must be numeric, but row {row} holds {value!r} ({count} non-numeric "
            "value(s) in total)."
        )
    return None


def _check_unique_columns(X: Any) -> None:
    if isinstance(X, pd.DataFrame) and not X.columns.is_unique:
        repeated = sorted({repr(c) for c in X.columns[X.columns.duplicated()]})
        raise ValueError(
            f"X has duplicate column names {', '.join(repeated)}; each feature needs its own "
            "name (rename the columns, or pass X.to_numpy() to drop the names)."
        )


def validate_fit_input(
    estimator: Any, X: Any, y: Any, sample_weight: Any, *, reset: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``X, y, sample_weight`` as float64 arrays, checked as :meth:`fit` needs them.

    ``reset=False`` (a warm start) checks ``X`` against the features of the earlier fit
    instead of recording new ones, as ``validate_data`` does for ``predict``.

    Raises
    ------
    ValueError
        On text cells (naming the column and row), duplicate column names, a weight sum that is
        not positive, and everything ``validate_data`` rejects (NaN, inf, shapes, sizes).
    """
    _check_unique_columns(X)
    try:
        X, y = validate_data(estimator, X, y, y_numeric=True, dtype=np.float64, reset=reset)
    except (ValueError, TypeError) as exc:
        explained = _explained(X=X, y=y) if _is_conversion_error(exc) else None
        if explained is None:
            raise
        raise explained from exc
    if y.dtype.kind in "USO":  # text labels survive validate_data's y_numeric conversion
        try:
            y = y.astype(np.float64)
        except ValueError as exc:
            explained = _explained(y=y)
            if explained is None:
                raise
            raise explained from exc
    y = y.astype(np.float64, copy=False)  # integer and boolean targets too
    sample_weight = _check_sample_weight(
        sample_weight, X, dtype=np.float64, ensure_non_negative=True
    )
    if not sample_weight.sum() > 0:
        raise ValueError("sample_weight must have a positive sum.")
    return X, y, sample_weight


def validate_predict_input(estimator: Any, X: Any) -> np.ndarray:
    """``X`` as a float64 array with the features seen in fit."""
    _check_unique_columns(X)
    try:
        return validate_data(estimator, X, reset=False, dtype=np.float64)
    except (ValueError, TypeError) as exc:
        explained = _explained(X=X) if _is_conversion_error(exc) else None
        if explained is None:
            raise
        raise explained from exc


def check_error_is_finite(fitness: Fitness, y: np.ndarray, sample_weight: np.ndarray) -> None:
    """Refuse a target whose error is not finite even for the best constant model.

    Squared errors overflow float64 once ``|y|`` passes about 1e154; then every program scores
    ``inf`` and the search is blind. Failing before the first generation names the cause.
    """
    with np.errstate(all="ignore"):
        mean = np.sum(sample_weight * y) / np.sum(sample_weight)
        baseline = fitness.loss(y, np.full_like(y, mean), sample_weight)
    if not np.isfinite(baseline):
        raise ValueError(
            f"The {fitness.name!r} error of a constant model is not finite for this y "
            f"(|y| up to {np.max(np.abs(y)):.3g}): the metric overflows float64 at this scale. "
            "Rescale y, e.g. divide it by its standard deviation, and scale predictions back."
        )
