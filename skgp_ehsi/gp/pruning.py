"""Pruning of the subtrees of a reported program that do not earn their place.

:func:`~skgp_ehsi.gp.simplify.simplify` removes only what changes no output bit, so evolution's
near-dead weight stays: ``x1 / -1.05896e+111`` beside ``tanh(x2)``, ``(x1 + -0.0244778)`` where
``x1`` alone does as well once the offset is refitted. :func:`prune_subtrees` tries, at every
node, two kinds of replacement, and keeps one when the training error barely moves:

- the subtree becomes a constant, its weighted mean on the data;
- the subtree becomes one of its children (a hoist: ``x1 + c`` becomes ``x1``).

"Barely" is a budget for the weighted sum of squared errors, with the linear scaling ``a + b
f`` refitted by least squares after each replacement: summed over all replacements, it may rise
over the unpruned program's by at most ``tolerance`` times the sum of squares of ``y`` about
its mean (a training R² lower by at most ``tolerance``, the budget of the terms of a
linear-in-parameters model, :data:`~skgp_ehsi.gp.terms.PRUNE_TOLERANCE`), and by at most
``relative_tolerance`` times the unpruned program's own error. The second bound matters for
near-exact fits: a term worth 1e-6 of the variance is noise on most data, but not when the
model's error is 1e-7 of it. Larger subtrees are tried first (prefix order), so one
replacement can remove a whole branch. Chains of constants are then merged
(:func:`~skgp_ehsi.gp.simplify.merge_constants`: ``2.2e24 * x / -2.3e23`` becomes ``-9.52 *
x``), within the same budget.

Each candidate is evaluated whole, so the cost grows with the square of the program's size
(times the samples): small for programs within the default ``max_size`` of
:class:`~skgp_ehsi.GPRegressor` (50 nodes), large for programs of hundreds of nodes.
"""

from __future__ import annotations

import numpy as np

from .evaluate import evaluate
from .fitness import BUILTIN_METRICS, score_output
from .program import CONSTANT, Program
from .simplify import merge_constants, simplify
from .terms import PRUNE_TOLERANCE

__all__ = ["RELATIVE_PRUNE_TOLERANCE", "prune_subtrees"]

#: Share of a program's own training error by which pruning may raise it.
RELATIVE_PRUNE_TOLERANCE = 0.01

_MAX_PASSES = 4
_SSE = BUILTIN_METRICS["sse"]


def prune_subtrees(
    program: Program,
    rows: np.ndarray,
    y: np.ndarray,
    sample_weight: np.ndarray,
    linear_scaling: bool,
    tolerance: float = PRUNE_TOLERANCE,
    relative_tolerance: float = RELATIVE_PRUNE_TOLERANCE,
) -> Program:
    """``program`` pruned (see the module) and simplified.

    Parameters
    ----------
    program : Program
        The program as scored, without its scaling terms.
    rows : ndarray of shape (n_features, n_samples)
        Inputs (see :func:`~skgp_ehsi.gp.evaluate.feature_rows`).
    y, sample_weight : ndarray of shape (n_samples,)
        Target and weights.
    linear_scaling : bool
        The error is that of ``a + b f`` with least-squares ``a, b``; otherwise that of ``f``.
    tolerance : float, default=PRUNE_TOLERANCE
        The error rise allowed in all, as a share of the sum of squares of ``y`` about its mean.
    relative_tolerance : float, default=RELATIVE_PRUNE_TOLERANCE
        The error rise allowed in all, as a share of the unpruned program's error.

    Returns
    -------
    Program
        Never larger than the given one (a division by a constant may become a product of
        the same size); the given one itself when nothing changed.

    Examples
    --------
    >>> import numpy as np
    >>> from skgp_ehsi.gp.parse import parse
    >>> rows = np.random.default_rng(0).uniform(-2, 2, (2, 300))
    >>> y = 2 * rows[0] + np.tanh(rows[1])
    >>> bloated = parse("x0 + 0.5 * tanh(x1 + x0 / -1e111) + (x1 + 3.0) * 1e-12")
    >>> str(prune_subtrees(bloated, rows, y, np.ones(300), linear_scaling=True))
    'x0 + 0.5 * tanh(x1)'
    """
    score = _Scorer(rows, y, sample_weight, linear_scaling)
    start_error = score(evaluate(program, rows))
    if not np.isfinite(start_error):
        return program
    budget = start_error + min(tolerance * score.total_sum_of_squares,
                               relative_tolerance * start_error)
    pruned = program
    for _ in range(_MAX_PASSES):
        candidate = simplify(_prune_pass(pruned, rows, score, budget))
        merged = simplify(merge_constants(candidate))
        if merged is not candidate and score(evaluate(merged, rows)) <= budget:
            candidate = merged
        if candidate == pruned:
            break
        pruned = candidate
    return program if pruned == program else pruned


class _Scorer:
    """The weighted sum of squared errors of a program's output, scaling refitted."""

    def __init__(self, rows, y, sample_weight, linear_scaling: bool):
        self.y, self.w, self.linear_scaling = y, sample_weight, linear_scaling
        self.total_weight = float(np.sum(sample_weight))
        mean_y = float(np.sum(sample_weight * y)) / self.total_weight
        self.total_sum_of_squares = float(np.sum(sample_weight * (y - mean_y) ** 2))

    def __call__(self, output: np.ndarray) -> float:
        """The error; inf for a non-finite output."""
        return score_output(output, self.y, self.w, _SSE, self.linear_scaling)[0]


def _prune_pass(program: Program, rows: np.ndarray, score: _Scorer, budget: float) -> Program:
    """One prefix-order sweep: at each node, the replacement with the lowest error, if it is
    within ``budget``; a hoisted child is then examined in its turn."""
    node = 0
    while node < program.size:
        if program.codes[node] == CONSTANT:
            node += 1
            continue
        best, best_error = None, budget
        for replacement in _replacements(program, node, rows, score):
            trial = program.replace_subtree(node, replacement)
            error = score(evaluate(trial, rows))
            if error <= best_error:
                best, best_error = trial, error
        if best is None:
            node += 1
        else:
            program = best
            if program.codes[node] < 0:  # a leaf now; a hoisted function is examined in turn
                node += 1
    return program


def _replacements(program: Program, node: int, rows: np.ndarray, score: _Scorer):
    """The subtree at ``node`` as its mean, then each of its children."""
    subtree = program.subtree(node)
    output = evaluate(subtree, rows)
    if np.all(np.isfinite(output)):
        mean = float(np.sum(score.w * output)) / score.total_weight
        yield Program(np.array([CONSTANT], dtype=np.int32), np.array([mean]),
                      program.function_set, validate=False)
    child = 1
    while child < subtree.size:
        end = subtree.subtree_end(child)
        yield Program(subtree.codes[child:end], subtree.constants[child:end],
                      program.function_set, validate=False)
        child = end
