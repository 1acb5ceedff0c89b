"""Automatic lags and speed: a blocked free-run check of a linear model in the identifier's
regressors."""

import warnings

import numpy as np
import pytest

from skgp_ehsi import GPSystemIdentifier, OrderCheckWarning
from skgp_ehsi._identification.orders import (
    MAX_AUTO_LAG,
    ROWS_PER_PARAMETER,
    choose_structure,
    selected_products,
)
from skgp_ehsi.dynamics import speed_step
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


def _choose(record, output_lags=None, input_lags=None, product_check=False):
    _, p, q, table = choose_structure({None: (_layout, record)}, output_band(record, 1.0),
                                      output_lags, input_lags, product_check=product_check)
    return p, q, table


def _first_order(n=400, seed=0):
    """y[k+1] = 0.8 y[k] + 0.4 u[k-1]: no earlier output, one input lag."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, n // 10 + 1), 10)[:n]
    y = np.zeros(n)
    for k in range(1, n - 1):
        y[k + 1] = 0.8 * y[k] + 0.4 * u[k - 1]
    return u, y


def _structures(u, y):
    """The two speed options of the identifier: without, and with the speed y[k] - y[k-1]."""
    speed = np.diff(y, prepend=y[0])[None, :]
    return {
        None: (_layout, [Trajectory(y, np.zeros((0, y.size)), u[None, :])]),
        "derived": (lambda p, q: SimulationLayout(n_inputs=1, output_lags=p, input_lags=q,
                                                  n_derivatives=1, derivative_step=speed_step),
                    [Trajectory(y, speed, u[None, :])]),
    }


def test_the_orders_of_a_linear_plant_are_found():
    u, y = _second_order()
    record = [Trajectory(y, np.zeros((0, y.size)), u[None, :])]
    p, q, table = _choose(record)
    assert (p, q) == (1, [2])
    # The polynomial check finds nothing a linear plant lacks: one structure.
    assert _choose(record, product_check=True)[:2] == (1, [2])
    assert len(table) == (MAX_AUTO_LAG + 1) ** 2


def test_a_fixed_order_stays_and_only_the_other_is_searched():
    u, y = _second_order()
    record = [Trajectory(y, np.zeros((0, y.size)), u[None, :])]
    p, _, table = _choose(record, output_lags=3)
    assert p == 3 and {row["output_lags"] for row in table} == {3}


def test_a_first_order_plant_needs_no_speed():
    u, y = _first_order()
    band = output_band([Trajectory(y, np.zeros((0, y.size)), u[None, :])], 1.0)
    speed, p, q, table = choose_structure(_structures(u, y), band, None, None)
    assert (speed, p, q) == (None, 0, [1])
    assert len(table) == 2 * (MAX_AUTO_LAG + 1) ** 2
    assert {row["speed"] for row in table} == {None, "derived"}


def test_at_equal_count_the_speed_stands_for_the_first_output_lag():
    # y[k] and y[k-1] span what y[k] and its speed span: the same score, the speed kept.
    u, y = _second_order()
    band = output_band([Trajectory(y, np.zeros((0, y.size)), u[None, :])], 1.0)
    speed, p, q, table = choose_structure(_structures(u, y), band, None, None)
    assert (speed, p, q) == ("derived", 0, [2])
    score = {(r["speed"], r["output_lags"], r["input_lags"]): r["free_run_rms"] for r in table}
    assert score[("derived", 0, 2)] == pytest.approx(score[(None, 1, 2)], rel=1e-6, abs=1e-9)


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


@pytest.fixture(scope="module")
def auto_speed_model():
    u, y = _first_order(200)
    model = GPSystemIdentifier(speed="auto", target="output", population_size=30,
                               generations=2, horizon=20, random_state=0)
    return model.fit(u[:, None], y), u


def test_the_identifier_drops_the_speed_it_does_not_need(auto_speed_model):
    model, _ = auto_speed_model
    assert (model.speed_, model.output_lags_, model.input_lags_) == (None, 0, 1)
    assert model.feature_names_[0] == ["y", "u0", "u0_lag1"]
    # pandas shows the option None as missing
    assert set(model.orders_["speed"].dropna()) == {"derived"}
    assert model.orders_["speed"].isna().sum() == len(model.orders_) // 2
    assert model.get_params()["speed"] == "auto"


def test_a_chosen_speed_survives_a_model_file(auto_speed_model, tmp_path):
    from skgp_ehsi import load_model, save_model

    model, u = auto_speed_model
    save_model(model, tmp_path / "model.json")
    loaded = load_model(tmp_path / "model.json")
    assert loaded.speed_ is None and loaded.get_params()["speed"] == "auto"
    np.testing.assert_array_equal(loaded.predict(u[:, None]), model.predict(u[:, None]))


def test_speed_auto_with_fixed_lags_still_chooses_the_speed():
    u, y = _first_order(200)
    model = GPSystemIdentifier(speed="auto", output_lags=0, input_lags=1, target="output",
                               population_size=20, generations=1, random_state=0)
    model.fit(u[:, None], y)
    assert model.speed_ is None and len(model.orders_) == 2


def test_a_set_speed_is_reported_as_set():
    u, y = _second_order(100)
    model = GPSystemIdentifier(speed="derived", output_lags=1, input_lags=0,
                               population_size=20, generations=1, random_state=0)
    model.fit(u[:, None], y)
    assert (model.speed_, model.orders_) == ("derived", None)


def test_a_structure_with_too_few_rows_per_parameter_is_not_scored():
    # 40 samples: halves of 20, 20 - 9 = 11 one-step rows at 8 lags, for 19 parameters.
    u, y = _second_order(n=40)
    record = [Trajectory(y, np.zeros((0, y.size)), u[None, :])]
    chosen_lags = _choose(record)
    table = chosen_lags[2]
    scores = {(row["output_lags"], row["input_lags"]): row["free_run_rms"] for row in table}
    rows_of_a_half = 20 - 1  # lags 0: one row per sample but the last
    for (p, q), score in scores.items():
        rows = rows_of_a_half - max(p, q)
        parameters = 1 + (p + 1) + (q + 1)
        if rows < ROWS_PER_PARAMETER * parameters:
            assert np.isinf(score), (p, q, score)
    # The table says which structures were fitted: none without the rows it needs, and an
    # inf among the fitted ones is a diverged run.
    for row in table:
        rows = rows_of_a_half - max(row["output_lags"], row["input_lags"])
        parameters = 3 + row["output_lags"] + row["input_lags"]
        if rows < ROWS_PER_PARAMETER * parameters:
            assert not row["fitted"], row
    assert all(row["fitted"] for row in table if np.isfinite(row["free_run_rms"]))
    # At the limit (16 rows, 8 parameters) a structure is still scored; one lag more is not
    # (a linear fit on so little data can also diverge, so finite is not asserted elsewhere).
    assert np.isfinite(scores[2, 3]) and np.isinf(scores[3, 3])
    assert chosen_lags[:2] == (1, [2])


@pytest.mark.needs_numba
def test_both_engines_score_every_structure_the_same():
    # The linear models hold only sums and products: the compiled free runs must give the
    # numpy engine's bits, so the engine cannot change the orders an identifier chooses.
    u, y = _second_order(noise=0.01)
    structures = _structures(u, y)
    tables = [choose_structure(structures, output_band(structures[None][1], 1.0), None, None,
                               engine)[3] for engine in ("numpy", "compiled")]
    scores = [np.array([row["free_run_rms"] for row in table]) for table in tables]
    assert np.isfinite(scores[0]).sum() > 100
    np.testing.assert_array_equal(scores[0], scores[1])


def _product_plant(n=600, seed=0, noise=0.0):
    """y[k+1] = 0.6 y[k] + 0.3 u[k] + u[k-2] u[k-3]: the third input lag acts only in a
    product, which no linear model of zero-mean random inputs can use."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1, 1, n)
    y = np.zeros(n)
    for k in range(3, n - 1):
        y[k + 1] = 0.6 * y[k] + 0.3 * u[k] + u[k - 2] * u[k - 3]
    return u, y + noise * rng.standard_normal(n)


