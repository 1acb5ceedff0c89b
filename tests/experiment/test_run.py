"""_run: the reported models, their equations and errors, and the tables of an experiment."""

import warnings

import numpy as np
import pandas as pd
import pytest
from sklearn.linear_model import LinearRegression

from skgp_ehsi import GPRegressor
from skgp_ehsi.dynamics import DynamicFeatures, SimulationDivergedWarning
from skgp_ehsi.experiment._run import (
    FEATURE_NAMES,
    SAME_MODEL_SHARE,
    ExperimentInterrupted,
    ProgramModel,
    _arx_equation,
    _chosen_reports,
    _free_run,
    _model_report,
    _next_position_equation,
    _one_step_data,
    _same_model,
    compare_table,
    run_experiment,
)
from skgp_ehsi.gp.evaluate import evaluate, feature_rows
from skgp_ehsi.gp.parse import parse

NAMES = list(FEATURE_NAMES)
FEATURES = DynamicFeatures(speed_time_constant=0.02)


@pytest.fixture(scope="module")
def train(tiny_records):
    return tiny_records["train"]


@pytest.fixture(scope="module")
def train_data(train):
    return _one_step_data(train, FEATURES)


@pytest.fixture
def no_search(monkeypatch):
    def fit(*args, **kwargs):
        raise AssertionError("the search started")

    monkeypatch.setattr(GPRegressor, "fit", fit)


def test_models_the_training_data_cannot_tell_apart_are_one_model():
    rng = np.random.default_rng(0)
    target = rng.normal(size=500)
    seen = target + 0.1 * rng.normal(size=500)  # RMS error about 0.1
    assert _same_model(seen + 0.5 * SAME_MODEL_SHARE * 0.1, seen, target)
    assert not _same_model(seen + 2.0 * SAME_MODEL_SHARE * 0.1, seen, target)


def test_a_program_model_predicts_the_programs_output(train_data):
    X, _ = train_data
    program = parse("0.01 * x3 - 0.1 * x1 * x2", NAMES)
    model = ProgramModel(program)
    assert model.n_features_in_ == 3
    np.testing.assert_array_equal(model.predict(X), evaluate(program, feature_rows(X)))


def test_the_reported_equation_is_the_next_position_in_the_given_names():
    program = parse("0.5 * x3 - x1", NAMES)
    assert _next_position_equation(program, ["angle", "rate", "valve"]) == (
        "angle + (0.5 * valve - angle)")


def test_the_arx_equation_writes_each_coefficient_with_its_sign():
    X = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    arx = LinearRegression().fit(X, X @ [-0.25, 2.0, 1e-7] + 0.5)
    assert _arx_equation(arx, NAMES) == "x1 + (0.5 - 0.25*x1 + 2*x2 + 1e-07*x3)"


def test_a_diverging_free_run_scores_inf_and_says_where_it_stopped_without_a_warning(train):
    model = ProgramModel(parse("1000 * x1 + 1", NAMES))
    with warnings.catch_warnings():
        warnings.simplefilter("error", SimulationDivergedWarning)
        result, rms, fit, diverged_at = _free_run(model, train, FEATURES)
    assert (rms, fit) == (np.inf, -np.inf)
    assert 0 < diverged_at < len(train) and diverged_at == result.diverged_at


def test_a_free_run_that_stays_scores_its_rms_and_fit(train):
    _, rms, fit, diverged_at = _free_run(ProgramModel(parse("0 * x1", NAMES)), train, FEATURES)
    position = train["position"].to_numpy()
    assert diverged_at == -1
    assert rms == pytest.approx(np.sqrt(np.mean((position - position[0]) ** 2)), rel=1e-12)
    assert fit < 100.0


def test_a_model_report_has_a_row_of_errors_per_record(tiny_records):
    data = {name: _one_step_data(record, FEATURES) for name, record in tiny_records.items()}
    model = ProgramModel(parse("x1 / (x2 - x2) * 1e300 * 1e300", NAMES))
    report = _model_report("GP 9", "x1 + (...)", 7, model, tiny_records, data, FEATURES)
    assert list(report.metrics.index) == list(tiny_records)
    assert list(report.metrics.columns) == ["one_step_rms", "free_run_rms",
                                            "free_run_fit_percent", "diverged_at"]
    assert np.all(report.metrics["one_step_rms"] == np.inf)  # non-finite predictions
    assert set(report.simulations) == set(tiny_records)
    assert (report.name, report.complexity, report.model) == ("GP 9", 7, model)


