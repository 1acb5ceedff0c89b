"""Hand-written term structures of the bundled arm, treated the way the identifier treats a
candidate: what does the training record say about each, and what do the validation records?

``benchmarks.arm_terms`` shows what the identifier evolves on the arm without the geometry
term. This benchmark takes the other direction: structures written by hand over the
identifier's regressors (``position``, ``position_speed``, ``command``, ``position_lag1``;
one output lag, the logger's speed filter, the increment as target) get the identifier's
treatment of a ranked candidate: weights by one-step least squares, either every term kept or
the one-step pruning of :func:`~skgp_ehsi._identification.selection.choose_model`
(``prune_terms`` and ``prune_subtrees``), then every constant refined by free run over
``train`` (:func:`~skgp_ehsi.gp.output_error.refine_by_simulation`). Each is scored on
``train`` only (the one-step RMS, the free-run RMS of windows of ``k`` samples, each started
from its measured samples, and the whole free run) and, in separate columns never used for a
choice, in free run on ``validation_1`` and ``validation_2``. RMS in mrad. Usage::

    python -m benchmarks.arm_term_structures    # writes benchmarks/results/arm_term_structures.md

It takes about a minute on one core.
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from benchmarks.report import md_table  # noqa: E402

OUTPUT = Path(__file__).resolve().parent / "results" / "arm_term_structures.md"
RECORDS = ("validation_1", "validation_2")
WINDOWS = (5, 20, 100, 300, 1000)
LINEAR = "position + position_lag1 + command + position_speed"
FRICTION = "tanh(10 * position_speed)"
GEOMETRY = "position * command"
GEOMETRY_2 = "command * position * position"
DRIFT = "position * position"
#: name -> the terms added to the model linear in the regressors.
STRUCTURES = {
    "linear": (),
    "+ geometry": (GEOMETRY,),
    "+ geometry + friction": (GEOMETRY, FRICTION),
    "+ geometry + geometry^2": (GEOMETRY, GEOMETRY_2),
    "+ geometry + geometry^2 + friction": (GEOMETRY, GEOMETRY_2, FRICTION),
    "+ geometry + friction + drift": (GEOMETRY, FRICTION, DRIFT),
    "+ geometry + geometry^2 + friction + drift": (GEOMETRY, GEOMETRY_2, FRICTION, DRIFT),
}


def _identifier_setup(records):
    """A fitted identifier of the fixed structure (its layout, names and predict) and the
    training record as its trajectories."""
    from skgp_ehsi import GPSystemIdentifier
    from skgp_ehsi._identification.records import read_records

    model = GPSystemIdentifier(output_lags=1, input_lags=0, speed="derived",
                               speed_time_constant=0.02, population_size=10, generations=1,
                               random_state=0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.fit(records["train"])
    prepared = read_records(model, records["train"], None, reset=False, record_mode=True)
    return model, model._trajectories(prepared, "derived")[0]


def _free_run_rms(model, program, record, start: int) -> float:
    model.programs_ = [program]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        error = model.predict(record)[start:] - record["position"].to_numpy()[start:]
    return float(1e3 * np.sqrt(np.mean(error * error))) if np.all(np.isfinite(error)) else np.inf


def _windowed_rms(model, program, record, start: int, window: int) -> float:
    """Free runs over consecutive windows of ``window`` samples, each from its own measured
    start: a ``window``-step-ahead error."""
    model.programs_ = [program]
    errors = []
    for first in range(0, len(record) - window - start, window):
        piece = record.iloc[first:first + window + start].reset_index(drop=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            errors.append(model.predict(piece)[start:] - piece["position"].to_numpy()[start:])
    error = np.concatenate(errors)
    return float(1e3 * np.sqrt(np.mean(error * error))) if np.all(np.isfinite(error)) else np.inf


def treated(program, trajectories, layout, pruned: bool, engine: str):
    """``program`` weighted (and pruned) as a ranked candidate, then refined by free run."""
    from skgp_ehsi._identification.selection import _whole_model
    from skgp_ehsi.gp.evaluate import evaluate
    from skgp_ehsi.gp.output_error import refine_by_simulation
    from skgp_ehsi.gp.parallel import basis_evaluator
    from skgp_ehsi.gp.simulation import make_simulation_data, one_step_data, output_band
    from skgp_ehsi.gp.terms import weigh_terms

    one_step = one_step_data(trajectories, layout)
    bases = basis_evaluator(one_step.rows, engine)
    if pruned:  # the identifier's own preparation of a front program (8 terms, unscaled)
        program = _whole_model(program, 0.0, 1.0, 8, bases, one_step)
    else:
        program = weigh_terms(program, program.size, bases, one_step.y,
                              one_step.sample_weight)[0]
    runs = make_simulation_data(trajectories, layout, None,
                                band=output_band(trajectories, 1.0))
    refined, _ = refine_by_simulation(program, runs, engine=engine)
    one_step_rms = np.sqrt(np.mean((evaluate(refined, one_step.rows) - one_step.y) ** 2))
    return refined, float(1e3 * one_step_rms)


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", default=str(OUTPUT))
    args = parser.parse_args(argv)
    from skgp_ehsi.datasets import load_actuator_records
    from skgp_ehsi.gp.compiled import is_available
    from skgp_ehsi.gp.parse import parse

    records = load_actuator_records()
    model, trajectories = _identifier_setup(records)
    layout, names = model._layout(), model.feature_names_[0]
    function_set = model.programs_[0].function_set
    engine = "compiled" if model.engine != "numpy" and is_available() else "numpy"
    start = model.max_lag_ + 1
    rows = []
    for name, terms in STRUCTURES.items():
        program = parse(" + ".join((LINEAR, *terms)), names, function_set)
        for pruned in (False, True):
            refined, one_step_rms = treated(program, trajectories, layout, pruned, engine)
            row = {"structure": name, "one-step pruning": "yes" if pruned else "no",
                   "nodes": refined.size, "one step": round(one_step_rms, 3)}
            for window in WINDOWS:
                row[f"k={window}"] = round(_windowed_rms(model, refined, records["train"],
                                                         start, window), 2)
            row["train free run"] = round(_free_run_rms(model, refined, records["train"],
                                                        start), 2)
            for record in RECORDS:
                row[record] = round(_free_run_rms(model, refined, records[record], start), 2)
            row["equation"] = refined.to_infix(names, 6)
            rows.append(row)
            print(name, pruned, row["train free run"], row["validation_1"],
                  row["validation_2"], flush=True)
    _write(rows, args.output, argv)
    return rows


def _write(rows: list[dict], output: str, argv) -> None:
    import sys

    command = ("python -m benchmarks.arm_term_structures "
               + " ".join(sys.argv[1:] if argv is None else argv)).strip()
    table = [{k: v for k, v in row.items() if k != "equation"} for row in rows]
    text = [
        "# Hand-written term structures of the bundled arm",
        "",
        f"Written by `{command}` on {datetime.date.today()} (Python "
        f"{platform.python_version()}, {platform.machine()}). Protocol: the module docstring "
        "of `benchmarks/arm_term_structures.py`. Every structure is the model linear in "
        f"`{LINEAR}` plus the terms its name lists: geometry `{GEOMETRY}`, geometry^2 "
        f"`{GEOMETRY_2}`, friction `{FRICTION}`, drift `{DRIFT}`. RMS in mrad; `k=n` is the "
        "free run of windows of n samples of `train`; the validation columns are never used "
        "for a choice. ARX: 11.15 and 10.20 (`benchmarks/results/freerun.md`).",
        "",
        md_table(pd.DataFrame(table)),
        "",
        "## Equations",
        "",
        *[f"- {row['structure']}, one-step pruning {row['one-step pruning']}: "
          f"`{row['equation']}`" for row in rows],
        "",
    ]
    Path(output).write_text("\n".join(text), encoding="utf-8")


if __name__ == "__main__":
    main()
