"""JSON model files: exact round trips, no code execution, and clear errors on bad files."""

import contextlib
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
from skgp_ehsi._common.model_file import checksum as _checksum
from skgp_ehsi.persistence import FORMAT_VERSION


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


@pytest.mark.parametrize(("edit", "message"), [
    (lambda p: p["settings"].update(speed=None), "speed 'derived' contradicts its setting"),
    (lambda p: p["model"].update(speed="filtered"), "speed 'filtered' is not"),
], ids=["contradiction", "unknown"])
def test_identifier_file_with_a_bad_speed_is_refused(identifier_model, edit, message):
    with pytest.raises(ModelFileError, match=message):
        from_json(_resigned(to_json(identifier_model[0]), edit))


def test_identifier_file_without_its_speed_takes_the_setting(identifier_model):
    # Files written before speed="auto" existed record no speed of their own.
    model, records = identifier_model
    loaded = from_json(_resigned(to_json(model), lambda p: p["model"].pop("speed")))
    assert loaded.speed_ == model.speed_ == "derived"
    record = records["validation_1"].iloc[:100]
    np.testing.assert_array_equal(loaded.predict(record), model.predict(record))


def test_other_estimators_are_refused_with_their_name():
    from sklearn.linear_model import LinearRegression

    model = LinearRegression().fit([[0.0], [1.0]], [0.0, 1.0])
    with pytest.raises(TypeError, match="got LinearRegression"):
        to_json(model)


# -- model files are held to the limits of a fit ------------------------------------------------


def _big_program(n_terms):
    return " + ".join(["x0"] * n_terms)


def test_a_program_beyond_the_files_own_max_size_is_refused(frame_model):
    def edit(payload):
        payload["settings"]["max_size"] = 50
        text = " + ".join(["speed"] * 200)  # 399 nodes
        payload["model"].update(expression=text, unscaled_expression=text, constants=[],
                                intercept=0.0, slope=1.0)

    with pytest.raises(ModelFileError, match="399 nodes, more than its max_size"):
        from_json(_resigned(to_json(frame_model[0]), edit))


def test_a_huge_program_is_refused_quickly_whatever_its_settings(frame_model):
    def edit(payload):
        payload["settings"]["max_size"] = None
        text = " + ".join(["speed"] * 100_000)
        payload["model"].update(expression=text, unscaled_expression=text, constants=[])

    with pytest.raises(ModelFileError, match="longer than 10000 nodes could be"):
        from_json(_resigned(to_json(frame_model[0]), edit))


def test_a_program_deeper_than_the_files_max_depth_is_refused(frame_model):
    def edit(payload):
        text = "speed"
        for _ in range(12):
            text = f"tanh({text})"
        payload["settings"].update(max_depth=8, init_depth=[3, 6], max_size=None)
        payload["model"].update(expression=text, unscaled_expression=text, constants=[],
                                intercept=0.0, slope=1.0)

    with pytest.raises(ModelFileError, match="13 levels deep, beyond its max_depth"):
        from_json(_resigned(to_json(frame_model[0]), edit))


@pytest.mark.parametrize(("setting", "value", "message"), [
    ("population_size", 0, "population_size"),
    ("generations", "many", "generations"),
    ("init_depth", [9, 3], "init_depth"),
    ("metric", "likelihood", "metric"),
])
def test_settings_a_fit_would_refuse_are_refused(frame_model, setting, value, message):
    text = _resigned(to_json(frame_model[0]),
                     lambda payload: payload["settings"].update({setting: value}))
    with pytest.raises(ModelFileError, match=f"settings are refused: .*{message}"):
        from_json(text)


