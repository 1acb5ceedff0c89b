"""Scoring many programs, serially or in joblib batches: the work unit of a generation.

A batch is a list of programs scored (and optionally constant-optimised) in one worker call, so
that the per-task overhead of joblib is paid once per batch, not per program. Results come back
in order, and scoring is deterministic, so the outcome is the same for any ``n_jobs``.
"""

from __future__ import annotations

import itertools
import threading
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from joblib import Parallel, delayed

from .compiled import compilable
from .constants import optimize_constants
from .evaluate import Evaluator
from .fitness import Fitness, Target, score_block
from .program import Program
from .scatter import task_argument
from .terms import weigh_terms

__all__ = ["BasisOutputs", "FitData", "Scorer", "basis_evaluator", "n_workers", "programs_to_score",
           "refit_constants", "score_batch"]

# Below this many node-sample operations in one call, the scorer stays serial. A joblib call
# costs about 0.02 s plus about 9 ms per batch for every 4 MB of data (more on a loaded
# machine), the workers' first call about 1.5 s for starting them, and the serial engine does
# roughly 3e8 node-samples per second; so a call pays off from a few tenths of a second of
# serial work, and this keeps a margin: e.g. population 500 x size 40 x 10,000 samples. At the
# issue's 2,000 samples a parallel fit was 14x slower than serial with the old 2e6 (measured
# before the workers recognised the built-in metrics, when every batch took the slow path).
MIN_PARALLEL_WORK = 200_000_000
# Outputs scored together by score_block: large enough that numpy's per-call overhead is paid
# once for tens of programs at a few thousand samples, small enough to stay in the L2 cache.
BLOCK_BYTES = 1 << 19


@dataclass(frozen=True)
class FitData:
    """Training data in the layout evaluation reads."""

    rows: np.ndarray  # (n_features, n_samples), contiguous
    y: np.ndarray
    sample_weight: np.ndarray

    @property
    def n_samples(self) -> int:
        return int(self.y.size)


@dataclass(frozen=True)
class ScoreSettings:
    fitness: Fitness
    linear_scaling: bool
    max_nfev: int
    engine: str = "numpy"  # which interpreter evaluates the outputs: "numpy" or "compiled"
    # Above 1, programs are linear in their parameters over up to this many terms (gp.terms):
    # scoring returns each program rewritten with its least-squares weights.
    max_terms: int = 1
    # Which tape fits constants (gp.constants.optimize_constants): "numpy", or "compiled"
    # (gp.compiled.CompiledTape; programs with a custom primitive stay on numpy's).
    constant_fit_engine: str = "numpy"


def refit_constants(
    program: Program, data: FitData, settings: ScoreSettings, start: tuple[float, float]
) -> Program | None:
    """``program`` with its constants fitted one step ahead from scaling ``start``; None if
    the fit failed (the caller scores it as invalid)."""
    intercept, slope = start
    fitted = optimize_constants(
        program, data.rows, data.y, data.sample_weight, intercept, slope,
        settings.linear_scaling, settings.max_nfev, settings.constant_fit_engine,
    )
    return None if fitted is None else fitted[0]


def programs_to_score(
    programs: list[Program],
    data: FitData,
    settings: ScoreSettings,
    optimize: bool,
    starts: list[tuple[float, float]] | None,
) -> Iterator[tuple[Program, tuple | None]]:
    """Each program to score, its constants refitted first when ``optimize``, paired with
    None; or, where the refit failed, the program paired with its result as invalid."""
    for k, program in enumerate(programs):
        if optimize:
            fitted = refit_constants(program, data, settings, starts[k])
            if fitted is None:
                yield program, (program, np.nan, *starts[k])
                continue
            program = fitted
        yield program, None


