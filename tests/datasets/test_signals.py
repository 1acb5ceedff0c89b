"""Excitation signals: shapes, bounds, seeding and argument checks."""

from __future__ import annotations

import numpy as np
import pytest

from skgp_ehsi.datasets import (
    chirp_signal,
    multisine_signal,
    prbs_signal,
    sample_times,
    sine_signal,
    step_signal,
)

DT = 0.01
N = 2000
T = sample_times(N, DT)

GENERATORS = {
    "step": (step_signal, {"step_times": [1.0, 5.0], "levels": [2.0, -3.0]}),
    "sine": (sine_signal, {"amplitude": 2.5, "frequency": 0.7}),
    "chirp": (chirp_signal, {"f_start": 0.1, "f_end": 3.0, "amplitude": 1.5}),
    "multisine": (multisine_signal, {"frequencies": [0.3, 0.9, 2.1], "amplitudes": 1.0}),
    "prbs": (prbs_signal, {"clock_period": 0.2, "amplitude": 4.0, "random_state": 0}),
}


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_time_vector_and_sample_count_agree(name):
    func, kwargs = GENERATORS[name]
    by_time = func(T, **kwargs)
    by_count = func(n_samples=N, sampling_period=DT, **kwargs)
    assert by_time.shape == (N,) and by_time.dtype == float
    np.testing.assert_array_equal(by_time, by_count)
    assert np.all(np.isfinite(by_time))
    assert func(np.array([]), **kwargs).shape == (0,)


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_time_arguments_are_checked(name):
    func, kwargs = GENERATORS[name]
    with pytest.raises(ValueError, match="either"):
        func(**kwargs)
    with pytest.raises(ValueError, match="not both"):
        func(T, n_samples=N, sampling_period=DT, **kwargs)
    with pytest.raises(ValueError, match="increasing"):
        func(T[::-1], **kwargs)
    with pytest.raises(ValueError, match="1-D"):
        func(T.reshape(2, -1), **kwargs)
    with pytest.raises(ValueError):
        func(n_samples=N, sampling_period=-DT, **kwargs)
    with pytest.raises(TypeError):
        func(n_samples=10.5, sampling_period=DT, **kwargs)


def test_sample_times():
    np.testing.assert_array_equal(sample_times(3, 0.5), [0.0, 0.5, 1.0])
    with pytest.raises(ValueError):
        sample_times(-1, 0.1)
    with pytest.raises(TypeError):
        sample_times(True, 0.1)


def test_step_values():
    s = step_signal(T, step_times=[1.0, 5.0], levels=[2.0, -3.0], initial=0.5)
    assert np.all(s[T < 1.0] == 0.5)
    assert np.all(s[(T >= 1.0) & (T < 5.0)] == 2.0)
    assert np.all(s[T >= 5.0] == -3.0)
    assert np.all(step_signal(T, step_times=[], levels=[], initial=1.0) == 1.0)
    with pytest.raises(ValueError, match="same length"):
        step_signal(T, step_times=[1.0, 2.0], levels=[1.0])
    with pytest.raises(ValueError, match="increasing"):
        step_signal(T, step_times=[2.0, 1.0], levels=[1.0, 2.0])


def test_sine_values_and_bounds():
    s = sine_signal(T, amplitude=2.5, frequency=0.5, offset=1.0)
    np.testing.assert_allclose(s, 1.0 + 2.5 * np.sin(np.pi * T))
    assert s.max() <= 3.5 and s.min() >= -1.5
    with pytest.raises(ValueError):
        sine_signal(T, frequency=0.0)
    with pytest.raises(ValueError):
        sine_signal(T, amplitude=-1.0)
    with pytest.raises(TypeError):
        sine_signal(T, amplitude="big")


def test_chirp_sweeps_between_its_frequencies():
    s = chirp_signal(T, f_start=0.5, f_end=4.0, amplitude=2.0)
    assert s[0] == 0.0 and np.max(np.abs(s)) <= 2.0
    crossings = np.flatnonzero(np.diff(np.signbit(s)))
    # Each half period lasts 1 / (2 f) with the linear instantaneous frequency f at its middle.
    half = np.diff(T[crossings])
    middle = (T[crossings[1:]] + T[crossings[:-1]]) / 2
    expected = 1 / (2 * (0.5 + (4.0 - 0.5) * middle / T[-1]))
    np.testing.assert_allclose(half, expected, rtol=0.05, atol=2 * DT)
    # A linear sweep covers (f0 + f1) / 2 * duration cycles; a logarithmic one fewer.
    n_lin = crossings.size / 2
    assert n_lin == pytest.approx((0.5 + 4.0) / 2 * T[-1], abs=1.0)
    log = chirp_signal(T, f_start=0.5, f_end=4.0, method="logarithmic")
    assert np.flatnonzero(np.diff(np.signbit(log))).size / 2 < n_lin
    np.testing.assert_allclose(chirp_signal(T, f_start=1.0, f_end=1.0),
                               sine_signal(T, frequency=1.0), atol=1e-9)
    with pytest.raises(ValueError, match="method"):
        chirp_signal(T, f_start=1.0, f_end=2.0, method="cubic")
    with pytest.raises(ValueError):
        chirp_signal(T, f_start=-1.0, f_end=2.0)


