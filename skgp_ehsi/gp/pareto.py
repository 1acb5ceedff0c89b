"""The archive of the best error at each complexity over a whole run, and its Pareto front."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .intervals import is_bounded
from .program import Program

__all__ = ["InputBox", "ParetoArchive"]

_ADMITTED_CACHE_SIZE = 10_000


@dataclass(frozen=True, eq=False)
class InputBox:
    """The range of every input seen in training; a program is admissible if interval
    arithmetic bounds its output on the box (:func:`~skgp_ehsi.gp.intervals.is_bounded`,
    compiled with ``engine="compiled"``: the same answer, faster)."""

    lows: np.ndarray
    highs: np.ndarray
    engine: str = "numpy"

    @classmethod
    def of_rows(cls, rows: np.ndarray, engine: str = "numpy") -> InputBox:
        """The box of feature rows (n_features, n_samples)."""
        return cls(np.min(rows, axis=1), np.max(rows, axis=1), engine)

    def widened(self, margins: Sequence[float]) -> InputBox:
        """The box with input ``i``'s range extended by ``margins[i]`` times itself on each
        side (a free run's states may leave the range they were measured in)."""
        extra = np.asarray(margins, dtype=float) * (self.highs - self.lows)
        return InputBox(self.lows - extra, self.highs + extra, self.engine)

    def admits(self, program: Program) -> bool:
        return is_bounded(program, self.lows, self.highs, self.engine)


class ParetoArchive:
    """For every complexity (program size) seen, the lowest-loss program of that size, unless a
    smaller program had a loss as low when it came (it is then dominated for good).

    With a ``box``, programs bounded on it are archived apart from the others: the front, and
    the model reported from it, has no pole inside the training range, unless no program
    of the run was bounded (then the front is that of the unbounded ones, and
    ``front_has_poles`` is True).

    Examples
    --------
    >>> from skgp_ehsi.gp.parse import parse
    >>> archive = ParetoArchive()
    >>> archive.update([parse("x0"), parse("x0 * x1"), parse("x0 + x1")],
    ...                np.array([1.0, 0.5, 2.0]), np.zeros(3), np.ones(3))
    >>> [(str(p), loss) for p, loss, _, _ in archive.front()]
    [('x0', 1.0), ('x0 * x1', 0.5)]
    """

    def __init__(self, box: InputBox | None = None) -> None:
        self.box = box
        self.best_by_size: dict[int, tuple[Program, float, float, float]] = {}
        self.with_poles_by_size: dict[int, tuple[Program, float, float, float]] = {}
        # An elite with a pole comes back every generation: check each program once.
        self._admitted: dict[Program, bool] = {}

    def update(
        self,
        programs: Sequence[Program],
        losses: np.ndarray,
        intercepts: np.ndarray,
        slopes: np.ndarray,
    ) -> None:
        losses = np.asarray(losses, dtype=float)
        sizes = np.fromiter((p.size for p in programs), dtype=np.int64, count=len(programs))
        # Slots only ever improve, so a program that does not beat its slot as the update
        # starts never will: one vectorised test leaves the loop a few programs a generation.
        slot_losses = np.full(int(sizes.max(initial=0)) + 1, np.inf)
        for size, (_, slot_loss, _, _) in self.best_by_size.items():
            if size < slot_losses.size:
                slot_losses[size] = slot_loss
        # A program no better than a smaller archived one is dominated, now and (slots only
        # improve) for good: it never reaches a front, so it is not archived, and its interval
        # check, the costly part of an update, is saved.
        smaller_best = np.concatenate([[np.inf], np.minimum.accumulate(slot_losses)[:-1]])
        with np.errstate(invalid="ignore"):
            contenders = np.flatnonzero(np.isfinite(losses) & (losses < slot_losses[sizes])
                                        & (losses < smaller_best[sizes]))
        for k in contenders.tolist():
            program, loss = programs[k], losses[k]
            entry = (program, float(loss), float(intercepts[k]), float(slopes[k]))
            current = self.best_by_size.get(program.size)
            if current is not None and loss >= current[1]:
                continue
            if any(size < program.size and slot[1] <= loss
                   for size, slot in self.best_by_size.items()):
                continue  # dominated by a program archived earlier in this update
            # The interval check runs only for a program that would take a slot (of the order
            # of a hundred per generation), once per program thanks to the cache.
            if self.box is None or self._admits(program):
                self.best_by_size[program.size] = entry
            elif not self.best_by_size:
                slot = self.with_poles_by_size.get(program.size)
                if slot is None or loss < slot[1]:
                    self.with_poles_by_size[program.size] = entry

    def __getstate__(self) -> dict:
        # The cache is rebuilt on demand; pickled run states (joblib, warm_start) stay small.
        state = self.__dict__.copy()
        state["_admitted"] = {}
        return state

    def with_box(self, box: InputBox | None) -> ParetoArchive:
        """This archive's entries under another box (a warm start on new data), re-checked."""
        archive = ParetoArchive(box)
        for slots in (self.best_by_size, self.with_poles_by_size):
            if slots:
                programs, losses, intercepts, slopes = zip(*slots.values(), strict=True)
                archive.update(programs, np.array(losses), np.array(intercepts),
                               np.array(slopes))
        return archive

    def _admits(self, program: Program) -> bool:
        admitted = self._admitted.get(program)
        if admitted is None:
            if len(self._admitted) >= _ADMITTED_CACHE_SIZE:
                self._admitted.clear()
            admitted = self._admitted[program] = self.box.admits(program)
        return admitted

    @property
    def front_has_poles(self) -> bool:
        """True if no bounded program was archived, so the front is of programs with poles."""
        return not self.best_by_size and bool(self.with_poles_by_size)

    def front(self) -> list[tuple[Program, float, float, float]]:
        """Non-dominated entries, by increasing size and strictly decreasing loss."""
        entries = self.with_poles_by_size if self.front_has_poles else self.best_by_size
        front, best = [], np.inf
        for size in sorted(entries):
            entry = entries[size]
            if entry[1] < best:
                front.append(entry)
                best = entry[1]
        return front