def score_batch(
    programs: list[Program],
    data: FitData,
    settings: ScoreSettings,
    optimize: bool,
    starts: list[tuple[float, float]] | None = None,
) -> list[tuple[Program, float, float, float]]:
    """``(program, loss, intercept, slope)`` for each program; optimised constants if asked.

    One :class:`~skgp_ehsi.gp.evaluate.Evaluator` serves the whole batch, so its work buffers
    are allocated once. Outputs are gathered into blocks of rows that
    :func:`~skgp_ehsi.gp.fitness.score_block` scores together. A block and its two scratch
    arrays hold ``BLOCK_BYTES`` each, or one output each beyond 65,536 samples, so memory does
    not grow with the batch size.
    """
    if settings.max_terms > 1:
        return _score_term_batch(programs, data, settings, optimize, starts)
    evaluator = Evaluator(data.rows)
    # The compiled engine evaluates a whole block in one call; custom primitives stay numpy's.
    compiled = _compiled_evaluator(data.rows) if settings.engine == "compiled" else None
    target = Target(data.y, data.sample_weight)
    n_rows = max(1, BLOCK_BYTES // (8 * data.n_samples))
    block = np.empty((n_rows, data.n_samples))
    scratch = (np.empty_like(block), np.empty_like(block))
    results: list = []
    pending: list[tuple[int, Program]] = []  # (position in results, program) of block rows
    deferred: list[int] = []  # block rows the compiled engine fills at the flush

    def flush() -> None:
        if deferred:
            programs = [pending[k][1] for k in deferred]
            if len(deferred) == len(pending):  # every row compiled: written in place
                compiled.outputs_into(programs, block[: len(pending)])
            else:
                block[np.array(deferred)] = compiled.outputs_into(
                    programs, np.empty((len(deferred), data.n_samples)))
            deferred.clear()
        scores = score_block(
            block[: len(pending)], target, settings.fitness, settings.linear_scaling, scratch,
            compiled=compiled is not None,
        )
        for (position, program), score in zip(pending, scores, strict=True):
            results[position] = (program, *score)
        pending.clear()

    for program, failed in programs_to_score(programs, data, settings, optimize, starts):
        if failed is not None:
            results.append(failed)
            continue
        if compiled is not None and compilable(program.function_set):
            deferred.append(len(pending))
        else:
            with np.errstate(all="ignore"):
                output = evaluator.output_unguarded(program)
            block[len(pending)] = output
            evaluator.release(output)
        pending.append((len(results), program))
        results.append(None)
        if len(pending) == n_rows:
            flush()
    if pending:
        flush()
    return results


class BasisOutputs:
    """Evaluates lists of programs (the bases of term models) on fixed ``rows`` into a
    (k, n_samples) array, remembering the outputs of the bases it has seen.

    The bases of a population repeat from one program to the next (crossover swaps whole
    terms): 85 % of those scored in the first 12 generations of a default identifier fit of
    the hydraulic actuator record were repeats. Evaluation is deterministic, so an output read
    from memory is the very one evaluating again would give. The memory holds up to
    ``MEMORY_BYTES`` of outputs and is emptied when full. ``feature_scale`` is the features'
    part of :func:`gp.terms.data_scale`, computed once per data; ``compiled`` says whether
    the engine is the compiled one.
    """

    #: Outputs kept at most, in bytes: 2,000 bases of 1,000 samples.
    MEMORY_BYTES = 16 << 20

    def __init__(self, rows: np.ndarray, engine: str):
        self.rows = rows
        self._evaluator = Evaluator(rows)
        self._compiled = _compiled_evaluator(rows) if engine == "compiled" else None
        self.compiled = engine == "compiled"  # gp.terms finds the terms by its kernel too
        self._limit = max(1, self.MEMORY_BYTES // (8 * max(rows.shape[1], 1)))
        self._known: dict = {}
        self._function_set = None
        magnitudes = np.abs(np.asarray(rows))
        self.feature_scale = float(np.max(magnitudes[np.isfinite(magnitudes)], initial=0.0))

    def __call__(self, programs: list[Program]) -> np.ndarray:
        function_set = programs[0].function_set
        if function_set is not self._function_set or len(self._known) >= self._limit:
            self._known = {}
            self._function_set = function_set
        keys = [(p.codes.tobytes(), p.constants.tobytes())
                if p.function_set is function_set else None for p in programs]
        new = [k for k, key in enumerate(keys) if key is None or key not in self._known]
        block = np.empty((len(programs), self.rows.shape[1]))
        if new:
            fresh = self._evaluate([programs[k] for k in new])
            block[new] = fresh
            for k, output in zip(new, fresh, strict=True):
                if keys[k] is not None:
                    output.flags.writeable = False
                    self._known[keys[k]] = output
        evaluated = set(new)
        for k, key in enumerate(keys):
            if k not in evaluated:
                block[k] = self._known[key]
        return block

    def _evaluate(self, programs: list[Program]) -> np.ndarray:
        if self._compiled is not None and compilable(programs[0].function_set):
            return self._compiled.outputs_into(
                programs, np.empty((len(programs), self.rows.shape[1])))
        block = np.empty((len(programs), self.rows.shape[1]))
        for k, program in enumerate(programs):
            output = self._evaluator.output(program)
            block[k] = output
            self._evaluator.release(output)
        return block


# Per thread, because the evaluators' work buffers are not shared safely (a dask worker may
# score two batches of the same data in two threads); a few entries (at most 64 MB of
# remembered outputs in all), since a fit reads one or two data arrays at a time and nothing
# should accumulate across fits.
_PER_THREAD_LIMIT = 4
_BASES: dict[tuple, tuple] = {}
_COMPILED: dict[tuple, tuple] = {}
_CACHE_LOCK = threading.Lock()


def _for_this_thread(cache: dict, rows: np.ndarray, tag: str, make):
    """The object ``make()`` built for ``rows`` (and ``tag``) in this thread, built once."""
    key = (id(rows), tag, threading.get_ident())
    with _CACHE_LOCK:
        # The entry holds the array itself, so its id cannot be reused while it is there.
        owner, found = cache.get(key, (None, None))
    if owner is rows:
        return found
    # Built outside the lock: a BasisOutputs builds its compiled evaluator through here too.
    # Only this thread builds for this key.
    found = make()
    with _CACHE_LOCK:
        cache.pop(key, None)
        while len(cache) >= _PER_THREAD_LIMIT:
            cache.pop(next(iter(cache)))  # the oldest
        cache[key] = (rows, found)
    return found


def basis_evaluator(rows: np.ndarray, engine: str) -> BasisOutputs:
    """The :class:`BasisOutputs` of ``rows`` in this process and thread: the same one for the
    same data array, so that what it remembers serves every generation of a fit."""
    return _for_this_thread(_BASES, rows, engine, lambda: BasisOutputs(rows, engine))


def _score_term_batch(programs, data, settings, optimize, starts):
    """:func:`score_batch` for term models: each program comes back weighted (gp.terms)."""
    outputs = basis_evaluator(data.rows, settings.engine)
    results = []
    for program, failed in programs_to_score(programs, data, settings, optimize, starts):
        if failed is not None:
            results.append(failed)
            continue
        weighed = weigh_terms(program, settings.max_terms, outputs, data.y, data.sample_weight)
        if weighed is None or not np.all(np.isfinite(weighed[1])):
            results.append((program, np.inf, 0.0, 1.0))
            continue
        weighted, prediction = weighed
        loss = settings.fitness.loss(data.y, prediction, data.sample_weight)
        results.append((weighted, loss if np.isfinite(loss) else np.inf, 0.0, 1.0))
    return results


def _compiled_evaluator(rows: np.ndarray):
    """One compiled evaluator per data array of this thread (its stack is reused)."""
    from .compiled import CompiledEvaluator

    return _for_this_thread(_COMPILED, rows, "compiled", lambda: CompiledEvaluator(rows))


def n_workers(n_jobs: int | None) -> int:
    """The joblib workers ``n_jobs`` stands for (1 for None)."""
    if n_jobs is None or n_jobs == 1:
        return 1
    from joblib import effective_n_jobs

    return effective_n_jobs(n_jobs)


class Scorer:
    """Scores lists of programs on fixed data, with ``n_jobs`` joblib workers when it pays."""

    def __init__(self, data: FitData, settings: ScoreSettings, n_jobs: int | None = None):
        self.data = data
        self.settings = settings
        self.n_jobs = n_jobs

    def __call__(
        self,
        programs: list[Program],
        optimize: bool = False,
        starts: list[tuple[float, float]] | None = None,
    ) -> list[tuple[Program, float, float, float]]:
        workers = n_workers(self.n_jobs)
        work = sum(p.size for p in programs) * self.data.n_samples
        if optimize:
            work *= self.settings.max_nfev
        if workers == 1 or len(programs) < 2 * workers or work < MIN_PARALLEL_WORK:
            return score_batch(programs, self.data, self.settings, optimize, starts)
        # A new Parallel per call (loky keeps its worker processes between calls anyway): a
        # reused instance remembers the memmaps of large arrays from its previous call, whose
        # files it has already deleted, and the workers then fail to load the data. No
        # memmapping either (max_nbytes=None): deleting a call's memmap folder waited about 1 s
        # for the workers to let go of the files, every generation; pickling the data with
        # each batch costs far less.
        parallel = Parallel(n_jobs=self.n_jobs, max_nbytes=None)
        # Every batch carries a copy of the data (about 9 ms per 4 MB to pickle and send), so
        # there are only two batches per worker, cut where the node counts, which set the
        # cost, are even.
        n_batches = min(len(programs), 2 * workers)
        sizes = np.cumsum([p.size for p in programs])
        cuts = np.searchsorted(sizes, sizes[-1] * np.arange(1, n_batches) / n_batches)
        bounds = [0, *sorted(set((cuts + 1).tolist()) - {0, len(programs)}), len(programs)]
        data = task_argument(self.data)  # on dask: broadcast once per fit, then a future
        batches = parallel(
            delayed(score_batch)(
                programs[lo:hi], data, self.settings, optimize,
                None if starts is None else starts[lo:hi],
            )
            for lo, hi in itertools.pairwise(bounds)
            if hi > lo
        )
        return [result for batch in batches for result in batch]