def test_two_forms_of_one_function_are_reported_once_and_arx_comes_last(tiny_records,
                                                                        train_data):
    X, increment = train_data
    data = {name: _one_step_data(record, FEATURES) for name, record in tiny_records.items()}
    twice = parse("0.004 * x2 + 0.004 * x2", NAMES)
    once = parse("0.008 * x2", NAMES)
    other = parse("0.006 * x2 + 0.0004 * x3", NAMES)
    scored = [(None, p.size, p) for p in (twice, once, other)]
    reports = _chosen_reports(scored, [1, 0, 2], 2, 0, None, X, increment, NAMES,
                              tiny_records, data, FEATURES)
    assert [r.name for r in reports] == ["GP 1", "GP 2", "ARX"]
    assert [r.equation for r in reports[:2]] == [_next_position_equation(once, NAMES),
                                                 _next_position_equation(other, NAMES)]
    assert reports[-1].complexity == 4 and isinstance(reports[-1].model, LinearRegression)


def test_the_training_record_comes_first_and_the_models_in_order(tiny_experiment):
    assert list(tiny_experiment.records) == ["train", "validation_1", "validation_2"]
    names = [report.name for report in tiny_experiment.models]
    assert names == [f"GP {k}" for k in range(1, len(names))] + ["ARX"]
    assert tiny_experiment.variable_names == FEATURE_NAMES
    X, increment = tiny_experiment.train_data
    assert X.shape == (399, 3) and increment.shape == (399,)


def test_the_metrics_frame_is_one_row_per_model_and_record(tiny_experiment):
    frame = tiny_experiment.metrics_frame()
    assert list(frame.columns) == ["model", "record", "one_step_rms", "free_run_rms",
                                   "free_run_fit_percent", "diverged_at", "equation"]
    assert len(frame) == len(tiny_experiment.models) * 3
    arx = frame[frame["model"] == "ARX"].set_index("record")
    pd.testing.assert_series_equal(arx["free_run_rms"],
                                   tiny_experiment.models[-1].metrics["free_run_rms"],
                                   check_names=False)


def test_the_compare_table_is_the_papers_layout(tiny_experiment):
    table = compare_table(tiny_experiment)
    assert list(table.index) == [report.name for report in tiny_experiment.models]
    assert list(table.columns) == [(kind, record) for kind in ("one_step_rms", "free_run_rms")
                                   for record in ("train", "validation_1", "validation_2")]
    gp1 = tiny_experiment.models[0].metrics
    assert table.loc["GP 1", ("free_run_rms", "validation_2")] == gp1.loc["validation_2",
                                                                          "free_run_rms"]
    only = compare_table(tiny_experiment, kinds=("free_run_fit_percent",))
    assert only.shape == (len(tiny_experiment.models), 3)


def test_an_interruption_after_the_search_says_its_stage_and_keeps_the_search():
    estimator = GPRegressor()
    interruption = ExperimentInterrupted("refitting the candidates", estimator)
    assert isinstance(interruption, KeyboardInterrupt)
    assert interruption.stage == str(interruption) == "refitting the candidates"
    assert interruption.estimator is estimator


@pytest.mark.parametrize(("settings", "message"), [
    ({"train_record": "calibration"},
     r"train_record 'calibration' is not among the records \['validation_1', 'train'"),
    ({"n_models": 0}, "n_models must be a positive integer, got 0"),
    ({"n_models": 1.0}, "n_models must be a positive integer, got 1.0"),
    ({"holdout": 0.0}, r"holdout must be in \(0, 1\), got 0.0"),
    ({"variable_names": "abc"}, "variable_names must name the position, the speed"),
    ({"features": DynamicFeatures(speed_time_constant=0.02, position_lags=1)},
     "features must build exactly x1, x2, x3"),
])
def test_bad_settings_are_named_before_the_search(tiny_records, no_search, settings, message):
    with pytest.raises(ValueError, match=message):
        run_experiment(tiny_records, GPRegressor(), **{"features": FEATURES, **settings})


def test_features_without_a_speed_are_refused(tiny_records, no_search):
    with pytest.raises(ValueError, match="no lags, and a speed"):
        run_experiment(tiny_records, features=DynamicFeatures(speed=None))
