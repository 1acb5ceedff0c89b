"""The main job's result files: the JSON summary, the tables, and the names they may take."""

import dataclasses
import json

import numpy as np
import pandas as pd
import pytest

from skgp_ehsi import __version__
from skgp_ehsi.datasets._loader import _exact_float_option
from skgp_ehsi.experiment._figures import FIGURE_NAMES
from skgp_ehsi.experiment._outputs import (
    SCHEMA_VERSION,
    _jsonable,
    _number,
    result_file_names,
    results_document,
    versions,
    write_results,
    write_search_results,
)

RUN_INFO = {"seed": 7, "command": "skgp-ehsi --runs 1"}


@pytest.mark.parametrize(("value", "expected"), [
    (np.inf, "inf"), (-np.inf, "-inf"), (np.nan, None), (np.float32(0.5), 0.5),
    (np.int64(3), 3), (np.True_, True), (False, False), (-2, -2), (1.25, 1.25)])
def test_numbers_are_written_as_json_can_hold_them(value, expected):
    number = _number(value)
    assert number == expected and type(number) is type(expected)


def test_settings_become_plain_json_and_custom_objects_their_repr():
    class Custom:
        def __repr__(self):
            return "Custom()"

    settings = {"function_set": ("add", "tanh"), 3: [np.float64(np.inf), None],
                "metric": Custom(), "nested": {"a": (np.int32(1), "b")}}
    assert _jsonable(settings) == {"function_set": ["add", "tanh"], "3": ["inf", None],
                                   "metric": "Custom()", "nested": {"a": [1, "b"]}}


def test_versions_name_the_package_and_its_dependencies():
    found = versions()
    assert found["skgp_ehsi"] == __version__ and found["numpy"] == np.__version__
    assert {"python", "scipy", "scikit-learn", "pandas", "joblib"} <= set(found)


def test_the_file_names_cover_every_record_and_figure():
    names = result_file_names(["train", "check"])
    assert {"results.json", "metrics.csv", "report.html", "free_run_train.csv",
            "free_run_check.csv", *FIGURE_NAMES} <= set(names)
    assert len(names) == len(set(names))


def test_the_document_summarises_every_model_and_record(tiny_experiment):
    document = results_document(tiny_experiment, RUN_INFO)
    json.dumps(document, allow_nan=False)
    assert document["schema_version"] == SCHEMA_VERSION and document["seed"] == 7
    names = [report.name for report in tiny_experiment.models]
    assert [m["name"] for m in document["models"]] == names
    assert [m["kind"] for m in document["models"]] == ["gp"] * (len(names) - 1) + ["arx"]
    assert document["train_record"] == "train"
    assert {name: r["role"] for name, r in document["records"].items()} == {
        "train": "train", "validation_1": "validation", "validation_2": "validation"}
    for record in document["records"].values():
        assert record["n_samples"] == 400 and record["sampling_period"] == pytest.approx(0.01)
    assert document["runs"] and "program" not in document["runs"][0]
    assert document["stop_reason"] == tiny_experiment.estimator.stop_reason_


def test_a_diverged_models_errors_are_written_as_strings(tiny_experiment):
    report = tiny_experiment.models[0]
    metrics = report.metrics.copy()
    metrics.loc["validation_2", ["free_run_rms", "free_run_fit_percent"]] = [np.inf, -np.inf]
    diverged = dataclasses.replace(tiny_experiment, models=[
        dataclasses.replace(report, metrics=metrics), *tiny_experiment.models[1:]])
    document = results_document(diverged, RUN_INFO)
    errors = document["models"][0]["records"]["validation_2"]
    assert errors["free_run_rms"] == "inf" and errors["free_run_fit_percent"] == "-inf"
    json.dumps(document, allow_nan=False)


def test_write_results_writes_the_named_files_and_no_others(tiny_experiment, tmp_path):
    directory = tmp_path / "new" / "out"
    written = write_results(tiny_experiment, directory, RUN_INFO, figures=False)
    names = [path.name for path in written]
    assert set(names) == set(result_file_names(tiny_experiment.records)) - set(FIGURE_NAMES)
    assert sorted(p.name for p in directory.iterdir()) == sorted(names)
    document = json.loads((directory / "results.json").read_text())
    assert document == json.loads(json.dumps(results_document(tiny_experiment, RUN_INFO)))
    metrics = pd.read_csv(directory / "metrics.csv")
    names = [report.name for report in tiny_experiment.models]
    assert len(metrics) == 3 * len(names) and list(metrics["model"].unique()) == names


def test_a_free_run_table_shows_each_model_beside_the_measurement(tiny_experiment, tmp_path):
    write_results(tiny_experiment, tmp_path, RUN_INFO, figures=False)
    record = tiny_experiment.records["validation_1"]
    # round_trip: pandas 2.0's default parser can miss the last bit of what was written.
    table = pd.read_csv(tmp_path / "free_run_validation_1.csv", **_exact_float_option())
    assert list(table.columns) == ["time", "command", "measured_position",
                                   *(f"{r.name} free_run" for r in tiny_experiment.models)]
    np.testing.assert_allclose(table["measured_position"], record["position"], rtol=1e-15)
    simulated = tiny_experiment.models[-1].simulations["validation_1"].position
    np.testing.assert_allclose(table["ARX free_run"], simulated, rtol=1e-15)


def test_a_free_run_that_stopped_early_is_padded_with_empty_cells(tiny_experiment, tmp_path):
    report = tiny_experiment.models[0]
    simulation = report.simulations["train"]
    short = dataclasses.replace(simulation, position=simulation.position[:50])
    stopped = dataclasses.replace(tiny_experiment, models=[
        dataclasses.replace(report, simulations={**report.simulations, "train": short}),
        *tiny_experiment.models[1:]])
    write_results(stopped, tmp_path, RUN_INFO, figures=False)
    column = pd.read_csv(tmp_path / "free_run_train.csv")["GP 1 free_run"]
    assert len(column) == 400 and column.iloc[:50].notna().all() and column.iloc[50:].isna().all()


def test_an_interrupted_search_writes_its_runs_without_models(tiny_experiment, tmp_path):
    info = {**RUN_INFO, "interrupted": True, "interrupted_stage": "refitting"}
    written = write_search_results(tiny_experiment.estimator, tmp_path / "out", info)
    assert sorted(p.name for p in written) == ["history.csv", "pareto_front.csv",
                                               "results.json", "runs.csv"]
    document = json.loads((tmp_path / "out" / "results.json").read_text())
    assert document["models"] == [] and document["interrupted_stage"] == "refitting"
    assert document["settings"]["population_size"] == 20
    assert len(pd.read_csv(tmp_path / "out" / "runs.csv")) == 1
