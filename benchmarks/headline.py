"""The figures README.md states, over seeds: the quick start and the main job.

A GP run is chaotic (the last bit of one ``tanh`` changes the evolved model), so the README
states each result as a median and range over seeds, measured here, never one seed's draw:

- the quick start (``examples/quickstart.py``: its data, its settings) over ``random_state``
  0-9, with one run and with the best of four (``n_runs=4``, what the quick start uses): how
  often the law ``x0*x1 + tanh(x2)`` is found exactly (held-out R^2 above 1 - 1e-9) and the
  held-out R^2;
- the main job (``skgp-ehsi`` with its defaults: population 200, 30 generations, 4 runs) over
  ``--seed`` 0-4: the free-run RMS of GP 1 and of ARX on the three records, GP 1's origin
  and size, and how firmly the held-out tail chose it;
- the paper's procedure (``skgp-ehsi --paper``: its GP settings, 4 runs, no seeds, linear
  parts or refit) over ``--seed`` 0-4: the free-run RMS of its GP 1.

Usage::

    python -m benchmarks.headline          # writes benchmarks/results/headline.{json,md}

About 5 minutes on 2 cores. ``tests/test_readme.py`` checks that README.md's block between
``<!-- headline -->`` and ``<!-- /headline -->`` is :func:`readme_block` of the JSON file.
"""

from __future__ import annotations

import argparse
import datetime
import json
import platform
import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "results"
QUICKSTART_SEEDS = tuple(range(10))
MAIN_JOB_SEEDS = tuple(range(5))
RECORDS = ("train", "validation_1", "validation_2")
EXACT_R2 = 1.0 - 1e-9


def quickstart_data() -> tuple[np.ndarray, ...]:
    """The quick start's samples, drawn exactly as ``examples/quickstart.py`` draws them."""
    rng = np.random.default_rng(0)
    X = rng.uniform(-2, 2, size=(400, 3))
    y = X[:, 0] * X[:, 1] + np.tanh(X[:, 2])
    X_test = rng.uniform(-2, 2, size=(400, 3))
    y_test = X_test[:, 0] * X_test[:, 1] + np.tanh(X_test[:, 2])
    return X, y, X_test, y_test


def quickstart(seeds=QUICKSTART_SEEDS, runs=(1, 4)) -> list[dict]:
    from skgp_ehsi import GPRegressor

    X, y, X_test, y_test = quickstart_data()
    rows = []
    for n_runs in runs:
        for seed in seeds:
            model = GPRegressor(population_size=200, generations=30, n_runs=n_runs,
                                random_state=seed).fit(X, y)
            r2 = float(model.score(X_test, y_test))
            rows.append({"n_runs": n_runs, "seed": seed, "test_r2": r2,
                         "exact": r2 > EXACT_R2, "expression": model.expression_})
    return rows


def main_job(seeds=MAIN_JOB_SEEDS, generations: int | None = None,
             paper: bool = False) -> list[dict]:
    """The main job as ``skgp-ehsi`` runs it (``--paper``: the paper's procedure).

    ``generations`` None keeps the command line's (30, or the paper's 300 with ``paper``).
    """
    from skgp_ehsi import PAPER_SETTINGS, GPRegressor
    from skgp_ehsi.cli import DEFAULTS
    from skgp_ehsi.datasets import load_actuator, load_actuator_records
    from skgp_ehsi.dynamics import DynamicFeatures
    from skgp_ehsi.experiment import MAIN_JOB_SETTINGS, run_experiment

    records = load_actuator_records()
    features = DynamicFeatures(speed_time_constant=load_actuator().speed_time_constant)
    if paper:  # as cli._estimator and cli.main build it for --paper
        settings = dict(PAPER_SETTINGS)
        procedure = {"prior_knowledge": False, "refine_max_nfev": 0, "linear_terms": False}
    else:
        settings = {"population_size": DEFAULTS["population_size"],
                    "generations": DEFAULTS["generations"], **MAIN_JOB_SETTINGS}
        procedure = {}
    if generations is not None:
        settings["generations"] = generations
    rows = []
    for seed in seeds:
        started = time.perf_counter()
        estimator = GPRegressor(**settings, n_runs=DEFAULTS["n_runs"], random_state=seed,
                                n_jobs=-1)
        result = run_experiment(records, estimator, features=features, **procedure)
        seconds = time.perf_counter() - started
        by_name = {report.name: report for report in result.models}
        row = {"seed": seed, "wall_seconds": seconds,
               "gp1_equation": by_name["GP 1"].equation,
               "gp1_complexity": by_name["GP 1"].complexity, **result.stability}
        for name in ("GP 1", "ARX"):
            key = name.lower().replace(" ", "")
            for record in RECORDS:
                value = float(by_name[name].metrics.loc[record, "free_run_rms"])
                row[f"{key}_{record}_mrad"] = 1e3 * value
        rows.append(row)
    return rows


def _versions() -> dict:
    from skgp_ehsi.experiment._outputs import versions

    return versions()


def _spread(values) -> dict:
    values = np.asarray(values, dtype=float)
    return {"median": float(np.median(values)), "min": float(values.min()),
            "max": float(values.max())}


