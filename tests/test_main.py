"""``python -m skgp_ehsi``: the console script's entry point, with its exit status."""

import os
import runpy
import subprocess
import sys

import pytest

from skgp_ehsi import cli


def test_help_prints_the_console_scripts_usage_and_exits_0(tmp_path, monkeypatch, capsys):
    environment = {**os.environ, "COLUMNS": "100"}
    done = subprocess.run([sys.executable, "-m", "skgp_ehsi", "--help"], capture_output=True,
                          text=True, cwd=tmp_path, env=environment, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("usage: skgp-ehsi ")
    assert "--output" in done.stdout and "--train" in done.stdout
    monkeypatch.setenv("COLUMNS", "100")
    with pytest.raises(SystemExit):
        cli.main(["--help"])
    assert done.stdout == capsys.readouterr().out


@pytest.mark.parametrize("status", [0, 2, 130])
def test_the_main_jobs_return_value_is_the_exit_status(monkeypatch, status):
    monkeypatch.setattr(cli, "main", lambda: status)
    with pytest.raises(SystemExit) as exit_info:
        runpy.run_module("skgp_ehsi", run_name="__main__")
    assert exit_info.value.code == status