def test_input_lags_that_act_only_in_products_are_offered_as_a_second_structure():
    for seed in range(3):
        u, y = _product_plant(seed=seed, noise=0.01)
        record = [Trajectory(y, np.zeros((0, y.size)), u[None, :])]
        p, q, _ = _choose(record, product_check=True)
        assert p == 0 and len(q) == 2, (seed, p, q)
        assert q[0] < 3 and q[1] == 3, (seed, q)
        assert _choose(record)[1] == q[:1]  # without the check, the linear choice alone


def test_a_fixed_input_lag_gets_no_second_structure():
    u, y = _product_plant()
    _, q, _ = _choose([Trajectory(y, np.zeros((0, y.size)), u[None, :])], input_lags=1,
                      product_check=True)
    assert q == [1]


def test_forward_selection_finds_the_product_and_no_more():
    rng = np.random.default_rng(0)
    rows = rng.standard_normal((4, 500))
    y = rows[0] - 2.0 * rows[1] * rows[3] + 0.01 * rng.standard_normal(500)
    assert selected_products(rows, y, 5) == [(1, 3)]
    assert selected_products(rows, y, 0) == []


def test_forward_selection_keeps_noise_out_on_most_draws():
    # The risk inflation criterion admits the best of the 10 products of pure noise when its
    # chi-square gain exceeds 2 ln 10, about 3 % per product, so on some 28 % of the draws;
    # without a criterion every draw would admit one. These 20 draws admit on 4.
    admitted = 0
    for seed in range(20):
        rng = np.random.default_rng(seed)
        rows = rng.standard_normal((4, 300))
        y = rows[0] + rng.standard_normal(300)
        admitted += bool(selected_products(rows, y, 5))
    assert admitted <= 10


