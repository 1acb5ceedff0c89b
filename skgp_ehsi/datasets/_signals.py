"""Excitation signals for identification experiments: steps, sines, chirps, multisines, PRBS.

Every generator is a function of time. Pass the sample times ``time`` (seconds) or, instead,
``n_samples`` and ``sampling_period`` (then ``time = arange(n_samples) * sampling_period``).
Signals combine with plain numpy: add them sample by sample (``a + b``, same time vector) or
chain experiments with ``numpy.concatenate`` (each segment starts from its own time zero);
``numpy.clip`` bounds the result to the drive's range.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

__all__ = [
    "chirp_signal",
    "multisine_signal",
    "prbs_signal",
    "sample_times",
    "sine_signal",
    "step_signal",
]


def sample_times(n_samples: int, sampling_period: float) -> np.ndarray:
    """Sample times ``arange(n_samples) * sampling_period`` [s], with checked arguments.

    Examples
    --------
    >>> sample_times(4, 0.5)
    array([0. , 0.5, 1. , 1.5])
    """
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)):
        raise TypeError(f"n_samples must be an int, got {type(n_samples).__name__}.")
    if n_samples < 0:
        raise ValueError(f"n_samples must be >= 0, got {n_samples}.")
    _check_positive(sampling_period, "sampling_period")
    return np.arange(int(n_samples)) * float(sampling_period)


def _resolve_time(time: Any, n_samples: int | None, sampling_period: float | None) -> np.ndarray:
    if time is None:
        if n_samples is None or sampling_period is None:
            raise ValueError("Give either time, or both n_samples and sampling_period.")
        return sample_times(n_samples, sampling_period)
    if n_samples is not None or sampling_period is not None:
        raise ValueError("Give either time, or n_samples and sampling_period, not both.")
    t = np.asarray(time, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"time must be 1-D, got shape {t.shape}.")
    if not np.all(np.isfinite(t)):
        raise ValueError("time must be finite.")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError("time must be strictly increasing.")
    return t


def _check_number(value: Any, name: str) -> None:
    # bool is an int to Python, but amplitude=True is a mistake, not 1.0.
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__}.")


def _check_positive(value: Any, name: str) -> float:
    _check_number(value, name)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}.")
    return float(value)


def _check_finite(value: Any, name: str) -> float:
    _check_number(value, name)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}.")
    return float(value)


def _check_non_negative(value: Any, name: str) -> float:
    value = _check_finite(value, name)
    if value < 0:
        raise ValueError(f"{name} must be >= 0, got {value!r}.")
    return value


def step_signal(
    time: Any = None,
    *,
    n_samples: int | None = None,
    sampling_period: float | None = None,
    step_times: Sequence[float],
    levels: Sequence[float],
    initial: float = 0.0,
) -> np.ndarray:
    """Piecewise-constant signal: ``levels[i]`` from ``step_times[i]`` on.

    Parameters
    ----------
    time : array-like of shape (n,), optional
        Sample times [s]; alternatively give ``n_samples`` and ``sampling_period``.
    n_samples : int, optional
    sampling_period : float, optional
    step_times : sequence of float
        Strictly increasing switching times [s].
    levels : sequence of float
        Value held from each switching time on; same length as ``step_times``.
    initial : float, default=0.0
        Value before the first switching time.

    Returns
    -------
    signal : ndarray of shape (n,)

    Examples
    --------
    >>> step_signal(n_samples=6, sampling_period=1.0, step_times=[2, 4], levels=[1.0, -1.0])
    array([ 0.,  0.,  1.,  1., -1., -1.])
    """
    t = _resolve_time(time, n_samples, sampling_period)
    switch = np.asarray(step_times, dtype=float)
    values = np.asarray(levels, dtype=float)
    if switch.ndim != 1 or values.ndim != 1 or switch.size != values.size:
        raise ValueError("step_times and levels must be 1-D sequences of the same length, got "
                         f"{switch.size} and {values.size}.")
    if not (np.all(np.isfinite(switch)) and np.all(np.isfinite(values))):
        raise ValueError("step_times and levels must be finite.")
    if switch.size > 1 and not np.all(np.diff(switch) > 0):
        raise ValueError("step_times must be strictly increasing.")
    initial = _check_finite(initial, "initial")
    # Index of the last switch at or before each time; -1 (before the first) takes initial.
    index = np.searchsorted(switch, t, side="right") - 1
    return np.where(index >= 0, values[np.maximum(index, 0)] if values.size else initial, initial)


def sine_signal(
    time: Any = None,
    *,
    n_samples: int | None = None,
    sampling_period: float | None = None,
    amplitude: float = 1.0,
    frequency: float = 1.0,
    phase: float = 0.0,
    offset: float = 0.0,
) -> np.ndarray:
    """``offset + amplitude * sin(2 pi frequency t + phase)``.

    Parameters
    ----------
    time : array-like of shape (n,), optional
        Sample times [s]; alternatively give ``n_samples`` and ``sampling_period``.
    n_samples : int, optional
    sampling_period : float, optional
    amplitude : float, default=1.0
        Peak amplitude (>= 0).
    frequency : float, default=1.0
        Frequency [Hz] (> 0).
    phase : float, default=0.0
        Phase at ``t = 0`` [rad].
    offset : float, default=0.0

    Returns
    -------
    signal : ndarray of shape (n,)

    Examples
    --------
    >>> sine_signal(n_samples=4, sampling_period=0.25, amplitude=2.0, frequency=1.0).round(12)
    array([ 0.,  2.,  0., -2.])
    """
    t = _resolve_time(time, n_samples, sampling_period)
    amplitude = _check_non_negative(amplitude, "amplitude")
    frequency = _check_positive(frequency, "frequency")
    phase, offset = _check_finite(phase, "phase"), _check_finite(offset, "offset")
    return offset + amplitude * np.sin(2.0 * np.pi * frequency * t + phase)


def chirp_signal(
    time: Any = None,
    *,
    n_samples: int | None = None,
    sampling_period: float | None = None,
    f_start: float,
    f_end: float,
    amplitude: float = 1.0,
    method: str = "linear",
    offset: float = 0.0,
) -> np.ndarray:
    """Swept sine from ``f_start`` at the first sample to ``f_end`` at the last.

    The sweep starts at zero with a rising slope, so it can follow a quiet segment without
    a jump.

    Parameters
    ----------
    time : array-like of shape (n,), optional
        Sample times [s]; alternatively give ``n_samples`` and ``sampling_period``.
    n_samples : int, optional
    sampling_period : float, optional
    f_start, f_end : float
        Instantaneous frequency at the first and last sample [Hz] (> 0).
    amplitude : float, default=1.0
        Peak amplitude (>= 0).
    method : {"linear", "logarithmic"}, default="linear"
        How the instantaneous frequency moves between the two.
    offset : float, default=0.0

    Returns
    -------
    signal : ndarray of shape (n,)

    Examples
    --------
    >>> s = chirp_signal(n_samples=1000, sampling_period=0.01, f_start=0.1, f_end=2.0)
    >>> float(s[0]), bool(abs(s).max() <= 1.0)
    (0.0, True)
    """
    t = _resolve_time(time, n_samples, sampling_period)
    f0, f1 = _check_positive(f_start, "f_start"), _check_positive(f_end, "f_end")
    amplitude = _check_non_negative(amplitude, "amplitude")
    offset = _check_finite(offset, "offset")
    if method not in ("linear", "logarithmic"):
        raise ValueError(f"method must be 'linear' or 'logarithmic', got {method!r}.")
    if t.size == 0:
        return t.copy()
    tau = t - t[0]
    span = tau[-1] if tau[-1] > 0 else 1.0
    if method == "linear" or f0 == f1:
        # Phase is the integral of the instantaneous frequency f0 + (f1 - f0) tau / span.
        cycles = f0 * tau + 0.5 * (f1 - f0) / span * tau**2
    else:
        ratio = f1 / f0
        cycles = f0 * span / math.log(ratio) * (ratio ** (tau / span) - 1.0)
    return offset + amplitude * np.sin(2.0 * np.pi * cycles)


def multisine_signal(
    time: Any = None,
    *,
    n_samples: int | None = None,
    sampling_period: float | None = None,
    frequencies: Sequence[float],
    amplitudes: float | Sequence[float] = 1.0,
    phases: str | Sequence[float] = "schroeder",
    peak: float | None = None,
    random_state: int | np.random.Generator | None = None,
) -> np.ndarray:
    """Sum of sines ``sum_k a_k sin(2 pi f_k t + phi_k)``.

    Parameters
    ----------
    time : array-like of shape (n,), optional
        Sample times [s]; alternatively give ``n_samples`` and ``sampling_period``.
    n_samples : int, optional
    sampling_period : float, optional
    frequencies : sequence of float
        Component frequencies [Hz] (> 0).
    amplitudes : float or sequence of float, default=1.0
        Amplitude of every component, or one per component (>= 0).
    phases : {"schroeder", "random"} or sequence of float, default="schroeder"
        Schroeder phases ``-pi k (k - 1) / K`` keep the crest factor low; "random" draws them
        uniformly in ``[0, 2 pi)`` from ``random_state``; or give one phase per component.
    peak : float or None, default=None
        If given, scale the result so that its largest absolute value is ``peak``.
    random_state : int, numpy.random.Generator or None, default=None
        Seed for ``phases="random"``.

    Returns
    -------
    signal : ndarray of shape (n,)
        Bounded by ``sum(amplitudes)``, or by ``peak`` when given.

    Examples
    --------
    >>> s = multisine_signal(n_samples=500, sampling_period=0.01, frequencies=[0.5, 1.5, 3.0],
    ...                      peak=2.0)
    >>> float(abs(s).max())
    2.0
    """
    t = _resolve_time(time, n_samples, sampling_period)
    freqs = np.asarray(frequencies, dtype=float)
    if freqs.ndim != 1 or freqs.size == 0 or not np.all(np.isfinite(freqs) & (freqs > 0)):
        raise ValueError("frequencies must be a non-empty sequence of finite values > 0.")
    amps = np.asarray(amplitudes, dtype=float)
    if amps.ndim == 0:
        amps = np.full(freqs.shape, float(amps))
    if amps.shape != freqs.shape:
        raise ValueError(f"amplitudes must be a number or have {freqs.size} values, "
                         f"got {amps.size}.")
    if not np.all(np.isfinite(amps) & (amps >= 0)):
        raise ValueError("amplitudes must be finite and >= 0.")
    k = np.arange(1, freqs.size + 1)
    if isinstance(phases, str):
        if phases == "schroeder":
            phi = -np.pi * k * (k - 1) / freqs.size
        elif phases == "random":
            phi = np.random.default_rng(random_state).uniform(0.0, 2.0 * np.pi, freqs.size)
        else:
            raise ValueError(f"phases must be 'schroeder', 'random' or a sequence, "
                             f"got {phases!r}.")
    else:
        phi = np.asarray(phases, dtype=float)
        if phi.shape != freqs.shape or not np.all(np.isfinite(phi)):
            raise ValueError(f"phases must have {freqs.size} finite values.")
    signal = np.sin(2.0 * np.pi * np.outer(t, freqs) + phi) @ amps
    if peak is not None:
        peak = _check_positive(peak, "peak")
        largest = float(np.max(np.abs(signal))) if signal.size else 0.0
        if largest > 0:
            signal = signal * (peak / largest)
        elif signal.size:
            raise ValueError(f"peak={peak:g} cannot scale a signal that is 0 everywhere "
                             "(its amplitudes are all 0, or its times all hit zeros).")
    return signal


def prbs_signal(
    time: Any = None,
    *,
    n_samples: int | None = None,
    sampling_period: float | None = None,
    clock_period: float,
    amplitude: float | tuple[float, float] = 1.0,
    modulated: bool = True,
    random_state: int | np.random.Generator | None = None,
) -> np.ndarray:
    """Pseudo-random binary sequence, plain or amplitude-modulated (APRBS).

    At every tick of a clock of period ``clock_period`` a random bit decides whether the
    signal switches, so hold times are multiples of the clock period (geometric, mean two
    ticks); sampled, a switch shows at the first sample at or after its tick, so with a clock
    period that is not a multiple of the sampling period the sampled holds differ from those
    multiples by up to one sample. A plain PRBS alternates between the two ends of the range;
    the amplitude-modulated version (Nelles, *Nonlinear System Identification*, 2001) draws
    a new level uniformly in the range at each switch, which excites a nonlinear plant at
    many operating points.

    Parameters
    ----------
    time : array-like of shape (n,), optional
        Sample times [s]; alternatively give ``n_samples`` and ``sampling_period``.
    n_samples : int, optional
    sampling_period : float, optional
    clock_period : float
        Shortest hold time [s] (> 0).
    amplitude : float or (low, high), default=1.0
        Range ``[-amplitude, amplitude]``, or ``[low, high]``.
    modulated : bool, default=True
        Draw each level in the range (APRBS) instead of switching between its ends.
    random_state : int, numpy.random.Generator or None, default=None
        Seed: the same seed gives the same signal.

    Returns
    -------
    signal : ndarray of shape (n,)
        Inside the range.

    Examples
    --------
    >>> s = prbs_signal(n_samples=1000, sampling_period=0.01, clock_period=0.1,
    ...                 amplitude=(-2.0, 3.0), random_state=0)
    >>> bool(s.min() >= -2.0 and s.max() <= 3.0)
    True
    >>> np.array_equal(s, prbs_signal(n_samples=1000, sampling_period=0.01, clock_period=0.1,
    ...                               amplitude=(-2.0, 3.0), random_state=0))
    True
    """
    t = _resolve_time(time, n_samples, sampling_period)
    clock = _check_positive(clock_period, "clock_period")
    if np.ndim(amplitude) == 0:
        high = _check_finite(amplitude, "amplitude")
        # Not _check_non_negative: like the pair's messages below, this one echoes the
        # argument as given.
        if high < 0:
            raise ValueError(f"amplitude must be >= 0, got {amplitude!r}.")
        low = -high
    else:
        if len(amplitude) != 2:
            raise ValueError(f"amplitude must be a number or a (low, high) pair, "
                             f"got {amplitude!r}.")
        low, high = (_check_finite(v, "amplitude") for v in amplitude)
        if low > high:
            raise ValueError(f"amplitude range must have low <= high, got {amplitude!r}.")
    if not isinstance(modulated, (bool, np.bool_)):
        raise TypeError(f"modulated must be a bool, got {type(modulated).__name__}.")
    rng = np.random.default_rng(random_state)
    if t.size == 0:
        return t.copy()
    ticks = np.floor((t - t[0]) / clock + 1e-9).astype(np.int64)
    n_ticks = int(ticks[-1]) + 1
    # Interval number of each tick: the signal switches at ticks whose bit is 1.
    switches = rng.integers(0, 2, n_ticks)
    switches[0] = 0
    interval = np.cumsum(switches)
    if modulated:
        levels = rng.uniform(low, high, int(interval[-1]) + 1)
    else:
        start_high = bool(rng.integers(0, 2))
        levels = np.where((np.arange(int(interval[-1]) + 1) % 2 == 0) == start_high, high, low)
    return levels[interval[ticks]]
