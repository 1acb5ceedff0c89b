"""JSON model files: exact round trips, no code execution, and clear errors on bad files."""

import json
import re

import numpy as np
import pandas as pd
import pytest
from sklearn.exceptions import NotFittedError

from skgp_ehsi import (
    PAPER_SETTINGS,
    GPRegressor,
    ModelFileError,
    from_json,
    load_model,
    make_fitness,
    make_function,
    save_model,
    to_json,
)
from skgp_ehsi.persistence import FORMAT_VERSION, _checksum


def _data(seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (150, 3))
    return X, 0.37 * X[:, 0] * X[:, 1] + np.tanh(X[:, 2]) - 1.3


@pytest.fixture(scope="module")
def frame_model():
    X, y = _data()
    frame = pd.DataFrame(X, columns=["position [rad]", "speed", "command"])
    model = GPRegressor(population_size=40, generations=4, random_state=3).fit(frame, y)
    return model, frame


def _resigned(text, edit):
    """The document after ``edit(payload)``, with a freshly computed checksum."""
    document = json.loads(text)
    edit(document["payload"])
    document["sha256"] = _checksum(document["payload"])
    return json.dumps(document)


def test_round_trip_predicts_bit_for_bit(frame_model):
    model, frame = frame_model
    loaded = from_json(to_json(model))
    assert loaded.program_ == model.program_
    assert loaded.expression_ == model.expression_
    assert loaded.best_error_ == model.best_error_
    assert list(loaded.feature_names_in_) == list(model.feature_names_in_)
    assert loaded.get_params() == model.get_params()
    far = frame * 1e3  # far outside the training range too
    for inputs in (frame, far):
        np.testing.assert_array_equal(loaded.predict(inputs), model.predict(inputs))


def test_file_holds_full_precision_constants_and_the_scaling(frame_model):
    model, _ = frame_model
    payload = json.loads(to_json(model))["payload"]
    stored = payload["model"]
    program = model.program_
    assert stored["constants"] == program.constants[program.codes == -1].tolist()
    raw, intercept, slope = model._linear_scaling
    assert (stored["intercept"], stored["slope"]) == (intercept, slope)
    assert stored["unscaled_expression"] == raw.to_infix(model._expression_names)
    assert stored["feature_names_in"] == ["position [rad]", "speed", "command"]
    assert stored["function_set"][:5] == ["add", "sub", "mul", "div", "tanh"]
    assert set(payload["versions"]) == {"skgp_ehsi", "numpy", "python"}
    assert payload["settings"]["init_depth"] == [3, 6]


def test_save_and_load_a_file(frame_model, tmp_path):
    model, frame = frame_model
    path = tmp_path / "model.json"
    save_model(model, path)
    assert [p.name for p in tmp_path.iterdir()] == ["model.json"]  # no temporary left behind
    np.testing.assert_array_equal(load_model(path).predict(frame), model.predict(frame))


def test_paper_settings_without_scaling_and_without_names():
    X, y = _data(1)
    model = GPRegressor(**{**PAPER_SETTINGS, "generations": 3}, random_state=0).fit(X, y)
    loaded = from_json(to_json(model))
    assert loaded.program_ == model.program_
    assert not hasattr(loaded, "feature_names_in_")
    assert json.loads(to_json(model))["payload"]["model"]["slope"] == 1.0
    np.testing.assert_array_equal(loaded.predict(X), model.predict(X))


def test_a_loaded_model_can_be_fitted_again():
    X, y = _data(2)
    model = GPRegressor(population_size=20, generations=2, random_state=0).fit(X, y)
    refit = from_json(to_json(model)).fit(X, y)
    assert refit.program_ == model.program_  # same settings and seed, fresh start


def _cube(a):
    return a * a * a


def _max_error(y, y_pred, w):
    return np.max(np.abs(y - y_pred))


def test_custom_function_cannot_be_saved():
    X, y = _data(3)
    model = GPRegressor(population_size=20, generations=2, random_state=0,
                        function_set=["add", make_function(_cube, "cube", 1)]).fit(X, y)
    with pytest.raises(TypeError, match=r"custom function 'cube'.*cannot be saved as JSON"):
        to_json(model)


def test_custom_metric_cannot_be_saved():
    X, y = _data(3)
    metric = make_fitness(_max_error, greater_is_better=False)
    model = GPRegressor(population_size=20, generations=2, random_state=0,
                        metric=metric).fit(X, y)
    with pytest.raises(TypeError, match="custom metric '_max_error'"):
        to_json(model)


def test_unfitted_model_cannot_be_saved():
    with pytest.raises(NotFittedError):
        to_json(GPRegressor())


def test_tampered_constant_fails_the_checksum(frame_model):
    model, _ = frame_model
    text = to_json(model)
    constant = repr(float(model.program_.constants[model.program_.codes == -1][0]))
    tampered = text.replace(constant, constant[:-1] + ("1" if constant[-1] != "1" else "2"))
    assert tampered != text
    with pytest.raises(ModelFileError, match="checksum does not match"):
        from_json(tampered)


