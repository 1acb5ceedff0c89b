"""DynamicFeatures and the aligned one-step target."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from sklearn.exceptions import NotFittedError
from sklearn.linear_model import LinearRegression
from sklearn.model_selection import TimeSeriesSplit, cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.utils._param_validation import InvalidParameterError

from skgp_ehsi.dynamics import (
    DynamicFeatures,
    derive_speed,
    feature_names,
    filter_coefficient,
    lag_matrix,
    make_one_step_data,
    speed_step,
)

DT, TAU = 0.01, 0.03


def make_record(n=200, seed=0):
    """A record of a linear plant in the paper's coordinates, speed logged as the rig does.

    ``p[k+1] = p[k] + dt (0.6 v[k] + 1.5 u[k] - 2 p[k])``, with ``v`` the filtered backward
    difference of ``p``: the next position (and the increment) is exactly linear in x1, x2, x3.
    """
    rng = np.random.default_rng(seed)
    command = np.repeat(rng.uniform(-1, 1, size=n // 20 + 1), 20)[:n]
    alpha = filter_coefficient(DT, TAU)
    position, speed = np.zeros(n), np.zeros(n)
    for k in range(n - 1):
        position[k + 1] = position[k] + DT * (0.6 * speed[k] + 1.5 * command[k] - 2 * position[k])
        speed[k + 1] = speed_step(speed[k], position[k], position[k + 1], DT, alpha)
    return pd.DataFrame(
        {"time": np.arange(n) * DT, "command": command, "position": position, "speed": speed}
    )


# -- the features ------------------------------------------------------------------------------


def test_columns_are_position_speed_command_then_lags():
    record = make_record(n=6)
    features = DynamicFeatures(position_lags=2, command_lags=1).fit(record)
    X = features.transform(record)
    p, v, u = (record[c].to_numpy() for c in ("position", "speed", "command"))
    assert list(features.get_feature_names_out()) == [
        "x1",
        "x2",
        "x3",
        "x1_lag1",
        "x1_lag2",
        "x3_lag1",
    ]
    np.testing.assert_array_equal(X[:, 0], p)
    np.testing.assert_array_equal(X[:, 1], v)
    np.testing.assert_array_equal(X[:, 2], u)
    np.testing.assert_array_equal(X[3:, 3], p[2:5])
    np.testing.assert_array_equal(X[3:, 4], p[1:4])
    np.testing.assert_array_equal(X[3:, 5], u[2:5])
    # Before the record the lags repeat the first row: the rig was at rest.
    np.testing.assert_array_equal(X[:3, 4], [p[0], p[0], p[0]])
    assert features.max_lag_ == 2
    assert features.n_features_in_ == 4
    assert list(features.feature_names_in_) == ["time", "command", "position", "speed"]


def test_rows_are_one_to_one_with_the_record():
    record = make_record(n=37)
    assert DynamicFeatures(position_lags=5).fit_transform(record).shape == (37, 8)


def test_derived_speed_uses_derive_speed_with_the_time_constant():
    record = make_record().drop(columns="speed")
    features = DynamicFeatures(speed="derived", speed_time_constant=TAU)
    X = features.fit_transform(record)
    np.testing.assert_allclose(X[:, 1], derive_speed(record["position"].to_numpy(), DT, TAU))
    # The rig's logger filtered the same way, so derived and measured speed agree.
    np.testing.assert_allclose(X[:, 1], make_record()["speed"], atol=1e-12)
    assert features.sampling_period_ == pytest.approx(DT)


def test_no_speed_keeps_the_other_names():
    X = DynamicFeatures(speed=None, command_lags=1).set_output(transform="pandas")
    assert list(X.fit_transform(make_record()).columns) == ["x1", "x3", "x3_lag1"]


def test_pandas_output_keeps_the_record_index():
    record = make_record(n=10)
    record.index = record.index + 100
    out = DynamicFeatures().set_output(transform="pandas").fit_transform(record)
    assert out.index.equals(record.index)
    assert list(out.columns) == ["x1", "x2", "x3"]


def test_array_in_record_layout_matches_the_dataframe():
    record = make_record()
    features = DynamicFeatures(position_lags=1, speed="derived", speed_time_constant=TAU)
    from_frame = features.fit_transform(record)
    from_array = features.fit_transform(record.to_numpy())
    np.testing.assert_allclose(from_array, from_frame)
    assert not hasattr(features, "feature_names_in_")


def test_integer_columns_and_custom_names():
    record = make_record()
    renamed = record.rename(columns={"position": "pos", "command": "u"})[["u", "pos", "time"]]
    expected = DynamicFeatures(speed=None).fit_transform(record)
    by_name = DynamicFeatures(speed=None, position_column="pos", command_column="u")
    np.testing.assert_array_equal(by_name.fit_transform(renamed), expected)
    by_position = DynamicFeatures(speed=None, command_column=0, position_column=1, time_column=2)
    np.testing.assert_array_equal(by_position.fit_transform(renamed.to_numpy()), expected)


def test_array_after_dataframe_fit_is_read_in_the_fitted_column_order():
    record = make_record()[["position", "speed", "command", "time"]]
    features = DynamicFeatures().fit(record)
    with pytest.warns(UserWarning, match="does not have valid feature names"):
        X = features.transform(record.to_numpy())
    np.testing.assert_array_equal(X, features.transform(record))


def test_extra_text_columns_of_a_dataframe_are_ignored():
    record = make_record()
    record["split"] = "estimation"
    DynamicFeatures().fit_transform(record)


def test_missing_measured_speed_suggests_deriving_it():
    with pytest.raises(ValueError, match="use speed='derived'"):
        DynamicFeatures().fit(make_record().drop(columns="speed"))


def test_derived_speed_without_time_or_period_is_refused():
    record = make_record().drop(columns=["time", "speed"])
    with pytest.raises(ValueError, match="missing column 'time'"):
        DynamicFeatures(speed="derived").fit(record)
    with pytest.raises(ValueError, match="needs the sampling period"):
        DynamicFeatures(speed="derived", time_column=None).fit(record)
    X = DynamicFeatures(speed="derived", sampling_period=DT).fit_transform(record)
    np.testing.assert_allclose(X[:, 1], derive_speed(record["position"].to_numpy(), DT))


def test_measured_speed_without_time_has_no_sampling_period():
    features = DynamicFeatures().fit(make_record().drop(columns="time"))
    assert features.sampling_period_ is None


def test_record_with_another_sampling_period_is_refused_at_transform():
    features = DynamicFeatures().fit(make_record())
    slower = make_record()
    slower["time"] *= 2
    with pytest.raises(ValueError, match=r"sampled every 0\.02 s but DynamicFeatures was fitted"):
        features.transform(slower)


def test_read_signals_checks_a_fitted_transformer_against_its_fit():
    record = make_record()
    features = DynamicFeatures().fit(record)
    signals = features.read_signals(record)
    np.testing.assert_array_equal(signals.position, record["position"].to_numpy())
    np.testing.assert_array_equal(signals.speed, record["speed"].to_numpy())
    assert signals.sampling_period == pytest.approx(DT)
    slower = make_record()
    slower["time"] *= 2
    with pytest.raises(ValueError, match=r"sampled every 0\.02 s but DynamicFeatures was fitted"):
        features.read_signals(slower)


def test_read_signals_leaves_an_unfitted_transformer_unfitted():
    features = DynamicFeatures(speed="derived", time_column=None)
    signals = features.read_signals(make_record().drop(columns="time"))
    assert signals.sampling_period is None and signals.speed is None
    assert not hasattr(features, "n_features_in_")
    with pytest.raises(NotFittedError):
        features.transform(make_record())


def test_bad_record_errors_come_from_validate_record():
    record = make_record()
    record.loc[7, "position"] = np.nan
    with pytest.raises(ValueError, match="X: column 'position' holds nan at row 7"):
        DynamicFeatures().fit(record)
    uneven = make_record().drop(index=50)
    with pytest.raises(ValueError, match="uneven"):
        DynamicFeatures().fit(uneven)


def test_array_too_narrow_for_the_layout():
    with pytest.raises(ValueError, match=r"X has 3 feature\(s\), but the speed is expected in"):
        DynamicFeatures().fit(np.zeros((5, 3)))


def test_custom_name_with_an_array_is_refused():
    with pytest.raises(ValueError, match="must be a position"):
        DynamicFeatures(position_column="pos").fit(make_record().to_numpy())


@pytest.mark.parametrize(
    "params",
    [
        {"position_lags": -1},
        {"speed": "estimated"},
        {"sampling_period": 0.0},
        {"speed_time_constant": -1.0},
        {"position_column": 1.5},
    ],
)
def test_parameters_are_validated_in_fit(params):
    features = DynamicFeatures(**params)  # stored unchanged
    assert features.get_params()[next(iter(params))] == next(iter(params.values()))
    with pytest.raises(InvalidParameterError):
        features.fit(make_record())


def test_two_signals_in_one_column_are_refused():
    with pytest.raises(ValueError, match="share a column"):
        DynamicFeatures(command_column="position").fit(make_record())


def test_unfitted_transformer_refuses_to_transform():
    with pytest.raises(NotFittedError):
        DynamicFeatures().transform(make_record())
    with pytest.raises(NotFittedError):
        DynamicFeatures().get_feature_names_out()


def test_feature_names_in_are_checked():
    features = DynamicFeatures().fit(make_record())
    with pytest.raises(ValueError, match="input_features"):
        features.get_feature_names_out(["a", "b", "c", "d"])


@settings(max_examples=50, deadline=None, derandomize=True)
@given(arrays(np.float64, st.integers(1, 30), elements=st.floats(-1e3, 1e3)), st.integers(0, 6))
def test_lag_matrix_shifts_with_edge_padding(values, n_lags):
    lagged = lag_matrix(values, n_lags)
    assert lagged.shape == (values.size, n_lags)
    for j in range(1, n_lags + 1):
        padded = np.concatenate([np.full(j, values[0]), values])[: values.size]
        np.testing.assert_array_equal(lagged[:, j - 1], padded)


def test_feature_names_function_matches_the_transformer():
    features = DynamicFeatures(speed=None, position_lags=3, command_lags=2).fit(make_record())
    assert feature_names(speed=None, position_lags=3, command_lags=2) == list(
        features.get_feature_names_out()
    )


# -- the aligned target ------------------------------------------------------------------------


def test_one_step_data_pairs_each_row_with_the_next_position():
    record = make_record(n=10)
    X, y = make_one_step_data(record)
    p = record["position"].to_numpy()
    pd.testing.assert_frame_equal(X, record.iloc[:-1])
    np.testing.assert_array_equal(y.to_numpy(), p[1:])
    assert y.index.equals(X.index)
    assert y.name == "position_next"
    _, dy = make_one_step_data(record, target="increment")
    np.testing.assert_allclose(dy.to_numpy(), p[1:] - p[:-1])
    assert dy.name == "position_increment"


def test_one_step_data_from_an_array_uses_the_record_layout():
    record = make_record(n=10)
    X, y = make_one_step_data(record.to_numpy())
    np.testing.assert_array_equal(X, record.to_numpy()[:-1])
    np.testing.assert_array_equal(y, record["position"].to_numpy()[1:])
    _, y = make_one_step_data(
        record[["command", "position"]].to_numpy(), position_column=1, time_column=None
    )
    np.testing.assert_array_equal(y, record["position"].to_numpy()[1:])


def test_one_step_data_refuses_rows_out_of_time_order():
    record = make_record(n=10).iloc[[0, 1, 2, 4, 3, 5, 6, 7, 8, 9]]
    with pytest.raises(ValueError, match="must increase strictly: at row 4"):
        make_one_step_data(record)


@pytest.mark.parametrize(
    ("record", "kwargs", "message"),
    [
        (make_record(n=1), {}, "at least 2"),
        (make_record(), {"target": "velocity"}, "'position' or 'increment'"),
        (make_record().drop(columns="position"), {}, "missing column 'position'"),
        (np.zeros(5), {}, "must be 2-D"),
    ],
)
def test_one_step_data_errors(record, kwargs, message):
    with pytest.raises(ValueError, match=message):
        make_one_step_data(record, **kwargs)


@pytest.mark.parametrize(
    ("target", "coef"), [("position", [0.98, 0.006, 0.015]), ("increment", [-0.02, 0.006, 0.015])]
)
def test_pipeline_cross_validates_with_time_series_split(target, coef):
    record = make_record(n=400)
    model = make_pipeline(DynamicFeatures(speed_time_constant=TAU), LinearRegression())
    X, y = make_one_step_data(record, target=target)
    scores = cross_val_score(
        model, X, y, cv=TimeSeriesSplit(n_splits=4), scoring="neg_root_mean_squared_error"
    )
    assert scores.shape == (4,)
    # The law is exactly linear in (x1, x2, x3), so every forward split predicts it exactly.
    assert np.all(-scores < 1e-9 * np.abs(y).max())
    np.testing.assert_allclose(model.fit(X, y)[-1].coef_, coef, atol=1e-9)


@pytest.mark.parametrize("speed, position_lags, command_lags",
                         [(None, 0, 0), ("measured", 2, 0), ("derived", 1, 3), (None, 3, 2)])
def test_the_columns_sit_where_the_engines_layout_reads_them(speed, position_lags,
                                                              command_lags):
    # The stepping loop reads a regressor's rows by the layout's slots; the columns and their
    # names are built from the same layout, so the two cannot drift apart.
    from skgp_ehsi.dynamics.features import feature_layout

    record = make_record()
    features = DynamicFeatures(speed=speed, position_lags=position_lags,
                               command_lags=command_lags, speed_time_constant=TAU)
    matrix = features.fit_transform(record)
    layout = feature_layout(speed=speed, position_lags=position_lags,
                            command_lags=command_lags)
    names = list(features.get_feature_names_out())
    assert matrix.shape[1] == layout.n_features == len(names)
    np.testing.assert_array_equal(matrix[:, 0], record["position"])
    np.testing.assert_array_equal(matrix[:, layout.input_slots[0]], record["command"])
    np.testing.assert_array_equal(
        matrix[:, layout.input_slots[1:]],
        lag_matrix(record["command"].to_numpy(), command_lags))
    np.testing.assert_array_equal(
        matrix[:, layout.lag_slot:layout.lag_slot + position_lags],
        lag_matrix(record["position"].to_numpy(), position_lags))
    assert [names[s] for s in layout.input_slots] == ["x3"] + [
        f"x3_lag{j}" for j in range(1, command_lags + 1)]
