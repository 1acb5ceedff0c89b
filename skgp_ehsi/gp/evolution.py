"""The generation loop of one run: breed, score, keep the best, record, stop.

One generation: the best ``elitism`` share passes unchanged (with its cached fitness); the rest
are children of parents chosen by roulette wheel or tournament, each made by crossover, subtree,
hoist or point mutation, or plain reproduction according to the operator probabilities. The
best-scoring share of the new, not yet optimised programs then get their constants fitted.
A run stops after ``generations`` populations, once the best loss reaches
``fitness_threshold``, or after ``n_iter_no_change`` generations without an improvement larger
than ``tol``. All randomness comes from the one ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from .compiled_variation import CompiledCrossovers
from .fitness import Fitness
from .init import TerminalSpec, initial_population
from .parallel import FitData, Scorer, ScoreSettings
from .pareto import InputBox, ParetoArchive
from .primitives import FunctionSet
from .program import Program
from .selection import elite_indices, roulette_probabilities, select_roulette, select_tournament
from .variation import crossover, hoist_mutation, point_mutation, subtree_mutation

__all__ = ["EvolutionConfig", "RunState", "evolve"]


@dataclass(frozen=True)
class EvolutionConfig:
    """Settings of one run; the estimator validates them before building this."""

    function_set: FunctionSet
    n_features: int
    fitness: Fitness
    population_size: int = 500
    generations: int = 50
    init_depth: tuple[int, int] = (3, 10)
    max_depth: int = 20
    max_size: int | None = None
    const_range: tuple[float, float] | None = (-1.0, 1.0)
    require_all_features: bool = True
    elitism: float = 0.2
    selection: str = "roulette"
    tournament_size: int = 7
    p_crossover: float = 0.9
    p_subtree_mutation: float = 0.02
    p_hoist_mutation: float = 0.0
    p_point_mutation: float = 0.0
    p_point_replace: float = 0.05
    parsimony_coefficient: float = 0.0
    linear_scaling: bool = True
    constant_optimization_share: float = 0.1
    constant_optimization_max_nfev: int = 20
    fitness_threshold: float | None = None
    n_iter_no_change: int | None = None
    tol: float = 0.0
    singularity_check: bool = True
    engine: str = "numpy"  # "numpy" or "compiled" (gp.compiled, for one-step scoring)
    max_terms: int = 1  # above 1: linear-in-parameters models over that many terms (gp.terms)
    constant_fit_engine: str = "numpy"  # the tape that fits constants (gp.parallel.ScoreSettings)
    # Per feature, how far (times its training range, on each side) the singularity check's
    # box reaches beyond the training range; empty: the training box.
    box_margins: tuple[float, ...] = ()

    @property
    def terminals(self) -> TerminalSpec:
        return TerminalSpec(self.n_features, self.const_range)

    @property
    def score_settings(self) -> ScoreSettings:
        return ScoreSettings(
            self.fitness, self.linear_scaling, self.constant_optimization_max_nfev, self.engine,
            self.max_terms, self.constant_fit_engine,
        )


@dataclass
class RunState:
    """Everything a run needs to continue (``warm_start``) and everything it found."""

    rng: np.random.Generator
    programs: list[Program]
    losses: np.ndarray
    intercepts: np.ndarray
    slopes: np.ndarray
    optimized: np.ndarray
    best_program: Program
    best_loss: float
    best_intercept: float
    best_slope: float
    pareto: ParetoArchive
    history: list[dict] = field(default_factory=list)
    evaluations: int = 0
    elapsed: float = 0.0
    stalled: int = 0
    stop_reason: str = ""
    interrupted: bool = False
    # Constant fits by program, kept between the rounds of a run continued on the same data
    # (parallel runs): the evaluations they save are counted, so the count, like the model,
    # must not depend on where a run was cut. See ``evolve(same_data=...)``.
    constant_fits: dict = field(default_factory=dict, repr=False)

    @property
    def n_generations(self) -> int:
        return len(self.history)


def _penalised(losses: np.ndarray, programs: Sequence[Program], coefficient: float) -> np.ndarray:
    if coefficient == 0:
        return losses
    sizes = np.fromiter((p.size for p in programs), dtype=float, count=len(programs))
    return losses + coefficient * sizes


class _Generation:
    """Scoring of a population in place, shared by the first and every later generation.

    Scores and constant fits are cached by program (codes and constants, the program's
    identity): crossover and mutation often rebuild a program already scored, and scoring is
    deterministic, so a cached result is exactly what scoring again would return, whatever
    ``n_jobs``. The caches hold numbers and programs only (no outputs) and are cleared when
    they pass ``_CACHE_GENERATIONS`` populations' worth of entries.
    """

    _CACHE_GENERATIONS = 20

    def __init__(self, config: EvolutionConfig, scorer: Scorer):
        self.config = config
        self.scorer = scorer
        self._scores: dict = {}
        self._limit = self._CACHE_GENERATIONS * max(config.population_size, 1)

    def _trim(self, cache: dict) -> dict:
        # Cleared between uses only, never while a generation reads it.
        if len(cache) >= self._limit:
            cache.clear()
        return cache

    def score(self, state: RunState, indices: np.ndarray) -> None:
        if indices.size == 0:
            return
        scores = self._trim(self._scores)
        programs = [state.programs[i] for i in indices.tolist()]
        todo = list(dict.fromkeys(p for p in programs if p not in scores))
        results = self.scorer(todo) if todo else []
        for program, (scored, loss, intercept, slope) in zip(todo, results, strict=True):
            scores[program] = (scored, loss, intercept, slope)
            # A term model comes back rewritten with its weights (gp.terms); scoring that
            # rewrite again gives the same weights, so it shares the entry.
            scores.setdefault(scored, scores[program])
        entries = [scores[p] for p in programs]
        for i, entry in zip(indices.tolist(), entries, strict=True):
            state.programs[i] = entry[0]
        values = np.array([entry[1:] for entry in entries], dtype=float).reshape(-1, 3)
        state.losses[indices], state.intercepts[indices], state.slopes[indices] = values.T
        state.evaluations += indices.size

    def optimise_constants(self, state: RunState, candidates: np.ndarray) -> None:
        config = self.config
        n_best = int(np.ceil(config.constant_optimization_share * config.population_size))
        if n_best == 0 or candidates.size == 0:
            return
        with_constants = [i for i in candidates if state.programs[i].n_constants]
        if not with_constants:
            return
        order = np.argsort(state.losses[with_constants], kind="stable")[:n_best]
        chosen = np.asarray(with_constants)[order]
        chosen = chosen[np.isfinite(state.losses[chosen])]
        fits = self._trim(state.constant_fits)
        todo, first_of = [], {}
        for i in chosen:
            program = state.programs[i]
            if program not in fits and program not in first_of:
                first_of[program] = len(todo)
                todo.append(i)
        starts = [(state.intercepts[i], state.slopes[i]) for i in todo]
        results = (
            self.scorer([state.programs[i] for i in todo], optimize=True, starts=starts)
            if todo else []
        )
        for i, result in zip(todo, results, strict=True):
            fits[state.programs[i]] = result
        for i in chosen:
            program, loss, intercept, slope = fits[state.programs[i]]
            state.optimized[i] = True
            # Lamarckian: the fitted constants replace the old ones only if the loss improved.
            if np.isfinite(loss) and loss < state.losses[i]:
                state.programs[i] = program
                state.losses[i], state.intercepts[i], state.slopes[i] = loss, intercept, slope
        state.evaluations += config.constant_optimization_max_nfev * len(todo)


def _record(state: RunState, config: EvolutionConfig, started: float) -> None:
    losses = state.losses
    finite = np.isfinite(losses)
    best = int(np.argmin(losses)) if finite.any() else 0
    loss = float(losses[best])
    # The best ever is kept by raw loss; ties go to the smaller program.
    candidate = state.programs[best]
    if loss < state.best_loss or (
        loss == state.best_loss and candidate.size < state.best_program.size
    ):
        improvement = state.best_loss - loss
        state.best_program, state.best_loss = candidate, loss
        state.best_intercept, state.best_slope = float(state.intercepts[best]), float(
            state.slopes[best]
        )
        state.stalled = 0 if improvement > config.tol else state.stalled + 1
    else:
        state.stalled += 1
    state.pareto.update(state.programs, losses, state.intercepts, state.slopes)
    sizes = np.fromiter((p.size for p in state.programs), dtype=float)
    state.elapsed += time.perf_counter() - started
    state.history.append(
        {
            "generation": len(state.history),
            "best_error": loss,
            "best_ever_error": state.best_loss,
            "mean_error": float(losses[finite].mean()) if finite.any() else np.inf,
            "median_error": float(np.median(losses[finite])) if finite.any() else np.inf,
            "best_size": candidate.size,
            "best_depth": candidate.depth,
            "mean_size": float(sizes.mean()),
            "n_invalid": int((~finite).sum()),
            "evaluations": state.evaluations,
            "elapsed_seconds": state.elapsed,
        }
    )


def _initial_state(
    config: EvolutionConfig, rng: np.random.Generator, seeds: Sequence[Program], data: FitData
) -> RunState:
    programs = initial_population(
        rng, config.population_size, config.init_depth, config.function_set,
        config.terminals, config.require_all_features, seeds, config.max_depth,
        compiled=config.engine == "compiled",
    )
    n = len(programs)
    return RunState(
        rng=rng,
        programs=programs,
        losses=np.full(n, np.inf),
        intercepts=np.zeros(n),
        slopes=np.ones(n),
        optimized=np.zeros(n, dtype=bool),
        best_program=programs[0],
        best_loss=np.inf,
        best_intercept=0.0,
        best_slope=1.0,
        pareto=ParetoArchive(_input_box(config, data)),
    )


def _input_box(config: EvolutionConfig, data: FitData) -> InputBox | None:
    if not config.singularity_check:
        return None
    box = InputBox.of_rows(data.rows, config.engine)
    return box.widened(config.box_margins) if config.box_margins else box


def _child(rng: np.random.Generator, config: EvolutionConfig, programs: list[Program],
           parents: np.ndarray, k: int, operation: int) -> Program:
    """Child ``k``, made by the operation drawn for it (its first parent if unchanged)."""
    parent = programs[parents[2 * k]]
    if operation == 0:
        return crossover(rng, parent, programs[parents[2 * k + 1]], config.max_depth,
                         max_size=config.max_size)
    if operation == 1:
        return subtree_mutation(rng, parent, config.function_set, config.terminals,
                                config.max_depth, max_size=config.max_size)
    if operation == 2:
        return hoist_mutation(rng, parent)
    if operation == 3:
        return point_mutation(rng, parent, config.terminals, config.p_point_replace)
    return parent


def _children(rng: np.random.Generator, config: EvolutionConfig, programs: list[Program],
              parents: np.ndarray, operations: np.ndarray) -> list[Program]:
    """Every child, in order. On the compiled engine the crossovers and copies are made in
    compiled stretches and each mutation in Python between them, so the draws keep their
    order and the children are the numpy engine's."""
    n_children = operations.size
    if config.engine != "compiled":
        return [_child(rng, config, programs, parents, k, operations[k])
                for k in range(n_children)]
    compiled = CompiledCrossovers(programs, parents, operations, config.max_depth,
                                  config.max_size)
    children: list[Program] = []
    k = 0
    while k < n_children:
        stop = compiled.make(rng, k)
        children.extend(compiled.children(k, stop))
        if stop < n_children:
            children.append(_child(rng, config, programs, parents, stop, operations[stop]))
            compiled.skip(stop)
            stop += 1
        k = stop
    return children


