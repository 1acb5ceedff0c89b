import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from skgp_ehsi import cli
from skgp_ehsi.datasets import load_actuator_records

SHORT = ["--population", "40", "--generations", "3", "--runs", "1", "--n-jobs", "1",
         "--no-figures", "--quiet"]


def run(tmp_path, *args):
    return cli.main([*SHORT, "--output", str(tmp_path / "out"), *args])


def run_small(tmp_path, *args, output=None):
    """The main job on a 600-row CSV (split 60/20/20): seconds, for the tests of what the job
    writes rather than of what it finds."""
    train = tmp_path / "small_train.csv"
    if not train.exists():
        load_actuator_records()["train"].iloc[:600].to_csv(train, index=False)
    return cli.main([*SHORT, "--output", str(output or tmp_path / "out"), "--train", str(train),
                     "--speed-time-constant", "0.02", *args])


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
    for name in ("a", "b"):
        (tmp_path / name).mkdir()
        run_small(tmp_path / name, "--seed", "3")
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
    assert document["data"]["variable_names"] == ["angle", "speed", "u"]
    assert set(pd.read_csv(tmp_path / "out" / "candidates.csv")["equation"].str[:9]) == {
        "angle + ("}
    # The search's own tables use the names too.
    for table in ("runs.csv", "pareto_front.csv"):
        expressions = pd.read_csv(tmp_path / "out" / table)["expression"]
        assert not expressions.str.contains(r"\bx[123]\b").any(), (table, expressions[:3])
    assert all(not re.search(r"\bx[123]\b", run["expression"]) for run in document["runs"])


