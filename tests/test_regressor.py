import pickle

import numpy as np
import pandas as pd
import pytest
from sklearn.base import clone
from sklearn.model_selection import GridSearchCV, cross_val_score
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from skgp_ehsi import PAPER_SETTINGS, FitInterruptedWarning, GPRegressor, make_function
from skgp_ehsi.gp.evaluate import evaluate, feature_rows


def _x0x1_tanh(n, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (n, 3))
    return X, X[:, 0] * X[:, 1] + np.tanh(X[:, 2])


def test_the_quickstart_recovers_its_law_over_seeds():
    # examples/quickstart.py over random_state 0-4: its data, its settings (the best of four
    # runs). Measured over seeds 0-9 (benchmarks/results/headline.md, numpy 2.4.6, x86_64):
    # one run finds the law exactly for 6 seeds of 10 (held-out R^2 0.992-1 otherwise), the
    # best of four for 10 of 10. A run's chance of about 0.6 makes all four fail for a seed
    # with a chance of about 3 %, so the claim is 4 of 5 seeds exact and every seed close.
    from benchmarks.headline import EXACT_R2, quickstart_data

    X, y, X_test, y_test = quickstart_data()
    scores = [GPRegressor(population_size=200, generations=30, n_runs=4, random_state=seed)
              .fit(X, y).score(X_test, y_test) for seed in range(5)]
    assert sum(score > EXACT_R2 for score in scores) >= 4, scores
    assert min(scores) > 0.99, scores


def test_fits_the_papers_solution_1_family_better_than_least_squares():
    # Linear terms plus tanh terms in three inputs, like the paper's Solution 1. A linear least-
    # squares fit already reaches 1 - R^2 = 1.6e-6 on the test half, so the claim is to do
    # better than that: over seeds 0-9 (numpy 2.4.6) 1 - R^2 was 0 to 1.7e-6, median 4.5e-7
    # over seeds 0-4.
    rng = np.random.default_rng(2)
    X = rng.uniform(-1, 1, (600, 3))
    truth = 0.98 * X[:, 0] + 0.01 * X[:, 1] + 0.002 * np.tanh(5 * X[:, 2]) - 0.003 * np.tanh(
        2 * X[:, 1])
    losses = []
    for seed in range(5):
        model = GPRegressor(population_size=300, generations=40, random_state=seed,
                            function_set=("add", "sub", "mul", "tanh"))
        losses.append(1.0 - model.fit(X[:400], truth[:400]).score(X[400:], truth[400:]))
    assert np.median(losses) < 1e-6, losses


def test_same_seed_same_model_for_any_n_jobs(monkeypatch):
    from skgp_ehsi.gp import parallel

    # Small data would stay serial (too little work to pay for processes); force the workers.
    monkeypatch.setattr(parallel, "MIN_PARALLEL_WORK", 0)
    X, y = _x0x1_tanh(2_000, 3)
    settings = dict(population_size=60, generations=4, random_state=11)
    serial = GPRegressor(n_jobs=1, **settings).fit(X, y)
    parallel = GPRegressor(n_jobs=2, **settings).fit(X, y)
    assert serial.expression_ == parallel.expression_
    columns = [c for c in serial.history_.columns if c != "elapsed_seconds"]
    pd.testing.assert_frame_equal(serial.history_[columns], parallel.history_[columns])


def test_independent_runs_in_parallel_match_serial(monkeypatch):
    from skgp_ehsi.gp import runs

    monkeypatch.setattr(runs, "ROUND_SECONDS", 0.0)  # parallel runs cut at every generation
    X, y = _x0x1_tanh(200, 4)
    settings = dict(population_size=40, generations=4, n_runs=3, random_state=5)
    serial = GPRegressor(n_jobs=1, **settings).fit(X, y)
    parallel = GPRegressor(n_jobs=2, **settings).fit(X, y)
    assert serial.expression_ == parallel.expression_
    assert serial.runs_["best_error"].tolist() == parallel.runs_["best_error"].tolist()
    columns = [c for c in serial.history_.columns if c != "elapsed_seconds"]
    pd.testing.assert_frame_equal(serial.history_[columns], parallel.history_[columns])
    assert len(serial.runs_) == 3


