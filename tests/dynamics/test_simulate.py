"""Free-run simulation and k-step-ahead prediction."""

import warnings

import numpy as np
import pandas as pd
import pytest
from _plants import plant_record
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import NotFittedError
from sklearn.linear_model import LinearRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgp_ehsi.dynamics import (
    DynamicFeatures,
    SimulationDivergedWarning,
    make_one_step_data,
    predict_k_step,
    simulate_free_run,
    simulate_record,
)

DT, TAU = 0.01, 0.02


class PlantModel(RegressorMixin, BaseEstimator):
    """The true one-step law of the test plant, over (x1, x2, x3).

    ``p[k+1] = p[k] + dt (0.6 v[k] + 1.5 u[k] - 2 p[k])``; counts its predict calls.
    """

    def __init__(self, increment=False):
        self.increment = increment

    def fit(self, X, y=None):
        self.n_features_in_ = np.asarray(X).shape[1]
        self.calls_ = []
        return self

    def predict(self, X):
        X = np.asarray(X)
        self.calls_.append(X.shape[0])
        step = DT * (0.6 * X[:, 1] + 1.5 * X[:, 2] - 2.0 * X[:, 0])
        return step if self.increment else X[:, 0] + step


class FunctionModel(RegressorMixin, BaseEstimator):
    """A fitted regressor defined by a function of the feature matrix."""

    def __init__(self, function=None, n_features=3):
        self.function = function
        self.n_features = n_features

    def fit(self, X=None, y=None):
        self.n_features_in_ = self.n_features
        return self

    def predict(self, X):
        return self.function(np.asarray(X))


def narx_record(n=300):
    """p[k+1] = 1.5 p[k] - 0.56 p[k-1] + 0.02 u[k] + 0.005 u[k-2], at rest before the start."""
    command = np.sin(np.arange(n) / 9.0) ** 3
    command[:3] = 0.0
    position = np.zeros(n)
    for k in range(2, n - 1):
        position[k + 1] = (
            1.5 * position[k] - 0.56 * position[k - 1] + 0.02 * command[k] + 0.005 * command[k - 2]
        )
    return pd.DataFrame({"time": np.arange(n) * DT, "command": command, "position": position})


def fitted_pipeline(record, target="position", **feature_params):
    feature_params.setdefault("speed_time_constant", TAU)
    model = make_pipeline(DynamicFeatures(**feature_params), LinearRegression())
    return model.fit(*make_one_step_data(record, target=target))


# -- free run reproduces the plant ---------------------------------------------------------------


