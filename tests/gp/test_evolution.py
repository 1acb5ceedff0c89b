import itertools

import numpy as np

from skgp_ehsi.gp.evaluate import feature_rows
from skgp_ehsi.gp.evolution import EvolutionConfig, evolve
from skgp_ehsi.gp.fitness import BUILTIN_METRICS
from skgp_ehsi.gp.parallel import FitData
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.runs import best_run, run_independent

FS = FunctionSet.from_names(["add", "sub", "mul", "div", "tanh"])


def _data(n=300, seed=0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (n, 3))
    y = X[:, 0] * X[:, 1] + np.tanh(X[:, 2])
    return FitData(feature_rows(X), y, np.ones(n))


def _config(**changes):
    settings = dict(function_set=FS, n_features=3, fitness=BUILTIN_METRICS["sse"],
                    population_size=60, generations=8, init_depth=(3, 5))
    settings.update(changes)
    return EvolutionConfig(**settings)


def test_history_and_best_ever_are_monotone():
    state = evolve(_config(), _data(), np.random.default_rng(0))
    best_ever = [row["best_ever_error"] for row in state.history]
    assert len(state.history) == 8 and state.stop_reason == "generations"
    assert all(b <= a for a, b in itertools.pairwise(best_ever))
    assert state.best_loss == best_ever[-1]
    evaluations = [row["evaluations"] for row in state.history]
    assert all(b > a for a, b in itertools.pairwise(evaluations))


def test_elites_survive_unchanged():
    seen = []
    evolve(_config(generations=3), _data(), np.random.default_rng(1),
           callback=lambda s: seen.append((list(s.programs), s.losses.copy())))
    (programs0, losses0), (programs1, _) = seen[0], seen[1]
    n_elite = 12  # 20 % of 60
    best = np.argsort(losses0, kind="stable")[:n_elite]
    assert [programs1[k] for k in range(n_elite)] == [programs0[i] for i in best]


def test_fitness_threshold_stops_early():
    # A seeded near-solution whose constant the optimiser fixes: the threshold is reachable
    # whatever path the search takes, so the test is about stopping, not about search luck.
    near = parse("x0 * x1 + tanh(0.5 * x2)", ["x0", "x1", "x2"], FS)
    state = evolve(_config(generations=100, fitness_threshold=1e-6), _data(),
                   np.random.default_rng(2), seeds=[near])
    assert state.stop_reason == "fitness_threshold"
    assert state.best_loss <= 1e-6 and state.n_generations < 100


def test_convergence_stops_early():
    state = evolve(_config(generations=200, n_iter_no_change=3, population_size=20),
                   _data(), np.random.default_rng(3))
    assert state.stop_reason in {"n_iter_no_change", "fitness_threshold"}
    assert state.n_generations < 200


def test_seeded_prior_knowledge_is_used():
    seed = parse("x0 * x1 + tanh(x2)", function_set=FS)
    state = evolve(_config(generations=1), _data(), np.random.default_rng(4), seeds=[seed])
    assert state.programs[0] == seed
    assert state.best_loss < 1e-20


def test_invalid_programs_never_win():
    # Every program divides by an exactly-zero input: protected, but exp-like blow-ups are not.
    rng = np.random.default_rng(5)
    X = np.column_stack([rng.uniform(-1, 1, 100), np.full(100, 1e200), rng.uniform(-1, 1, 100)])
    data = FitData(feature_rows(X), X[:, 0] + X[:, 2], np.ones(100))
    state = evolve(_config(generations=4), data, rng)
    assert np.isfinite(state.best_loss)
    assert all(np.isfinite(row["best_error"]) for row in state.history)


def test_warm_start_continues_the_same_population():
    config = _config(generations=4)
    state = evolve(config, _data(), np.random.default_rng(6))
    longer = _config(generations=7)
    state = evolve(longer, _data(), state.rng, state=state)
    assert state.n_generations == 7
    fresh = evolve(longer, _data(), np.random.default_rng(6))
    assert [r["best_error"] for r in fresh.history] == [r["best_error"] for r in state.history]


def test_independent_runs_are_reproducible_and_best_is_kept():
    runs = run_independent(_config(generations=3), _data(), seed=7, n_runs=3)
    again = run_independent(_config(generations=3), _data(), seed=7, n_runs=3)
    assert [r.best_loss for r in runs] == [r.best_loss for r in again]
    assert len({r.best_loss for r in runs}) > 1  # the runs really differ
    assert runs[best_run(runs)].best_loss == min(r.best_loss for r in runs)


def test_interrupt_keeps_the_best_so_far():
    calls = []

    def interrupt(state):
        calls.append(state.n_generations)
        if state.n_generations == 3:
            raise KeyboardInterrupt

    state = evolve(_config(generations=10), _data(), np.random.default_rng(8), callback=interrupt)
    assert state.interrupted and state.stop_reason == "interrupted"
    assert state.n_generations == 3 and np.isfinite(state.best_loss)


def test_score_cache_returns_what_scoring_again_would(monkeypatch):
    # Same seed with the caches emptied before every use: the run must not change at all.
    from skgp_ehsi.gp import evolution

    cached = evolve(_config(generations=6), _data(), np.random.default_rng(9))
    monkeypatch.setattr(evolution._Generation, "_CACHE_GENERATIONS", 0)
    fresh = evolve(_config(generations=6), _data(), np.random.default_rng(9))
    assert str(cached.best_program) == str(fresh.best_program)
    # Everything but the work done: a cached constant fit costs no evaluations.
    skip = {"elapsed_seconds", "evaluations"}
    keep = [{k: v for k, v in row.items() if k not in skip} for row in cached.history]
    again = [{k: v for k, v in row.items() if k not in skip} for row in fresh.history]
    assert keep == again
    assert cached.evaluations <= fresh.evaluations


def test_box_margins_widen_the_box_the_front_is_checked_on():
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(0.5, 1.0, 200), rng.uniform(-1, 1, 200),
                         rng.uniform(-1, 1, 200)])
    data = FitData(feature_rows(X), X[:, 1] / X[:, 0], np.ones(200))
    pole = parse("x1 / x0")  # bounded while x0 stays in [0.5, 1]
    small = {"population_size": 30, "generations": 2}
    narrow = evolve(_config(**small), data, np.random.default_rng(1), seeds=[pole])
    wide = evolve(_config(**small, box_margins=(2.0, 0.0, 0.0)), data,
                  np.random.default_rng(1), seeds=[pole])
    assert narrow.pareto.box.admits(pole) and not wide.pareto.box.admits(pole)
    assert all(wide.pareto.box.admits(p) for p, *_ in wide.pareto.front())
    np.testing.assert_allclose(wide.pareto.box.lows, [X[:, 0].min() - 2 * np.ptp(X[:, 0]),
                                                      X[:, 1].min(), X[:, 2].min()])