def summarise(quick: list[dict], job: list[dict], paper: list[dict]) -> dict:
    summary = {"quickstart": {}, "main_job": {}, "paper": {}}
    for n_runs in sorted({row["n_runs"] for row in quick}):
        rows = [row for row in quick if row["n_runs"] == n_runs]
        summary["quickstart"][str(n_runs)] = {
            "seeds": [row["seed"] for row in rows],
            "exact": sum(row["exact"] for row in rows),
            "test_r2": _spread([row["test_r2"] for row in rows]),
        }
    main = summary["main_job"]
    main["seeds"] = [row["seed"] for row in job]
    for key in ("gp1", "arx"):
        for record in RECORDS:
            main[f"{key}_{record}_mrad"] = _spread([row[f"{key}_{record}_mrad"] for row in job])
    main["gp1_beats_arx_on_both_validations"] = sum(
        row["gp1_validation_1_mrad"] < row["arx_validation_1_mrad"]
        and row["gp1_validation_2_mrad"] < row["arx_validation_2_mrad"] for row in job)
    origins: dict[str, int] = {}
    for row in job:
        origins[row["pick_origin"]] = origins.get(row["pick_origin"], 0) + 1
    main["gp1_origins"] = origins
    main["wall_seconds"] = _spread([row["wall_seconds"] for row in job])
    summary["paper"]["seeds"] = [row["seed"] for row in paper]
    for record in RECORDS:
        summary["paper"][f"gp1_{record}_mrad"] = _spread(
            [row[f"gp1_{record}_mrad"] for row in paper])
    return summary


def _f(spread: dict, digits: int = 1) -> str:
    return f"{spread['median']:.{digits}f} ({spread['min']:.{digits}f}-{spread['max']:.{digits}f})"


def readme_block(document: dict) -> str:
    """The README's headline paragraph, written from the results file alone."""
    quick = document["summary"]["quickstart"]
    main = document["summary"]["main_job"]
    paper = document["summary"]["paper"]
    machine = document["machine"]
    versions = document["versions"]
    one, four = quick["1"], quick["4"]
    n_quick, n_main = len(four["seeds"]), len(main["seeds"])
    origins = ", ".join(f"{name} {count}" for name, count in sorted(main["gp1_origins"].items()))
    return "\n".join([
        f"Measured by `python -m benchmarks.headline` on {document['date']} ({machine}; "
        f"Python {versions['python']}, numpy {versions['numpy']}, scikit-learn "
        f"{versions['scikit-learn']}); medians with the range over the seeds in brackets.",
        "",
        f"- Quick start, `random_state` 0-{n_quick - 1}: the best of four runs found "
        f"`x0*x1 + tanh(x2)` exactly for {four['exact']} of {n_quick} seeds (one run: "
        f"{one['exact']} of {n_quick}, held-out R² {_f(one['test_r2'], 4)}).",
        f"- Main job, `--seed` 0-{n_main - 1}: GP 1's free-run RMS error is "
        f"{_f(main['gp1_train_mrad'])}, {_f(main['gp1_validation_1_mrad'])} and "
        f"{_f(main['gp1_validation_2_mrad'])} mrad on the training and the two validation "
        f"records, against {_f(main['arx_train_mrad'])}, {_f(main['arx_validation_1_mrad'])} "
        f"and {_f(main['arx_validation_2_mrad'])} mrad for ARX; GP 1 beat ARX on both "
        f"validation records for {main['gp1_beats_arx_on_both_validations']} of {n_main} "
        f"seeds. GP 1 came from: {origins}. Wall time {_f(main['wall_seconds'], 0)} s "
        "on 2 cores.",
        f"- The paper's procedure (`--paper`), `--seed` 0-{n_main - 1}: GP 1's free-run RMS "
        f"error is {_f(paper['gp1_train_mrad'])}, {_f(paper['gp1_validation_1_mrad'])} and "
        f"{_f(paper['gp1_validation_2_mrad'])} mrad (inf: the simulation diverged).",
    ])


def _markdown(document: dict) -> str:
    import pandas as pd

    from benchmarks.report import md_table

    lines = ["# The README's headline figures", "", readme_block(document), "",
             "## Quick start, per seed", "",
             md_table(pd.DataFrame(document["quickstart"])), "",
             "## Main job, per seed", "",
             md_table(pd.DataFrame(document["main_job"]).drop(columns="gp1_equation")), "",
             "## Main job, GP 1 per seed", ""]
    lines += [f"- seed {row['seed']}: `{row['gp1_equation']}`" for row in document["main_job"]]
    lines += ["", "## The paper's procedure (`--paper`), per seed", "",
              md_table(pd.DataFrame(document["paper"]).drop(columns="gp1_equation")), ""]
    lines += [f"- seed {row['seed']}: `{row['gp1_equation']}`" for row in document["paper"]]
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--quick", action="store_true",
                        help="two seeds each and 3 main-job generations (a smoke run)")
    args = parser.parse_args(argv)
    quick_seeds, job_seeds, generations = (
        ((0, 1), (0, 1), 3) if args.quick else (QUICKSTART_SEEDS, MAIN_JOB_SEEDS, None))
    quick = quickstart(quick_seeds)
    job = main_job(job_seeds, generations)
    paper = main_job(job_seeds, generations, paper=True)
    document = {
        "date": datetime.date.today().isoformat(),
        "machine": f"{platform.machine()}, {_cores()} cores",
        "versions": _versions(),
        "quickstart": quick,
        "main_job": job,
        "paper": paper,
        "summary": summarise(quick, job, paper),
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "headline.json").write_text(json.dumps(document, indent=2) + "\n")
    (args.out / "headline.md").write_text(_markdown(document))
    print(readme_block(document))
    return document


def _cores() -> int:
    import os

    return os.cpu_count() or 1


if __name__ == "__main__":
    main()