def _closed_loop_record(n=300, seed=0):
    """An open-loop unstable plant, y[k+1] = 1.1 y[k] + u[k], logged under the feedback
    u[k] = -1.2 y[k] + r[k]: its open-loop model, run free on the logged input, diverges."""
    rng = np.random.default_rng(seed)
    reference = np.repeat(rng.uniform(-1, 1, n // 10 + 1), 10)[:n]
    y, u = np.zeros(n), np.zeros(n)
    for k in range(n - 1):
        u[k] = -1.2 * y[k] + reference[k]
        y[k + 1] = 1.1 * y[k] + u[k] + 0.01 * rng.standard_normal()
    return u, y


def test_orders_chosen_among_few_scored_structures_are_warned_about():
    u, y = _closed_loop_record()
    model = GPSystemIdentifier(population_size=20, generations=1, random_state=0)
    with pytest.warns(OrderCheckWarning, match="all 81 structures the order check could fit"):
        model.fit(u[:, None], y)
    assert model.orders_["fitted"].all() and np.isinf(model.orders_["free_run_rms"]).all()


def test_the_order_check_warning_suggests_only_the_settings_left_to_it():
    u, y = _closed_loop_record()
    model = GPSystemIdentifier(output_lags=0, population_size=20, generations=1,
                               random_state=0)
    with pytest.warns(OrderCheckWarning, match=r"all 9 structures .* setting input_lags\.$"):
        model.fit(u[:, None], y)


def test_a_stable_plant_gives_no_order_check_warning():
    u, y = _second_order(noise=0.01)
    with warnings.catch_warnings():
        warnings.simplefilter("error", OrderCheckWarning)
        model = GPSystemIdentifier(population_size=20, generations=1, random_state=0)
        model.fit(u[:, None], y)
    assert np.isfinite(model.orders_["free_run_rms"]).mean() > 0.5
