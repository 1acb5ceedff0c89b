"""Equal CPU budget on the ground-truth problems: both engines beside pyoperon and gplearn.

Issue 15's accuracy target: with the same CPU seconds per fit (1 s and 5 s), skgp_ehsi's test
R² at or above pyoperon's on at least 22 of the 24 ground-truth problems of
:mod:`benchmarks.problems`, and exact recovery (:mod:`benchmarks.recovery`) at least as often
as either peer. The accuracy family (``benchmarks.run``) measures this for the numpy engine on
one seed; this module runs every tool, engine and budget on the same seeds in one run.

Protocol: every problem, seed and budget; ``GPRegressor`` at its defaults (population 500,
the problem's function set) on each engine, and the peers through
:func:`benchmarks.tools.fit_for_time` (skgp_ehsi and gplearn add generations by warm start,
5 at a time, until the budget is spent; pyoperon gets it as its own ``max_time``). One core
per fit; with ``--jobs 2`` two problems run side by side, one per core. Before the timed fits
each worker compiles (or loads from numba's cache) the compiled engine's kernels with a tiny
untimed fit per function set, so the budget buys search, not compilation. A problem counts
as a win when the median test R² over the seeds is at or above the peer's.

Usage::

    python -m benchmarks.budget --jobs 2     # writes benchmarks/results/budget.md and .csv
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import pandas as pd  # noqa: E402

from . import accuracy, tools  # noqa: E402
from . import problems as problem_sets  # noqa: E402
from .report import md_table  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
POPULATION = 500
RECOVERY_SECONDS = 10.0
#: (label, tool, options): skgp_ehsi once per engine.
VARIANTS = (("skgp_ehsi numpy", "skgp_ehsi", {"engine": "numpy"}),
            ("skgp_ehsi compiled", "skgp_ehsi", {"engine": "compiled"}),
            ("pyoperon", "pyoperon", {}),
            ("gplearn", "gplearn", {}))
OURS = tuple(label for label, tool, _ in VARIANTS if tool == "skgp_ehsi")
PEERS = tuple(label for label, tool, _ in VARIANTS if tool != "skgp_ehsi")
#: The issue's floor: problems (of 24) where a skgp_ehsi engine is at or above pyoperon.
WINS_TARGET = 22


def _warm_up(functions: tuple[str, ...]) -> None:
    import numpy as np

    from skgp_ehsi import GPRegressor

    X = np.random.default_rng(0).uniform(1.0, 2.0, (50, 2))
    GPRegressor(population_size=20, generations=2, function_set=functions, engine="compiled",
                random_state=0).fit(X, X[:, 0] * X[:, 1])


def problem_rows(name: str, seeds, budgets, variants=VARIANTS,
                 recovery_seconds: float = RECOVERY_SECONDS) -> list[dict]:
    """Every seed, budget and variant on the problem called ``name``."""
    problem = next(p for p in problem_sets.all_problems() if p.name == name)
    available = tools.available()
    variants = [v for v in variants if available[v[1]]]
    if any(options.get("engine") == "compiled" for _, _, options in variants):
        _warm_up(problem.functions)
    rows = []
    for seed in seeds:
        X, y, X_test, y_test = problem.sample(seed)
        for seconds in budgets:
            for label, tool, options in variants:
                fitted = tools.fit_for_time(tool, X, y, seconds=seconds, population=POPULATION,
                                            functions=problem.functions, seed=seed,
                                            options=options)
                scored = accuracy.score(fitted, problem, X_test, y_test,
                                        {"recovery_seconds": recovery_seconds})
                rows.append({"budget_s": seconds, "problem": problem.name,
                             "family": problem.family, "variant": label, "seed": seed,
                             **scored})
    return rows


def summary(frame: pd.DataFrame) -> pd.DataFrame:
    """Per budget and skgp_ehsi engine: problems at or above each peer (median test R² over
    the seeds), and each variant's exact recovery rate and median CPU seconds."""
    out = []
    for seconds, part in frame.groupby("budget_s"):
        r2 = part.groupby(["problem", "variant"])["test_r2"].median().unstack()
        recovered = part.groupby("variant")["recovered"].mean()
        nguyen = part[part["family"] == "nguyen"].groupby("variant")["recovered"].mean()
        cpu = part.groupby("variant")["cpu_s"].median()
        for ours in (v for v in OURS if v in r2):
            row = {"budget_s": seconds, "engine": ours.removeprefix("skgp_ehsi "),
                   "problems": len(r2)}
            for peer in (p for p in PEERS if p in r2):
                row[f"at or above {peer}"] = int((r2[ours] >= r2[peer] - 1e-12).sum())
            for label in (ours, *PEERS):
                if label in recovered:
                    name = "skgp_ehsi" if label == ours else label
                    row[f"recovery {name}"] = round(float(recovered[label]), 3)
                    row[f"Nguyen recovery {name}"] = round(float(nguyen.get(label, 0.0)), 3)
            row["median cpu_s"] = round(float(cpu[ours]), 2)
            out.append(row)
    return pd.DataFrame(out)


def per_problem(frame: pd.DataFrame) -> pd.DataFrame:
    """Median test R² over the seeds, per budget, problem and variant."""
    table = frame.groupby(["budget_s", "problem", "variant"])["test_r2"].median().unstack()
    return table.reset_index()


def _versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    found = []
    for name in ("numpy", "scikit-learn", "numba", "pyoperon", "gplearn", "sympy"):
        try:
            found.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            found.append(f"{name} not installed")
    return ", ".join(found)


def report(frame: pd.DataFrame, command: str) -> str:
    seeds = sorted(frame["seed"].unique())
    cpu = frame.groupby(["budget_s", "variant"])["cpu_s"].agg(["median", "min", "max"])
    return "\n".join([
        "# Equal CPU budget: both engines, pyoperon and gplearn", "",
        f"Written by `{command}` on {datetime.date.today().isoformat()} "
        f"({platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
        f"{_versions()}); seeds {', '.join(map(str, seeds))}; population {POPULATION}.", "",
        "Protocol: the module docstring of `benchmarks/budget.py`. Issue 15's target: at or "
        f"above pyoperon on at least {WINS_TARGET} of 24 problems at each budget, and exact "
        "recovery at least as often as either peer.", "",
        md_table(summary(frame)), "",
        "## CPU seconds actually used per fit", "", md_table(cpu), "",
        "## Median test R² per problem", "", md_table(per_problem(frame)), "",
    ])


def main(argv=None) -> pd.DataFrame:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budgets", default="1,5", help="CPU seconds per fit, comma-separated")
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--problems", help="problem names, comma-separated (default: all 24)")
    parser.add_argument("--jobs", type=int, default=1, help="problems run side by side")
    parser.add_argument("--recovery-seconds", type=float, default=RECOVERY_SECONDS)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    from joblib import Parallel, delayed

    names = (args.problems.split(",") if args.problems
             else [p.name for p in problem_sets.all_problems()])
    seeds = [int(s) for s in args.seeds.split(",")]
    budgets = [float(b) for b in args.budgets.split(",")]
    parts = Parallel(n_jobs=args.jobs)(
        delayed(problem_rows)(name, seeds, budgets, recovery_seconds=args.recovery_seconds)
        for name in names)
    frame = pd.DataFrame([row for part in parts for row in part])
    args.out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(args.out / "budget.csv", index=False)
    command = "python -m benchmarks.budget " + " ".join(argv if argv is not None
                                                        else sys.argv[1:])
    text = report(frame, command.strip())
    (args.out / "budget.md").write_text(text)
    print(text)
    return frame


if __name__ == "__main__":
    main()