def test_names_that_contradict_the_feature_names_are_refused(frame_model):
    text = _resigned(to_json(frame_model[0]), lambda payload: payload["model"].update(
        feature_names_in=["a", "b", "c"]))
    with pytest.raises(ModelFileError, match="expression names do not match"):
        from_json(text)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda m: m.update(max_lag=1), "max_lag 1 contradicts"),
    (lambda m: m.update(max_lag=10**12), "max_lag 1000000000000 contradicts"),
    (lambda m: m.update(max_lag=10**6), "max_lag 1000000 contradicts"),
    (lambda m: m.update(sampling_period=-0.01), "sampling_period -0.01 is not a positive"),
    (lambda m: m.update(n_outputs=2, expressions=m["expressions"] * 2,
                        function_sets=m["function_sets"] * 2, one_dimensional=False,
                        regressor_names=m["regressor_names"] * 2), "regressor names contradict"),
    (lambda m: m.update(feature_names_in=["volts"]), "regressor names contradict"),
    (lambda m: m.update(n_features_in=10**9), "n_features_in 1000000000 is out of range"),
], ids=["max_lag 1", "max_lag 1e12", "max_lag 1e6", "negative period", "outputs", "names",
        "inputs"])
def test_identifier_files_that_contradict_themselves_are_refused(identifier_model, edit,
                                                                 message):
    model, _ = identifier_model
    text = _resigned(to_json(model), lambda payload: edit(payload["model"]))
    with pytest.raises(ModelFileError, match=message):
        from_json(text)


# (speed="measured" against "derived" is not among them: both give the programs the same
# regressors, so a re-signed file with the other one is self-consistent; predict then reads the
# record's speed column and names it when it is missing.)
@pytest.mark.parametrize(("setting", "value"), [
    ("speed", None), ("output_lags", 2), ("input_lags", 1), ("outputs", "angle"),
])
def test_identifier_settings_that_contradict_the_programs_are_refused(identifier_model,
                                                                      setting, value):
    model, _ = identifier_model
    text = _resigned(to_json(model), lambda payload: payload["settings"].update({setting: value}))
    with pytest.raises(ModelFileError, match="contradict"):
        from_json(text)


# -- reading is bounded and never lets a low-level error through --------------------------------


def test_a_deeply_nested_document_is_refused(frame_model):
    # json.loads itself would raise RecursionError on this.
    text = to_json(frame_model[0])[:-1] + ', "x": ' + "[" * 100_000 + "]" * 100_000 + "}"
    with pytest.raises(ModelFileError, match="nests deeper than 16 levels"):
        from_json(text)


def test_a_file_that_is_not_utf8_is_refused(tmp_path):
    path = tmp_path / "model.json"
    path.write_bytes(b'{"format": "skgp_ehsi.model", "x": "\xff\xfe"}')
    with pytest.raises(ModelFileError, match="not UTF-8 text"):
        load_model(path)


@pytest.mark.parametrize("where", ["device", "link to a device", "folder", "missing"])
def test_a_path_that_is_not_a_regular_file_is_refused(tmp_path, where):
    import os

    path = {"device": "/dev/zero", "folder": str(tmp_path), "missing": str(tmp_path / "no"),
            "link to a device": str(tmp_path / "link.json")}[where]
    if where == "link to a device":
        os.symlink("/dev/zero", path)
    with pytest.raises(ModelFileError, match=r"not a regular file|cannot read"):
        load_model(path)


def test_a_file_beyond_the_size_bound_is_refused_unread(tmp_path, monkeypatch):
    from skgp_ehsi._common import model_file as _model_file

    monkeypatch.setattr(_model_file, "MAX_FILE_BYTES", 100)
    path = tmp_path / "model.json"
    path.write_text("{" + " " * 200 + "}")
    with pytest.raises(ModelFileError, match="more than a model file holds"):
        load_model(path)


@pytest.mark.parametrize("version", [0, -3])
def test_format_versions_below_one_are_refused(frame_model, version):
    document = json.loads(to_json(frame_model[0]))
    document["format_version"] = version
    with pytest.raises(ModelFileError, match="versions start at 1"):
        from_json(json.dumps(document))


@pytest.mark.parametrize(("path", "value"), [
    (("model", "expression_names"), [1, 2, 3]),
    (("model", "feature_names_in"), [1, 2, 3]),
    (("model", "constants"), "none"),
    (("settings", "function_set"), [1, 2]),
    (("model", "intercept"), "1.0"),
])
def test_wrong_types_are_a_model_file_error(frame_model, path, value):
    text = _resigned(to_json(frame_model[0]),
                     lambda payload: payload[path[0]].update({path[1]: value}))
    with pytest.raises(ModelFileError):
        from_json(text)


# -- saves are safe -------------------------------------------------------------------------------


