"""Held-out free-run scores with their standard error, and the one-standard-error rule.

A held-out error is itself an estimate. Its standard error comes from the spread of the
error over contiguous blocks of the held-out samples (contiguous, because the errors of a free
run are correlated in time). Of the candidates whose errors the data cannot tell apart, the
rule takes the smallest. Both the main job (:mod:`skgp_ehsi.experiment`) and
:class:`~skgp_ehsi.GPSystemIdentifier` (``selection_rule="one_standard_error"``) rank their
candidates with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["HOLDOUT_BLOCKS", "HeldOutScore", "held_out_score", "select_order"]


#: Contiguous blocks of the held-out tail whose spread gives the standard error of its error.
HOLDOUT_BLOCKS = 5


@dataclass(frozen=True, eq=False)
class HeldOutScore:
    """A candidate's free-run error on the held-out tail, with its standard error.

    ``block_mse`` holds the mean squared error of each of ``HOLDOUT_BLOCKS`` contiguous blocks
    of the tail; ``rms`` is the RMS over the whole tail (``inf`` if the run diverged).
    """

    rms: float
    block_mse: np.ndarray

    @property
    def standard_error(self) -> float:
        """Standard error of the tail's mean squared error, from the spread of its blocks."""
        if not np.isfinite(self.rms) or self.block_mse.size < 2:
            return 0.0
        return float(np.std(self.block_mse, ddof=1) / np.sqrt(self.block_mse.size))

    @property
    def rms_limit(self) -> float:
        """The RMS error one standard error above this one: ``sqrt(rms^2 + standard_error)``."""
        return float(np.sqrt(self.rms**2 + self.standard_error))


def held_out_score(error: np.ndarray, n_blocks: int = HOLDOUT_BLOCKS) -> HeldOutScore:
    """:class:`HeldOutScore` of the free-run errors of the held-out tail."""
    rms = float(np.sqrt(np.mean(error**2)))
    if not np.isfinite(rms):
        return HeldOutScore(np.inf, np.full(n_blocks, np.inf))
    blocks = np.array_split(error, min(n_blocks, error.size))
    return HeldOutScore(rms, np.array([np.mean(block**2) for block in blocks]))


def select_order(scored: list[tuple[HeldOutScore, int]]) -> list[int]:
    """Order of the candidates ``(score, size)``: repeatedly the smallest of those whose
    held-out error is within one standard error of the best left.

    This is the one-standard-error rule of cross-validation (Breiman et al. 1984; Hastie,
    Tibshirani & Friedman, *Elements of Statistical Learning*, sec. 7.10): a held-out error is
    itself an estimate, and of the models it cannot tell apart the simplest is the safer bet
    outside the training range (lesson 5 of SYSID_NOTES). The standard error comes from the
    spread of the error over contiguous blocks of the tail. Ties in size go to the lower error.
    """
    left = list(range(len(scored)))
    order = []
    while left:
        best = min(left, key=lambda i: (scored[i][0].rms, scored[i][1]))
        best_score = scored[best][0]
        if np.isfinite(best_score.rms):
            near = [i for i in left if scored[i][0].rms <= best_score.rms_limit]
        else:
            near = left
        pick = min(near, key=lambda i: (scored[i][1], scored[i][0].rms))
        order.append(pick)
        left.remove(pick)
    return order
