"""Figures of linearisations, equilibria and step responses (drawn with Agg and closed
after each test by tests/plotting/conftest.py)."""

import numpy as np
import pandas as pd
import pytest

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi.dynamics import Linearization
from skgp_ehsi.plotting import (
    plot_bode,
    plot_measured_steps,
    plot_static_gain,
    plot_step_response,
)


@pytest.fixture(scope="module")
def model():
    # y[k+1] = 0.9 y[k] + 0.1 tanh(u[k]), sampled at 0.1 s: the equilibria are tanh(u).
    rng = np.random.default_rng(0)
    u = np.repeat(rng.uniform(-1.5, 1.5, 40), 10)[:, None]
    y = np.zeros(u.shape[0])
    for k in range(u.shape[0] - 1):
        y[k + 1] = 0.9 * y[k] + 0.1 * np.tanh(u[k, 0])
    return GPSystemIdentifier(speed=None, output_lags=0, input_lags=0, sampling_period=0.1,
                              function_set=("add", "mul", "tanh"), population_size=100,
                              generations=15, random_state=0).fit(u, y)


def _first_order(pole=0.9, dt=0.1):
    return Linearization(np.array([[pole]]), np.array([[1 - pole]]), np.eye(1),
                         np.zeros((1, 1)), dt, ["y"], ["u"], 0.0, np.zeros(1))


def test_bode_of_a_first_order_lag_starts_at_its_gain_and_rolls_off():
    magnitude, phase = plot_bode([_first_order(0.9), _first_order(0.5)], labels=["a", "b"])
    for line in magnitude.get_lines():
        db = line.get_ydata()
        assert db[0] == pytest.approx(0.0, abs=0.01)  # unit static gain
        assert db[-1] < -5 and np.all(np.diff(db) <= 1e-12)  # a low-pass
    w = phase.get_lines()[0].get_xdata()
    exact = 0.1 / (np.exp(1j * w * 0.1) - 0.9)  # the first: (1 - p) / (z - p)
    np.testing.assert_allclose(phase.get_lines()[0].get_ydata(), np.degrees(np.angle(exact)),
                               atol=1e-9)
    np.testing.assert_allclose(magnitude.get_lines()[0].get_ydata(),
                               20 * np.log10(np.abs(exact)), atol=1e-9)
    assert [t.get_text() for t in magnitude.get_legend().get_texts()] == ["a", "b"]
    with pytest.raises(ValueError, match="one label per linearisation"):
        plot_bode([_first_order()], labels=["a", "b"])


def test_static_gain_draws_every_equilibrium_of_the_model(model):
    inputs = np.linspace(-1.5, 1.5, 7)
    ax = plot_static_gain(model, inputs)
    (stable,) = ax.get_lines()
    np.testing.assert_allclose(stable.get_xdata(), inputs)
    expected = [model.equilibria(u)[0] for u in inputs]
    np.testing.assert_allclose(stable.get_ydata(), expected)
    np.testing.assert_allclose(stable.get_ydata(), np.tanh(inputs), atol=2e-3)


def test_a_small_step_of_the_model_follows_its_linearisation(model):
    ax = plot_step_response(model, 0.3, 0.01, n_samples=120)
    free_run, linear = (line.get_ydata() for line in ax.get_lines())
    assert free_run[0] == pytest.approx(linear[0])
    change = free_run[-1] - free_run[0]
    assert change == pytest.approx(0.01 * (1 - np.tanh(0.3) ** 2), rel=0.05)
    np.testing.assert_allclose(free_run, linear, atol=0.02 * abs(change))
    assert ax.get_xlabel() == "time [s]"


def test_the_step_response_of_a_model_fitted_on_dataframe_records():
    rng = np.random.default_rng(0)
    u = np.repeat(rng.uniform(-1, 1, 20), 15)
    y = np.zeros(u.size)
    for k in range(u.size - 1):
        y[k + 1] = 0.9 * y[k] + 0.2 * u[k]  # equilibria 2 u
    record = pd.DataFrame({"time": np.arange(u.size) * 0.05, "volts": u, "angle": y})
    model = GPSystemIdentifier(speed=None, output_lags=0, input_lags=0, inputs=["volts"],
                               outputs="angle", population_size=20, generations=2,
                               random_state=0).fit(record)
    ax = plot_step_response(model, 0.1, 0.2, n_samples=100)
    free_run, linear = (line.get_ydata() for line in ax.get_lines())
    assert free_run[0] == pytest.approx(0.2) and free_run[-1] == pytest.approx(0.6, abs=1e-3)
    np.testing.assert_allclose(free_run, linear, atol=1e-9)
    assert ax.get_lines()[0].get_xdata()[-1] == pytest.approx(99 * 0.05)


def test_measured_steps_draw_the_largest_steps_against_the_records(model):
    rng = np.random.default_rng(1)
    u = np.repeat(rng.uniform(-1.5, 1.5, 12), 15)[:, None]
    y = np.zeros(u.shape[0])
    for k in range(u.shape[0] - 1):
        y[k + 1] = 0.9 * y[k] + 0.1 * np.tanh(u[k, 0])
    axes = plot_measured_steps(model, u, y, max_steps=3)
    responses = model.step_responses(u, y)
    sizes = responses.groupby("step")["size"].first()
    largest = sorted(sizes.abs().sort_values(ascending=False).index[:3])
    assert len(axes) == 3 and len(sizes) > 3
    for axis, number in zip(axes, largest, strict=True):
        measured, simulated = (line.get_ydata() for line in axis.get_lines()[:2])
        window = responses[responses["step"] == number]
        np.testing.assert_array_equal(measured, window["measured"])
        np.testing.assert_array_equal(simulated, window["simulated"])
        error = np.sqrt(np.mean((measured - simulated) ** 2))
        assert f"RMS {error:.3g}" in axis.get_legend().get_texts()[1].get_text()
        assert f"by {sizes[number]:.3g}" in axis.get_title()
    assert axes[-1].get_xlabel() == "time from the step [s]"
    with pytest.raises(ValueError, match="no step of input 0"):
        plot_measured_steps(model, u, y, min_hold=40)
