import io
import pickle
import re
import sys

import numpy as np
import pytest

from skgp_ehsi import GPRegressor, GPSystemIdentifier
from skgp_ehsi._common.progress import ProgressBar, progress_reporter


def _data(n=60, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, 2))
    return X, X[:, 0] * X[:, 1] + 0.5 * X[:, 1]


def test_quiet_by_default(capsys):
    GPRegressor(population_size=20, generations=2, random_state=0).fit(*_data())
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err == ""


def test_verbose_2_shows_a_progress_bar(capsys):
    GPRegressor(population_size=20, generations=4, n_runs=2, random_state=0,
                verbose=2).fit(*_data())
    captured = capsys.readouterr()
    assert captured.out == ""  # no table
    final = captured.err.strip().split("\r")[-1]
    assert final.startswith("GP fit") and "8/8" in final and "gen" in final
    assert re.search(r"run=2/2, best error=\d", final)
    assert "<00:00" in final  # the time left


def test_the_identifier_shows_the_same_bar(capsys):
    # Its GP parameters mean what GPRegressor's do, verbose included; the bar spans both
    # phases of a simulation-error fit (one step, then multiple shooting).
    u = np.sin(np.arange(120) / 7.0)
    y = np.convolve(u, [0.0, 0.4, 0.2])[:120]
    GPSystemIdentifier(speed=None, population_size=20, generations=4, n_runs=2,
                       switch_generation=2, horizon=10, random_state=0,
                       verbose=2).fit(u[:, None], y)
    captured = capsys.readouterr()
    assert captured.out == ""
    final = captured.err.strip().split("\r")[-1]
    assert final.startswith("GP fit") and "8/8" in final, final


def test_the_identifiers_table_has_a_row_for_every_generation(capsys):
    u = np.sin(np.arange(120) / 7.0)
    y = np.convolve(u, [0.0, 0.4, 0.2])[:120]
    GPSystemIdentifier(speed=None, population_size=20, generations=5, switch_generation=2,
                       horizon=10, random_state=0, verbose=1).fit(u[:, None], y)
    rows = [line.split() for line in capsys.readouterr().out.splitlines()
            if re.match(r"\s*0\s+\d+\s", line)]
    assert [int(row[1]) for row in rows] == [0, 1, 2, 3, 4]  # the switch generation (2) too


def test_bar_positions_follow_runs_and_early_stops():
    stream = io.StringIO()
    bar = ProgressBar(n_runs=2, generations=5, stream=stream)

    class State:
        best_loss = 0.25

        def __init__(self, n):
            self.n_generations = n

    first, second = bar.for_run(0), bar.for_run(1)
    for n in (1, 2, 3):  # run 0 stops early after 3 generations
        first(State(n))
    assert bar.bar.n == 3
    second(State(1))
    assert bar.bar.n == 6  # run 1 starts at its own place in the budget
    bar.close()
    assert "best error=0.25" in stream.getvalue()


def test_bar_callback_is_a_no_op_in_a_worker():
    bar = ProgressBar(n_runs=2, generations=3, stream=io.StringIO())
    copy = pickle.loads(pickle.dumps(bar.for_run(1)))
    assert copy.parent is None and copy.run == 1
    copy(object())  # nothing to draw, nothing raised
    bar.close()
    assert bar.bar.n == 6  # finished runs from workers are shown as done


def test_parallel_runs_with_a_bar(capsys):
    GPRegressor(population_size=20, generations=3, n_runs=2, n_jobs=2, random_state=0,
                verbose=2).fit(*_data())
    assert "6/6" in capsys.readouterr().err


def test_verbose_1_is_still_the_table():
    stream = io.StringIO()
    with progress_reporter(1, n_runs=1, generations=2, stream=stream) as report:
        assert report(0).__class__.__name__ == "_RunPrinter"


def test_missing_tqdm_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "tqdm", None)
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)
    hint = 'pip install "skgp_ehsi[progress]" (in a clone of the repository: pip install -e'
    with pytest.raises(ImportError, match=re.escape(hint)):
        GPRegressor(population_size=20, generations=2, verbose=2).fit(*_data())
