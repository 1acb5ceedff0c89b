"""Automatic lags: a blocked free-run check of a linear model in the identifier's regressors."""

import numpy as np
import pytest

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi._orders import MAX_AUTO_LAG, choose_orders
from skgp_ehsi.gp.simulation import SimulationLayout, Trajectory, output_band


def _second_order(n=400, seed=0, noise=0.0):
    """y[k+1] = 1.5 y[k] - 0.7 y[k-1] + 0.5 u[k-2]: one output lag and two input lags."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, n // 10 + 1), 10)[:n]
    y = np.zeros(n)
    for k in range(2, n - 1):
        y[k + 1] = 1.5 * y[k] - 0.7 * y[k - 1] + 0.5 * u[k - 2]
    return u, y + noise * rng.standard_normal(n)


def _layout(p, q):
    return SimulationLayout(n_inputs=1, output_lags=p, input_lags=q)


def test_the_orders_of_a_linear_plant_are_found():
    u, y = _second_order()
    record = [Trajectory(y, np.zeros((0, y.size)), u[None, :])]
    p, q, table = choose_orders(_layout, record, output_band(record, 1.0), None, None)
    assert (p, q) == (1, 2)
    assert len(table) == (MAX_AUTO_LAG + 1) ** 2


def test_a_fixed_order_stays_and_only_the_other_is_searched():
    u, y = _second_order()
    record = [Trajectory(y, np.zeros((0, y.size)), u[None, :])]
    p, _, table = choose_orders(_layout, record, output_band(record, 1.0), 3, None)
    assert p == 3 and {row["output_lags"] for row in table} == {3}


@pytest.fixture(scope="module")
def auto_model():
    u, y = _second_order()
    model = GPSystemIdentifier(output_lags="auto", input_lags="auto", speed=None,
                               target="output", population_size=40, generations=3,
                               horizon=20, random_state=0)
    return model.fit(u[:, None], y), u, y


def test_the_identifier_uses_the_lags_it_chose(auto_model):
    model, _, _ = auto_model
    assert (model.output_lags_, model.input_lags_) == (1, 2)
    assert model.max_lag_ == 2
    assert model.feature_names_[0][-3:] == ["y_lag1", "u0_lag1", "u0_lag2"]
    assert set(model.orders_.columns) >= {"output_lags", "input_lags", "free_run_rms"}
    assert model.get_params()["output_lags"] == "auto"


def test_a_model_with_chosen_lags_survives_a_model_file(auto_model, tmp_path):
    from skgp_ehsi import load_model, save_model

    model, u, _ = auto_model
    save_model(model, tmp_path / "model.json")
    loaded = load_model(tmp_path / "model.json")
    assert (loaded.output_lags_, loaded.input_lags_) == (1, 2)
    np.testing.assert_array_equal(loaded.predict(u[:, None]), model.predict(u[:, None]))


def test_fixed_lags_are_reported_as_set():
    u, y = _second_order(100)
    model = GPSystemIdentifier(output_lags=2, input_lags=0, speed=None, population_size=20,
                               generations=1, random_state=0).fit(u[:, None], y)
    assert (model.output_lags_, model.input_lags_, model.orders_) == (2, 0, None)
