"""What ``verbose`` shows during a fit: a table row per generation, or a progress bar.

``verbose=1`` prints the table below; ``verbose=2`` (or more) shows one tqdm progress bar over
all generations of all runs, with the run, the best error so far and the time left. tqdm is an
optional dependency (``pip install "skgp_ehsi[progress]"``), imported only when a bar is asked
for. The library is quiet by default (``verbose=0``).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from .._extras import install_hint
from ..gp.evolution import RunState

__all__ = ["GenerationPrinter", "ProgressBar", "progress_reporter"]

Callback = Callable[[RunState], None]


class GenerationPrinter:
    """Prints one row per generation; one instance serves all runs of a fit."""

    HEADER = (
        f"{'run':>4} {'gen':>5} {'best error':>12} {'mean error':>12} {'median':>12} "
        f"{'size':>5} {'depth':>5} {'evals':>8} {'seconds':>8}"
    )

    def __init__(self, n_runs: int, generations: int, stream=None):
        self.n_runs = n_runs
        self.generations = generations
        self.stream = stream

    def for_run(self, run: int):
        return _RunPrinter(self, run)


class _RunPrinter:
    def __init__(self, parent: GenerationPrinter, run: int):
        self.parent = parent
        self.run = run

    def __call__(self, state: RunState) -> None:
        stream = self.parent.stream or sys.stdout
        row = state.history[-1]
        if row["generation"] == 0:
            print(GenerationPrinter.HEADER, file=stream)
        print(
            f"{self.run:>4} {row['generation']:>5} {row['best_error']:>12.5g} "
            f"{row['mean_error']:>12.5g} {row['median_error']:>12.5g} {row['best_size']:>5} "
            f"{row['best_depth']:>5} {row['evaluations']:>8} {row['elapsed_seconds']:>8.2f}",
            file=stream,
            flush=True,
        )


def _import_tqdm():
    try:
        from tqdm.auto import tqdm
    except ImportError as exc:
        raise ImportError(
            "verbose=2 shows a progress bar through the optional dependency tqdm: "
            f"{install_hint('progress')}; or use verbose=1 for a printed table."
        ) from exc
    return tqdm


class ProgressBar:
    """One tqdm bar over the ``n_runs * generations`` generations of a fit.

    The bar stands at ``run * generations + generations done in that run``, so a run that
    stops early (threshold, no improvement) makes the next one start at its own place and the
    time left stays an estimate for the full budget.

    Parameters
    ----------
    n_runs, generations : int
        Runs of the fit and the generation budget of each.
    stream : file-like, optional
        Where the bar is written; tqdm's default (stderr) when None.
    """

    def __init__(self, n_runs: int, generations: int, stream=None):
        tqdm = _import_tqdm()
        self.n_runs = n_runs
        self.generations = generations
        self.bar = tqdm(
            total=n_runs * generations, desc="GP fit", unit="gen", file=stream,
            dynamic_ncols=True, leave=True,
        )

    def for_run(self, run: int) -> Callback:
        return _RunBar(self, run)

    def update(self, run: int, state: RunState) -> None:
        position = run * self.generations + state.n_generations
        run_text = f"{run + 1}/{self.n_runs}" if self.n_runs > 1 else None
        postfix = {"run": run_text} if run_text else {}
        postfix["best error"] = f"{state.best_loss:.5g}"
        self.bar.set_postfix(postfix, refresh=False)
        self.bar.update(max(position - self.bar.n, 0))

    def close(self) -> None:
        if self.bar.n == 0:
            # Runs in worker processes update copies of the bar; mark the fit done here.
            self.bar.update(self.bar.total)
        self.bar.close()


class _RunBar:
    """The callback of one run; a no-op once pickled into a worker process."""

    def __init__(self, parent: ProgressBar | None, run: int):
        self.parent = parent
        self.run = run

    def __call__(self, state: RunState) -> None:
        if self.parent is not None:
            self.parent.update(self.run, state)

    def __getstate__(self):
        # A tqdm bar holds a terminal handle and a lock; a worker cannot draw the parent's bar.
        return {"parent": None, "run": self.run}


@contextmanager
def progress_reporter(
    verbose: int, n_runs: int, generations: int, stream=None
) -> Iterator[Callable[[int], Callback] | None]:
    """The per-run callback factory ``verbose`` asks for, closed when the fit ends.

    Yields None for ``verbose=0``, the table printer's for ``verbose=1`` and a
    :class:`ProgressBar`'s for ``verbose >= 2``.

    Examples
    --------
    >>> with progress_reporter(0, n_runs=1, generations=10) as report:
    ...     print(report)
    None
    """
    if not verbose:
        yield None
        return
    if verbose == 1:
        yield GenerationPrinter(n_runs, generations, stream).for_run
        return
    bar = ProgressBar(n_runs, generations, stream)
    try:
        yield bar.for_run
    finally:
        bar.close()
