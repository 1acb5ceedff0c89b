"""The steps of a measured input: where it jumps and then holds, for step-response checks."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Step", "find_steps"]


@dataclass(frozen=True)
class Step:
    """One step of an input: at sample ``index`` it changes by ``size`` from ``before`` and
    holds for ``hold`` samples (to the next change or the record's end)."""

    index: int
    before: float
    size: float
    hold: int


def find_steps(u, *, min_size: float = 0.1, min_hold: int = 10,
               tolerance: float = 0.01) -> list[Step]:
    """The steps of input ``u``: jumps of at least ``min_size`` of its range, held after.

    A sample starts a step when the input differs from the previous sample by at least
    ``min_size`` times its range (max - min) and then stays within ``tolerance`` times that
    range of its new value for at least ``min_hold`` samples, and must have held its old
    value as long before (so that the system starts near rest).

    Parameters
    ----------
    u : array-like of shape (n_samples,)
        One input, equally sampled.
    min_size : float, default=0.1
        The smallest jump, as a fraction of the input's range, in (0, 1].
    min_hold : int, default=10
        Samples the input must hold before and after the jump.
    tolerance : float, default=0.01
        How far from a held value the input may wander, as a fraction of its range.

    Returns
    -------
    steps : list of Step
        In time order; empty for a constant input or one without held steps.

    Examples
    --------
    >>> find_steps([0.0] * 20 + [1.0] * 30 + [0.5] * 5)
    [Step(index=20, before=0.0, size=1.0, hold=30)]
    """
    u = np.asarray(u, dtype=float)
    if u.ndim != 1 or u.size == 0 or not np.all(np.isfinite(u)):
        raise ValueError(f"u must be one finite input of shape (n_samples,), got an array "
                         f"of shape {u.shape}" + ("" if u.ndim != 1 or u.size == 0 else
                                                   " with non-finite values") + ".")
    if not 0.0 < min_size <= 1.0:
        raise ValueError(f"min_size must be in (0, 1], got {min_size!r}.")
    if int(min_hold) != min_hold or min_hold < 1:
        raise ValueError(f"min_hold must be a positive integer, got {min_hold!r}.")
    if not 0.0 <= tolerance < min_size:
        raise ValueError(f"tolerance must be in [0, min_size), got {tolerance!r}.")
    span = float(u.max() - u.min())
    if span == 0.0:
        return []
    jumps = np.flatnonzero(np.abs(np.diff(u)) >= min_size * span) + 1
    steps = []
    for index in jumps.tolist():
        hold = _held(u[index:], tolerance * span)
        held_before = _held(u[index - 1::-1], tolerance * span)
        if hold >= min_hold and held_before >= min_hold:
            steps.append(Step(index, float(u[index - 1]), float(u[index] - u[index - 1]),
                              hold))
    return steps


def _held(values: np.ndarray, tolerance: float) -> int:
    """How many leading samples of ``values`` stay within ``tolerance`` of the first."""
    away = np.flatnonzero(np.abs(values - values[0]) > tolerance)
    return int(away[0]) if away.size else int(values.size)