def _breed(state: RunState, config: EvolutionConfig) -> np.ndarray:
    """Replace the population by the next one; return the indices that need scoring."""
    rng = state.rng
    n = config.population_size
    penalised = _penalised(state.losses, state.programs, config.parsimony_coefficient)
    n_elite = round(config.elitism * n)
    elites = elite_indices(penalised, n_elite)
    n_children = n - n_elite
    if config.selection == "roulette":
        probabilities = roulette_probabilities(penalised)
        parents = select_roulette(rng, probabilities, 2 * n_children)
    else:
        parents = select_tournament(rng, penalised, 2 * n_children, config.tournament_size)
    thresholds = np.cumsum(
        [config.p_crossover, config.p_subtree_mutation, config.p_hoist_mutation,
         config.p_point_mutation]
    )
    operators = np.searchsorted(thresholds, rng.random(n_children), side="right")

    children = _children(rng, config, state.programs, parents, operators)
    programs = [state.programs[i] for i in elites] + children
    # Index in the old population of each program carried unchanged, -1 for a new child.
    carried = list(elites) + [parents[2 * k] if child is state.programs[parents[2 * k]] else -1
                              for k, child in enumerate(children)]
    carried = np.asarray(carried)
    keep = carried >= 0
    source = carried[keep]
    losses, intercepts, slopes = (np.full(n, np.inf), np.zeros(n), np.ones(n))
    optimized = np.zeros(n, dtype=bool)
    losses[keep], intercepts[keep] = state.losses[source], state.intercepts[source]
    slopes[keep], optimized[keep] = state.slopes[source], state.optimized[source]
    state.programs, state.losses, state.intercepts = programs, losses, intercepts
    state.slopes, state.optimized = slopes, optimized
    return np.flatnonzero(~keep)