def test_user_figures_show_no_invented_unit(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    from skgp_ehsi.experiment import _figures

    labels = []
    original = _figures.write_figures

    def spy(result, directory, quantity, unit, command_unit):
        import matplotlib.pyplot as plt

        written = original(result, directory, quantity, unit, command_unit)
        assert tuple(path.name for path in written) == _figures.FIGURE_NAMES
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


# -- hostile input: everything that can be checked fails before the fit, and nothing is half
#    written ---------------------------------------------------------------------------------


def _fails_before_the_fit(tmp_path, capsys, *args, output=None):
    with pytest.raises(SystemExit) as exit_info:
        cli.main([*SHORT, "--output", str(output or tmp_path / "out"), *args])
    captured = capsys.readouterr()
    assert exit_info.value.code == 2
    assert "GP run(s)" not in captured.out, "the fit started"
    return captured.err


def test_an_output_that_is_a_file_is_refused_before_the_fit(tmp_path, capsys):
    target = tmp_path / "results"
    target.write_text("not a folder")
    error = _fails_before_the_fit(tmp_path, capsys, output=target)
    assert f"--output {target} is a file, not a folder" in error
    assert target.read_text() == "not a folder"


def test_a_result_name_taken_by_a_folder_is_refused_before_the_fit(tmp_path, capsys):
    (tmp_path / "out" / "metrics.csv").mkdir(parents=True)
    error = _fails_before_the_fit(tmp_path, capsys)
    assert "holds 'metrics.csv', which is not a file" in error
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["metrics.csv"]


@pytest.mark.parametrize("value", ["nan", "0", "-0.01", "inf"])
def test_a_bad_sampling_period_names_the_option(tmp_path, capsys, value):
    error = _fails_before_the_fit(tmp_path, capsys, "--sampling-period", value)
    assert "--sampling-period must be a positive number of seconds" in error


def test_the_same_column_for_two_signals_is_refused(tmp_path, capsys):
    write_user_csv(tmp_path / "train.csv", load_actuator_records()["train"].iloc[:300])
    error = _fails_before_the_fit(tmp_path, capsys, "--train", str(tmp_path / "train.csv"),
                                  "--position-column", "u", "--command-column", "u")
    assert "columns must differ" in error


def test_duplicate_column_names_in_a_csv_are_refused(tmp_path, capsys):
    path = tmp_path / "train.csv"
    frame = load_actuator_records()["train"].iloc[:300]
    frame.to_csv(path, index=False)
    path.write_text(path.read_text().replace("speed", "position", 1))
    error = _fails_before_the_fit(tmp_path, capsys, "--train", str(path))
    assert f"{path}: the column name(s) 'position' appear more than once" in error


def test_a_constant_output_is_refused_before_the_fit(tmp_path, capsys):
    frame = load_actuator_records()["train"].iloc[:300].assign(position=0.25)
    frame.drop(columns="speed").to_csv(tmp_path / "flat.csv", index=False)
    error = _fails_before_the_fit(tmp_path, capsys, "--train", str(tmp_path / "flat.csv"))
    assert "flat.csv: column 'position' is constant (0.25 throughout)" in error


def test_ctrl_c_while_refitting_writes_the_search_and_stops_at_once(tmp_path, monkeypatch,
                                                                    capsys):
    from skgp_ehsi.experiment import _run as experiment

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(experiment, "refine_candidate", interrupt)
    assert run_small(tmp_path) == 130
    error = capsys.readouterr().err
    assert "interrupted while refitting the candidates to their free-run error" in error
    assert "first generation" not in error
    out = tmp_path / "out"
    assert sorted(p.name for p in out.iterdir()) == ["history.csv", "pareto_front.csv",
                                                     "results.json", "runs.csv"]
    document = json.loads((out / "results.json").read_text())
    assert document["models"] == [] and document["interrupted"] is True
    assert document["interrupted_stage"].startswith("refitting")


@pytest.mark.parametrize("problem", [KeyboardInterrupt, OSError("disk full")],
                         ids=["ctrl-c", "disk full"])
def test_a_write_that_fails_leaves_the_old_results_untouched(tmp_path, monkeypatch, capsys,
                                                             problem):
    from skgp_ehsi.experiment import _outputs

    out = tmp_path / "out"
    out.mkdir()
    (out / "results.json").write_text("old")
    original = _outputs.write_results

    def failing(result, directory, *args, **kwargs):
        (directory / "metrics.csv").write_text("half")
        raise problem

    monkeypatch.setattr(cli, "write_results", failing)
    status = run_small(tmp_path)
    assert status == (130 if problem is KeyboardInterrupt else 2)
    assert "is as it was" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["results.json"]
    assert (out / "results.json").read_text() == "old"
    assert not [p for p in [*tmp_path.iterdir(), *out.iterdir()]
                if p.name.startswith(".skgp-ehsi-")]
    assert original is _outputs.write_results


@pytest.mark.parametrize("signal_name", ["SIGINT", "SIGTERM"])
def test_a_real_signal_during_the_search_stops_cleanly(tmp_path, signal_name):
    import signal
    import subprocess
    import sys

    out = tmp_path / "out"
    # A short record keeps the refit after the interrupt short.
    load_actuator_records()["train"].iloc[:500].to_csv(tmp_path / "train.csv", index=False)
    # A shell that starts the suite in the background (``nohup pytest ... &``) makes its
    # children ignore SIGINT, and Python then leaves Ctrl-C ignored: give the main job the
    # default disposition a terminal gives it.
    process = subprocess.Popen(
        [sys.executable, "-m", "skgp_ehsi", "--population", "200", "--generations", "500",
         "--runs", "1", "--n-jobs", "1", "--no-figures", "--output", str(out),
         "--train", str(tmp_path / "train.csv"), "--speed-time-constant", "0.02"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # The per-generation table: once a generation is printed, the search is under way.
    for line in process.stdout:
        if re.match(r"\s*0\s+[2-9]\s", line):  # run 0, generation 2 done
            break
    process.send_signal(getattr(signal, signal_name))
    try:
        _, stderr = process.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        process.kill()
        raise
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    document = json.loads((out / "results.json").read_text())
    assert document["interrupted"] is True and document["models"]


def test_ctrl_c_while_reading_the_files_exits_130_without_a_traceback(tmp_path, monkeypatch,
                                                                      capsys):
    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "read_user_records", interrupt)
    write_user_csv(tmp_path / "train.csv", load_actuator_records()["train"].iloc[:300])
    assert run(tmp_path, "--train", str(tmp_path / "train.csv"), "--position-column", "angle",
               "--command-column", "u") == 130
    assert "interrupted; nothing was written" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_an_output_through_a_link_to_another_filesystem(tmp_path):
    import os
    import shutil
    import tempfile

    elsewhere = Path(tempfile.mkdtemp(dir="/dev/shm" if os.path.isdir("/dev/shm") else None))
    try:
        os.symlink(elsewhere, tmp_path / "link")
        assert run_small(tmp_path, output=tmp_path / "link") == 0
        assert (elsewhere / "results.json").is_file()
        assert not [p for p in elsewhere.iterdir() if p.name.startswith(".skgp-ehsi-")]
    finally:
        shutil.rmtree(elsewhere, ignore_errors=True)


def test_a_new_run_leaves_no_result_of_an_earlier_one(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "free_run.png").write_bytes(b"an earlier run's figure")
    (out / "notes.txt").write_text("the user's own file")
    assert run_small(tmp_path) == 0  # --no-figures
    assert not (out / "free_run.png").exists()
    assert (out / "notes.txt").read_text() == "the user's own file"


def test_a_writable_output_in_a_read_only_folder(tmp_path):
    import os

    parent = tmp_path / "read_only"
    (parent / "out").mkdir(parents=True)
    os.chmod(parent, 0o555)
    try:
        assert run_small(tmp_path, output=parent / "out") == 0
        assert (parent / "out" / "results.json").is_file()
    finally:
        os.chmod(parent, 0o755)


def test_a_new_output_folder_gets_the_usual_permissions(tmp_path):
    import os

    umask = os.umask(0o022)
    try:
        assert run_small(tmp_path) == 0
    finally:
        os.umask(umask)
    assert oct(os.stat(tmp_path / "out").st_mode & 0o777) == oct(0o755)


def test_a_flat_part_of_a_split_train_file_is_refused_before_the_fit(tmp_path, capsys):
    frame = load_actuator_records()["train"].iloc[:600].copy()
    frame.loc[420:, "position"] = frame["position"].iloc[420]
    frame.drop(columns="speed").to_csv(tmp_path / "train.csv", index=False)
    error = _fails_before_the_fit(tmp_path, capsys, "--train", str(tmp_path / "train.csv"))
    assert "the validation_2 part of the 60/20/20 split has a constant 'position'" in error


def test_a_unit_with_mathtext_characters_is_shown_as_written(tmp_path):
    with_figures = [a for a in SHORT if a != "--no-figures"]
    write_user_csv(tmp_path / "train.csv", load_actuator_records()["train"].iloc[:600])
    assert cli.main([*with_figures, "--output", str(tmp_path / "out"), "--train",
                     str(tmp_path / "train.csv"), "--position-column", "angle",
                     "--command-column", "u", "--units", "$\\mum$"]) == 0
    assert (tmp_path / "out" / "free_run.png").stat().st_size > 1000


@pytest.mark.parametrize(("option", "value", "message"), [
    ("--seed", "-1", "--seed must be a non-negative integer"),
    ("--n-jobs", "0", "--n-jobs must be a number of workers"),
    ("--population", "1", "--population must be at least 2"),
])
def test_option_values_are_named_before_the_fit(tmp_path, capsys, option, value, message):
    assert message in _fails_before_the_fit(tmp_path, capsys, option, value)


def test_a_folder_as_train_file_and_a_missing_time_column_are_named(tmp_path, capsys):
    (tmp_path / "folder.csv").mkdir()
    error = _fails_before_the_fit(tmp_path, capsys, "--train", str(tmp_path / "folder.csv"))
    assert "is not a regular file" in error
    frame = load_actuator_records()["train"].iloc[:300].rename(columns={"time": "t"})
    frame.to_csv(tmp_path / "train.csv", index=False)
    error = _fails_before_the_fit(tmp_path, capsys, "--train", str(tmp_path / "train.csv"))
    assert "has no time column 'time'; name it with --time-column" in error