@pytest.mark.parametrize("round_seconds", [0.0, 0.05])
def test_parallel_runs_stop_by_their_own_rules_as_serial_runs_do(monkeypatch, round_seconds):
    # Parallel runs advance in rounds (of one generation, or of several, cut where the clock
    # says); a run that meets a stopping rule inside a round must stop there, as in one go.
    from skgp_ehsi.gp import runs

    monkeypatch.setattr(runs, "ROUND_SECONDS", round_seconds)
    X, y = _x0x1_tanh(200, 6)
    settings = dict(population_size=40, generations=30, n_runs=3, random_state=1,
                    n_iter_no_change=3)
    serial = GPRegressor(n_jobs=1, **settings).fit(X, y)
    parallel = GPRegressor(n_jobs=2, **settings).fit(X, y)
    columns = [c for c in serial.runs_.columns if c != "elapsed_seconds"]
    pd.testing.assert_frame_equal(serial.runs_[columns], parallel.runs_[columns])
    assert "n_iter_no_change" in set(serial.runs_["stop_reason"])
    assert serial.expression_ == parallel.expression_
    assert serial.best_error_ == serial.runs_["best_error"].min()


def test_dataframe_names_appear_in_the_expression():
    X, y = _x0x1_tanh(200, 5)
    frame = pd.DataFrame(X, columns=["position", "speed", "command [V]"])
    model = GPRegressor(population_size=50, generations=3, random_state=0,
                        seed_programs=["position * speed + tanh(command_V)"]).fit(frame, y)
    assert list(model.feature_names_in_) == ["position", "speed", "command [V]"]
    assert "command_V" in model.expression_
    assert model.score(frame, y) > 0.9999


def test_history_and_pareto_front():
    X, y = _x0x1_tanh(200, 6)
    model = GPRegressor(population_size=50, generations=6, random_state=0).fit(X, y)
    assert list(model.history_.index) == list(range(6)) and model.n_generations_ == 6
    for column in ["best_error", "mean_error", "median_error", "best_size", "best_depth",
                   "evaluations", "elapsed_seconds"]:
        assert column in model.history_
    front = model.pareto_front_
    assert front["complexity"].is_monotonic_increasing
    assert front["error"].is_monotonic_decreasing
    # The front leaves out programs with a pole on the training box, which the best-ever
    # program may have; without the check the best-ever program is the front's last entry.
    assert front["error"].iloc[-1] >= model.best_error_
    unchecked = clone(model).set_params(singularity_check=False).fit(X, y)
    assert unchecked.pareto_front_["error"].iloc[-1] == unchecked.best_error_
    simple = clone(model).set_params(model_selection="best").fit(X, y)
    assert simple.program_.size <= model.program_.size


def test_paper_settings_are_one_call_away():
    model = GPRegressor(**PAPER_SETTINGS)
    assert (model.population_size, model.generations, model.init_depth, model.max_depth,
            model.elitism, model.selection, model.p_crossover, model.p_subtree_mutation) == (
        50, 300, (3, 10), 20, 0.2, "roulette", 0.9, 0.02)
    assert "tanh" in model.function_set
    X, y = _x0x1_tanh(100, 7)
    short = clone(model).set_params(generations=3, random_state=0).fit(X, y)
    assert short.program_.depth <= 20


def test_warm_start_continues():
    X, y = _x0x1_tanh(200, 8)
    model = GPRegressor(population_size=40, generations=3, random_state=0, warm_start=True)
    model.fit(X, y)
    first = model.history_["best_error"].tolist()
    model.set_params(generations=6).fit(X, y)
    assert model.n_generations_ == 6
    assert model.history_["best_error"].tolist()[:3] == first
    cold = GPRegressor(population_size=40, generations=6, random_state=0).fit(X, y)
    assert cold.history_["best_error"].tolist() == model.history_["best_error"].tolist()

@pytest.mark.parametrize("columns", [[0], [0, 1, 2, 2]])
def test_a_warm_start_on_other_features_is_refused_and_keeps_the_model(columns):
    X, y = _x0x1_tanh(100, 8)
    model = GPRegressor(population_size=20, generations=2, random_state=0, warm_start=True)
    expression = model.fit(X, y).expression_
    with pytest.raises(ValueError, match=f"X has {len(columns)} features, but GPRegressor is "
                                         "expecting 3 features"):
        model.set_params(generations=3).fit(X[:, columns], y)
    assert (model.n_features_in_, model.n_generations_, model.expression_) == (3, 2, expression)


def test_a_warm_start_on_renamed_columns_is_refused():
    X, y = _x0x1_tanh(100, 8)
    frame = pd.DataFrame(X, columns=["a", "b", "c"])
    model = GPRegressor(population_size=20, generations=2, random_state=0, warm_start=True)
    model.fit(frame, y).set_params(generations=3)
    with pytest.raises(ValueError, match="feature names should match"):
        model.fit(frame.rename(columns={"a": "d"}), y)
    assert model.fit(frame, y).n_generations_ == 3



