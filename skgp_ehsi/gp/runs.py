"""Several independent runs, the best kept: the paper's "several runs".

Each run gets its own child of one ``numpy.random.SeedSequence``, so the runs are independent and
the result does not depend on how they are spread over workers. With one run, the workers
score programs inside it instead.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
from joblib import Parallel, delayed
from threadpoolctl import threadpool_limits  # a dependency of scikit-learn

from .evolution import EvolutionConfig, RunState, evolve
from .parallel import FitData, Scorer
from .program import Program
from .scatter import task_argument

__all__ = ["ROUND_SECONDS", "best_run", "run_independent"]

#: Runs in parallel are advanced in rounds of about this many seconds (see _parallel_runs).
ROUND_SECONDS = 5.0


def _one_run(config, data, generator, seeds, state, callback, n_jobs, scorer_factory=Scorer,
             same_data=False):
    return evolve(
        config, data, generator, seeds=seeds, state=state, callback=callback, n_jobs=n_jobs,
        scorer_factory=scorer_factory, same_data=same_data,
    )


def run_independent(
    config: EvolutionConfig,
    data: FitData,
    seed: int,
    n_runs: int,
    *,
    seeds: Sequence[Program] = (),
    states: Sequence[RunState | None] | None = None,
    n_jobs: int | None = None,
    callback_factory: Callable[[int], Callable[[RunState], None] | None] | None = None,
    scorer_factory: Callable[..., Scorer] = Scorer,
) -> list[RunState]:
    """Run ``n_runs`` independent evolutions, continuing those whose state is given.

    ``scorer_factory`` is passed to :func:`evolve`; it must pickle for parallel runs.
    """
    # One BLAS thread in this process, as joblib gives each worker: the products and solves
    # of constant fitting are too small to gain from threads, whose spinning cost a serial
    # fit CPU time for nothing and, on a loaded machine, wall time too. Results do not change
    # (see lsq.levenberg_marquardt).
    with threadpool_limits(limits=1, user_api="blas"):
        results = _runs(config, data, seed, n_runs, seeds, states, n_jobs, callback_factory,
                        scorer_factory)
    for state in results:
        state.constant_fits = {}  # needed between rounds only; a kept model stays small
    return results


def _runs(config, data, seed, n_runs, seeds, states, n_jobs, callback_factory, scorer_factory):
    states = list(states or [])
    states += [None] * (n_runs - len(states))
    spawned = np.random.SeedSequence(seed).spawn(n_runs)
    generators = [
        state.rng if state is not None else np.random.default_rng(child)
        for state, child in zip(states, spawned, strict=True)
    ]
    callbacks = [callback_factory(k) if callback_factory else None for k in range(n_runs)]
    if n_runs == 1 or n_jobs in (None, 1):
        results = []
        for k in range(n_runs):
            try:
                results.append(
                    _one_run(
                        config, data, generators[k], seeds, states[k], callbacks[k], n_jobs,
                        scorer_factory,
                    )
                )
            except KeyboardInterrupt:
                if not results:
                    raise  # nothing found yet: nothing to keep
                break  # Ctrl-C before run k completed a generation
            if results[-1].interrupted:
                break
        # Ctrl-C: keep what the finished runs found, and the states of later runs a warm start
        # had already made; do not start the others.
        results += [state for state in states[len(results):] if state is not None]
        return results
    return _parallel_runs(config, data, generators, seeds, states, callbacks, n_jobs,
                          scorer_factory)


def _parallel_runs(config, data, generators, seeds, states, callbacks, n_jobs, scorer_factory):
    """The runs side by side, advanced in rounds of generations until each one stops.

    A Ctrl-C reaches the parent while the workers hold the runs, and joblib then drops them;
    between rounds the parent holds every run's state, so an interrupt loses only the round in
    flight. A run continued from its state is the run made in one go (the warm start's
    guarantee, constant fits included), so where the rounds end changes nothing in the result,
    and their length can follow the clock: one generation first, then about ``ROUND_SECONDS``
    each (every round costs a dispatch of the states and a wait for the slowest run).
    """
    shared = task_argument(data)  # on dask: broadcast once, not copied into every run
    step = 1
    active = list(range(len(states)))
    first_round = True
    while active:
        before = max(0 if states[k] is None else states[k].n_generations for k in active)
        started = time.perf_counter()
        # Every run's generation count after this round, capped at the goal.
        goals = [
            min(config.generations, (0 if states[k] is None else states[k].n_generations) + step)
            for k in active
        ]
        try:
            advanced = Parallel(n_jobs=n_jobs)(
                delayed(_one_run)(
                    replace(config, generations=goal), shared,
                    generators[k] if states[k] is None else states[k].rng, seeds, states[k],
                    callbacks[k], 1, scorer_factory, not first_round,
                )
                for k, goal in zip(active, goals, strict=True)
            )
            first_round = False
        except KeyboardInterrupt:
            kept = [state for state in states if state is not None]
            if not kept:
                raise  # nothing found yet: nothing to keep
            for k in active:  # the runs that were in flight
                if states[k] is not None:
                    states[k].interrupted, states[k].stop_reason = True, "interrupted"
            return kept
        for k, state in zip(active, advanced, strict=True):
            states[k] = state
        if any(state.interrupted for state in advanced):
            return list(states)  # the workers took the Ctrl-C themselves
        made = max(1, max(state.n_generations for state in advanced) - before)
        per_generation = (time.perf_counter() - started) / made
        step = max(1, int(ROUND_SECONDS / max(per_generation, 1e-9)))
        # A run stopped by its own rule (fitness threshold, no improvement) is done.
        active = [k for k in active
                  if states[k].n_generations < config.generations
                  and states[k].stop_reason == "generations"]
    return list(states)


def best_run(states: Sequence[RunState]) -> int:
    """Index of the run with the lowest best loss (the first among ties)."""
    return int(np.argmin([state.best_loss for state in states]))
