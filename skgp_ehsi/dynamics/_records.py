"""Checks on user records, shared by the features, the simulator and the command line.

A record is a time series with one row per sample. Errors name the column and the first bad row,
because the usual culprit is one hand-edited or truncated line of a CSV file.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import pandas as pd

__all__ = ["PERIOD_RTOL", "RECORD_COLUMNS", "infer_sampling_period", "validate_record"]

#: Two records whose sampling periods differ by less than this share it: loggers and rounded
#: CSV stamps give slightly different mean steps for the same nominal rate.
PERIOD_RTOL = 1e-2

#: Column order of a record given as a 2-D array (and the default column names of a DataFrame).
RECORD_COLUMNS = ("time", "command", "position", "speed")

# Real loggers jitter and CSV files round their time stamps; a dropped or repeated sample is an
# error of 100 %, far beyond this.
_DEFAULT_TIME_RTOL = 1e-2
# Stamps rounded to a logger's resolution make single steps uneven (300 Hz stamps rounded to
# 0.1 ms: steps of 3.3 and 3.4 ms, 3 % apart) while every stamp stays within half that
# resolution of one uniform grid; a dropped or doubled sample moves the grid by half a step.
# The grid's tolerance is this many times the step tolerance (a tenth of a step by default).
GRID_FACTOR = 10.0


#: Index name of a frame read from a file whose index holds the file's line numbers (as
#: the command line's CSV reader sets it): errors then name the line a user can look up.
LINE_INDEX = "line"


def _row(row: int, first_line: int | None) -> str:
    return f"row {row}" if first_line is None else f"data row {row} (line {first_line + row})"


def _where(frame: pd.DataFrame, row: int) -> str:
    """Describe a row by position, and by index label when the two differ."""
    label = frame.index[row]
    if frame.index.name == LINE_INDEX:
        return f"data row {row} (line {label})"
    if isinstance(frame.index, pd.RangeIndex) and label == row:
        return f"row {row}"
    return f"row {row} (index {label!r})"


def _as_float(frame: pd.DataFrame, column: str, name: str) -> np.ndarray:
    series = frame[column]
    if isinstance(series, pd.DataFrame):
        raise ValueError(f"{name}: column {column!r} appears {series.shape[1]} times.")
    if pd.api.types.is_complex_dtype(series.dtype):
        raise ValueError(f"{name}: column {column!r} is complex; a real number is expected.")
    if pd.api.types.is_numeric_dtype(series.dtype):
        return series.to_numpy(dtype=float, na_value=np.nan)
    # Object or string columns: usually one bad cell ("n/a", "1,5") made the whole column text.
    converted = pd.to_numeric(series, errors="coerce")
    offending = converted.isna() & series.notna()
    if offending.any():
        row = int(np.flatnonzero(offending.to_numpy())[0])
        raise ValueError(
            f"{name}: column {column!r} is not numeric: {_where(frame, row)} holds "
            f"{series.iloc[row]!r} ({int(offending.sum())} non-numeric value(s) in total)."
        )
    return converted.to_numpy(dtype=float, na_value=np.nan)


def _check_finite(frame: pd.DataFrame, column: str, values: np.ndarray, name: str) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{name}: column {column!r} holds {values[row]} at {_where(frame, row)} "
            f"({int(bad.sum())} NaN or infinite value(s) in total); remove or fill those rows."
        )


def infer_sampling_period(
    time: Sequence[float] | np.ndarray, *, rtol: float = _DEFAULT_TIME_RTOL, name: str = "time",
    first_line: int | None = None,
) -> float:
    """Sampling period of evenly spaced, increasing time stamps.

    The period is the mean step ``(t[-1] - t[0]) / (n - 1)``, which is less sensitive to rounded
    time stamps than any single step.

    Parameters
    ----------
    time : array-like of shape (n_samples,)
        Time stamps in seconds, at least two.
    rtol : float, default=0.01
        Largest accepted deviation of a step from the median step, relative to the median,
        unless every stamp lies within ``10 * rtol`` of a step (a tenth by default) of the
        uniform grid fitted to all stamps by least squares: stamps rounded to the logger's
        resolution, which a dropped or repeated sample is not (it moves the grid by half a
        step).
    name : str, default="time"
        Name used in error messages.
    first_line : int or None, default=None
        The line of a file that holds the first stamp: errors then name the file's line
        beside the row.

    Returns
    -------
    sampling_period : float

    Raises
    ------
    ValueError
        If there are fewer than two stamps, a stamp is not finite, the stamps do not increase
        strictly, or a step deviates from the period by more than ``rtol``. The message gives the
        row and the size of the offending step.

    Examples
    --------
    >>> infer_sampling_period([0.0, 0.01, 0.02, 0.03])
    0.01
    >>> infer_sampling_period([0.0, 0.01, 0.02, 0.04])
    Traceback (most recent call last):
    ...
    ValueError: time stamps are uneven: the step before row 3 is 0.02, 100% off the typical step 0.01 (tolerance 1%; 1 uneven step(s) in total).
    """  # noqa: E501
    t = np.asarray(time, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {t.shape}.")
    if t.size < 2:
        raise ValueError(f"{name}: at least 2 time stamps are needed, got {t.size}.")
    bad = ~np.isfinite(t)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name} holds {t[row]} at {_row(row, first_line)}.")
    step = np.diff(t)
    not_increasing = step <= 0
    if not_increasing.any():
        row = int(np.flatnonzero(not_increasing)[0]) + 1
        what = "repeats" if step[row - 1] == 0 else f"goes back by {-step[row - 1]:g}"
        raise ValueError(
            f"{name} stamps must increase strictly: at {_row(row, first_line)} the time "
            f"{t[row]:g} {what} "
            f"(previous stamp {t[row - 1]:g}); sort the record or remove duplicates."
        )
    # The median step is the reference, so that one gap is reported as the gap it is instead of
    # skewing the reference for every other step.
    typical = float(np.median(step))
    deviation = np.abs(step - typical) / typical
    uneven = np.flatnonzero(deviation > rtol)
    if uneven.size and _on_a_uniform_grid(t, GRID_FACTOR * rtol):
        uneven = uneven[:0]
    if uneven.size:
        row = int(uneven[np.argmax(deviation[uneven])]) + 1  # the worst step: a gap, say
        raise ValueError(
            f"{name} stamps are uneven: the step before {_row(row, first_line)} is "
            f"{step[row - 1]:g}, "
            f"{100 * deviation[row - 1]:.3g}% off the typical step {typical:g} "
            f"(tolerance {100 * rtol:g}%; {uneven.size} uneven step(s) in total)."
        )
    return float((t[-1] - t[0]) / (t.size - 1))


def _on_a_uniform_grid(t: np.ndarray, rtol: float) -> bool:
    """Does every stamp lie within ``rtol`` of a step of the least-squares line through the
    stamps against their index?"""
    k = np.arange(t.size, dtype=float)
    slope, intercept = np.polyfit(k, t, 1)
    return bool(slope > 0 and np.max(np.abs(t - (intercept + slope * k))) <= rtol * slope)


def validate_record(
    record: pd.DataFrame,
    *,
    required_columns: Iterable[str],
    optional_columns: Iterable[str] = (),
    time_column: str | None = None,
    min_rows: int = 2,
    time_rtol: float = _DEFAULT_TIME_RTOL,
    name: str = "record",
) -> pd.DataFrame:
    """Check a record and return its useful columns as floats.

    Parameters
    ----------
    record : pandas.DataFrame
        One row per sample. Columns not named here are ignored and may hold anything.
    required_columns : iterable of str
        Columns that must be present, numeric and finite.
    optional_columns : iterable of str, default=()
        Columns checked like the required ones when present, and otherwise left out.
    time_column : str or None, default=None
        If given, this column is required too, and its stamps must increase strictly and evenly
        (see :func:`infer_sampling_period`).
    min_rows : int, default=2
        Fewest rows accepted.
    time_rtol : float, default=0.01
        Tolerance on uneven time steps, relative to the sampling period.
    name : str, default="record"
        How the record is called in error messages, e.g. the file name.

    Returns
    -------
    checked : pandas.DataFrame
        The time column (if any), the required columns and the present optional columns, in that
        order, as float64, with the record's index.

    Raises
    ------
    TypeError
        If ``record`` is not a DataFrame.
    ValueError
        On a missing, duplicated, non-numeric or non-finite column, bad time stamps or too few
        rows; the message names the column and the first offending row.

    Examples
    --------
    >>> import pandas as pd
    >>> record = pd.DataFrame({"time": [0.0, 0.1, 0.2], "command": [1, 1, 1],
    ...                        "position": [0.0, 0.0, 0.1]})
    >>> validate_record(record, required_columns=["command", "position"], time_column="time")
       time  command  position
    0   0.0      1.0       0.0
    1   0.1      1.0       0.0
    2   0.2      1.0       0.1
    >>> validate_record(record, required_columns=["speed"])
    Traceback (most recent call last):
    ...
    ValueError: record is missing column 'speed'; available columns: 'time', 'command', 'position'.
    """
    if not isinstance(record, pd.DataFrame):
        raise TypeError(f"{name} must be a pandas DataFrame, got {type(record).__name__}.")
    required = [time_column] if time_column is not None else []
    required += [c for c in required_columns if c not in required]
    optional = [c for c in optional_columns if c not in required and c in record.columns]
    missing = [c for c in required if c not in record.columns]
    if missing:
        available = ", ".join(repr(c) for c in record.columns) or "none"
        plural = "s" if len(missing) > 1 else ""
        raise ValueError(
            f"{name} is missing column{plural} {', '.join(repr(c) for c in missing)}; "
            f"available columns: {available}."
        )
    if len(record) < min_rows:
        raise ValueError(f"{name} has {len(record)} row(s); at least {min_rows} are needed.")
    values = {}
    for column in required + optional:
        values[column] = _as_float(record, column, name)
        _check_finite(record, column, values[column], name)
    if time_column is not None and len(record) > 1:  # one stamp has no step to check
        first_line = int(record.index[0]) if record.index.name == LINE_INDEX else None
        infer_sampling_period(values[time_column], rtol=time_rtol, name=f"{name}: {time_column}",
                              first_line=first_line)
    return pd.DataFrame(values, index=record.index)