@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_report_holds_one_offset_not_the_scalings_and_the_programs(seed):
    # Seeds 0 and 2 evolve x0/x1 with an offset of their own, beside the scaling's intercept
    # (-0.24 + (x0 / x1 + 0.34) before the offsets were joined); numpy 2.3.5.
    rng = np.random.default_rng(0)
    X = pd.DataFrame({"pos_rad": rng.uniform(-2, 2, 300), "u": rng.uniform(0.5, 2, 300)})
    model = GPRegressor(population_size=100, generations=10, random_state=seed)
    model.fit(X, X.pos_rad / X.u + 0.1)
    assert model.expression_ == "0.1 + pos_rad / u"
    np.testing.assert_allclose(model.predict(X), X.pos_rad / X.u + 0.1, rtol=1e-12)


def test_pipeline_grid_search_and_pickle():
    X, y = _x0x1_tanh(150, 9)
    pipe = make_pipeline(StandardScaler(), GPRegressor(population_size=30, generations=3,
                                                       random_state=0))
    search = GridSearchCV(pipe, {"gpregressor__selection": ["roulette", "tournament"]}, cv=3)
    search.fit(X, y)
    assert cross_val_score(pipe, X, y, cv=3).shape == (3,)
    restored = pickle.loads(pickle.dumps(search.best_estimator_))
    np.testing.assert_array_equal(restored.predict(X), search.best_estimator_.predict(X))


def _cube(a):
    return a * a * a


def test_custom_function_and_metric():
    rng = np.random.default_rng(10)
    X = rng.uniform(-1, 1, (200, 1))
    y = X[:, 0] ** 3
    model = GPRegressor(population_size=30, generations=3, random_state=0,
                        function_set=["add", make_function(_cube, "cube", 1)],
                        metric="mae", seed_programs=["cube(x0)"]).fit(X, y)
    assert model.best_error_ < 1e-12 and "cube" in model.expression_


def test_max_size_bounds_every_evolved_program():
    X, y = _x0x1_tanh(100, 3)
    model = GPRegressor(population_size=60, generations=6, init_depth=(2, 3), max_size=9,
                        random_state=0).fit(X, y)
    sizes = [p.size for p in model._run_states[0].programs]
    assert max(sizes) <= 9
    assert model.pareto_front_["complexity"].max() <= 9


@pytest.mark.parametrize(
    ("params", "message"),
    [
        (dict(init_depth=(5, 3)), "init_depth"),
        (dict(init_depth=(3, 25)), "max_depth=20"),
        (dict(p_crossover=0.9, p_subtree_mutation=0.2), "add up to"),
        (dict(function_set=["add", "nope"]), "Unknown function 'nope'"),
        (dict(seed_programs=["x0 +"]), "Cannot parse seed program"),
        (dict(const_range=(1.0, -1.0)), "const_range"),
        (dict(selection="tournament", tournament_size=100, population_size=10),
         "tournament_size"),
        (dict(max_size=3), "max_size=3 is below the smallest initial tree.*7 nodes"),
        (dict(function_set=["tanh"]), "require_all_features=True cannot be met"),
        (dict(population_size=1), "population_size"),
        (dict(selection="rank"), "selection"),
        (dict(max_size=0), "max_size"),
        (dict(seed_programs=["x0 * x1 + x2"], max_size=3, init_depth=(1, 2)),
         "5 nodes, more than max_size=3"),
    ],
)
def test_bad_parameters_are_named(params, message):
    X, y = _x0x1_tanh(20, 11)
    with pytest.raises(ValueError, match=message):
        GPRegressor(generations=1, **params).fit(X, y)


def test_ctrl_c_leaves_a_usable_model(monkeypatch):
    import skgp_ehsi.gp.evolution as evolution

    original = evolution._record

    def interrupting(state, config, started):
        original(state, config, started)
        if state.n_generations == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(evolution, "_record", interrupting)
    X, y = _x0x1_tanh(100, 12)
    model = GPRegressor(population_size=30, generations=10, random_state=0)
    with pytest.warns(FitInterruptedWarning, match="interrupted"):
        model.fit(X, y)
    assert model.stop_reason_ == "interrupted" and model.n_generations_ == 2
    assert np.all(np.isfinite(model.predict(X)))


def test_verbose_prints_a_table(capsys):
    X, y = _x0x1_tanh(50, 13)
    GPRegressor(population_size=20, generations=2, random_state=0, verbose=1).fit(X, y)
    out = capsys.readouterr().out.splitlines()
    assert "best error" in out[0] and len(out) == 3