def _should_stop(state: RunState, config: EvolutionConfig) -> str:
    if state.n_generations >= config.generations:
        return "generations"
    if config.fitness_threshold is not None and state.best_loss <= config.fitness_threshold:
        return "fitness_threshold"
    if config.n_iter_no_change is not None and state.stalled >= config.n_iter_no_change:
        return "n_iter_no_change"
    return ""


def evolve(
    config: EvolutionConfig,
    data: FitData,
    rng: np.random.Generator,
    *,
    seeds: Sequence[Program] = (),
    state: RunState | None = None,
    n_jobs: int | None = None,
    callback: Callable[[RunState], None] | None = None,
    scorer_factory: Callable[..., Scorer] = Scorer,
    same_data: bool = False,
) -> RunState:
    """Run (or, given ``state``, continue) one evolution until a stopping rule fires.

    A continued run forgets its constant fits (the data or the scorer may be new) unless
    ``same_data`` says they are the ones it was run on so far.

    ``scorer_factory(data, config.score_settings, n_jobs)`` builds what scores programs: the
    one-step :class:`Scorer` by default, or any object with its call signature, such as
    :class:`~skgp_ehsi.gp.simulation_scoring.SimulationScorer`.

    A ``KeyboardInterrupt`` ends the run after the last complete generation; the returned
    state has ``interrupted=True`` and still holds the best program found.
    """
    generation = _Generation(config, scorer_factory(data, config.score_settings, n_jobs))
    try:
        if state is None:
            started = time.perf_counter()
            state = _initial_state(config, rng, seeds, data)
            everyone = np.arange(len(state.programs))
            generation.score(state, everyone)
            generation.optimise_constants(state, everyone)
            _record(state, config, started)
            if callback is not None:
                callback(state)
        else:
            if not same_data:
                state.constant_fits = {}
            # A warm start may bring new data or a new singularity_check: re-check the archive.
            state.pareto = state.pareto.with_box(_input_box(config, data))
        state.stop_reason, state.interrupted = "", False  # a warm start resumes an interrupt
        while not (reason := _should_stop(state, config)):
            started = time.perf_counter()
            snapshot = (state.programs, state.losses, state.intercepts, state.slopes,
                        state.optimized, state.evaluations)
            try:
                new = _breed(state, config)
                generation.score(state, new)
                generation.optimise_constants(state, new)
            except KeyboardInterrupt:
                # Roll back the half-made generation so the state stays consistent.
                (state.programs, state.losses, state.intercepts, state.slopes,
                 state.optimized, state.evaluations) = snapshot
                raise
            _record(state, config, started)
            if callback is not None:
                callback(state)
        state.stop_reason = reason
    except KeyboardInterrupt:
        if state is None or not state.history:
            raise
        state.interrupted = True
        state.stop_reason = "interrupted"
    return state
