import pandas as pd

from benchmarks import engines
from benchmarks.engines import ratios


def _rows(cpus_by_engine, settings="no constant fitting"):
    return [{"target": "t", "settings": "defaults" if engine in ("pyoperon", "gplearn")
             else settings, "engine": engine, "seed": seed, "cpu_s": cpu, "test_r2": 0.9}
            for engine, cpus in cpus_by_engine.items() for seed, cpu in enumerate(cpus)]


def test_ratios_divide_each_engines_median_by_each_peers():
    rows = _rows({"numpy": (2.0, 4.0, 3.0), "compiled": (1.0, 1.0, 5.0),
                  "pyoperon": (0.5, 0.5, 0.5), "gplearn": (10.0, 20.0, 30.0)})
    table = ratios(pd.DataFrame(rows)).set_index("engine")
    assert table.loc["numpy", "cpu / pyoperon"] == 6.0
    assert table.loc["compiled", "cpu / pyoperon"] == 2.0
    assert table.loc["compiled", "cpu / gplearn"] == 0.05
    assert set(table.index) == {"numpy", "compiled"}  # the peers are the denominators


def test_each_settings_is_compared_with_the_peers_defaults():
    rows = (_rows({"compiled": (1.0,), "pyoperon": (0.5,)})
            + _rows({"compiled": (3.0,)}, settings="defaults"))
    table = ratios(pd.DataFrame(rows)).set_index("settings")
    assert table.loc["no constant fitting", "cpu / pyoperon"] == 2.0
    assert table.loc["defaults", "cpu / pyoperon"] == 6.0


def test_a_missing_peer_gives_no_column():
    table = ratios(pd.DataFrame(_rows({"numpy": (1.0,), "compiled": (1.0,),
                                       "pyoperon": (1.0,)})))
    assert not any("gplearn" in column for column in table.columns)


def test_latency_only_writes_its_own_file_and_fits_nothing(monkeypatch, tmp_path):
    row = {"estimator": "GPRegressor", "engine": "compiled", "numba cache": "empty",
           "wall_s": 12.5}
    monkeypatch.setattr(engines, "first_fit_latency", lambda: [row])

    def no_fits(*args, **kwargs):
        raise AssertionError("--latency-only must not fit")

    for name in ("scoring", "fits", "identifier_fits"):
        monkeypatch.setattr(engines, name, no_fits)
    engines.main(["--latency-only", "--out", str(tmp_path)])
    text = (tmp_path / "engines_latency.md").read_text()
    assert "`python -m benchmarks.engines --latency-only`" in text
    assert "| GPRegressor | compiled | empty | 12.5 |" in text
    assert not (tmp_path / "engines.md").exists()
