"""Linear-in-parameters models: a program read as a weighted sum of evolved terms.

A program's *terms* are the subtrees left when its root is split at ``add`` and ``sub`` nodes,
leftmost first, until ``max_terms`` terms hold features (pure-constant terms are absorbed by
the intercept). Constant factors and divisors on top of a term (``c * X``, ``X * c``,
``X / c``) are absorbed by its weight, so ``c * (a + b)`` splits into ``a`` and ``b``; what is
left of a term is its *basis*. The weights and an intercept are fitted by least squares over the
bases, so every term gets its own coefficient (multi-gene GP, Searson 2010; GP with orthogonal
least squares, Madar, Abonyi & Szeifert 2005), where linear scaling gives the whole tree one.

The fitted model is written back as a program (Lamarckian): ``b + w1*X1 + ... + wk*Xk`` with
the sum balanced, which splits into the very same bases again, so a program keeps its shape
from one generation to the next and the usual tree operators act on terms as genes (crossover
at a ``w*X`` node swaps a term, inside it changes one). Bases that are constant on the data,
duplicates of earlier ones, or whose least-squares weight is zero are dropped.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence

import numpy as np

from .compiled import term_ranges
from .evaluate import evaluate
from .primitives import FunctionSet
from .program import CONSTANT, Program

__all__ = ["MAX_AMPLIFICATION", "MAX_CONSTANT", "PRUNE_TOLERANCE", "ROUNDING_INTERCEPT",
           "TERM_FUNCTIONS", "fit_weights", "linear_program", "prune_terms", "term_bases",
           "weigh_terms", "weighted_program", "without_rounding_intercept"]

# The primitives a weighted sum is written with; a term model needs both in its library.
TERM_FUNCTIONS = ("add", "mul")
#: Terms that add up to more than this many times the target's size cancel each other out (an
#: intercept of 1e7 against a term of -1e7 for an output of 5): a numerically fragile model that
#: breaks on new inputs (SYSID_NOTES 10). Linear models of the six measured records of the
#: benchmarks, at 0 to 8 lags, reach 1 to 117.
MAX_AMPLIFICATION = 1e3
#: Constants inside a term may reach this many times the data's scale (1 plus the largest
#: magnitude among the features and the target): far beyond any physical coefficient of
#: data on that scale, far below the 1e26 of a ``tanh`` used as a switch.
MAX_CONSTANT = 1e6
#: Default of :func:`prune_terms`: a term whose removal costs less than this share of the
#: target's variance goes (R^2 falls by at most that much in all).
PRUNE_TOLERANCE = 1e-5
#: An intercept below this share of the rest of the model's root mean square is the rounding
#: of ``mean(y) - w @ mean(bases)`` where the fitted law has none (``3.7e-19 + (-0.1 * y +
#: 0.2 * u0)``): :func:`without_rounding_intercept` leaves it out of a reported model.
ROUNDING_INTERCEPT = 1e-12
# Relative size, against the largest singular value of the scaled bases, below which a
# direction of the basis space is treated as missing (collinear bases then split the weight
# of their common direction, the minimum-norm solution).
_RCOND = 1e-10


def _code(function_set: FunctionSet, name: str) -> int:
    try:
        return function_set.code(name)
    except KeyError:
        return -100  # matches no node


# Per function set, by identity: the codes of add, sub, mul and div (-100 where missing).
# Asked for twice per scored program; a fit holds one or two sets.
_SUM_CODES: dict[int, tuple[FunctionSet, tuple[int, int, int, int]]] = {}


def _sum_codes(function_set: FunctionSet) -> tuple[int, int, int, int]:
    entry = _SUM_CODES.get(id(function_set))
    if entry is None or entry[0] is not function_set:
        if len(_SUM_CODES) >= 64:
            _SUM_CODES.clear()
        entry = (function_set, tuple(_code(function_set, n) for n in ("add", "sub", "mul", "div")))
        _SUM_CODES[id(function_set)] = entry
    return entry[1]


@functools.cache
def _balanced_layout(n_pieces: int) -> tuple[int, ...]:
    """The prefix order of a balanced sum of ``n_pieces`` terms: -1 for an ``add`` node,
    ``k`` for term ``k``."""
    if n_pieces == 1:
        return (0,)
    half = n_pieces // 2
    return (-1, *_balanced_layout(half),
            *(k + half if k >= 0 else k for k in _balanced_layout(n_pieces - half)))


def term_bases(program: Program, max_terms: int | None,
               compiled: bool = False) -> list[tuple[int, int]]:
    """``(start, end)`` node ranges of the bases of ``program``'s terms, in prefix order;
    ``max_terms=None`` splits every sum (a weighted sum nested in a term, as crossover makes
    them, becomes terms of its own). ``compiled`` finds the same ranges in one numba call
    (:mod:`~skgp_ehsi.gp._term_kernels`; numba must be installed)."""
    if max_terms is None:
        max_terms = program.size
    add, sub, mul, div = _sum_codes(program.function_set)
    if compiled:
        starts, ends = term_ranges(program.codes, program.arities(), add, sub, mul, div,
                                   max_terms)
        ranges = zip(starts.tolist(), ends.tolist(), strict=True)
    else:
        ranges = _term_ranges(program, max_terms, add, sub, mul, div)
    bases, seen = [], set()
    for start, end in ranges:
        # A repeated basis would share its weight with its copy: it is one term.
        key = (program.codes[start:end].tobytes(), program.constants[start:end].tobytes())
        if key not in seen:
            seen.add(key)
            bases.append((start, end))
    return bases


def _term_ranges(program: Program, max_terms: int, add: int, sub: int, mul: int,
                 div: int) -> list[tuple[int, int]]:
    """The ranges of the terms that hold a feature, repeats kept: the reference of
    :func:`skgp_ehsi.gp._term_kernels.term_ranges`."""
    codes = program.codes.tolist()
    # features_before[i]: feature nodes among the first i; a range holds features iff it grows.
    features_before = [0, *np.cumsum(program.codes <= -2).tolist()]

    def has_features(start: int, end: int) -> bool:
        return features_before[end] > features_before[start]

    def stripped(start: int, end: int) -> tuple[int, int]:
        """The range without constant factors and divisors at its top (a weight absorbs
        them)."""
        while codes[start] in (mul, div) and end - start > 2:
            middle = program.subtree_end(start + 1)
            if codes[start] == mul and codes[start + 1] == CONSTANT:
                start = middle
            elif codes[middle] == CONSTANT and middle + 1 == end:
                start, end = start + 1, middle
            else:
                break
        return start, end

    terms = [stripped(0, program.size)]
    n_with_features = int(has_features(*terms[0]))
    while n_with_features < max_terms:
        splittable = next((k for k, (s, _) in enumerate(terms) if codes[s] in (add, sub)), None)
        if splittable is None:
            break
        start, end = terms[splittable]
        middle = program.subtree_end(start + 1)
        left, right = stripped(start + 1, middle), stripped(middle, end)
        terms[splittable:splittable + 1] = [left, right]
        n_with_features += has_features(*left) + has_features(*right) - 1
    return [(start, end) for start, end in terms if has_features(start, end)]


def fit_weights(
    outputs: np.ndarray, y: np.ndarray, sample_weight: np.ndarray
) -> tuple[float, np.ndarray]:
    """Weighted least-squares ``(intercept, weights)`` of ``y`` on the rows of ``outputs``.

    The bases are centred and scaled to unit norm first, so the solution does not depend on
    their units; a direction that carries less than ``1e-10`` of the largest singular value
    gets no weight (collinear bases split the weight of their common direction). Sums use
    ``einsum``, not BLAS, so the weights are the same bits in any process.
    """
    total = np.sum(sample_weight)
    means = np.einsum("kn,n->k", outputs, sample_weight) / total
    mean_y = float(np.sum(sample_weight * y) / total)
    root_weight = np.sqrt(sample_weight)
    centred = (outputs - means[:, None]) * root_weight
    norms = np.sqrt(np.einsum("kn,kn->k", centred, centred))
    usable = np.isfinite(norms) & (norms > 1e-300)
    weights = np.zeros(outputs.shape[0])
    if usable.any():
        scaled = centred[usable] / norms[usable, None]
        gram = np.einsum("kn,jn->kj", scaled, scaled)
        moment = np.einsum("kn,n->k", scaled, root_weight * (y - mean_y))
        solution = np.linalg.lstsq(gram, moment, rcond=_RCOND)[0]
        weights[usable] = solution / norms[usable]
    weights[~np.isfinite(weights)] = 0.0
    return mean_y - float(weights @ means), weights


def weighted_program(
    program: Program, bases: Sequence[tuple[int, int]], weights: Sequence[float],
    intercept: float,
) -> Program:
    """``intercept + sum w_i * basis_i`` as one program; zero weights are left out.

    The sum is balanced (depth grows with the logarithm of the number of terms), and its
    intercept comes first, so :func:`term_bases` finds these very bases in it.
    """
    function_set = program.function_set
    add, _, mul, _ = _sum_codes(function_set)
    if add < 0 or mul < 0:  # as function_set.code says it
        raise KeyError("add" if add < 0 else "mul")
    pieces = [(s, e, float(w)) for (s, e), w in zip(bases, weights, strict=True) if w != 0.0]
    if not pieces:
        return Program([CONSTANT], [float(intercept)], function_set, validate=False)
    # The prefix encoding as lists, turned into arrays once: [add, left..., right...] for each
    # sum (lists of Python numbers: numpy converts a mix of small tuples and arrays slowly).
    codes: list = []
    constants: list = []
    if intercept != 0.0:
        codes += (add, CONSTANT)
        constants += (0.0, float(intercept))
    source_codes, source_constants = program.codes.tolist(), program.constants.tolist()
    for k in _balanced_layout(len(pieces)):
        if k < 0:
            codes.append(add)
            constants.append(0.0)
            continue
        start, end, weight = pieces[k]
        codes += (mul, CONSTANT)
        codes += source_codes[start:end]
        constants += (0.0, weight)
        constants += source_constants[start:end]
    return Program(np.array(codes, dtype=np.int32), np.array(constants, dtype=np.float64),
                   function_set, validate=False)


def without_rounding_intercept(program: Program, rows: np.ndarray) -> Program:
    """``program`` without the intercept :func:`weighted_program` put first, where that
    intercept is rounding: below ``ROUNDING_INTERCEPT`` of the rest's root mean square on
    ``rows`` (the features, one row each). Otherwise, and for a program without such an
    intercept, ``program`` itself.

    Examples
    --------
    >>> from skgp_ehsi.gp.parse import parse
    >>> rows = np.array([[1.0, 2.0, 3.0], [0.5, -1.0, 2.0]])
    >>> str(without_rounding_intercept(parse("3.7e-19 + (-0.1 * x0 + 0.2 * x1)"), rows))
    '-0.1 * x0 + 0.2 * x1'
    >>> str(without_rounding_intercept(parse("1e-4 + (-0.1 * x0 + 0.2 * x1)"), rows))
    '0.0001 + (-0.1 * x0 + 0.2 * x1)'
    """
    add = _sum_codes(program.function_set)[0]
    codes = program.codes
    if add < 0 or program.size < 3 or codes[0] != add or codes[1] != CONSTANT:
        return program
    rest = Program(codes[2:], program.constants[2:], program.function_set, validate=False)
    with np.errstate(all="ignore"):
        outputs = evaluate(rest, rows)
    scale = float(np.sqrt(np.mean(outputs * outputs)))
    if not (np.isfinite(scale) and abs(program.constants[1]) <= ROUNDING_INTERCEPT * scale):
        return program
    return rest


def data_scale(basis_outputs: Callable, y: np.ndarray) -> float:
    """1 plus the largest magnitude among the features (``basis_outputs.feature_scale``, where
    the evaluator knows it) and the target."""
    features = getattr(basis_outputs, "feature_scale", 0.0)
    return 1.0 + max(features, float(np.max(np.abs(y), initial=0.0)))


def linear_program(function_set: FunctionSet, n_features: int) -> Program:
    """``x0 + x1 + ...`` over every feature: weighed, the model linear in the regressors."""
    add = function_set.code("add")
    codes = [add] * (n_features - 1) + [-2 - i for i in range(n_features)]
    return Program(np.array(codes, dtype=np.int32), np.zeros(len(codes)), function_set,
                   validate=False)


def _basis_programs(program: Program, bases: Sequence[tuple[int, int]]) -> list[Program]:
    return [Program(program.codes[s:e], program.constants[s:e], program.function_set,
                    validate=False) for s, e in bases]


def weigh_terms(
    program: Program,
    max_terms: int,
    basis_outputs: Callable[[list[Program]], np.ndarray],
    y: np.ndarray,
    sample_weight: np.ndarray,
) -> tuple[Program, np.ndarray] | None:
    """``program`` rewritten with least-squares weights, and its prediction on the data.

    ``basis_outputs`` evaluates a list of programs into an array of shape (k, n_samples); where
    its ``compiled`` attribute is true, the terms are found by the compiled kernel too. None
    (the caller scores the program as invalid) when a constant inside a basis exceeds
    ``MAX_CONSTANT`` times the data's scale (a switch such as ``tanh(1e26 * x)``, not a
    physical coefficient), when a basis is not finite on the data, or when the weighted terms
    cancel each other: their summed sizes (``|b| + sum |w_i| rms(X_i)``) exceed
    ``MAX_AMPLIFICATION`` times the target's root mean square.
    """
    bases = term_bases(program, max_terms, getattr(basis_outputs, "compiled", False))
    if not bases:
        value = float(np.sum(sample_weight * y) / np.sum(sample_weight))
        return weighted_program(program, [], [], value), np.full(y.shape, value)
    inner = np.concatenate([program.constants[s:e][program.codes[s:e] == CONSTANT]
                            for s, e in bases])
    if inner.size and np.max(np.abs(inner)) > MAX_CONSTANT * data_scale(basis_outputs, y):
        return None
    outputs = basis_outputs(_basis_programs(program, bases))
    if not np.all(np.isfinite(outputs)):
        return None
    with np.errstate(all="ignore"):
        intercept, weights = fit_weights(outputs, y, sample_weight)
        prediction = intercept + weights @ outputs
        sizes = abs(intercept) + np.abs(weights) @ np.sqrt(np.mean(outputs * outputs, axis=1))
    if not sizes <= MAX_AMPLIFICATION * max(float(np.sqrt(np.mean(y * y))), 1e-300):
        return None
    return weighted_program(program, bases, weights, intercept), prediction


def prune_terms(
    program: Program,
    max_terms: int | None,
    basis_outputs: Callable[[list[Program]], np.ndarray],
    y: np.ndarray,
    sample_weight: np.ndarray,
    tolerance: float = PRUNE_TOLERANCE,
    reference: np.ndarray | None = None,
) -> Program:
    """``program`` without the terms that do not earn their place, weights refitted.

    The terms are those of :func:`term_bases` with ``max_terms`` (None: every sum split, so
    the result is one flat weighted sum, whose least-squares fit is at least as close as the
    nested one it comes from). Backward elimination: the term whose removal raises the
    weighted sum of squared errors least goes, as long as the total rise over the full model
    stays below ``tolerance`` times the sum of squares of ``reference`` (default ``y``) about
    its mean (a share of the variance to explain); the last term always stays. A model of the
    next output explains its increment: that, not the output's own spread, is its
    ``reference``.
    """
    bases = term_bases(program, max_terms, getattr(basis_outputs, "compiled", False))
    if len(bases) < 2:
        return program
    outputs = basis_outputs(_basis_programs(program, bases))
    if not np.all(np.isfinite(outputs)):
        return program
    spread = y if reference is None else reference
    mean = np.sum(sample_weight * spread) / np.sum(sample_weight)
    budget = tolerance * float(np.sum(sample_weight * (spread - mean) ** 2))

    def sse(keep):
        intercept, weights = fit_weights(outputs[keep], y, sample_weight)
        residual = y - intercept - weights @ outputs[keep]
        return float(np.sum(sample_weight * residual * residual)), intercept, weights

    keep = list(range(len(bases)))
    with np.errstate(all="ignore"):
        best, intercept, weights = sse(keep)
        while len(keep) > 1:
            trials = [(sse([k for k in keep if k != drop]), drop) for drop in keep]
            (error, trial_intercept, trial_weights), drop = min(trials, key=lambda t: t[0][0])
            if not error - best < budget:
                break
            keep.remove(drop)
            intercept, weights = trial_intercept, trial_weights
    return weighted_program(program, [bases[k] for k in keep], weights, intercept)
