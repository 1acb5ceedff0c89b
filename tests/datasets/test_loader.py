"""The bundled actuator records: loader conventions, usefulness (the recipe: test_make_bundled)."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest
from sklearn.utils import Bunch

from skgp_ehsi.datasets import ArmParameters, load_actuator, load_actuator_records
from skgp_ehsi.datasets._make_bundled import SHIPPED_COLUMNS, make_bundled_commands
from skgp_ehsi.dynamics.derivative import derive_speed

NAMES = ("train", "validation_1", "validation_2")
P = ArmParameters()


@pytest.fixture(scope="module")
def shipped():
    return load_actuator_records()


def test_records_are_logged_consistently(shipped):
    for record in shipped.values():
        assert record.shape == (3000, len(SHIPPED_COLUMNS))
        np.testing.assert_allclose(np.diff(record["time"]), 0.01, rtol=1e-9)
        speed = derive_speed(record["position"].to_numpy(), 0.01, P.speed_time_constant)
        np.testing.assert_array_equal(record["speed"], speed)


def test_records_use_different_commands(shipped):
    commands = make_bundled_commands()
    for name in NAMES:
        np.testing.assert_array_equal(shipped[name]["command"], commands[name])
    train, v1, v2 = (commands[name] for name in NAMES)
    assert not np.array_equal(train, v1) and not np.array_equal(v1, v2)
    # Sines fill validation_1 with many distinct levels; training and validation_2 are
    # piecewise constant apart from the chirp.
    assert np.unique(v1).size > 10 * np.unique(train).size
    # validation_2 reaches beyond the training amplitude, staying inside the drive's range.
    assert np.abs(v2).max() > 1.4 * np.abs(train).max()
    assert max(np.abs(u).max() for u in commands.values()) < P.command_limit


def test_records_exercise_the_plant(shipped):
    joint_range = P.angle_max - P.angle_min
    for name, record in shipped.items():
        angle = record["true_position"].to_numpy()
        on_stop = (angle > P.angle_max - 0.01) | (angle < P.angle_min + 0.01)
        assert on_stop.mean() < 0.01, name
        assert np.ptp(angle) > 0.35 * joint_range, name
        assert np.abs(record["speed"]).max() > 0.5, name
        pressure = np.maximum(record["pressure_a"], record["pressure_b"])
        assert pressure.max() < P.relief_pressure + 1e6
    assert np.ptp(shipped["train"]["true_position"]) > 0.6 * joint_range


def _rms(error):
    return float(np.sqrt(np.mean(np.square(error))))


@pytest.mark.parametrize("name", NAMES)
def test_command_matters_beyond_persistence(name):
    X, y = load_actuator(name, return_X_y=True, as_frame=False)
    persistence = _rms(y - X[:, 0])
    with_bias = np.column_stack([X, np.ones(len(y))])
    coef, *_ = np.linalg.lstsq(with_bias, y, rcond=None)
    arx = _rms(y - with_bias @ coef)
    no_command = with_bias[:, [0, 1, 3]]
    coef2, *_ = np.linalg.lstsq(no_command, y, rcond=None)
    # A linear ARX beats persistence clearly, and it needs the command to do so.
    assert arx < 0.35 * persistence
    assert arx < 0.9 * _rms(y - no_command @ coef2)
    # ... but stays above the sensor's noise floor: the problem is not trivial.
    assert arx > P.sensor_noise_std


def test_bunch_fields_and_shapes():
    data = load_actuator(as_frame=False)
    assert isinstance(data, Bunch)
    assert data.data.shape == (2999, 3) and data.target.shape == (2999,)
    assert isinstance(data.data, np.ndarray) and isinstance(data.target, np.ndarray)
    assert data.feature_names == ["x1", "x2", "x3"] and data.target_names == ["y"]
    assert data.frame is None
    assert isinstance(data.record, pd.DataFrame)
    assert {"time", "command", "position", "speed"} <= set(data.record.columns)
    assert data.record_name == "train"
    assert data.sampling_period == 0.01
    assert data.speed_time_constant == P.speed_time_constant
    assert isinstance(data.DESCR, str) and len(data.DESCR) > 500
    for name in NAMES:
        assert name in data.DESCR


@pytest.mark.parametrize("name", NAMES)
def test_data_and_target_are_aligned(name):
    data = load_actuator(name, as_frame=False)
    record = data.record
    np.testing.assert_array_equal(data.data[:, 0], record["position"][:-1])
    np.testing.assert_array_equal(data.data[:, 1], record["speed"][:-1])
    np.testing.assert_array_equal(data.data[:, 2], record["command"][:-1])
    np.testing.assert_array_equal(data.target, record["position"][1:])
    np.testing.assert_array_equal(data.target[:-1], data.data[1:, 0])


def test_as_frame_and_return_X_y():
    frame = load_actuator("validation_2", as_frame=True)
    assert isinstance(frame.data, pd.DataFrame) and list(frame.data.columns) == ["x1", "x2", "x3"]
    assert isinstance(frame.target, pd.Series) and frame.target.name == "y"
    assert list(frame.frame.columns) == ["x1", "x2", "x3", "y"]
    plain = load_actuator("validation_2", as_frame=False)
    np.testing.assert_array_equal(frame.data.to_numpy(), plain.data)
    X, y = load_actuator("validation_2", return_X_y=True, as_frame=False)
    assert isinstance(X, np.ndarray) and isinstance(y, np.ndarray)
    np.testing.assert_array_equal(y, plain.target)
    Xf, yf = load_actuator("validation_2", return_X_y=True)
    assert isinstance(Xf, pd.DataFrame) and isinstance(yf, pd.Series)


def test_a_fit_on_the_default_data_names_the_papers_variables():
    from skgp_ehsi import GPRegressor

    data = load_actuator()
    model = GPRegressor(population_size=20, generations=2, random_state=0)
    model.fit(data.data.iloc[:300], data.target.iloc[:300])
    assert list(model.feature_names_in_) == ["x1", "x2", "x3"]
    used = set(re.findall(r"\bx\d\b", model.expression_))
    assert used and used <= {"x1", "x2", "x3"}, model.expression_


@pytest.mark.parametrize("bad", ["test", "Train", "validation", "", None, 0])
def test_bad_record_name(bad):
    with pytest.raises(ValueError, match="record must be one of"):
        load_actuator(bad)


def test_bad_flags():
    with pytest.raises(TypeError):
        load_actuator(return_X_y="yes")
    with pytest.raises(TypeError):
        load_actuator(as_frame=1)


def test_loader_returns_fresh_objects():
    a = load_actuator(as_frame=False)
    a.data[0, 0] = 123.0
    a.record.loc[0, "position"] = 123.0
    b = load_actuator(as_frame=False)
    assert b.data[0, 0] != 123.0 and b.record.loc[0, "position"] != 123.0