def test_a_save_keeps_the_targets_permissions(frame_model, tmp_path):
    import os

    path = tmp_path / "model.json"
    path.write_text("old")
    os.chmod(path, 0o600)
    save_model(frame_model[0], path)
    assert oct(os.stat(path).st_mode & 0o777) == oct(0o600)
    assert load_model(path).expression_ == frame_model[0].expression_
    assert sorted(p.name for p in tmp_path.iterdir()) == ["model.json"]


def test_a_link_planted_at_the_old_temporary_name_is_not_followed(frame_model, tmp_path):
    import os

    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    path = tmp_path / "model.json"
    os.symlink(victim, f"{path}.tmp-{os.getpid()}")
    save_model(frame_model[0], path)
    assert victim.read_text() == "keep me"
    assert load_model(path).expression_ == frame_model[0].expression_


# -- fuzz: mutated, re-signed files give a model or a ModelFileError, never anything else --------

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

_JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-10**15, 10**15)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=30),
    lambda children: st.lists(children, max_size=5)
    | st.dictionaries(st.text(max_size=10), children, max_size=5),
    max_leaves=20,
)


def _paths(value, prefix=()):
    """Every (container path) in a JSON value, leaves included."""
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _paths(item, (*prefix, index))


def _set(document, path, value):
    for key in path[:-1]:
        document = document[key]
    document[path[-1]] = value


@pytest.fixture(scope="module")
def valid_files(frame_model, identifier_model):
    return [to_json(frame_model[0]), to_json(identifier_model[0])]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
          HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_files_load_or_raise_model_file_error(valid_files, data):
    import tracemalloc

    text = data.draw(st.sampled_from(valid_files))
    document = json.loads(text)
    payload = document["payload"]
    paths = [p for p in _paths(payload) if p]
    for _ in range(data.draw(st.integers(1, 3))):
        path = data.draw(st.sampled_from(paths))
        with contextlib.suppress(KeyError, IndexError, TypeError):
            _set(payload, path, data.draw(_JSON))  # unless an earlier mutation removed it
    # Through JSON once, as a file would be (a key set by a list index becomes text).
    payload = document["payload"] = json.loads(json.dumps(payload))
    document["sha256"] = _checksum(payload)
    tracemalloc.start()
    try:
        from_json(json.dumps(document))
    except ModelFileError:
        pass
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    assert peak < 64 * 2**20, peak


def test_a_save_writes_through_a_link_and_refuses_a_device(frame_model, tmp_path):
    import os

    target = tmp_path / "models" / "model.json"
    target.parent.mkdir()
    link = tmp_path / "current.json"
    os.symlink(target, link)
    save_model(frame_model[0], link)
    assert os.path.islink(link) and target.is_file()
    assert load_model(target).expression_ == frame_model[0].expression_
    with pytest.raises(ValueError, match="is not a regular file"):
        save_model(frame_model[0], "/dev/null")
    assert not os.path.isfile("/dev/null")  # still the device
    with pytest.raises(ValueError, match="is not a regular file"):
        save_model(frame_model[0], tmp_path)


def test_a_loading_error_names_the_file(frame_model, tmp_path):
    path = tmp_path / "model.json"
    path.write_text(to_json(frame_model[0]).replace('"sse"', '"mse"', 1))
    with pytest.raises(ModelFileError, match=re.escape(f"{path}: The model file's checksum")):
        load_model(path)


@pytest.mark.parametrize(("edit", "message"), [
    (lambda p: p["settings"].update(output_lags=10**6), "lags exceed"),
    (lambda p: p["settings"].update(inputs=["position"]), "include the output or speed"),
    (lambda p: p["model"].update(n_generations=-5), "negative"),
    (lambda p: p["model"].update(comment="hello"), r"unknown fields \['comment'\]"),
    (lambda p: p.update(extra=1), r"unknown fields \['extra'\]"),
], ids=["huge lags", "leaking inputs", "negative generations", "model field", "payload field"])
def test_identifier_files_are_held_to_what_fit_accepts(identifier_model, edit, message):
    model, _ = identifier_model
    with pytest.raises(ModelFileError, match=message):
        from_json(_resigned(to_json(model), edit))