def test_zero_jobs_is_refused_by_the_parameter_table():
    X, y = _x0x1_tanh(50, 3)
    with pytest.raises(ValueError, match="'n_jobs' parameter"):
        GPRegressor(n_jobs=0, population_size=10, generations=1).fit(X, y)


def test_singularity_check_keeps_a_pole_between_the_samples_out_of_the_model():
    from skgp_ehsi.gp.intervals import is_bounded

    # 1 / x0 sampled away from 0 on both sides: the box of the inputs spans the pole.
    rng = np.random.default_rng(0)
    x0 = np.concatenate([rng.uniform(-2, -0.5, 50), rng.uniform(0.5, 2, 50)])
    X = np.column_stack([x0, rng.uniform(-1, 1, 100)])
    y = 1.0 / x0
    params = dict(population_size=200, generations=10, function_set=("add", "mul", "div"),
                  require_all_features=False, random_state=0)
    free = GPRegressor(singularity_check=False, **params).fit(X, y)
    checked = GPRegressor(**params).fit(X, y)
    box = X.min(axis=0), X.max(axis=0)
    assert free.score(X, y) > 0.999 and not is_bounded(free.program_, *box)
    assert is_bounded(checked.program_, *box)
    assert checked.pareto_front_["program"].map(lambda p: is_bounded(p, *box)).all()
    # The same in joblib worker processes, where the primitives arrive pickled.
    params |= {"n_runs": 2, "generations": 5}
    serial = GPRegressor(n_jobs=1, **params).fit(X, y)
    parallel = GPRegressor(n_jobs=2, **params).fit(X, y)
    assert parallel.expression_ == serial.expression_
    assert parallel.pareto_front_["program"].map(lambda p: is_bounded(p, *box)).all()
    # A warm start re-checks the archive under the current setting.
    parallel.set_params(warm_start=True, singularity_check=False, generations=6).fit(X, y)
    assert all(state.pareto.box is None for state in parallel._run_states)


def test_a_law_found_on_noisy_data_is_reported_without_noise_fitted_scaling():
    rng = np.random.default_rng(0)
    X = rng.uniform(-2, 2, (200, 3))
    law = X[:, 0] * X[:, 1]
    y = law + 0.1 * np.std(law) * rng.normal(size=200)
    model = GPRegressor(population_size=200, generations=15, random_state=0).fit(X, y)
    assert model.expression_ in ("x0 * x1", "x1 * x0")
    # The front keeps the programs as scored; a real offset and gain are kept.
    assert model.pareto_front_["expression"].str.contains(r"\+").all()
    row = model.pareto_front_[model.pareto_front_["selected"]]
    assert len(row) == 1 and row["expression"].iloc[0].endswith(("(x1 * x0)", "(x0 * x1)"))
    shifted = clone(model).fit(X, 3.0 + 2.0 * y)
    assert shifted.program_.n_constants == 2 and shifted.expression_.startswith("2.9")


def test_tournament_size_does_not_bound_a_roulette_population():
    X, y = _x0x1_tanh(20, 12)
    model = GPRegressor(population_size=5, generations=2, random_state=0).fit(X, y)
    assert model.n_generations_ == 2


@pytest.mark.parametrize("max_terms", [1, 4])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_reported_program_is_pruned_within_its_error_budget(seed, max_terms):
    # Pruning (skgp_ehsi.gp.pruning) may raise the selected program's training error by 1 %
    # of it at most, and each scaling term the data do not support may raise it by a factor
    # n^(1/n) at most (skgp_ehsi._common.scaling_terms); the refitted weights of a term model only
    # lower it. The report is never larger than the program.
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (300, 3))
    y = 1.5 * X[:, 0] - X[:, 1] * np.tanh(2 * X[:, 2]) + 0.3
    model = GPRegressor(population_size=200, generations=15, max_terms=max_terms,
                        random_state=seed).fit(X, y)
    selected = model.pareto_front_[model.pareto_front_["selected"]]["program"].iloc[0]
    reported_sse = np.sum((y - model.predict(X)) ** 2)
    selected_sse = np.sum((y - evaluate(selected, feature_rows(X))) ** 2)
    assert reported_sse <= selected_sse * 1.01 * y.size ** (2 / y.size) * (1 + 1e-12)
    assert model.program_.size <= selected.size


@pytest.mark.needs_numba
@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_constants_are_fitted_on_the_tape_of_the_engine(constant_fit_engines, engine):
    X = np.random.default_rng(0).uniform(-1, 1, (60, 2))
    GPRegressor(population_size=30, generations=3, engine=engine, random_state=0,
                const_optimization_share=0.5).fit(X, X[:, 0] * 0.3 + X[:, 1])
    assert constant_fit_engines == {engine}
