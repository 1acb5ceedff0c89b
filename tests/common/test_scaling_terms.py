import numpy as np

from skgp_ehsi._common.scaling_terms import supported_scaling


def _fit(f, y):
    slope, intercept = np.polyfit(f, y, 1)
    return float(intercept), float(slope)


def test_terms_fitted_to_noise_are_dropped():
    rng = np.random.default_rng(1)
    f = rng.uniform(0.5, 2.0, 300)  # mean far from 0: intercept and slope are distinct terms
    y = f + 0.05 * rng.normal(size=300)
    assert supported_scaling(f, y, np.ones(300), *_fit(f, y)) == (0.0, 1.0)


def test_a_real_offset_or_gain_is_kept_and_the_other_refitted_alone():
    rng = np.random.default_rng(2)
    f = rng.uniform(0.5, 2.0, 300)
    noise = 0.05 * rng.normal(size=300)
    both = 1.0 + 3.0 * f + noise
    assert supported_scaling(f, both, np.ones(300), *_fit(f, both)) == _fit(f, both)
    gain = 3.0 * f + noise
    intercept, slope = supported_scaling(f, gain, np.ones(300), *_fit(f, gain))
    assert intercept == 0.0 and slope == np.sum(f * gain) / np.sum(f * f)
    offset = 1.0 + f + noise
    intercept, slope = supported_scaling(f, offset, np.ones(300), *_fit(f, offset))
    assert slope == 1.0 and np.isclose(intercept, np.mean(offset - f))


def test_exact_data_drop_exact_identity_terms():
    f = np.linspace(-1.0, 1.0, 50)
    y = f.copy()
    # A least-squares fit of exact data lands next to (0, 1), not on it.
    assert supported_scaling(f, y, np.ones(50), 1e-17, 1.0 + 1e-16) == (0.0, 1.0)
    assert supported_scaling(f, 2.0 * y, np.ones(50), 0.0, 2.0) == (0.0, 2.0)


def test_constant_models_unscaled_programs_and_tiny_samples_are_left_alone():
    f = np.linspace(-1.0, 1.0, 20)
    assert supported_scaling(f, f + 0.3, np.ones(20), 0.3, 0.0) == (0.3, 0.0)
    assert supported_scaling(f, f, np.ones(20), 0.0, 1.0) == (0.0, 1.0)
    weights = np.zeros(20)
    weights[3] = 1.0
    assert supported_scaling(f, f + 0.1, weights, 0.1, 1.0) == (0.1, 1.0)


def test_samples_without_weight_do_not_count():
    rng = np.random.default_rng(3)
    f = rng.uniform(0.5, 2.0, 400)
    y = f + 0.05 * rng.normal(size=400)
    y[200:] += 100.0  # outliers with no weight
    weights = np.r_[np.ones(200), np.zeros(200)]
    intercept, slope = np.polynomial.polynomial.polyfit(f[:200], y[:200], 1)
    assert supported_scaling(f, y, weights, intercept, slope) == (0.0, 1.0)