def test_tampered_setting_fails_the_checksum(frame_model):
    text = to_json(frame_model[0])
    with pytest.raises(ModelFileError, match="checksum does not match"):
        from_json(text.replace('"population_size": 40', '"population_size": 41'))


@pytest.mark.parametrize("keep", [0, 1, 100, -2])
def test_truncated_file_is_refused(frame_model, keep):
    text = to_json(frame_model[0])
    with pytest.raises(ModelFileError, match="not complete JSON"):
        from_json(text[:keep] if keep >= 0 else text[:len(text) + keep])


def test_resigned_but_inconsistent_expression_is_refused(frame_model):
    def edit(payload):
        payload["model"]["constants"][0] += 1.0

    with pytest.raises(ModelFileError, match="disagrees with its constants"):
        from_json(_resigned(to_json(frame_model[0]), edit))


def test_code_in_the_expression_is_never_run(frame_model, tmp_path):
    marker = tmp_path / "ran"

    def edit(payload):
        payload["model"]["expression"] = f"__import__('pathlib').Path({str(marker)!r}).touch()"

    with pytest.raises(ModelFileError, match="expression cannot be read"):
        from_json(_resigned(to_json(frame_model[0]), edit))
    assert not marker.exists()


def test_nan_smuggled_into_the_file_is_refused(frame_model):
    text = to_json(frame_model[0])
    document = json.loads(text)
    document["payload"]["model"]["intercept"] = float("nan")
    with pytest.raises(ModelFileError, match="not canonical JSON"):
        from_json(json.dumps(document))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.update(format="pickle"), "Not a skgp_ehsi model file"),
        (lambda d: d.update(format_version=FORMAT_VERSION + 1),
         f"format version {FORMAT_VERSION + 1}; this skgp_ehsi reads versions up to"),
        (lambda d: d.pop("sha256"), "lacks 'sha256'"),
        (lambda d: d.update(payload=[]), "'payload' in the model file has the wrong type"),
    ],
    ids=["format", "newer_version", "no_checksum", "payload_type"],
)
def test_not_a_model_file(frame_model, edit, message):
    document = json.loads(to_json(frame_model[0]))
    edit(document)
    with pytest.raises(ModelFileError, match=re.escape(message)):
        from_json(json.dumps(document))


def test_unknown_setting_is_refused(frame_model):
    def edit(payload):
        payload["settings"]["pop_size"] = 3

    with pytest.raises(ModelFileError, match=re.escape("unknown settings ['pop_size']")):
        from_json(_resigned(to_json(frame_model[0]), edit))


# -- GPSystemIdentifier ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def identifier_model():
    from skgp_ehsi import GPSystemIdentifier
    from skgp_ehsi.datasets import load_actuator_records

    records = load_actuator_records()
    train = records["train"].iloc[:400]
    model = GPSystemIdentifier(speed_time_constant=0.02, horizon=20, population_size=40,
                               generations=4, switch_generation=2,
                               function_set=("add", "sub", "mul", "tanh"), random_state=0)
    return model.fit(train), records


def test_identifier_round_trip_simulates_bit_for_bit(identifier_model, tmp_path):
    model, records = identifier_model
    save_model(model, tmp_path / "identifier.json")
    loaded = load_model(tmp_path / "identifier.json")
    assert type(loaded) is type(model)
    assert loaded.get_params() == model.get_params()
    assert loaded.programs_ == model.programs_ and loaded.expressions_ == model.expressions_
    assert loaded.feature_names_ == model.feature_names_
    for name in ("validation_1", "validation_2"):
        record = records[name].iloc[:300]
        np.testing.assert_array_equal(loaded.predict(record), model.predict(record))
        assert loaded.score(record) == model.score(record)


def test_identifier_fitted_on_arrays_round_trips(tmp_path, first_order_plant):
    from skgp_ehsi import GPSystemIdentifier

    u, y = first_order_plant(seed=0, n_steps=20)
    model = GPSystemIdentifier(speed=None, horizon=10, population_size=30, generations=3,
                               random_state=1).fit(u, y)
    loaded = from_json(to_json(model))
    assert not hasattr(loaded, "feature_names_in_")
    np.testing.assert_array_equal(loaded.predict(u), model.predict(u))
    np.testing.assert_array_equal(loaded.predict(u, initial_output=[0.3]),
                                  model.predict(u, initial_output=[0.3]))


def test_identifier_file_with_mismatched_outputs_is_refused(identifier_model):
    model, _ = identifier_model
    text = _resigned(to_json(model), lambda p: p["model"].update(n_outputs=2))
    with pytest.raises(ModelFileError, match="do not match n_outputs"):
        from_json(text)


def test_identifier_file_with_a_bad_band_is_refused(identifier_model):
    model, _ = identifier_model
    text = _resigned(to_json(model), lambda p: p["model"].update(band=[1.0, -1.0]))
    with pytest.raises(ModelFileError, match="divergence band"):
        from_json(text)


def test_other_estimators_are_refused_with_their_name():
    from sklearn.linear_model import LinearRegression

    model = LinearRegression().fit([[0.0], [1.0]], [0.0, 1.0])
    with pytest.raises(TypeError, match="got LinearRegression"):
        to_json(model)
