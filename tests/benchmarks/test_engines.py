import pandas as pd

from benchmarks.engines import ratios


def test_ratios_divide_each_engines_median_by_each_peers():
    rows = [{"target": "t", "engine": engine, "seed": seed, "cpu_s": cpu}
            for engine, cpus in (("numpy", (2.0, 4.0, 3.0)), ("compiled", (1.0, 1.0, 5.0)),
                                 ("pyoperon", (0.5, 0.5, 0.5)), ("gplearn", (10.0, 20.0, 30.0)))
            for seed, cpu in enumerate(cpus)]
    table = ratios(pd.DataFrame(rows)).set_index("engine")
    assert table.loc["numpy", "cpu / pyoperon"] == 6.0
    assert table.loc["compiled", "cpu / pyoperon"] == 2.0
    assert table.loc["compiled", "cpu / gplearn"] == 0.05


def test_a_missing_peer_gives_no_column():
    rows = [{"target": "t", "engine": e, "seed": 0, "cpu_s": 1.0}
            for e in ("numpy", "compiled", "pyoperon")]
    assert list(ratios(pd.DataFrame(rows)).columns) == ["target", "engine", "cpu / pyoperon"]
