"""run_experiment: the search, the candidates refitted, the models scored on every record."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from joblib import Parallel, delayed
from sklearn.base import clone
from sklearn.linear_model import LinearRegression

from .._common.results import EXPRESSION_PRECISION, expression_names
from .._regressor import GPRegressor
from ..dynamics import (
    DynamicFeatures,
    SimulationDivergedWarning,
    SimulationResult,
    fit_percent,
    make_one_step_data,
    rms_error,
    simulate_record,
)
from ..gp import compiled
from ..gp.evaluate import evaluate, feature_rows
from ..gp.holdout import select_order
from ..gp.parse import parse
from ..gp.primitives import FunctionSet
from ..gp.program import Program
from ._candidates import (
    FEATURE_NAMES,
    FUNCTION_SET,
    MAIN_JOB_SETTINGS,
    SEED_NAMES,
    candidate_programs,
    choice_stability,
    prior_knowledge_seeds,
    refine_candidate,
    refinement_problem,
    with_linear_terms,
)
from ._refine import refine_program


class ExperimentInterrupted(KeyboardInterrupt):
    """Ctrl-C after the GP search had finished: the stage it stopped and the fitted search.

    Attributes
    ----------
    stage : str
        What was interrupted, in words ("refitting the candidates ...").
    estimator : GPRegressor
        The fitted GP search (its runs, history and Pareto front are complete).
    """

    def __init__(self, stage: str, estimator: GPRegressor):
        super().__init__(stage)
        self.stage = stage
        self.estimator = estimator


class ProgramModel:
    """A fitted one-step model made of one program: what the simulator needs, nothing more.

    Parameters
    ----------
    program : Program
        Maps the feature vector ``(x1, x2, x3)`` to the predicted increment (or position).
    """

    def __init__(self, program: Program):
        self.program = program
        self.n_features_in_ = len(FEATURE_NAMES)

    def predict(self, X: Any) -> np.ndarray:
        return evaluate(self.program, feature_rows(X))

    def _stepping_program(self) -> tuple[Program, str]:
        """The program for the simulator's loop, stepped as the refinement steps it: on the
        compiled engine where numba is installed."""
        return self.program, "compiled" if compiled.is_available() else "numpy"


@dataclass
class ModelReport:
    """One identified model and its errors on every record.

    Attributes
    ----------
    name : str
        ``"GP 1"``, ``"GP 2"`` (best first) or ``"ARX"``.
    equation : str
        The next position as an equation of ``x1, x2, x3``.
    complexity : int
        Nodes of the GP program (for ARX, its number of coefficients).
    metrics : pandas.DataFrame
        One row per record: ``one_step_rms``, ``free_run_rms``, ``free_run_fit_percent``,
        ``diverged_at`` (sample index, or -1).
    simulations : dict of str to SimulationResult
        The free-run trajectory on every record.
    model : object
        A fitted one-step model of the increment (``predict`` on ``x1, x2, x3``).
    """

    name: str
    equation: str
    complexity: int
    metrics: pd.DataFrame
    simulations: dict[str, SimulationResult]
    model: Any


@dataclass
class ExperimentResult:
    """Everything :func:`run_experiment` found.

    Attributes
    ----------
    models : list of ModelReport
        The GP models (best first), then the ARX baseline.
    estimator : GPRegressor
        The fitted GP estimator (history, runs, Pareto front).
    candidates : pandas.DataFrame
        Every GP candidate considered, in the order chosen: its free-run RMS on the held-out
        tail of the training record, the margin one standard error adds to it
        (``holdout_rms_margin``, in the same units), its complexity, where it came from
        (``origin``: ``"run k best"``, ``"run k front"`` or one of the prior-knowledge seeds) and
        its equation.
    records : dict of str to pandas.DataFrame
        The records used, training first.
    train_record : str
        Name of the training record.
    settings : dict
        The GP estimator's parameters.
    stability : dict
        How firmly the held-out tail decides GP 1
        (:func:`~skgp_ehsi.experiment._candidates.choice_stability`): ``pick_origin``,
        ``near_ties`` (candidates within one standard error of the best held-out error) and
        ``runs_agreeing`` of ``n_runs`` (runs whose own
        best program and the seeds alone give the same GP 1).
    variable_names : tuple of str
        The names of position, speed and command in the equations.
    train_data : tuple of ndarray
        The GP's training data: the features ``x1, x2, x3`` and the increments.
    """

    models: list[ModelReport]
    estimator: GPRegressor
    candidates: pd.DataFrame
    records: dict[str, pd.DataFrame]
    train_record: str
    settings: dict = field(default_factory=dict)
    stability: dict = field(default_factory=dict)
    variable_names: tuple[str, ...] = FEATURE_NAMES
    train_data: tuple[np.ndarray, np.ndarray] | None = None

    def metrics_frame(self) -> pd.DataFrame:
        """All errors in one long table: one row per model and record."""
        frames = [
            report.metrics.assign(model=report.name, equation=report.equation)
            .rename_axis("record")
            .reset_index()
            for report in self.models
        ]
        columns = ["model", "record", "one_step_rms", "free_run_rms", "free_run_fit_percent",
                   "diverged_at", "equation"]
        return pd.concat(frames, ignore_index=True)[columns]


def _one_step_data(
    record: pd.DataFrame, features: DynamicFeatures
) -> tuple[np.ndarray, np.ndarray]:
    rows, increment = make_one_step_data(
        record,
        target="increment",
        position_column=features.position_column,
        time_column=features.time_column,
    )
    return clone(features).fit_transform(rows), np.asarray(increment)


def _free_run(
    model: Any, record: pd.DataFrame, features: DynamicFeatures
) -> tuple[SimulationResult, float, float, int]:
    """Free-run error on a record; a diverged run scores inf, and says where it stopped."""
    with warnings.catch_warnings():
        # Divergence is reported in the table (diverged_at), not as a warning per candidate.
        warnings.simplefilter("ignore", SimulationDivergedWarning)
        result = simulate_record(model, record, target="increment", features=features)
    if result.diverged:
        return result, np.inf, -np.inf, int(result.diverged_at)
    measured = result.measured
    return result, rms_error(measured, result.position), fit_percent(measured, result.position), -1


def _model_report(name, equation, complexity, model, records, data, features) -> ModelReport:
    rows, simulations = {}, {}
    for record_name, record in records.items():
        X, increment = data[record_name]
        one_step = model.predict(X)
        one_step_rms = rms_error(increment, one_step) if np.all(np.isfinite(one_step)) else np.inf
        simulations[record_name], free_rms, fit, diverged_at = _free_run(model, record, features)
        rows[record_name] = {
            "one_step_rms": one_step_rms,
            "free_run_rms": free_rms,
            "free_run_fit_percent": fit,
            "diverged_at": diverged_at,
        }
    metrics = pd.DataFrame.from_dict(rows, orient="index")
    return ModelReport(name, equation, complexity, metrics, simulations, model)


#: Two models whose one-step outputs on the training record differ by less than this share of
#: their RMS error there cannot be told apart by the data: they are reported once.
SAME_MODEL_SHARE = 0.01


def _same_model(output: np.ndarray, seen: np.ndarray, target: np.ndarray) -> bool:
    error = np.sqrt(np.mean((seen - target) ** 2))
    return bool(np.sqrt(np.mean((output - seen) ** 2)) <= SAME_MODEL_SHARE * error)


def _next_position_equation(program: Program, names: Sequence[str]) -> str:
    return f"{names[0]} + ({program.to_infix(list(names), EXPRESSION_PRECISION)})"


def _arx_equation(model: LinearRegression, names: Sequence[str]) -> str:
    terms = " + ".join(
        f"{coef:.6g}*{name}" for coef, name in zip(model.coef_, names, strict=True)
    )
    return f"{names[0]} + ({model.intercept_:.6g} + {terms})".replace("+ -", "- ")


def _chosen_reports(scored, order, n_models, refine_max_nfev, whole, X_train, increment_train,
                    names, records, data, features) -> list[ModelReport]:
    """GP 1, GP 2, ... in ``order`` (distinct models only), then the ARX baseline."""
    models: list[ModelReport] = []
    chosen_outputs: list[np.ndarray] = []
    for i in order:
        if len(models) == n_models:
            break
        # Structure and starting constants were chosen on the held-out tail; the final
        # constants use the whole record, as any model is refitted after its selection.
        program = scored[i][2]
        if refine_max_nfev:
            program = refine_program(program, whole, refine_max_nfev)
        model = ProgramModel(program)
        output = model.predict(X_train)
        # Two forms of one function (x + x and 2 * x, or a structure and the same structure
        # with one redundant factor, refitted to almost the same solution) are one model, not
        # the two best.
        if any(_same_model(output, seen, increment_train) for seen in chosen_outputs):
            continue
        chosen_outputs.append(output)
        equation = _next_position_equation(program, names)
        models.append(
            _model_report(f"GP {len(models) + 1}", equation, program.size, model, records, data,
                    features)
        )
    arx = LinearRegression().fit(X_train, increment_train)
    models.append(_model_report("ARX", _arx_equation(arx, names), 4, arx, records, data, features))
    return models


def run_experiment(
    records: Mapping[str, pd.DataFrame],
    estimator: GPRegressor | None = None,
    *,
    features: DynamicFeatures | None = None,
    train_record: str = "train",
    n_models: int = 2,
    on_candidates: Callable[[int], None] | None = None,
    prior_knowledge: bool = True,
    holdout: float = 0.3,
    max_candidates: int = 6,
    max_candidate_size: int = 40,
    refine_max_nfev: int = 40,
    linear_terms: bool = True,
    variable_names: Sequence[str] = FEATURE_NAMES,
) -> ExperimentResult:
    """Identify the actuator on one record with GP and ARX and score both on every record.

    The GP part has four stages, all on the training record:

    1. GP searches for the increment ``f(x1, x2, x3)`` one step ahead, its population seeded
       with :func:`prior_knowledge_seeds` (when ``prior_knowledge``).
    2. The best program of every run and the smallest-error members of the Pareto front (up
       to ``max_candidates``, none over ``max_candidate_size`` nodes) and the prior-knowledge
       seeds become candidates; each gets an explicit linear part (``a + b*x1 + c*x2 + d*x3 +
       f``) unless it already has one (and when ``linear_terms``).
    3. Every constant of each candidate is refitted to the free-run (output) error on the
       first ``1 - holdout`` of the training record
       (:func:`~skgp_ehsi.experiment._refine.refine_program`),
       then the candidate is simulated over the whole training record and scored on its
       held-out tail, which it was not fitted on. The smallest candidate within one standard
       error of the best held-out error is GP 1, and so on
       (:func:`~skgp_ehsi.gp.holdout.select_order`).
    4. The chosen models' constants are refitted on the whole training record.

    The validation records are only scored, never used to fit or choose.

    Parameters
    ----------
    records : mapping of str to pandas.DataFrame
        Records with the columns ``time``, ``command``, ``position`` and ``speed`` (as
        :func:`~skgp_ehsi.datasets.load_actuator_records` returns), evenly sampled.
    estimator : GPRegressor or None, default=None
        The GP settings (cloned, then fitted on the training record's increments).
        None means ``GPRegressor(n_runs=4, random_state=0, **MAIN_JOB_SETTINGS)``.
    features : DynamicFeatures or None, default=None
        How to read the records: columns, speed source and the speed filter's time constant,
        which the free-run simulation re-applies to its own positions (for the bundled data,
        ``speed_time_constant=0.02``). It must build exactly ``x1, x2, x3``.
        None means ``DynamicFeatures()``.
    train_record : str, default="train"
        The record to fit on; the others validate.
    n_models : int, default=2
        GP equations to report, best first (the paper's Table I shows two).
    on_candidates : callable or None, default=None
        Called with the number of GP candidates before they are refined (for progress).
    prior_knowledge : bool, default=True
        Add :func:`prior_knowledge_seeds` to the estimator's ``seed_programs``.
    holdout : float in (0, 1), default=0.3
        Share of the training record, at its end, held out to choose among the candidates.
    max_candidates : int, default=6
        GP candidates refined by output error, besides the seeds (each costs a few seconds).
    max_candidate_size : int, default=40
        Pareto-front members larger than this many nodes are not candidates.
    refine_max_nfev : int, default=40
        Residual evaluations per output-error fit; 0 skips the refinement, so candidates
        compete with the constants GP gave them.
    linear_terms : bool, default=True
        Give each candidate the explicit linear part of stage 2. With ``prior_knowledge``
        and ``refine_max_nfev`` off too, the candidates are the GP's programs as it found
        them, the paper's procedure (``skgp-ehsi --paper``).
    variable_names : sequence of 3 str, default=("x1", "x2", "x3")
        How the reported equations and the search's own tables name the position, the speed
        and the command (the CLI passes the columns of a user's files). Names that are not
        identifiers are cleaned as ``GPRegressor`` cleans column names; the cleaned names are
        ``ExperimentResult.variable_names``. An ``estimator`` given with ``seed_programs``
        writes them in these names.

    Returns
    -------
    result : ExperimentResult

    Raises
    ------
    ExperimentInterrupted
        On Ctrl-C after the GP search (a Ctrl-C during the search ends it early with the best
        programs found, as :class:`GPRegressor` does): it says which stage stopped and holds
        the fitted search.

    Examples
    --------
    >>> from skgp_ehsi import GPRegressor
    >>> from skgp_ehsi.datasets import load_actuator_records
    >>> from skgp_ehsi.dynamics import DynamicFeatures
    >>> records = {k: v.iloc[:600] for k, v in load_actuator_records().items()}
    >>> gp = GPRegressor(population_size=60, generations=4, random_state=0)
    >>> features = DynamicFeatures(speed_time_constant=0.02)
    >>> result = run_experiment(records, gp, features=features, n_models=1, max_candidates=2,
    ...                         refine_max_nfev=5)
    >>> [report.name for report in result.models]
    ['GP 1', 'ARX']
    >>> result.metrics_frame().shape
    (6, 7)
    """
    if train_record not in records:
        raise ValueError(f"train_record {train_record!r} is not among the records {list(records)}.")
    if not (isinstance(n_models, int) and n_models >= 1):
        raise ValueError(f"n_models must be a positive integer, got {n_models!r}.")
    if not 0.0 < holdout < 1.0:
        raise ValueError(f"holdout must be in (0, 1), got {holdout!r}.")
    for name, value, low in [("max_candidates", max_candidates, 0),
                             ("max_candidate_size", max_candidate_size, 1),
                             ("refine_max_nfev", refine_max_nfev, 0)]:
        if not (isinstance(value, int) and value >= low):
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}.")
    if isinstance(variable_names, str) or len(variable_names) != len(FEATURE_NAMES):
        raise ValueError("variable_names must name the position, the speed and the command, "
                         f"got {variable_names!r}.")
    names = expression_names(list(variable_names), len(FEATURE_NAMES))
    if max_candidates == 0 and not prior_knowledge:
        raise ValueError("With max_candidates=0 and prior_knowledge=False there is no GP "
                         "candidate to report.")
    records = {train_record: records[train_record]} | {
        k: v for k, v in records.items() if k != train_record
    }
    features = DynamicFeatures() if features is None else features
    if features.position_lags or features.command_lags or features.speed is None:
        raise ValueError("features must build exactly x1, x2, x3: no lags, and a speed.")
    data = {name: _one_step_data(record, features) for name, record in records.items()}
    X_train, increment_train = data[train_record]

    estimator = (
        clone(estimator)
        if estimator is not None
        else GPRegressor(n_runs=4, random_state=0, **MAIN_JOB_SETTINGS)
    )
    seeds = prior_knowledge_seeds(X_train, increment_train) if prior_knowledge else []
    seed_set = FunctionSet.from_names(FUNCTION_SET)
    seed_programs = [parse(text, list(FEATURE_NAMES), seed_set) for text in seeds]
    available = {f if isinstance(f, str) else f.name for f in estimator.function_set}
    # The seeds join the population only when its function set can express them (they use
    # add, mul and tanh); they are candidates below in any case. The search sees the
    # variables by their reported names, so that its own tables (runs_, pareto_front_) use
    # them too; the seeds are written in those names.
    if seeds and {"add", "mul", "tanh"} <= available:
        named = [program.to_infix(names) for program in seed_programs]
        estimator.set_params(seed_programs=[*(estimator.seed_programs or ()), *named])
    estimator.fit(pd.DataFrame(X_train, columns=names), increment_train)

    found = candidate_programs(estimator, max_candidates, max_candidate_size)
    # The seeds compete too. One-step constant fitting tends to drive a seed's friction slope
    # k to a sign function (k ~ 1e4), where the output-error fit has no gradient left to
    # bring it back; the seed as written, from the one-step least-squares start, does not
    # have that problem. Which of them wins is decided on the held-out tail like the rest.
    origin_of: dict[Program, str] = dict(found)
    for program, origin in zip(seed_programs, SEED_NAMES[: len(seeds)], strict=True):
        # A seed that survived in a run's front unchanged is still the seed (every run had it).
        origin_of[program] = origin
    origins = list(origin_of.values())
    candidates = [
        with_linear_terms(program, X_train, increment_train) if linear_terms else program
        for program in origin_of
    ]
    if on_candidates is not None:
        on_candidates(len(candidates))
    reader = clone(features).fit(records[train_record])
    rows = reader.transform(records[train_record])
    dt = reader.sampling_period_ or 1.0
    split = round((1.0 - holdout) * rows.shape[0])
    estimation = refinement_problem(rows[:split], features, dt)
    whole = refinement_problem(rows, features, dt)
    # Each fit is independent and deterministic, so the result does not depend on n_jobs.
    # Ctrl-C from here on stops at once: the search is complete, the choice is not.
    try:
        fits = Parallel(n_jobs=estimator.n_jobs)(
            delayed(refine_candidate)(program, estimation, whole, split, refine_max_nfev)
            for program in candidates
        )
    except KeyboardInterrupt:
        raise ExperimentInterrupted("refitting the candidates to their free-run error",
                                    estimator) from None
    scored = [(score, program.size, program) for score, program in fits]
    order = select_order([(score, size) for score, size, _ in scored])
    # The runs made: an interrupted fit may have fewer than n_runs.
    stability = choice_stability([(score, size) for score, size, _ in scored], origins,
                                 len(estimator.runs_))
    table = pd.DataFrame(
        [
            {"holdout_free_run_rms": scored[i][0].rms,
             "holdout_rms_margin": scored[i][0].rms_limit - scored[i][0].rms,
             "complexity": scored[i][1],
             "origin": origins[i],
             "equation": _next_position_equation(scored[i][2], names)}
            for i in order
        ]
    )

    try:
        models = _chosen_reports(scored, order, n_models, refine_max_nfev, whole, X_train,
                                 increment_train, names, records, data, features)
    except KeyboardInterrupt:
        raise ExperimentInterrupted("refitting and scoring the chosen models", estimator) from None
    return ExperimentResult(
        models=models,
        estimator=estimator,
        candidates=table,
        records=dict(records),
        train_record=train_record,
        settings=estimator.get_params(deep=False),
        stability=stability,
        variable_names=tuple(names),
        train_data=(X_train, increment_train),
    )


def compare_table(result: ExperimentResult, kinds: Sequence[str] = ("one_step_rms",
                                                                   "free_run_rms")) -> pd.DataFrame:
    """The paper's Table I layout: one row per model, one column per (error, record)."""
    frame = result.metrics_frame().pivot(index="model", columns="record", values=list(kinds))
    order = [report.name for report in result.models]
    return frame.reindex(order)[[(k, r) for k in kinds for r in result.records]]

