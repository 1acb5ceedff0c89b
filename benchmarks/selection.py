"""Which model of the Pareto front should be reported? Rules compared on the same fits.

Every ground-truth problem and seed is fitted once at the accuracy family's equal-evaluation
settings (population 500, 30 generations, skgp_ehsi's defaults). Each rule then picks one
program of that fit's front, which is reported as ``GPRegressor`` would report it (the scaling
terms the data support, :mod:`skgp_ehsi._common.scaling_terms`, simplified by
:func:`skgp_ehsi.gp.simplify.simplify`), and scored by test R²:

- ``best``: the default, PySR's "best" (:func:`skgp_ehsi._common.results.select_from_front`);
- ``accuracy``: the lowest training error;
- ``bic`` and ``aic``: the lowest ``n ln(SSE / n) + k ln(n)`` and ``n ln(SSE / n) + 2 k``, with
  ``k`` the reported program's node count (information criteria, which penalise size more on
  small data);
- ``oracle``: the front's highest *test* R², the ceiling of any rule on these fronts.

The table adds gplearn's median from ``results/accuracy.csv`` when that file has it.

Usage::

    python -m benchmarks.selection            # writes benchmarks/results/selection.md

It takes about 3 minutes on 2 cores.
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from joblib import Parallel, delayed  # noqa: E402
from sklearn.metrics import r2_score  # noqa: E402

from benchmarks import problems, tools  # noqa: E402
from benchmarks.report import md_table  # noqa: E402
from skgp_ehsi._common.results import merged_front, scaled_program, select_from_front  # noqa: E402
from skgp_ehsi._common.scaling_terms import supported_scaling  # noqa: E402
from skgp_ehsi.gp.evaluate import evaluate, feature_rows  # noqa: E402
from skgp_ehsi.gp.simplify import simplify  # noqa: E402

RESULTS = Path(__file__).parent / "results"
RULES = ("best", "accuracy", "bic", "aic", "oracle")


def _reported(front, data):
    """Per front entry: the reported program's training SSE, node count and test R²."""
    X, y, X_test, y_test = data
    weights = np.ones_like(y)
    entries = []
    for program, _, intercept, slope in front:
        output = evaluate(program, feature_rows(X))
        intercept, slope = supported_scaling(output, y, weights, intercept, slope)
        program = simplify(program)  # as GPRegressor reports it: the same outputs
        with np.errstate(all="ignore"):
            fitted = intercept + slope * output
            prediction = intercept + slope * evaluate(program, feature_rows(X_test))
        finite = np.all(np.isfinite(prediction))
        entries.append({
            "sse": float(np.sum((y - fitted) ** 2)),
            "k": scaled_program(program, intercept, slope).size,
            "test_r2": float(r2_score(y_test, prediction)) if finite else -np.inf,
        })
    return entries


def _information_criterion(entries, n, penalty):
    tiny = np.finfo(float).tiny
    return int(np.argmin([n * np.log(max(e["sse"], tiny) / n) + penalty * e["k"]
                          for e in entries]))


def _fit_and_choose(problem, seed, population, generations) -> list[dict]:
    data = problem.sample(seed)
    X, y = data[0], data[1]
    fitted = tools.fit("skgp_ehsi", X, y, population=population, generations=generations,
                       functions=problem.functions, seed=seed)
    front = merged_front(fitted.model._run_states)
    entries = _reported(front, data)
    n = y.size
    chosen = {
        "best": select_from_front(front, "best"),
        "accuracy": select_from_front(front, "accuracy"),
        "bic": _information_criterion(entries, n, np.log(n)),
        "aic": _information_criterion(entries, n, 2.0),
        "oracle": int(np.argmax([e["test_r2"] for e in entries])),
    }
    return [{"problem": problem.name, "seed": seed, "rule": rule,
             "test_r2": entries[index]["test_r2"], "size": entries[index]["k"]}
            for rule, index in chosen.items()]


def _gplearn_medians() -> pd.Series | None:
    path = RESULTS / "accuracy.csv"
    if not path.exists():
        return None
    rows = pd.read_csv(path)
    rows = rows[(rows["budget"] == "evaluations") & (rows["tool"] == "gplearn")]
    return rows.groupby("problem")["test_r2"].median() if len(rows) else None


def report(rows: pd.DataFrame, seeds) -> str:
    medians = rows.pivot_table(index="problem", columns="rule", values="test_r2",
                               aggfunc="median")[list(RULES)]
    gplearn = _gplearn_medians()
    lines = [
        "# Model selection on the Pareto front",
        "",
        f"Written by `python -m benchmarks.selection` on "
        f"{datetime.date.today().isoformat()}; seeds {', '.join(map(str, seeds))}; "
        "population 500, 30 generations. See the module docstring for the rules.",
        "",
    ]
    summary = []
    clipped = rows.assign(test_r2=rows["test_r2"].clip(lower=-1.0))
    for rule in RULES:
        line = {"rule": rule,
                "mean_test_r2_clipped": round(clipped[clipped.rule == rule].test_r2.mean(), 4),
                "median_size": rows[rows.rule == rule]["size"].median()}
        if gplearn is not None:
            common = medians.index.intersection(gplearn.index)
            line["problems_at_or_above_gplearn"] = (
                f"{int((medians.loc[common, rule] >= gplearn[common]).sum())} of {len(common)}")
        summary.append(line)
    lines += [md_table(pd.DataFrame(summary)), "", "Median test R² per problem:", ""]
    table = medians.copy()
    if gplearn is not None:
        table["gplearn"] = gplearn.reindex(table.index)
    lines.append(md_table(table, floatfmt="{:.6f}"))
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.selection")
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--problems", help="names or families, comma-separated")
    parser.add_argument("--population", type=int, default=500)
    parser.add_argument("--generations", type=int, default=30)
    parser.add_argument("--jobs", type=int, default=2, help="fits run side by side")
    parser.add_argument("--out", default=str(RESULTS / "selection.md"))
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    chosen = problems.all_problems()
    if args.problems:
        wanted = args.problems.split(",")
        chosen = [p for p in chosen if p.name in wanted or p.family in wanted]
    batches = Parallel(n_jobs=args.jobs)(
        delayed(_fit_and_choose)(p, s, args.population, args.generations)
        for p in chosen for s in seeds
    )
    rows = pd.DataFrame([row for batch in batches for row in batch])
    text = report(rows, seeds)
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
