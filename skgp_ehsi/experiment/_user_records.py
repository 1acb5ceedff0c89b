"""Reading a user's logged records from CSV files into the layout the experiment reads.

A record becomes a frame with the columns ``time``, ``command``, ``position`` and ``speed``.
A missing speed column is derived from the position with the causal filter of
:func:`~skgp_ehsi.dynamics.derive_speed`, so that training and free-run simulation see the same
speed. Every problem (missing column, text in a numeric column, NaN, uneven or unsorted time
stamps, too few rows) raises ``ValueError`` naming the file, the column and the first bad row.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..dynamics import LINE_INDEX, derive_speed, infer_sampling_period, validate_record

__all__ = ["ColumnMap", "read_user_records", "split_record"]

MIN_ROWS = 20


@dataclass(frozen=True)
class ColumnMap:
    """Where the signals are in the user's files, and how they were sampled."""

    command: str = "command"
    position: str = "position"
    speed: str | None = "speed"
    time: str | None = "time"
    sampling_period: float | None = None
    speed_time_constant: float | None = None


def _read_csv(path: Path) -> pd.DataFrame:
    if not path.exists():
        raise ValueError(f"{path}: no such file.")
    if not path.is_file():
        raise ValueError(f"{path} is not a regular file (a folder, a device or a pipe); give "
                         "the CSV file itself.")
    try:
        with open(path, newline="", encoding="utf-8") as stream:
            header = next(csv.reader(stream), [])
        frame = pd.read_csv(path)
    except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError, csv.Error,
            OSError) as error:
        raise ValueError(f"{path}: not a readable CSV file ({error}).") from error
    # pandas would rename a repeated name ("position.1") and the first would be used silently.
    repeated = sorted({name for name in header if header.count(name) > 1})
    if repeated:
        raise ValueError(f"{path}: the column name(s) {', '.join(map(repr, repeated))} appear "
                         "more than once in the header; each column needs its own name.")
    # Line 1 is the header: errors name the line a user finds in an editor.
    frame.index = pd.RangeIndex(2, len(frame) + 2, name=LINE_INDEX)
    return frame


def _standard_record(frame: pd.DataFrame, columns: ColumnMap, name: str) -> pd.DataFrame:
    required = [columns.command, columns.position]
    has_speed = columns.speed is not None and columns.speed in frame.columns
    if columns.speed not in (None, "speed") and not has_speed:
        # A speed column named on purpose but absent is a typo, not a request to derive it.
        raise ValueError(f"{name} has no speed column {columns.speed!r}; available columns: "
                         f"{', '.join(repr(c) for c in frame.columns)}.")
    if columns.time is not None and columns.time not in frame.columns:
        raise ValueError(
            f"{name} has no time column {columns.time!r}; name it with --time-column, or give "
            "--time-column none --sampling-period SECONDS. Its columns: "
            f"{', '.join(repr(c) for c in frame.columns)}."
        )
    checked = validate_record(
        frame,
        required_columns=required + ([columns.speed] if has_speed else []),
        time_column=columns.time,
        min_rows=MIN_ROWS,
        name=name,
    )
    if columns.time is not None:
        time = checked[columns.time].to_numpy()
        period = infer_sampling_period(time, name=f"{name}: {columns.time}",
                                       first_line=int(checked.index[0]))
        if columns.sampling_period is not None and not np.isclose(
            period, columns.sampling_period, rtol=1e-2
        ):
            raise ValueError(
                f"{name}: the time stamps say a sampling period of {period:g} s, but "
                f"--sampling-period is {columns.sampling_period:g} s."
            )
    elif columns.sampling_period is None:
        raise ValueError(f"{name}: without a time column, give the sampling period "
                         "(--sampling-period SECONDS).")
    else:
        period = columns.sampling_period
        time = np.arange(len(checked)) * period
    position = checked[columns.position].to_numpy()
    if np.ptp(position) == 0:
        raise ValueError(f"{name}: column {columns.position!r} is constant "
                         f"({position[0]:g} throughout); there is no response to identify.")
    if has_speed:
        speed = checked[columns.speed].to_numpy()
    else:
        speed = derive_speed(position, period, columns.speed_time_constant)
    return pd.DataFrame(
        {
            "time": time - time[0],
            "command": checked[columns.command].to_numpy(),
            "position": position,
            "speed": speed,
        }
    )


def read_user_records(paths: dict[str, Path], columns: ColumnMap) -> dict[str, pd.DataFrame]:
    """Read and check each CSV file; keys are the record names, the first is for training.

    Parameters
    ----------
    paths : dict of str to Path
        Record name to CSV file.
    columns : ColumnMap
        Column names, sampling period (needed without a time column) and speed filter.

    Returns
    -------
    records : dict of str to pandas.DataFrame
        Each with the columns ``time`` (from 0), ``command``, ``position``, ``speed``.

    Raises
    ------
    ValueError
        Naming the file, the column and the first offending row.
    """
    records = {}
    periods = {}
    frames = {name: _read_csv(Path(path)) for name, path in paths.items()}
    if columns.speed is not None:
        with_speed = [str(paths[n]) for n, frame in frames.items() if columns.speed in frame]
        without = [str(paths[n]) for n, frame in frames.items() if columns.speed not in frame]
        if with_speed and without:
            # Measured in some records, derived in others: the model would be fitted and
            # scored on two different signals.
            raise ValueError(
                f"{', '.join(with_speed)} {'has' if len(with_speed) == 1 else 'have'} a speed "
                f"column {columns.speed!r} and {', '.join(without)} not; give it in every file "
                "or in none (then it is derived from the position in all of them)."
            )
    for name, path in paths.items():
        record = _standard_record(frames[name], columns, str(path))
        records[name] = record
        # The mean step, as the estimators read it: one rounded stamp does not decide.
        periods[name] = infer_sampling_period(record["time"].to_numpy(), name=str(path))
    first = next(iter(periods.values()))
    for name, period in periods.items():
        if not np.isclose(period, first, rtol=1e-2):
            raise ValueError(
                f"The records are sampled differently ({paths[name]}: {period:g} s, "
                f"first record: {first:g} s); resample them to one period first."
            )
    return records


def split_record(record: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """One record cut in three, like the paper's three: 60 % train, then two 20 % validations.

    Each validation part starts from its own first measured sample, as a separate experiment
    would.
    """
    n = len(record)
    if n < 5 * MIN_ROWS:
        raise ValueError(
            f"A single record needs at least {5 * MIN_ROWS} rows to be split into training and "
            f"two validation parts; it has {n}. Give --validation files instead."
        )
    cut_1, cut_2 = int(0.6 * n), int(0.8 * n)
    parts = {"train": record.iloc[:cut_1], "validation_1": record.iloc[cut_1:cut_2],
             "validation_2": record.iloc[cut_2:]}
    return {
        name: part.assign(time=part["time"] - part["time"].iloc[0]).reset_index(drop=True)
        for name, part in parts.items()
    }
