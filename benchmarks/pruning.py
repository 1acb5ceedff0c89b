"""The reported equation with and without subtree pruning, on the same fits.

Every ground-truth problem, plus ``law`` (``1.5*x0 - x1*tanh(2*x2) + 0.3``, 600 points on
[-2, 2]³ with the default function set, the example of the sound-equations issue), is fitted
once per seed with ``GPRegressor`` at the accuracy family's equal-evaluation settings
(population 500, 30 generations, defaults otherwise). Two programs of that fit are compared:

- ``unpruned``: the selected program of the front as ``GPRegressor`` reported it before
  pruning: the scaling terms the data support, simplified without changing an output bit;
- ``pruned``: ``model.program_``, after :func:`skgp_ehsi.gp.pruning.prune_subtrees`.

Each is scored by test R², node count, its largest constant in magnitude, and exact recovery
(:mod:`benchmarks.recovery`; needs sympy).

Usage::

    python -m benchmarks.pruning            # writes benchmarks/results/pruning.md

It takes about 10 minutes on 2 cores.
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
from benchmarks.recovery import is_recovered  # noqa: E402
from benchmarks.report import md_table  # noqa: E402
from skgp_ehsi._common.results import merged_front, scaled_program, select_from_front  # noqa: E402
from skgp_ehsi._common.scaling_terms import supported_scaling  # noqa: E402
from skgp_ehsi.gp.evaluate import evaluate, feature_rows  # noqa: E402
from skgp_ehsi.gp.program import CONSTANT  # noqa: E402
from skgp_ehsi.gp.simplify import simplify  # noqa: E402

RESULTS = Path(__file__).parent / "results"
VARIANTS = ("unpruned", "pruned")

LAW = problems.Problem(
    "law", "law", "1.5*x0 - x1*tanh(2*x2) + 0.3",
    lambda X: 1.5 * X[:, 0] - X[:, 1] * np.tanh(2 * X[:, 2]) + 0.3,
    ((-2.0, 2.0),) * 3, 600, ("add", "sub", "mul", "div", "tanh"),
)


def _unpruned(model, X, y):
    """The selected front program as reported before pruning (see the module)."""
    front = merged_front(model._run_states)
    program, _, intercept, slope = front[select_from_front(front, model.model_selection)]
    output = evaluate(program, feature_rows(X))
    intercept, slope = supported_scaling(output, y, np.ones_like(y), intercept, slope)
    return scaled_program(simplify(program), intercept, slope)


def _measure(problem, program, X_test, y_test) -> dict:
    with np.errstate(all="ignore"):
        prediction = evaluate(program, feature_rows(X_test))
    finite = np.all(np.isfinite(prediction))
    r2 = float(r2_score(y_test, prediction)) if finite else -np.inf
    constants = np.abs(program.constants[program.codes == CONSTANT])
    return {
        "test_r2": r2,
        "size": program.size,
        "largest_constant": float(constants.max()) if constants.size else 0.0,
        "recovered": is_recovered(program.to_infix(), problem.formula, problem.n_features,
                                  positive=problem.positive, test_r2=r2),
    }


def _fit_and_compare(problem, seed, population, generations) -> list[dict]:
    X, y, X_test, y_test = problem.sample(seed)
    fitted = tools.fit("skgp_ehsi", X, y, population=population, generations=generations,
                       functions=problem.functions, seed=seed)
    programs = {"unpruned": _unpruned(fitted.model, X, y), "pruned": fitted.model.program_}
    return [{"problem": problem.name, "seed": seed, "variant": variant,
             **_measure(problem, program, X_test, y_test),
             "expression": program.to_infix(precision=6)}
            for variant, program in programs.items()]


def _versions_text() -> str:
    return ", ".join(f"{name} {version}" for name, version in tools.versions().items()
                     if name in ("skgp_ehsi", "numpy", "sympy"))


def report(rows: pd.DataFrame, seeds, population, generations) -> str:
    clipped = rows.assign(test_r2=rows["test_r2"].clip(lower=-1.0))
    summary = pd.DataFrame([{
        "variant": variant,
        "mean_test_r2_clipped": round(part.test_r2.mean(), 5),
        "median_size": part["size"].median(),
        "mean_size": round(part["size"].mean(), 1),
        "largest_constant_median": f"{part.largest_constant.median():.3g}",
        "constants_above_1e6": int((part.largest_constant > 1e6).sum()),
        "recovered": f"{int(part.recovered.sum())} of {len(part)}",
    } for variant in VARIANTS for part in [clipped[clipped.variant == variant]]])
    by_problem = rows.pivot_table(index="problem", columns="variant",
                                  values=["test_r2", "size"], aggfunc="median")
    by_problem.columns = [f"{value}_{variant}" for value, variant in by_problem.columns]
    law = rows[rows.problem == "law"][["seed", "variant", "test_r2", "size", "expression"]]
    return "\n".join([
        "# Subtree pruning of the reported equation",
        "",
        f"Written by `python -m benchmarks.pruning` on {datetime.date.today().isoformat()}; "
        f"seeds {', '.join(map(str, seeds))}; population {population}, {generations} "
        f"generations; {_versions_text()}. See the module docstring.",
        "",
        md_table(summary),
        "",
        "Median test R² and size per problem:",
        "",
        md_table(by_problem, floatfmt="{:.6f}"),
        "",
        "The example law, every seed:",
        "",
        md_table(law.reset_index(drop=True), floatfmt="{:.6f}"),
    ]) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.pruning")
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--problems", help="names or families, comma-separated")
    parser.add_argument("--population", type=int, default=500)
    parser.add_argument("--generations", type=int, default=30)
    parser.add_argument("--jobs", type=int, default=2, help="fits run side by side")
    parser.add_argument("--out", default=str(RESULTS / "pruning.md"))
    args = parser.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    chosen = [*problems.all_problems(), LAW]
    if args.problems:
        wanted = args.problems.split(",")
        chosen = [p for p in chosen if p.name in wanted or p.family in wanted]
    batches = Parallel(n_jobs=args.jobs)(
        delayed(_fit_and_compare)(p, s, args.population, args.generations)
        for p in chosen for s in seeds
    )
    rows = pd.DataFrame([row for batch in batches for row in batch])
    rows.to_csv(Path(args.out).with_suffix(".csv"), index=False)
    text = report(rows, seeds, args.population, args.generations)
    Path(args.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
