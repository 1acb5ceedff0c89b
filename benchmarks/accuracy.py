"""(b) Accuracy on ground-truth problems at an equal evaluation budget and an equal time budget.

Equal evaluation budget: every tool gets the same population and generations (skgp_ehsi and
Operon count their local-search evaluations on top; the ``evaluations`` column shows them).
Equal time budget: every tool gets the same CPU seconds per fit (see
:func:`benchmarks.tools.fit_for_time`). Reported per problem and tool: test R², exact recovery
(:mod:`benchmarks.recovery`) and model size, over the seeds.
"""

from __future__ import annotations

import numpy as np
from sklearn.metrics import r2_score

from . import problems as problem_sets
from . import tools
from .recovery import is_recovered


def score(fitted, problem, X_test, y_test, settings) -> dict:
    with np.errstate(all="ignore"):
        prediction = np.asarray(fitted.predict(X_test), dtype=float)
    r2 = float(r2_score(y_test, prediction)) if np.all(np.isfinite(prediction)) else -np.inf
    recovered = is_recovered(fitted.expression, problem.formula, problem.n_features,
                             positive=problem.positive, test_r2=r2,
                             seconds=settings["recovery_seconds"])
    return {"test_r2": r2, "recovered": bool(recovered), "size": fitted.size,
            "cpu_s": fitted.cpu_seconds, "evaluations": fitted.evaluations,
            "expression": fitted.expression[:200]}


def select(settings: dict):
    chosen = problem_sets.all_problems(settings["noise_levels"])
    if settings["problems"]:
        wanted = settings["problems"]
        chosen = [p for p in chosen if p.name in wanted or p.family in wanted]
    return chosen


def run(settings: dict) -> list[dict]:
    rows = []
    for problem in select(settings):
        for seed in settings["seeds"]:
            X, y, X_test, y_test = problem.sample(seed)
            for tool in tools.TOOLS:
                if not settings["available"][tool]:
                    continue
                fitted = tools.fit(tool, X, y, population=settings["population"],
                                   generations=settings["generations"],
                                   functions=problem.functions, seed=seed)
                rows.append({"budget": "evaluations", "problem": problem.name,
                             "family": problem.family, "noise": problem.noise, "tool": tool,
                             "seed": seed, **score(fitted, problem, X_test, y_test, settings)})
                if settings["time_budget"] and seed in settings["seeds"][
                        : settings["time_budget_seeds"]]:
                    fitted = tools.fit_for_time(
                        tool, X, y, seconds=settings["time_budget"],
                        population=settings["population"], functions=problem.functions,
                        seed=seed,
                    )
                    rows.append({"budget": "time", "problem": problem.name,
                                 "family": problem.family, "noise": problem.noise,
                                 "tool": tool, "seed": seed,
                                 **score(fitted, problem, X_test, y_test, settings)})
        settings["log"](f"accuracy {problem.name} done")
    return rows
