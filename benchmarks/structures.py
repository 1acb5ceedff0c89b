"""Which one-term extension of the linear model can the training record tell apart?

The main job's third prior-knowledge seed adds the lever geometry's ``x1*x3`` to the linear
model with friction. This benchmark asks whether the training record alone could have found
that term: every structure ``a + b*x1 + c*x2 + d*x3 [+ e*tanh(k*x2)] [+ g*term]`` for a list
of candidate terms gets the main job's treatment (constants from one-step least squares, then
refitted to the free-run error on the first 70 % of ``train``), and is scored three ways on
training data only: the one-step SSE relative to the linear model's, the free-run RMS of the
held-out last 30 % with its standard error (what the main job chooses by), and the free-run
RMS on all of ``train`` after a refit on all of it. The validation records are reported in
separate columns, never used.

Usage::

    python -m benchmarks.structures           # writes benchmarks/results/structures.md

It takes about 30 s on 2 cores.
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from joblib import Parallel, delayed  # noqa: E402
from sklearn.base import clone  # noqa: E402

from benchmarks.report import md_table  # noqa: E402
from skgp_ehsi.datasets import load_actuator_records  # noqa: E402
from skgp_ehsi.dynamics import DynamicFeatures  # noqa: E402
from skgp_ehsi.experiment._candidates import refine_candidate, refinement_problem  # noqa: E402
from skgp_ehsi.experiment._refine import refine_program  # noqa: E402
from skgp_ehsi.experiment._run import (  # noqa: E402
    FEATURE_NAMES,
    FUNCTION_SET,
    ProgramModel,
    _model_report,
    _one_step_data,
)
from skgp_ehsi.gp.evaluate import evaluate, feature_rows  # noqa: E402
from skgp_ehsi.gp.parse import parse  # noqa: E402
from skgp_ehsi.gp.primitives import FunctionSet  # noqa: E402

#: Every product of two regressors and a few saturating shapes: the small subtrees a GP
#: search over add, sub, mul and tanh proposes first.
TERMS = (None, "x1 * x3", "x1 * x2", "x2 * x3", "x1 * x1", "x2 * x2", "x3 * x3",
         "tanh(x1)", "tanh(x2)", "tanh(x3)", "x3 * tanh(x1)", "x1 * x1 * x3")
HOLDOUT = 0.3
MAX_NFEV = 40


def _structure(X, increment, term, friction_sharpness, functions):
    """The structure as a program, its constants from one-step least squares."""
    columns, names = [np.ones(len(X)), *X.T], ["1", *FEATURE_NAMES]
    if friction_sharpness is not None:
        columns.append(np.tanh(friction_sharpness * X[:, 1]))
        names.append(f"tanh({friction_sharpness!r} * x2)")
    if term is not None:
        columns.append(evaluate(parse(term, list(FEATURE_NAMES), functions), feature_rows(X)))
        names.append(f"({term})")
    design = np.column_stack(columns)
    coef = np.linalg.lstsq(design, increment, rcond=None)[0].tolist()
    residual = increment - design @ np.asarray(coef)
    text = " + ".join(f"{c!r} * {n}" for c, n in zip(coef, names, strict=True))
    return parse(text, list(FEATURE_NAMES), functions), float(residual @ residual)


def _score(term, friction, context):
    records, features, data, estimation, whole, split, k = context
    X, increment = data["train"]
    functions = FunctionSet.from_names(FUNCTION_SET)
    program, sse = _structure(X, increment, term, k if friction else None, functions)
    held_out, program = refine_candidate(program, estimation, whole, split, MAX_NFEV)
    program = refine_program(program, whole, MAX_NFEV)
    report = _model_report("", "", program.size, ProgramModel(program), records, data, features)
    free_run = report.metrics["free_run_rms"]
    return {
        "term": term or "(none)",
        "friction": "yes" if friction else "no",
        "one_step_sse": sse,
        "holdout_rms": held_out.rms,
        "holdout_se": held_out.rms_limit - held_out.rms,
        "train_rms": free_run["train"],
        "validation_1_rms": free_run["validation_1"],
        "validation_2_rms": free_run["validation_2"],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default="benchmarks/results/structures.md")
    parser.add_argument("--n-jobs", type=int, default=2)
    args = parser.parse_args(argv)
    records = load_actuator_records()
    features = DynamicFeatures(speed_time_constant=0.02)
    data = {name: _one_step_data(record, features) for name, record in records.items()}
    reader = clone(features).fit(records["train"])
    rows = reader.transform(records["train"])
    split = round((1.0 - HOLDOUT) * rows.shape[0])
    dt = reader.sampling_period_
    X = data["train"][0]
    # The main job's friction seed: tanh(k x2) at 100 / (largest training speed).
    k = float(100.0 / np.max(np.abs(X[:, 1])))
    context = (records, features, data, refinement_problem(rows[:split], features, dt),
               refinement_problem(rows, features, dt), split, k)
    table = pd.DataFrame(
        Parallel(n_jobs=args.n_jobs)(
            delayed(_score)(term, friction, context)
            for friction in (False, True) for term in TERMS
        )
    )
    linear_sse = table.loc[(table.term == "(none)") & (table.friction == "no"), "one_step_sse"]
    table["one_step_sse"] = table["one_step_sse"] / float(linear_sse.iloc[0])
    table = table.sort_values("holdout_rms", kind="stable").rename(
        columns={"one_step_sse": "one-step SSE / linear"}
    )
    for column in ("holdout_rms", "holdout_se", "train_rms", "validation_1_rms",
                   "validation_2_rms"):
        table[column] = 1e3 * table[column]
    header = [
        "# Which structure can the training record tell apart?",
        "",
        f"Written by `python -m benchmarks.structures` on {datetime.date.today()} "
        f"({platform.python_version()}, {platform.machine()}).",
        "",
        "Each row is `a + b*x1 + c*x2 + d*x3 [+ e*tanh(k*x2)] [+ g*term]`, constants from "
        "one-step least squares, then refitted to the free-run error on the first 70 % of "
        f"`train` ({MAX_NFEV} residual evaluations); sorted by the free-run RMS on the held-out "
        "last 30 % (what the main job chooses by). `holdout_se` is the one-standard-error "
        "margin the main job allows. `train_rms` is after a refit on all of `train`. RMS in "
        "mrad. The validation columns are shown, never used.",
        "",
    ]
    body = md_table(table)
    Path(args.output).write_text("\n".join(header) + body + "\n")
    print(body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
