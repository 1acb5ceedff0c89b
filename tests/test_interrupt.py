"""Ctrl-C during fit: a usable model with a warning, and warm_start carries on from there.

The interrupt is simulated by a KeyboardInterrupt raised from inside the scorer, that is in the
middle of a generation, the place where a real Ctrl-C almost always lands.
"""

import warnings

import numpy as np
import pandas as pd
import pytest

from skgp_ehsi import FitInterruptedWarning, GPRegressor
from skgp_ehsi.gp import evolution, parallel


def _data(seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (120, 3))
    return X, X[:, 0] * X[:, 1] + np.tanh(X[:, 2])


@pytest.fixture
def interrupt_after(monkeypatch):
    """``interrupt_after(k)``: once k generations (over all runs) are complete, the next scoring
    call raises KeyboardInterrupt; ``interrupt_after(None)`` disarms it."""
    armed = {"recorded": 0, "after": None}
    original_record = evolution._record
    original_score = parallel.Scorer.__call__

    def record(*args, **kwargs):
        original_record(*args, **kwargs)
        armed["recorded"] += 1

    def scoring(self, *args, **kwargs):
        if armed["after"] is not None and armed["recorded"] >= armed["after"]:
            armed["after"] = None
            raise KeyboardInterrupt
        return original_score(self, *args, **kwargs)

    monkeypatch.setattr(evolution, "_record", record)
    monkeypatch.setattr(parallel.Scorer, "__call__", scoring)

    def arm(k):
        armed["recorded"], armed["after"] = 0, k

    return arm


SETTINGS = dict(population_size=30, generations=8, random_state=0)


def test_interrupt_mid_generation_leaves_the_best_so_far(interrupt_after):
    X, y = _data()
    interrupt_after(3)  # during the scoring of generation 3 (0-based)
    with pytest.warns(FitInterruptedWarning, match="Fit interrupted after 3 generation"):
        model = GPRegressor(**SETTINGS).fit(X, y)
    assert model.stop_reason_ == "interrupted" and model.n_generations_ == 3
    # The half-made generation was rolled back: the model is the best of the complete ones.
    assert model.best_error_ == model.history_["best_ever_error"].iloc[-1]
    assert np.all(np.isfinite(model.predict(X)))
    assert model.score(X, y) > 0


def test_interrupt_before_the_first_generation_completes_propagates(interrupt_after):
    # Nothing was found yet, so there is no model to keep: Ctrl-C means stop.
    X, y = _data()
    interrupt_after(0)
    with pytest.raises(KeyboardInterrupt):
        GPRegressor(**SETTINGS).fit(X, y)


def test_warm_start_resumes_after_an_interrupt(interrupt_after):
    X, y = _data()
    model = GPRegressor(warm_start=True, **SETTINGS)
    interrupt_after(2)
    with pytest.warns(FitInterruptedWarning):
        model.fit(X, y)
    partial = model.history_.copy()
    assert len(partial) == 2
    interrupt_after(None)
    with warnings.catch_warnings():
        warnings.simplefilter("error", FitInterruptedWarning)
        model.fit(X, y)
    assert model.n_generations_ == SETTINGS["generations"]
    assert model.stop_reason_ == "generations"
    pd.testing.assert_frame_equal(model.history_.iloc[:2], partial)
    assert model.best_error_ <= partial["best_ever_error"].iloc[-1]


def test_interrupt_during_independent_runs_keeps_finished_runs(interrupt_after):
    X, y = _data(1)
    settings = dict(SETTINGS, generations=3, n_runs=3, warm_start=True)
    # Run 0 makes 3 generations; interrupt run 1 in its second generation.
    interrupt_after(3 + 1)
    model = GPRegressor(**settings)
    with pytest.warns(FitInterruptedWarning):
        model.fit(X, y)
    assert len(model.runs_) == 2
    assert model.runs_["stop_reason"].tolist() == ["generations", "interrupted"]
    assert model.best_error_ == model.runs_["best_error"].min()
    interrupt_after(None)
    model.fit(X, y)  # resumes run 1 and starts run 2
    assert model.runs_["n_generations"].tolist() == [3, 3, 3]
    assert set(model.runs_["stop_reason"]) == {"generations"}


def test_interrupt_as_a_run_starts_keeps_the_finished_runs(interrupt_after):
    # Ctrl-C while run 1 scores its very first population: run 0's model must survive.
    X, y = _data(2)
    interrupt_after(3)
    with pytest.warns(FitInterruptedWarning):
        model = GPRegressor(**dict(SETTINGS, generations=3, n_runs=3)).fit(X, y)
    assert len(model.runs_) == 1 and model.runs_["stop_reason"].iloc[0] == "generations"
    assert np.all(np.isfinite(model.predict(X)))


def test_interrupt_during_parallel_runs_keeps_the_rounds_done(monkeypatch):
    # joblib drops runs held by its workers when Ctrl-C reaches the parent; the parent holds
    # every run's state between rounds, so the completed rounds survive.
    from skgp_ehsi.gp import runs

    calls = {"n": 0}
    real_parallel = runs.Parallel

    class InterruptedOnThirdRound(real_parallel):
        def __call__(self, tasks):
            calls["n"] += 1
            if calls["n"] == 3:
                raise KeyboardInterrupt
            return super().__call__(tasks)

    monkeypatch.setattr(runs, "Parallel", InterruptedOnThirdRound)
    monkeypatch.setattr(runs, "ROUND_SECONDS", 0.0)  # rounds of one generation
    X, y = _data(3)
    settings = dict(SETTINGS, generations=10, n_runs=2, warm_start=True)
    model = GPRegressor(n_jobs=2, **settings)
    with pytest.warns(FitInterruptedWarning):
        model.fit(X, y)
    # Two rounds were done: the initial population, then one generation.
    assert model.runs_["n_generations"].tolist() == [2, 2]
    assert set(model.runs_["stop_reason"]) == {"interrupted"}
    assert np.all(np.isfinite(model.predict(X)))
    model.fit(X, y)  # a warm start finishes both runs: the model of an uninterrupted fit
    straight = GPRegressor(n_jobs=1, **dict(settings, warm_start=False)).fit(X, y)
    assert model.expression_ == straight.expression_
    assert model.runs_["best_error"].tolist() == straight.runs_["best_error"].tolist()


def test_interrupt_in_the_first_parallel_round_propagates(monkeypatch):
    from skgp_ehsi.gp import runs

    class Interrupted(runs.Parallel):
        def __call__(self, tasks):
            raise KeyboardInterrupt

    monkeypatch.setattr(runs, "Parallel", Interrupted)
    with pytest.raises(KeyboardInterrupt):
        GPRegressor(n_jobs=2, **dict(SETTINGS, n_runs=2)).fit(*_data(4))


def test_interrupt_in_the_first_parallel_round_of_a_warm_start_keeps_the_old_runs(monkeypatch):
    # One run fitted, then two asked for: Ctrl-C before the new round completes keeps run 0.
    from skgp_ehsi.gp import runs

    X, y = _data(5)
    model = GPRegressor(n_jobs=2, **dict(SETTINGS, generations=3, warm_start=True)).fit(X, y)

    class Interrupted(runs.Parallel):
        def __call__(self, tasks):
            raise KeyboardInterrupt

    monkeypatch.setattr(runs, "Parallel", Interrupted)
    model.set_params(n_runs=2, generations=5)
    with pytest.warns(FitInterruptedWarning):
        model.fit(X, y)
    assert len(model.runs_) == 1 and model.runs_["n_generations"].iloc[0] == 3
    assert np.all(np.isfinite(model.predict(X)))
