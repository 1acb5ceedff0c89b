"""``output_lags="auto"`` / ``input_lags="auto"`` / ``speed="auto"``: orders from a blocked
free-run check.

For every structure tried (a speed option and a pair of lags), a check model is fitted on the
first half of every estimation record and simulated in free run on the second half, and the
other way round. The check model is linear in the identifier's own regressors (the output, its
derivatives, the inputs and the lags, with an intercept) plus the pairwise products of those
regressors (squares included) that orthogonal forward selection keeps, by least squares: a
product enters when it lowers the one-step residual sum of squares by more than ``2 ln M``
residual variances, ``M`` the number of candidate products (the risk inflation criterion of
Foster & George 1994, which pays for picking the best of ``M``). A linear model cannot tell
which lags a nonlinear plant needs: on the coupled drives, whose sensor sees the speed's
absolute value, every input lag left the linear check's score flat, while the evolved models
used them. The score is the mean of the
two RMS errors (a diverged run, or a structure with fewer than ``ROWS_PER_PARAMETER`` rows
per parameter in a half, scores infinity). The structure kept is the smallest (fewest
regressors of the output and its lags, derivatives included, plus input lags; then, at equal
count, the one with the derived speed, whose linear span is the same as one more output lag;
then fewest output lags) whose score is within ``ORDER_TOLERANCE`` of the best (plus a
millionth of the divergence band, for records without noise), because the evolved terms add
what a linear model lacks, and every regressor widens the search. Only the data passed to
``fit`` is used (with ``validation_fraction``, only the part evolution sees).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from .gp.codes import feature_code
from .gp.output_error import simulation_sse
from .gp.parallel import basis_evaluator
from .gp.primitives import FunctionSet
from .gp.program import Program
from .gp.simulation import SimulationLayout, Trajectory, make_simulation_data, one_step_data
from .gp.terms import weigh_terms

__all__ = ["MAX_AUTO_LAG", "ORDER_TOLERANCE", "ROWS_PER_PARAMETER", "choose_structure",
           "halves", "selected_products"]

#: The grid: 0 .. MAX_AUTO_LAG lags of the output and of every input.
MAX_AUTO_LAG = 8
#: A structure is scored only where each half holds at least this many one-step rows per
#: parameter of its linear model (the regressors and the intercept): with fewer, least squares
#: fits the noise of the half (on 50 samples of 10 inputs, lags 8 and 7 make 90 regressors).
ROWS_PER_PARAMETER = 2
#: Orders within this relative margin of the best score count as equally good.
ORDER_TOLERANCE = 0.05

_CHECK = FunctionSet.from_names(["add", "mul"])


def selected_products(rows: np.ndarray, y: np.ndarray, max_products: int) -> list[tuple]:
    """Pairs ``(i, j)``, ``i <= j``, whose products ``rows[i] * rows[j]`` forward orthogonal
    least squares adds to an intercept and every row, best first, while each lowers the
    residual sum of squares by more than ``2 ln M`` residual variances (``M`` pairs); at most
    ``max_products``."""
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
        chosen: list[tuple] = []
        while len(chosen) < max_products:
            norms = np.sum(candidates * candidates, axis=0)
            usable = norms > 1e-12 * norms.max() if norms.size and norms.max() > 0 else norms > 0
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
    """``x0 + x1 + ... + xi * xj + ...``: weighed, the check model."""
    add, mul = _CHECK.code("add"), _CHECK.code("mul")
    terms = [[feature_code(i)] for i in range(n_features)]
    terms += [[mul, feature_code(i), feature_code(j)] for i, j in products]
    codes = [add] * (len(terms) - 1) + [code for term in terms for code in term]
    return Program(np.array(codes, dtype=np.int32), np.zeros(len(codes)), _CHECK,
                   validate=False)


def _fit_check_models(layout: SimulationLayout, fitted: Sequence[Trajectory],
                      engine: str) -> list[Program | None] | None:
    """The linear and the polynomial check model (the linear one alone when no product is
    kept), by one-step least squares; None if a regressor is not finite or the rows are too
    few for the linear model's parameters, and a model None if its weights are refused
    (:func:`~skgp_ehsi.gp.terms.weigh_terms`)."""
    data = one_step_data(fitted, layout)
    n_rows, n_features = data.rows.shape[1], layout.n_features
    spare = n_rows // ROWS_PER_PARAMETER - (n_features + 1)
    if spare < 0 or not np.all(np.isfinite(data.rows)):
        return None
    products = selected_products(data.rows, data.y, spare)
    evaluator = basis_evaluator(data.rows, engine)
    models = []
    for kept in ([], products) if products else ([],):
        weighed = weigh_terms(_check_program(n_features, kept), n_features + len(kept),
                              evaluator, data.y, data.sample_weight)
        models.append(None if weighed is None else weighed[0])
    return models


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
                  engine: str = "numpy") -> float:
    """Mean free-run RMS of the check models, fitted on each half and run on the other: the
    lower of the linear model's mean and the polynomial model's (a product that helps one
    step ahead may still make the free run diverge; the structure is then judged by its
    linear model, as it would be without the products).

    The models hold only sums and products, which both engines compute to the same bits, so
    ``engine`` changes the time this takes, not the score."""
    parts = halves(records, layout.max_lag)
    if parts is None:
        return np.inf
    errors = []
    for fit_part, test_part in (parts, parts[::-1]):
        models = _fit_check_models(layout, fit_part, engine)
        if models is None:
            return np.inf
        runs = make_simulation_data(test_part, layout, None, band=band)
        with np.errstate(all="ignore"):
            sse = [np.inf if m is None else simulation_sse(m, runs, engine) for m in models]
        # Without a product the polynomial model is the linear one.
        errors.append(np.sqrt(np.resize(sse, 2) / runs.n_steps))
    return float(np.min(np.mean(errors, axis=0)))


def choose_structure(
    structures: Mapping[object, tuple[Callable[[int, int], SimulationLayout],
                                      Sequence[Trajectory]]],
    band: tuple[float, float],
    output_lags: int | None,
    input_lags: int | None,
    engine: str = "numpy",
) -> tuple[object, int, int, list[dict]]:
    """``(key, output_lags, input_lags, table)`` over several regressor structures.

    ``structures`` maps a key (the speed option) to the layout it makes for given lags and the
    records with its derivative states. A given (not None) order stays fixed. ``engine`` runs
    the free runs (see :func:`blocked_score`).
    """
    output_grid = range(MAX_AUTO_LAG + 1) if output_lags is None else [output_lags]
    input_grid = range(MAX_AUTO_LAG + 1) if input_lags is None else [input_lags]
    table, counts = [], []
    for key, (make_layout, records) in structures.items():
        for p in output_grid:
            for q in input_grid:
                layout = make_layout(p, q)
                table.append({"speed": key, "output_lags": p, "input_lags": q,
                              "free_run_rms": blocked_score(layout, records, band, engine)})
                counts.append((layout.n_derivatives + p + q, -layout.n_derivatives, p))
    scores = np.array([row["free_run_rms"] for row in table])
    if np.isfinite(scores).any():
        low, high = band
        # Differences below a millionth of the band are rounding, not better dynamics.
        threshold = ((1.0 + ORDER_TOLERANCE) * scores[np.isfinite(scores)].min()
                     + 1e-6 * (high - low))
        candidates = [i for i, s in enumerate(scores) if s <= threshold]
    else:
        candidates = range(len(table))
    chosen = table[min(candidates, key=counts.__getitem__)]
    return chosen["speed"], chosen["output_lags"], chosen["input_lags"], table