def test_true_model_reproduces_its_record_exactly():
    record = plant_record()
    model = PlantModel().fit(np.zeros((1, 3)))
    result = simulate_record(model, record, features=DynamicFeatures(speed_time_constant=TAU))
    np.testing.assert_allclose(result.position, record["position"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(result.speed, record["speed"], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(result.measured, record["position"])
    np.testing.assert_array_equal(result.time, record["time"])
    assert not result.diverged and result.diverged_at is None
    assert result.n_initial == 1
    assert "first 1 measured sample" in result.initial_state_note
    # One predict call per predicted sample, each for the single trajectory.
    assert model.calls_ == [1] * (len(record) - 1)


@pytest.mark.parametrize("target", ["position", "increment"])
@pytest.mark.parametrize("speed", ["measured", "derived"])
def test_fitted_pipeline_free_run_matches_the_record(target, speed):
    record = plant_record()
    model = fitted_pipeline(record, target=target, speed=speed)
    result = simulate_record(model, record, target=target)
    np.testing.assert_allclose(result.position, record["position"], atol=1e-9)


def test_free_run_never_reads_measurements_after_the_initial_state():
    record = plant_record()
    model = fitted_pipeline(record)
    spoiled = record.copy()
    spoiled.loc[1:, "position"] += 100.0
    spoiled.loc[1:, "speed"] -= 100.0
    clean, dirty = simulate_record(model, record), simulate_record(model, spoiled)
    np.testing.assert_array_equal(clean.position, dirty.position)
    np.testing.assert_array_equal(clean.speed[1:], dirty.speed[1:])


def test_narx_lags_take_the_initial_state_from_max_lag_plus_one_samples():
    record = narx_record()
    model = fitted_pipeline(record, speed=None, position_lags=1, command_lags=2)
    assert model[0].max_lag_ == 2
    result = simulate_record(model, record)
    assert result.n_initial == 3
    assert "first 3 measured sample(s) (rows 0-2" in result.initial_state_note
    np.testing.assert_allclose(result.position, record["position"], atol=1e-9)
    # Bare regressor + features gives the same run as the pipeline.
    bare = simulate_record(model[-1], record, features=model[0])
    np.testing.assert_array_equal(bare.position, result.position)


def test_short_initial_history_is_edge_padded():
    record = narx_record()
    model = fitted_pipeline(record, speed=None, position_lags=1, command_lags=2)
    command = record["command"].to_numpy()
    padded = simulate_free_run(model, command, [0.0, 0.0, 0.0])
    short = simulate_free_run(model, command, 0.0)
    np.testing.assert_allclose(short.position, padded.position, atol=1e-15)
    assert short.n_initial == 1 and padded.n_initial == 3


def test_free_run_from_a_given_state():
    record = plant_record(n=120)
    model = PlantModel().fit(np.zeros((1, 3)))
    start = 40
    result = simulate_free_run(
        model,
        record["command"].to_numpy()[start:],
        record["position"][start],
        record["speed"][start],
        sampling_period=DT,
        speed_time_constant=TAU,
    )
    np.testing.assert_allclose(result.position, record["position"][start:], atol=1e-14)
    np.testing.assert_allclose(result.time, np.arange(80) * DT)
    frame = result.to_frame()
    assert list(frame.columns) == ["time", "command", "position", "speed"]
    assert len(frame) == 80


# -- batches and efficiency ----------------------------------------------------------------------


def test_batch_equals_separate_runs_with_one_predict_call_per_step():
    commands = np.stack([plant_record(n=100, seed=s)["command"].to_numpy() for s in range(3)])
    starts, speeds = np.array([0.0, 0.1, -0.2]), np.array([0.0, 1.0, 0.5])
    model = PlantModel().fit(np.zeros((1, 3)))
    kwargs = {"sampling_period": DT, "speed_time_constant": TAU}
    batch = simulate_free_run(model, commands, starts, speeds, **kwargs)
    assert model.calls_ == [3] * 99
    assert batch.position.shape == (3, 100)
    np.testing.assert_array_equal(batch.diverged, [False] * 3)
    np.testing.assert_array_equal(batch.diverged_at, [-1] * 3)
    for i in range(3):
        one = simulate_free_run(model, commands[i], starts[i], speeds[i], **kwargs)
        np.testing.assert_allclose(batch.position[i], one.position, rtol=0, atol=1e-15)
        np.testing.assert_allclose(batch.speed[i], one.speed, rtol=0, atol=1e-13)
    frame = batch.to_frame()
    assert frame["trajectory"].tolist() == [0] * 100 + [1] * 100 + [2] * 100


def test_pipeline_simulation_uses_the_regressor_not_the_transformer():
    record = plant_record()
    model = fitted_pipeline(record)

    def refuse(*args, **kwargs):
        raise AssertionError("transform was called inside the simulation loop")

    model[0].transform = refuse
    result = simulate_free_run(model, record["command"].to_numpy(), 0.0)
    np.testing.assert_allclose(result.position, record["position"], atol=1e-9)


def test_pandas_output_pipeline_simulates_without_warnings():
    record = plant_record()
    features = DynamicFeatures(speed_time_constant=TAU).set_output(transform="pandas")
    model = make_pipeline(features, StandardScaler(), LinearRegression())
    model.fit(*make_one_step_data(record))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = simulate_record(model, record)
        prediction = predict_k_step(model, record, k=3)
    np.testing.assert_allclose(result.position, record["position"], atol=1e-9)
    np.testing.assert_allclose(prediction.position, prediction.measured, atol=1e-9)


# -- divergence ----------------------------------------------------------------------------------


def exploding(X):
    return 2.0 * X[:, 0] + 1.0


def test_diverging_model_stops_cleanly_with_a_warning():
    model = FunctionModel(exploding).fit()
    with pytest.warns(SimulationDivergedWarning, match="first at sample 10 "):
        result = simulate_free_run(model, np.zeros(50), 0.0, sampling_period=DT)
    # Bound 1000 (|initial position| is 0): p[k] = 2**k - 1 passes it at k = 10.
    assert result.diverged and result.diverged_at == 10
    assert result.position.shape == result.speed.shape == result.time.shape == (10,)
    assert np.all(np.isfinite(result.position)) and np.all(np.isfinite(result.speed))
    assert result.position[-1] == 2.0**9 - 1


def test_divergence_bound_is_configurable():
    model = FunctionModel(exploding).fit()
    with pytest.warns(SimulationDivergedWarning, match="divergence_bound=10"):
        result = simulate_free_run(
            model, np.zeros(50), 0.0, sampling_period=DT, divergence_bound=10.0
        )
    assert result.diverged_at == 4
    with pytest.raises(ValueError, match="divergence_bound must be > 0"):
        simulate_free_run(model, np.zeros(5), 0.0, sampling_period=DT, divergence_bound=0.0)


def test_default_bound_scales_with_the_measured_positions():
    record = plant_record()
    scale = np.abs(record["position"]).max()
    model = FunctionModel(lambda X: X[:, 0] + 99 * scale).fit()
    with pytest.warns(SimulationDivergedWarning):
        result = simulate_record(model, record)
    assert result.diverged_at == 11  # 11 steps of 99 * scale pass 1000 * scale, 10 do not


@pytest.mark.parametrize(
    "function",
    [
        lambda X: np.exp(X[:, 0] * 100.0 + 800.0),  # overflows to inf inside the model
        lambda X: np.where(X[:, 0] > 0.3, np.nan, X[:, 0] + 0.1),  # returns NaN
        lambda X: np.log(X[:, 0] - 0.25),
    ],  # invalid value, then NaN
)
def test_non_finite_predictions_never_leak_or_raise_runtime_warnings(function):
    # pytest turns RuntimeWarning into errors, so a leaked floating-point warning fails here.
    model = FunctionModel(function).fit()
    with pytest.warns(SimulationDivergedWarning):
        result = simulate_free_run(model, np.zeros(30), 0.0, sampling_period=DT)
    assert result.diverged
    assert np.all(np.isfinite(result.position))


def test_non_finite_speed_counts_as_divergence():
    model = FunctionModel(lambda X: X[:, 0] + 1e300).fit()
    with pytest.warns(SimulationDivergedWarning):
        result = simulate_free_run(
            model, np.zeros(5), 0.0, sampling_period=1e-10, divergence_bound=1e308
        )
    assert result.diverged_at == 1  # 1e300 / 1e-10 overflows the speed
    assert np.all(np.isfinite(result.speed))


def test_non_finite_speed_counts_as_divergence_for_a_model_that_does_not_read_it():
    # The speed is in the result even when the model ignores it; it never goes non-finite
    # beside a finite position.
    model = FunctionModel(lambda X: X[:, 0] + 1e300, n_features=2).fit()
    with pytest.warns(SimulationDivergedWarning):
        result = simulate_free_run(
            model, np.zeros(5), 0.0, sampling_period=1e-10, divergence_bound=1e308,
            features=DynamicFeatures(speed=None),
        )
    assert result.diverged_at == 1
    assert np.all(np.isfinite(result.speed)) and np.all(np.isfinite(result.position))


def test_one_diverging_trajectory_does_not_stop_the_others():
    model = FunctionModel(lambda X: X[:, 0] + X[:, 2]).fit()
    commands = np.stack([np.zeros(40), np.full(40, 200.0), np.ones(40)])
    with pytest.warns(SimulationDivergedWarning, match="in 1 of 3 trajectories"):
        result = simulate_free_run(model, commands, 1.0, sampling_period=DT)
    np.testing.assert_array_equal(result.diverged, [False, True, False])
    np.testing.assert_array_equal(result.diverged_at, [-1, 5, -1])  # 1 + 5 * 200 > 1000
    assert np.all(np.isnan(result.position[1, 5:])) and np.all(np.isfinite(result.position[1, :5]))
    np.testing.assert_allclose(result.position[2], 1.0 + np.arange(40))
    assert len(result.to_frame()) == 40 + 5 + 40


# -- k-step-ahead ------------------------------------------------------------------------------


def test_one_step_ahead_equals_the_pipeline_prediction():
    record = narx_record()
    model = fitted_pipeline(record, speed=None, position_lags=1, command_lags=2)
    prediction = predict_k_step(model, record, k=1)
    np.testing.assert_array_equal(prediction.index, np.arange(3, len(record)))
    one_step = model.predict(record.iloc[:-1])[2:]
    np.testing.assert_allclose(prediction.position, one_step, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(prediction.measured, record["position"].to_numpy()[3:])


def test_k_step_with_more_position_lags_than_command_lags_matches_free_runs():
    # Every window reads the commands of its own samples, whatever the lags: a window from
    # row s is the free run from the measured positions s - 3 .. s.
    record = narx_record()
    model = fitted_pipeline(record, speed=None, position_lags=3, command_lags=1)
    k = 4
    prediction = predict_k_step(model, record, k)
    command, position = record["command"].to_numpy(), record["position"].to_numpy()
    for s in (3, 50, 200, len(record) - 1 - k):
        run = simulate_free_run(model, command[s - 3 : s + k + 1], position[s - 3 : s + 1])
        assert prediction.index[s - 3] == s + k
        # To rounding: the linear fast path multiplies 1 row here and ~300 there.
        assert prediction.position[s - 3] == pytest.approx(run.position[-1], rel=1e-13)


def test_k_step_windows_run_in_one_batch_and_match_free_runs():
    record = plant_record(n=80)
    model = PlantModel().fit(np.zeros((1, 3)))
    features = DynamicFeatures(speed_time_constant=TAU)
    k = 7
    prediction = predict_k_step(model, record, k, features=features)
    assert model.calls_ == [80 - k] * k
    # Each window is a free run from the measured state at index - k.
    for s in (0, 30, 72):
        run = simulate_free_run(
            model,
            record["command"].to_numpy()[s : s + k + 1],
            record["position"][s],
            record["speed"][s],
            features=features,
            sampling_period=DT,
        )
        assert prediction.position[s] == pytest.approx(run.position[-1], abs=1e-15)
    np.testing.assert_allclose(prediction.position, prediction.measured, atol=1e-14)
    frame = prediction.to_frame()
    assert frame.index.name == "row" and frame.index[0] == k
    np.testing.assert_allclose(frame["time"], record["time"].to_numpy()[k:])


def test_k_step_marks_diverged_windows():
    record = plant_record(n=60, command=np.where(np.arange(60) % 10 == 3, 1.0, 0.0))
    model = FunctionModel(lambda X: np.where(X[:, 2] > 0.5, np.inf, X[:, 0])).fit()
    with pytest.warns(SimulationDivergedWarning, match="in 12 of 58 windows"):
        prediction = predict_k_step(model, record, 2, features=DynamicFeatures())
    expected = record["command"].to_numpy() > 0.5
    diverged = expected[:-2] | expected[1:-1]
    np.testing.assert_array_equal(prediction.diverged, diverged)
    assert np.all(np.isnan(prediction.position[diverged]))
    assert np.all(np.isfinite(prediction.position[~diverged]))


@pytest.mark.parametrize("k", [0, -1, 2.5, True])
def test_k_must_be_a_positive_int(k):
    with pytest.raises(ValueError, match="k must be an int >= 1"):
        predict_k_step(PlantModel().fit(np.zeros((1, 3))), plant_record(), k)


def test_k_step_needs_enough_rows():
    with pytest.raises(ValueError, match="too few for k=10"):
        predict_k_step(PlantModel().fit(np.zeros((1, 3))), plant_record(n=10), 10)


# -- what the simulator refuses -----------------------------------------------------------------


def test_feature_count_mismatch_is_explained():
    model = LinearRegression().fit(np.zeros((5, 4)), np.zeros(5))
    with pytest.raises(ValueError, match="fitted on 4 features but the simulated feature vector"):
        simulate_free_run(model, np.zeros(5), 0.0, sampling_period=DT)


def test_feature_name_mismatch_is_explained():
    X = pd.DataFrame(np.zeros((5, 3)), columns=["x1", "x3", "x2"])
    model = LinearRegression().fit(X, np.zeros(5))
    with pytest.raises(ValueError, match="order and meaning must match"):
        simulate_free_run(model, np.zeros(5), 0.0, sampling_period=DT)


def test_unfitted_model_is_refused():
    with pytest.raises(NotFittedError):
        simulate_free_run(LinearRegression(), np.zeros(5), 0.0, sampling_period=DT)


def test_model_without_speed_needs_no_sampling_period():
    model = FunctionModel(lambda X: X[:, 0] + X[:, 1], n_features=2).fit()
    result = simulate_free_run(model, np.ones(4), 0.0, features=DynamicFeatures(speed=None))
    np.testing.assert_array_equal(result.position, [0.0, 1.0, 2.0, 3.0])
    np.testing.assert_array_equal(result.time, [0.0, 1.0, 2.0, 3.0])  # in samples


def test_sampling_period_must_be_known_and_consistent():
    model = PlantModel().fit(np.zeros((1, 3)))
    with pytest.raises(ValueError, match="sampling period is unknown"):
        simulate_free_run(model, np.zeros(5), 0.0)
    pipeline = fitted_pipeline(plant_record())
    with pytest.raises(ValueError, match="conflicts with the features'"):
        simulate_free_run(pipeline, np.zeros(5), 0.0, sampling_period=0.02)
    with pytest.raises(ValueError, match=r"record is sampled every 0\.01"):
        simulate_record(model, plant_record(), sampling_period=0.02)


def test_speed_filter_must_match_the_training_filter():
    pipeline = fitted_pipeline(plant_record(), speed="derived")
    with pytest.raises(ValueError, match="must filter its speed as the training data"):
        simulate_free_run(pipeline, np.zeros(5), 0.0, speed_time_constant=0.5)


def test_pipeline_features_cannot_be_overridden():
    pipeline = fitted_pipeline(plant_record())
    with pytest.raises(ValueError, match="read from the pipeline"):
        simulate_free_run(pipeline, np.zeros(5), 0.0, features=DynamicFeatures())


@pytest.mark.parametrize(
    ("command", "initial", "message"),
    [
        (np.zeros(0), 0.0, "non-empty"),
        (np.zeros((2, 2, 2)), 0.0, "1-D or 2-D"),
        (np.zeros(3), np.zeros(4), "4 initial samples but only 3"),
        (np.zeros((2, 5)), np.zeros(3), "does not fit 2 trajectories"),
        (np.array([0.0, np.nan]), 0.0, "command holds NaN"),
        (np.zeros(3), np.nan, "initial_position holds NaN"),
    ],
)
def test_bad_simulation_inputs(command, initial, message):
    model = PlantModel().fit(np.zeros((1, 3)))
    with pytest.raises(ValueError, match=message):
        simulate_free_run(model, command, initial, sampling_period=DT)


def test_bad_target():
    with pytest.raises(ValueError, match="'position' or 'increment'"):
        simulate_free_run(
            PlantModel().fit(np.zeros((1, 3))), np.zeros(3), 0.0, sampling_period=DT, target="speed"
        )


def test_record_with_bad_rows_is_refused_before_simulating():
    record = plant_record()
    record.loc[5, "command"] = np.nan
    with pytest.raises(ValueError, match="column 'command' holds nan at row 5"):
        simulate_record(fitted_pipeline(plant_record()), record)
