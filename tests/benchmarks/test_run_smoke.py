"""A smoke run of the benchmark runner: skgp_ehsi only, tiny settings, every family."""

import os

import pytest

from benchmarks import run, tools


@pytest.fixture
def without_competitors(monkeypatch):
    # The test extra does not install gplearn or pyoperon; behave the same where they are.
    monkeypatch.setattr(tools, "available", lambda: {
        "skgp_ehsi": True, "gplearn": False, "pyoperon": False})


def test_quick_run_writes_every_result(tmp_path, without_competitors, monkeypatch):
    from skgp_ehsi.gp import parallel

    # The quick problems are far below the work that makes scoring parallel: force it, so the
    # parallel family compares a really parallel fit with the serial one.
    monkeypatch.setattr(parallel, "MIN_PARALLEL_WORK", 0)
    tables = run.main(["--quick", "--problems", "nguyen1", "--out", str(tmp_path), "--quiet",
                       "--fresh"])
    assert set(tables) == set(run.FAMILIES)
    for name, table in tables.items():
        assert not table.empty, name
        assert set(table["tool"]) <= {"skgp_ehsi", "persistence"}, name
        assert (tmp_path / f"{name}.csv").is_file()
    report = (tmp_path / "results.md").read_text()
    assert "not installed, not measured:** gplearn, pyoperon" in report
    assert "load_average_at_start" in report and "seeds: [0]" in report
    for figure in ("throughput.png", "accuracy_evaluations.png", "actuator.png",
                   "scaling.png"):
        assert f"`{figure}`" in report and os.path.getsize(tmp_path / figure) > 0
    assert "(d) Parallel scoring" in report
    assert tables["parallel"]["same_model"].all()
    accuracy = tables["accuracy"]
    assert set(accuracy["budget"]) == {"evaluations", "time"}
    assert accuracy["test_r2"].between(-1e9, 1).all()


def test_engine_reaches_every_skgp_fit_and_does_not_leak(tmp_path, without_competitors,
                                                         monkeypatch):
    engines = []
    real_fit = tools.fit

    def recording_fit(tool, X, y, **kwargs):
        fitted = real_fit(tool, X, y, **kwargs)
        engines.append(fitted.model.engine)
        return fitted

    monkeypatch.setattr(tools, "fit", recording_fit)
    arguments = ["--quick", "--families", "throughput", "--out", str(tmp_path), "--quiet",
                 "--fresh"]
    run.main([*arguments, "--engine", "auto"])
    assert engines and set(engines) == {"auto"}
    assert "skgp_ehsi_engine: auto" in (tmp_path / "results.md").read_text()
    engines.clear()
    run.main(arguments)
    assert engines and set(engines) == {"numpy"}  # GPRegressor's default again
    assert tools.SKGP_OPTIONS == {}


def test_scaling_child_fits_skgp_on_the_engine_it_is_given():
    from benchmarks import scaling

    row = scaling._child("skgp_ehsi", 200, 10, 1, 0, "numpy")
    assert row["engine"] == "numpy" and row["peak_rss_mib"] >= row["baseline_rss_mib"]
    assert scaling._child("skgp_ehsi", 200, 10, 1, 0)["engine"] == "-"