def test_multisine_bounds_phases_and_seeding():
    freqs = [0.2, 0.5, 1.1, 2.3]
    amps = [1.0, 0.5, 0.25, 0.25]
    s = multisine_signal(T, frequencies=freqs, amplitudes=amps)
    assert np.max(np.abs(s)) <= sum(amps)
    peaked = multisine_signal(T, frequencies=freqs, amplitudes=amps, peak=3.0)
    assert np.max(np.abs(peaked)) == pytest.approx(3.0)
    np.testing.assert_allclose(peaked / s, peaked[1] / s[1])
    r1 = multisine_signal(T, frequencies=freqs, phases="random", random_state=1)
    r2 = multisine_signal(T, frequencies=freqs, phases="random", random_state=1)
    r3 = multisine_signal(T, frequencies=freqs, phases="random", random_state=2)
    np.testing.assert_array_equal(r1, r2)
    assert not np.allclose(r1, r3)
    explicit = multisine_signal(T, frequencies=[1.0], phases=[0.0])
    np.testing.assert_allclose(explicit, sine_signal(T, frequency=1.0), atol=1e-12)
    for bad in ({"frequencies": []}, {"frequencies": [1.0, -2.0]},
                {"frequencies": [1.0], "amplitudes": [1.0, 2.0]},
                {"frequencies": [1.0], "amplitudes": -1.0},
                {"frequencies": [1.0], "phases": "zero"},
                {"frequencies": [1.0, 2.0], "phases": [0.0]},
                {"frequencies": [1.0], "peak": 0.0}):
        with pytest.raises(ValueError):
            multisine_signal(T, **bad)


def test_prbs_levels_holds_and_seeding():
    binary = prbs_signal(T, clock_period=0.2, amplitude=(-1.0, 3.0), modulated=False,
                         random_state=0)
    assert set(np.unique(binary)) == {-1.0, 3.0}
    aprbs = prbs_signal(T, clock_period=0.2, amplitude=4.0, random_state=0)
    assert aprbs.min() >= -4.0 and aprbs.max() <= 4.0
    levels = np.unique(aprbs)
    assert levels.size > 20  # amplitude-modulated: many levels
    # Switches only on clock ticks, so every hold lasts a whole number of clock periods.
    switch_times = T[1:][np.diff(aprbs) != 0]
    np.testing.assert_allclose(switch_times / 0.2, np.round(switch_times / 0.2), atol=1e-9)
    np.testing.assert_array_equal(aprbs, prbs_signal(T, clock_period=0.2, amplitude=4.0,
                                                     random_state=0))
    other = prbs_signal(T, clock_period=0.2, amplitude=4.0, random_state=1)
    assert not np.array_equal(aprbs, other)
    rng = np.random.default_rng(7)
    a, b = prbs_signal(T, clock_period=0.2, random_state=rng), prbs_signal(
        T, clock_period=0.2, random_state=rng)
    assert not np.array_equal(a, b)  # a Generator advances
    for bad in ({"clock_period": 0.0}, {"clock_period": 0.2, "amplitude": (2.0, 1.0)},
                {"clock_period": 0.2, "amplitude": -1.0},
                {"clock_period": 0.2, "amplitude": (1.0, 2.0, 3.0)}):
        with pytest.raises(ValueError):
            prbs_signal(T, **bad)
    with pytest.raises(TypeError):
        prbs_signal(T, clock_period=0.2, modulated="yes")


def test_signals_combine_with_numpy():
    base = step_signal(T, step_times=[2.0], levels=[1.0])
    ripple = sine_signal(T, amplitude=0.2, frequency=3.0)
    total = np.clip(base + ripple, -1.0, 1.0)
    assert total.shape == (N,) and total.max() <= 1.0
    chained = np.concatenate([base, chirp_signal(T, f_start=0.1, f_end=1.0)])
    assert chained.shape == (2 * N,)


def test_a_peak_cannot_scale_a_multisine_of_zero_amplitudes():
    with pytest.raises(ValueError, match="peak=1 cannot scale a signal that is 0 everywhere"):
        multisine_signal(n_samples=100, sampling_period=0.01, frequencies=[1.0, 2.0],
                         amplitudes=0.0, peak=1.0)
    silent = multisine_signal(n_samples=100, sampling_period=0.01, frequencies=[1.0],
                              amplitudes=0.0)  # no peak asked: zeros are the answer
    assert not silent.any()
