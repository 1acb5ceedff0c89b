import json
import re

import numpy as np
import pandas as pd
import pytest

from skgp_ehsi import cli
from skgp_ehsi.datasets import load_actuator_records

SHORT = ["--population", "40", "--generations", "3", "--runs", "1", "--n-jobs", "1",
         "--no-figures", "--quiet"]


def run(tmp_path, *args):
    return cli.main([*SHORT, "--output", str(tmp_path / "out"), *args])


def test_help_explains_every_option(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["--help"])
    assert exit_info.value.code == 0
    text = capsys.readouterr().out
    for option in ["--output", "--seed", "--runs", "--paper", "--train", "--validation",
                   "--command-column", "--position-column", "--speed-column", "--time-column",
                   "--sampling-period", "--speed-time-constant", "--no-figures"]:
        assert option in text


def test_bundled_run_writes_the_documented_results(tmp_path, capsys):
    assert run(tmp_path, "--models", "2") == 0
    out = tmp_path / "out"
    document = json.loads((out / "results.json").read_text())
    assert document["schema_version"] == 1
    assert document["seed"] == 0
    assert set(document["records"]) == {"train", "validation_1", "validation_2"}
    assert [m["kind"] for m in document["models"]][-1] == "arx"
    for model in document["models"]:
        assert model["equation"].startswith("x1 + (")
        for record in document["records"]:
            errors = model["records"][record]
            assert {"one_step_rms", "free_run_rms", "free_run_fit_percent", "diverged_at"} <= set(
                errors
            )
    assert {"skgp_ehsi", "numpy", "scikit-learn"} <= set(document["versions"])
    metrics = pd.read_csv(out / "metrics.csv")
    assert len(metrics) == 3 * len(document["models"])
    for name in ["history.csv", "runs.csv", "pareto_front.csv", "candidates.csv",
                 "free_run_validation_1.csv"]:
        assert (out / name).stat().st_size > 0
    printed = capsys.readouterr().out
    assert "free_run_rms" in printed and "ARX: y = x1 +" in printed


def test_same_seed_same_results(tmp_path):
    run(tmp_path / "a", "--seed", "3")
    run(tmp_path / "b", "--seed", "3")
    first = json.loads((tmp_path / "a" / "out" / "results.json").read_text())
    second = json.loads((tmp_path / "b" / "out" / "results.json").read_text())
    assert first["models"] == second["models"]


def write_user_csv(path, record):
    record.rename(columns={"position": "angle", "command": "u"}).drop(columns="speed").to_csv(
        path, index=False
    )


def test_user_csv_with_derived_speed(tmp_path):
    records = load_actuator_records()
    write_user_csv(tmp_path / "train.csv", records["train"].iloc[:800])
    write_user_csv(tmp_path / "check.csv", records["validation_1"].iloc[:400])
    status = run(tmp_path, "--train", str(tmp_path / "train.csv"), "--validation",
                 str(tmp_path / "check.csv"), "--position-column", "angle",
                 "--command-column", "u", "--speed-time-constant", "0.02")
    assert status == 0
    document = json.loads((tmp_path / "out" / "results.json").read_text())
    assert document["records"]["train"]["n_samples"] == 800
    assert document["records"]["validation_1"]["role"] == "validation"
    # The user's names, and no unit that the files do not give.
    for model in document["models"]:
        assert model["equation"].startswith("angle + ("), model["equation"]
        assert not re.search(r"\bx[123]\b", model["equation"]), model["equation"]
    assert document["data"]["unit"] is None
    assert set(pd.read_csv(tmp_path / "out" / "candidates.csv")["equation"].str[:9]) == {
        "angle + ("}


def test_user_figures_show_no_invented_unit(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from skgp_ehsi import _figures

    labels = []
    original = _figures.write_figures

    def spy(result, directory, quantity, unit, command_unit):
        import matplotlib.pyplot as plt

        written = original(result, directory, quantity, unit, command_unit)
        labels.append((quantity, unit, command_unit))
        plt.close("all")
        return written

    monkeypatch.setattr(_figures, "write_figures", spy)
    records = load_actuator_records()
    write_user_csv(tmp_path / "train.csv", records["train"].iloc[:600])
    with_figures = [a for a in SHORT if a != "--no-figures"]
    user = ["--train", str(tmp_path / "train.csv"), "--position-column", "angle",
            "--command-column", "u", "--speed-time-constant", "0.02"]
    assert cli.main([*with_figures, "--output", str(tmp_path / "a"), *user]) == 0
    assert cli.main([*with_figures, "--output", str(tmp_path / "b"), *user, "--units", "mm"]) == 0
    assert cli.main([*with_figures, "--output", str(tmp_path / "c")]) == 0
    assert labels == [("angle", None, None), ("angle", "mm", None), ("position", "rad", "V")]


def test_a_file_without_time_stamps_names_the_option(tmp_path, capsys):
    frame = load_actuator_records()["train"].iloc[:300].drop(columns="time")
    frame.to_csv(tmp_path / "train.csv", index=False)
    with pytest.raises(SystemExit):
        run(tmp_path, "--train", str(tmp_path / "train.csv"), "--time-column", "none")
    assert "--sampling-period SECONDS" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("corrupt", "message"),
    [
        (lambda f: f.drop(columns="angle"), "missing column 'angle'"),
        # Data row 9 is line 11 of the file (line 1 is the header).
        (lambda f: f.assign(u=f["u"].astype(object).where(f.index != 9, "high")),
         "'u' is not numeric: data row 9 (line 11)"),
        (lambda f: f.assign(angle=f["angle"].where(f.index != 5, np.nan)),
         "'angle' holds nan at data row 5 (line 7)"),
        (lambda f: f.assign(time=f["time"] * np.where(f.index > 50, 1.3, 1.0)), "time"),
    ],
    ids=["missing column", "non-numeric", "NaN", "uneven sampling"],
)
def test_bad_user_csv_names_the_problem(tmp_path, capsys, corrupt, message):
    frame = load_actuator_records()["train"].iloc[:300]
    frame = frame.rename(columns={"position": "angle", "command": "u"})
    corrupt(frame).to_csv(tmp_path / "bad.csv", index=False)
    with pytest.raises(SystemExit) as exit_info:
        run(tmp_path, "--train", str(tmp_path / "bad.csv"), "--position-column", "angle",
            "--command-column", "u")
    assert exit_info.value.code == 2
    error = capsys.readouterr().err
    assert error.startswith("skgp-ehsi: error:") and message in error


def test_bad_option_values_are_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        run(tmp_path, "--runs", "0")
    assert exit_info.value.code == 2
    assert "--runs must be at least 1" in capsys.readouterr().err


def test_interrupt_writes_partial_results(tmp_path, monkeypatch, capsys):
    from skgp_ehsi.gp import evolution

    real_breed, calls = evolution._breed, []

    def breed_then_interrupt(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_breed(*args, **kwargs)

    monkeypatch.setattr(evolution, "_breed", breed_then_interrupt)
    status = cli.main([*SHORT, "--generations", "10", "--output", str(tmp_path / "out")])
    assert status == 130
    document = json.loads((tmp_path / "out" / "results.json").read_text())
    assert document["interrupted"] is True
    assert document["stop_reason"] == "interrupted"
    assert "interrupted" in capsys.readouterr().out


def test_interrupt_before_any_generation_exits_130_without_a_traceback(tmp_path, monkeypatch,
                                                                       capsys):
    from skgp_ehsi.gp import evolution

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(evolution, "_initial_state", interrupted)
    status = cli.main([*SHORT, "--output", str(tmp_path / "out")])
    assert status == 130
    assert "nothing to write" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
