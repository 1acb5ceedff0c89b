import pandas as pd

from benchmarks import budget, tools


def _rows(r2_by_variant, problem="p", family="nguyen", seconds=1.0, recovered=False):
    return [{"budget_s": seconds, "problem": problem, "family": family, "variant": variant,
             "seed": seed, "test_r2": r2, "recovered": recovered, "cpu_s": seconds}
            for variant, values in r2_by_variant.items() for seed, r2 in enumerate(values)]


def test_a_win_is_a_median_at_or_above_the_peers():
    rows = (_rows({"skgp_ehsi compiled": (0.9, 1.0, 1.0), "pyoperon": (1.0, 1.0, 0.0)}, "a")
            + _rows({"skgp_ehsi compiled": (0.5, 0.5, 0.9), "pyoperon": (0.6, 0.6, 0.6)}, "b"))
    table = budget.summary(pd.DataFrame(rows))
    assert list(table["engine"]) == ["compiled"]
    assert table.loc[0, "at or above pyoperon"] == 1  # a: 1.0 >= 1.0; b: 0.5 < 0.6
    assert table.loc[0, "problems"] == 2


def test_each_budget_and_engine_is_a_row_with_every_tools_recovery():
    rows = []
    for seconds in (1.0, 5.0):
        rows += _rows({"skgp_ehsi numpy": (1.0,), "skgp_ehsi compiled": (1.0,),
                       "gplearn": (0.5,)}, seconds=seconds, recovered=True)
        rows += _rows({"skgp_ehsi numpy": (1.0,), "skgp_ehsi compiled": (1.0,),
                       "gplearn": (0.5,)}, "f", "feynman", seconds=seconds)
    table = budget.summary(pd.DataFrame(rows))
    assert len(table) == 4
    assert set(table["engine"]) == {"numpy", "compiled"}
    assert (table["recovery skgp_ehsi"] == 0.5).all()  # one problem of two
    assert (table["Nguyen recovery skgp_ehsi"] == 1.0).all()
    assert (table["at or above gplearn"] == 2).all()
    assert "at or above pyoperon" not in table  # not measured, so not reported


def test_problem_rows_times_every_variant_on_every_seed_and_budget(monkeypatch):
    calls = []

    def fake_fit(tool, X, y, *, seconds, population, functions, seed, options):
        calls.append((tool, seconds, seed, options.get("engine")))
        return tools.Fitted(tool, None, lambda X: X[:, 0] ** 3 + X[:, 0] ** 2 + X[:, 0],
                            seconds, seconds, 0, 0, 0.0, 7, "x0**3 + x0**2 + x0")

    monkeypatch.setattr(budget.tools, "fit_for_time", fake_fit)
    monkeypatch.setattr(budget.tools, "available", lambda: dict.fromkeys(tools.TOOLS, True))
    monkeypatch.setattr(budget, "_warm_up", lambda functions: None)
    rows = budget.problem_rows("nguyen1", seeds=[0, 1], budgets=[1.0],
                               recovery_seconds=5.0)
    assert len(rows) == len(calls) == 2 * len(budget.VARIANTS)
    assert {c[3] for c in calls if c[0] == "skgp_ehsi"} == {"numpy", "compiled"}
    assert all(row["test_r2"] == 1.0 and row["recovered"] for row in rows)  # the true law
