"""Writing an experiment's results: JSON summary, CSV tables, PNG figures.

The JSON layout (``SCHEMA_VERSION``) is documented in README.md under "Results files"; change
both together.
"""

from __future__ import annotations

import json
import math
import platform
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .._version import __version__
from ..dynamics import infer_sampling_period
from ._figures import FIGURE_NAMES
from ._run import ExperimentResult

__all__ = ["SCHEMA_VERSION", "result_file_names", "results_document", "versions",
           "write_results", "write_search_results"]

SCHEMA_VERSION = 1


def versions() -> dict[str, str]:
    import joblib
    import scipy
    import sklearn

    return {
        "skgp_ehsi": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
        "pandas": pd.__version__,
        "joblib": joblib.__version__,
    }


def _number(value: Any) -> float | int | str | None:
    """JSON has no inf or NaN: a diverged model's error is written as the string "inf"."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    value = float(value)
    if math.isnan(value):
        return None
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, (int, float, np.number, bool, np.bool_)):
        return _number(value)
    return repr(value)  # custom primitives or fitness objects: named, not serialised


def results_document(result: ExperimentResult, run_info: dict[str, Any]) -> dict[str, Any]:
    """The JSON summary: per model and record, one-step and free-run errors and the equation."""
    models = []
    for report in result.models:
        models.append(
            {
                "name": report.name,
                "kind": "arx" if report.name == "ARX" else "gp",
                "equation": report.equation,
                "complexity": report.complexity,
                "records": {
                    record: {column: _number(value) for column, value in row.items()}
                    for record, row in report.metrics.to_dict(orient="index").items()
                },
            }
        )
    records = {
        name: {
            "n_samples": len(frame),
            "sampling_period": infer_sampling_period(frame["time"].to_numpy()),
            "role": "train" if name == result.train_record else "validation",
        }
        for name, frame in result.records.items()
    }
    estimator = result.estimator
    return {
        "schema_version": SCHEMA_VERSION,
        **run_info,
        "versions": versions(),
        "train_record": result.train_record,
        "records": records,
        "settings": _jsonable(result.settings),
        "models": models,
        "choice_stability": _jsonable(result.stability),
        "runs": _runs(estimator),
        "stop_reason": estimator.stop_reason_,
    }


def _runs(estimator) -> list:
    runs = estimator.runs_.drop(columns="program").reset_index()
    return _jsonable(runs.to_dict(orient="records"))


def _search_tables(estimator) -> dict[str, tuple[pd.DataFrame, bool]]:
    """The GP search's own tables: file name to (frame, write the index)."""
    return {"history.csv": (estimator.history_, True),
            "runs.csv": (estimator.runs_.drop(columns="program"), True),
            "pareto_front.csv": (estimator.pareto_front_.drop(columns="program"), False)}


def result_file_names(records) -> list[str]:
    """Every file :func:`write_results` may write for these record names."""
    return ["results.json", "metrics.csv", "history.csv", "runs.csv", "pareto_front.csv",
            "candidates.csv", *(f"free_run_{record}.csv" for record in records), *FIGURE_NAMES,
            "report.html"]


def write_search_results(estimator, directory: Path, run_info: dict[str, Any]) -> list[Path]:
    """What a search interrupted before its models were chosen has: its runs and history.

    ``results.json`` then has ``"models": []`` and says in ``interrupted_stage`` what stopped.
    """
    directory.mkdir(parents=True, exist_ok=True)
    document = {
        "schema_version": SCHEMA_VERSION,
        **run_info,
        "versions": versions(),
        "settings": _jsonable(estimator.get_params(deep=False)),
        "models": [],
        "runs": _runs(estimator),
        "stop_reason": estimator.stop_reason_,
    }
    path = directory / "results.json"
    path.write_text(json.dumps(document, indent=2) + "\n")
    written = [path]
    for name, (frame, index) in _search_tables(estimator).items():
        frame.to_csv(directory / name, index=index)
        written.append(directory / name)
    return written


def _trajectories(result: ExperimentResult, record: str) -> pd.DataFrame:
    frame = result.records[record]
    table = pd.DataFrame({"time": frame["time"].to_numpy(), "command": frame["command"],
                          "measured_position": frame["position"].to_numpy()})
    for report in result.models:
        simulated = np.full(len(frame), np.nan)
        position = report.simulations[record].position
        simulated[: len(position)] = position
        table[f"{report.name} free_run"] = simulated
    return table


def write_results(
    result: ExperimentResult, directory: Path, run_info: dict[str, Any], figures: bool = True,
    quantity: str = "position", unit: str | None = "rad", command_unit: str | None = "V",
) -> list[Path]:
    """Write everything into ``directory`` (created if needed); return the paths written.

    Figures are made when ``figures`` is true and matplotlib is installed; otherwise the return
    value simply lacks them (the CLI says why). ``quantity``, ``unit`` and ``command_unit``
    label their axes (no unit where None). ``report.html`` shows everything on one page.
    """
    directory.mkdir(parents=True, exist_ok=True)
    written = []

    def save_csv(frame: pd.DataFrame, name: str, index: bool = False) -> None:
        path = directory / name
        frame.to_csv(path, index=index)
        written.append(path)

    path = directory / "results.json"
    path.write_text(json.dumps(results_document(result, run_info), indent=2) + "\n")
    written.append(path)
    save_csv(result.metrics_frame(), "metrics.csv")
    for name, (frame, index) in _search_tables(result.estimator).items():
        save_csv(frame, name, index=index)
    save_csv(result.candidates, "candidates.csv")
    for record in result.records:
        save_csv(_trajectories(result, record), f"free_run_{record}.csv")
    drawn: list[Path] = []
    if figures:
        from ._figures import write_figures

        drawn = write_figures(result, directory, quantity, unit, command_unit)
        written += drawn
    from ._report import write_report  # the page shows what was written above

    written.append(write_report(result, directory, run_info, drawn))
    return written
