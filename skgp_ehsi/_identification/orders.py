"""``output_lags="auto"`` / ``input_lags="auto"`` / ``speed="auto"``: orders from a blocked
free-run check.

For every structure tried (a speed option and a pair of lags), a model linear in the
identifier's own regressors (the output, its derivatives, the inputs and the lags, with an
intercept, by least squares) is fitted on the first half of every estimation record and
simulated in free run on the second half, and the other way round. The score is the mean of the
two RMS errors (a diverged run, or a structure with fewer than ``ROWS_PER_PARAMETER`` rows
per parameter in a half, scores infinity). The structure kept is the smallest (fewest
regressors of the output and its lags, derivatives included, plus input lags; then, at equal
count, the one with the derived speed, whose linear span is the same as one more output lag;
then fewest output lags) whose score is within ``ORDER_TOLERANCE`` of the best (plus a
millionth of the divergence band, for records without noise), because the evolved terms add
what a linear model lacks, and every regressor widens the search. Only the data passed to
``fit`` is used (with ``validation_fraction``, only the part evolution sees).

A linear check cannot see input lags that matter only through products (an output that is
the magnitude of a speed, say). With ``product_check``, a second check runs along the chosen
speed and output lags: for each input lag, the lower score of the linear model and of a
polynomial one (the linear model plus the degree-2 products that forward orthogonal least
squares keeps, see :func:`selected_products`), and the smallest input lag within
``ORDER_TOLERANCE`` of the best of them. Where that asks for more input lags than the linear
check, both input lags are returned, and the identifier evolves a model in each structure
and keeps the one its selection rule prefers by a blocked cross-validation of the free run.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from .._common.results import _user_stacklevel
from ..gp.codes import feature_code
from ..gp.output_error import simulation_sse
from ..gp.parallel import basis_evaluator
from ..gp.primitives import FunctionSet
from ..gp.program import Program
from ..gp.simulation import SimulationLayout, Trajectory, make_simulation_data, one_step_data
from ..gp.terms import linear_program, weigh_terms

__all__ = ["MAX_AUTO_LAG", "ORDER_TOLERANCE", "ROWS_PER_PARAMETER", "OrderCheckWarning",
           "choose_structure", "halves", "selected_products", "warn_if_few_scored"]

#: The grid: 0 .. MAX_AUTO_LAG lags of the output and of every input.
MAX_AUTO_LAG = 8
#: A structure is scored only where each half holds at least this many one-step rows per
#: parameter of its linear model (the regressors and the intercept): with fewer, least squares
#: fits the noise of the half (on 50 samples of 10 inputs, lags 8 and 7 make 90 regressors).
ROWS_PER_PARAMETER = 2
#: Orders within this relative margin of the best score count as equally good.
ORDER_TOLERANCE = 0.05

_LINEAR = FunctionSet.from_names(["add", "mul"])


class OrderCheckWarning(UserWarning):
    """The automatic orders rest on few structures: most of those whose check model could be
    fitted diverged in the blocked free-run check (see ``orders_``)."""


def selected_products(rows: np.ndarray, y: np.ndarray, max_products: int) -> list[tuple]:
    """Pairs ``(i, j)``, ``i <= j``, of the regressors ``rows`` (n, n_samples) whose products
    join the model linear in them, by forward orthogonal least squares.

    At each step the product whose part orthogonal to the model so far explains most of the
    residual is added, while that gain exceeds ``2 ln(number of pairs)`` times the residual
    variance (the risk inflation criterion of Foster & George 1994, which keeps a product of
    pure noise out with high probability however many pairs there are), up to
    ``max_products``.
    """
    n, n_samples = rows.shape
    pairs = [(i, j) for i in range(n) for j in range(i, n)]
    if max_products <= 0 or not pairs:
        return []
    with np.errstate(all="ignore"):
        basis, _ = np.linalg.qr(np.vstack([np.ones(n_samples), rows]).T)
        residual = y - basis @ (basis.T @ y)
        candidates = np.array([rows[i] * rows[j] for i, j in pairs]).T
        candidates -= basis @ (basis.T @ candidates)
        penalty = 2.0 * np.log(len(pairs))
        chosen = []
        while len(chosen) < max_products:
            norms = np.sum(candidates * candidates, axis=0)
            # A product (nearly) in the span of the model so far adds nothing but rounding.
            usable = norms > 1e-12 * norms.max()
            if not usable.any():
                break
            gains = np.zeros(len(pairs))
            gains[usable] = (candidates[:, usable].T @ residual) ** 2 / norms[usable]
            best = int(np.argmax(gains))
            dof = n_samples - (n + 1) - len(chosen) - 1
            if dof <= 0 or not gains[best] > penalty * float(residual @ residual) / dof:
                break
            chosen.append(pairs[best])
            direction = candidates[:, best] / np.sqrt(norms[best])
            residual = residual - direction * (direction @ residual)
            candidates -= np.outer(direction, direction @ candidates)
    return chosen


def _check_program(n_features: int, products: Sequence[tuple]) -> Program:
    """The sum of every regressor and of the given products, for :func:`weigh_terms`."""
    add, mul = _LINEAR.code("add"), _LINEAR.code("mul")
    terms = [[feature_code(i)] for i in range(n_features)]
    terms += [[mul, feature_code(i), feature_code(j)] for i, j in products]
    codes = [add] * (len(terms) - 1) + [code for term in terms for code in term]
    return Program(np.array(codes, dtype=np.int32), np.zeros(len(codes)), _LINEAR,
                   validate=False)


def _fit_linear(layout: SimulationLayout, fitted: Sequence[Trajectory], engine: str,
                polynomial: bool = False) -> Program | None:
    """The model linear in the layout's regressors (with ``polynomial``, plus the products
    :func:`selected_products` keeps, while every parameter has ``ROWS_PER_PARAMETER`` rows),
    by one-step least squares; None if a regressor is not finite or the rows are too few for
    its parameters."""
    data = one_step_data(fitted, layout)
    n_rows, n_features = data.rows.shape[1], layout.n_features
    if n_rows < ROWS_PER_PARAMETER * (n_features + 1):
        return None
    if not polynomial:
        weighed = weigh_terms(linear_program(_LINEAR, n_features), n_features,
                              basis_evaluator(data.rows, engine), data.y, data.sample_weight)
        return None if weighed is None else weighed[0]
    spare = n_rows // ROWS_PER_PARAMETER - (n_features + 1)
    if spare < 0 or not np.all(np.isfinite(data.rows)):
        return None
    products = selected_products(data.rows, data.y, spare)
    weighed = weigh_terms(_check_program(n_features, products), n_features + len(products),
                          basis_evaluator(data.rows, engine), data.y, data.sample_weight)
    return None if weighed is None else weighed[0]


def halves(records: Sequence[Trajectory], max_lag: int) -> tuple[list, list] | None:
    """``(first, second)`` halves of every record; None if a half is too short for the lags."""
    first, second = [], []
    for t in records:
        half = t.n_samples // 2
        if half < max_lag + 2 or t.n_samples - half < max_lag + 2:
            return None
        first.append(t.take(slice(0, half)))
        second.append(t.take(slice(half, None)))
    return first, second


def blocked_score(layout: SimulationLayout, records: Sequence[Trajectory], band,
                  engine: str = "numpy", polynomial: bool = False) -> float:
    """Mean free-run RMS of the linear (or ``polynomial``) check model, fitted on each half
    and run on the other.

    The model holds only sums and products, which both engines compute to the same bits, so
    ``engine`` changes the time this takes, not the score."""
    return _scored_halves(layout, records, band, engine, polynomial)[0]


def _scored_halves(layout: SimulationLayout, records: Sequence[Trajectory], band,
                   engine: str, polynomial: bool = False) -> tuple[float, bool]:
    """``(score, fitted)``: :func:`blocked_score`'s score, and whether a check model was
    fitted on both halves (so that an infinite score with ``fitted`` is a diverged free
    run, not too few rows or a least-squares fit :func:`weigh_terms` rejected)."""
    parts = halves(records, layout.max_lag)
    if parts is None:
        return np.inf, False
    programs = [_fit_linear(layout, part, engine, polynomial) for part in parts]
    if any(program is None for program in programs):
        return np.inf, False
    errors = []
    for program, test_part in zip(programs, parts[::-1], strict=True):
        runs = make_simulation_data(test_part, layout, None, band=band)
        with np.errstate(all="ignore"):
            sse = simulation_sse(program, runs, engine)
        errors.append(np.sqrt(sse / runs.n_steps))
    return float(np.mean(errors)), True


def choose_structure(
    structures: Mapping[object, tuple[Callable[[int, int], SimulationLayout],
                                      Sequence[Trajectory]]],
    band: tuple[float, float],
    output_lags: int | None,
    input_lags: int | None,
    engine: str = "numpy",
    *,
    product_check: bool = False,
) -> tuple[object, int, list[int], list[dict]]:
    """``(key, output_lags, input_lag_options, table)`` over several regressor structures.

    ``structures`` maps a key (the speed option) to the layout it makes for given lags and the
    records with its derivative states. A given (not None) order stays fixed.
    ``input_lag_options`` holds the linear check's input lags, then, with ``product_check``
    and where the polynomial check along the chosen speed and output lags asks for more,
    those (see the module docstring).
    ``engine`` runs the free runs (see :func:`blocked_score`).
    """
    output_grid = range(MAX_AUTO_LAG + 1) if output_lags is None else [output_lags]
    input_grid = range(MAX_AUTO_LAG + 1) if input_lags is None else [input_lags]
    table, counts = [], []
    for key, (make_layout, records) in structures.items():
        for p in output_grid:
            for q in input_grid:
                layout = make_layout(p, q)
                score, fitted = _scored_halves(layout, records, band, engine)
                table.append({"speed": key, "output_lags": p, "input_lags": q,
                              "free_run_rms": score, "fitted": fitted})
                counts.append((layout.n_derivatives + p + q, -layout.n_derivatives, p))
    scores = np.array([row["free_run_rms"] for row in table])
    if np.isfinite(scores).any():
        threshold = _threshold(scores, band)
        candidates = [i for i, s in enumerate(scores) if s <= threshold]
    else:
        candidates = range(len(table))
    chosen = table[min(candidates, key=counts.__getitem__)]
    options = [chosen["input_lags"]]
    if product_check and input_lags is None:
        make_layout, records = structures[chosen["speed"]]
        linear = {row["input_lags"]: row["free_run_rms"] for row in table
                  if row["speed"] == chosen["speed"]
                  and row["output_lags"] == chosen["output_lags"]}
        wanted = _polynomial_input_lags(make_layout, records, band, chosen["output_lags"],
                                        linear, engine)
        if wanted is not None and wanted > options[0]:
            options.append(wanted)
    return chosen["speed"], chosen["output_lags"], options, table


def _polynomial_input_lags(make_layout, records, band, output_lags: int,
                           linear: Mapping[int, float], engine: str) -> int | None:
    """The smallest input lag whose better check score (``linear[q]``, or the polynomial
    check's) is within ``ORDER_TOLERANCE`` of the best; None if every one diverged."""
    lags = sorted(linear)
    scores = np.array([
        min(linear[q], blocked_score(make_layout(output_lags, q), records, band, engine,
                                     polynomial=True))
        for q in lags
    ])
    if not np.isfinite(scores).any():
        return None
    limit = _threshold(scores, band)
    return min(q for q, score in zip(lags, scores, strict=True) if score <= limit)


def warn_if_few_scored(table: Sequence[Mapping], output: int, automatic: Sequence[str]) -> None:
    """Warn (:class:`OrderCheckWarning`) when fewer than half of the structures whose check
    model could be fitted on both halves got a finite score: the orders were then chosen
    among the few structures whose free run stayed in the band, and the check says little
    about the others. ``automatic`` names the settings the check chose (``"output_lags"``,
    ``"input_lags"``, ``"speed"``), which the warning suggests setting."""
    fitted = [row for row in table if row["fitted"]]
    scored = [row for row in fitted if np.isfinite(row["free_run_rms"])]
    if len(fitted) < 2 or 2 * len(scored) >= len(fitted):
        return
    rest = (f"rest on {len(scored)} of the {len(fitted)} structures the order check could "
            "fit: the others" if scored else
            f"are the smallest structure: all {len(fitted)} structures the order check could "
            "fit")
    warnings.warn(
        f"The automatic orders of output {output} {rest} diverged in free run on one half "
        "of the estimation records when fitted on the other. The halves may differ (an "
        "excitation that grows or changes over the record), or the plant may be unstable "
        f"in open loop. See orders_, and consider setting {' and '.join(automatic)}.",
        OrderCheckWarning, stacklevel=_user_stacklevel())


def _threshold(scores: np.ndarray, band: tuple[float, float]) -> float:
    """The score up to which a structure counts as good as the best finite one."""
    low, high = band
    # Differences below a millionth of the band are rounding, not better dynamics.
    return float((1.0 + ORDER_TOLERANCE) * scores[np.isfinite(scores)].min() + 1e-6 * (high - low))
