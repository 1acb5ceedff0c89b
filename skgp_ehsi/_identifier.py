"""GPSystemIdentifier: a GP model of a dynamic system, fitted and judged in free run."""

from __future__ import annotations

import warnings
from numbers import Integral, Real
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, _fit_context
from sklearn.metrics import r2_score
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import check_is_fitted

from ._common.params import (
    GP_PARAMETER_CONSTRAINTS,
    IDENTIFIER_EXCLUDED,
)
from ._identification.linear import LinearModelsMixin
from ._identification.records import (
    check_initial_output,
    free_run,
    is_record_call,
    is_record_list,
    read_records,
    regressor_names,
)
from ._identification.search import SearchMixin
from ._identification.selection import (
    RANKINGS,
    SELECTION_RULES,
)
from .dynamics import SimulationDivergedWarning, filter_coefficient, speed_step
from .dynamics._records import PERIOD_RTOL
from .gp.primitives import DEFAULT_FUNCTION_SET
from .gp.simulation import SimulationLayout

__all__ = ["GPSystemIdentifier"]

_GP_CONSTRAINTS = {k: v for k, v in GP_PARAMETER_CONSTRAINTS.items()
                   if k not in IDENTIFIER_EXCLUDED}


class GPSystemIdentifier(SearchMixin, LinearModelsMixin, RegressorMixin, BaseEstimator):
    """Identify a dynamic system by genetic programming, scored by its simulation error.

    The model is one-step, ``y[k+1] = y[k] + f(y[k], y'[k], u[k], lags)`` (or ``y[k+1] = f``
    with ``target="output"``, or the continuous-time ``d2y/dt2 = f`` integrated over each
    period with ``target="derivative"``), but by default candidates are ranked by how well
    they reproduce the measured outputs when fed their own predictions: over segments of
    ``horizon`` steps started from measured states (multiple shooting) or over whole records
    (free run). ``predict`` simulates in free run; ``score`` is the free-run R^2. Read more in
    ``docs/system_identification.md``.

    Parameters
    ----------
    output_lags : int or "auto", default="auto"
        Earlier outputs in the regressors (``y[k-1] .. y[k-output_lags]``). ``"auto"``
        chooses 0 to 8 from the estimation data by a blocked free-run check of a linear model
        in these regressors (see ``orders_``).
    input_lags : int or "auto", default="auto"
        Earlier values of every input (``u[k-1] .. u[k-input_lags]``); ``"auto"`` as for
        ``output_lags``.
    product_check : bool, default=False
        With ``input_lags="auto"``: also check the input lags with a model that adds
        degree-2 products (lags that act only in products, which a linear check cannot see),
        and where that asks for more input lags, evolve a model with each and keep the
        structure that ``selection_rule`` prefers by a 2-fold blocked cross-validation of the
        free run on the estimation records (see ``structures_``); such a fit takes about
        twice as long. Off by default: measured on the records of
        ``docs/system_identification.md``, it helped two and hurt the bundled arm.
    speed : {"auto", "derived", "measured"} or None, default="derived"
        The output's speed as a regressor: derived from the output by the causal filter of
        :func:`~skgp_ehsi.dynamics.derive_speed`, or read from the records' speed columns in
        training. In simulation it is always derived from the simulated output by the same
        filter (:func:`~skgp_ehsi.dynamics.speed_step` with ``speed_time_constant``). None
        leaves it out. ``"auto"`` chooses between ``"derived"`` and None with the lags, by
        the same blocked free-run check (the derived speed spans what one more output lag
        spans, so at an equal number of regressors it is kept; see ``speed_``).
    acceleration : bool, default=False
        Add the acceleration, derived from the speed by the same filter.
    speed_time_constant : float or None, default=None
        Time constant [s] of that low-pass; for a measured speed, the logger's. None: plain
        backward difference.
    sampling_period : float or None, default=None
        Sampling period [s]. None: inferred from the records' time column, else 1 (the speed
        is then per sample).
    target : {"increment", "output", "derivative"}, default="increment"
        What ``f`` predicts: ``y[k+1] - y[k]``, which keeps the trivial ``y[k+1] = y[k]`` from
        dominating at fast sampling, or ``y[k+1]`` itself; or, for a continuous-time model,
        the time derivative of the output's highest state: ``dy/dt = f`` without a speed,
        ``d2y/dt2 = f`` with one (``d3y/dt3`` with the acceleration). The speed (and
        acceleration) are then the model's own states, integrated from ``f``, and every
        sampling period is integrated by fourth-order Runge-Kutta with the inputs held; the
        one-step phase fits ``f`` to forward differences of the highest state. Suits
        fast-sampled mechanical systems, whose discrete increments are tiny; the filtered
        speed of the records starts each simulation, so keep ``speed_time_constant`` short.
        Both engines run them; ``linearize`` and ``state_update`` work on the Runge-Kutta
        step of one sampling period.
    fitness : {"multiple_shooting", "free_run", "one_step"}, default="multiple_shooting"
        What candidates are ranked by: the simulation error over segments of ``horizon``
        steps, over whole records, or the one-step-ahead error.
    horizon : int, default=50
        Steps per multiple-shooting segment.
    switch_generation : int, default=5
        Generations ranked by one-step error before switching to simulation error (see
        :mod:`skgp_ehsi.gp.schedule`); 0 simulates from the start. Ignored for ``"one_step"``.
    divergence_margin : float, default=1.0
        During fitting a trajectory leaving the measured output range widened by this many
        ranges on each side is diverged, and its program gets the worst loss. With
        ``singularity_check``, the interval check bounds programs on that widened range of the
        output, its derivatives and its lags (the inputs keep their measured range), since a
        free run may take them there.
    one_step_weight : float in [0, 1), default=0.0
        Blend after the switch: the loss is ``(1 - w) E_sim / P_sim + w E_1 / P_1``, the
        simulation and one-step errors each relative to persistence's. 0 is pure simulation
        error.
    refine_by_free_run : bool, default=True
        After evolution, refine the constants of the front's best candidates by their
        free-run error over the estimation records (output error) and report the candidate
        with the lowest free-run error (see ``docs/system_identification.md``). False reports
        the front's model chosen by ``model_selection``, as fitted.
    validation_fraction : float in (0, 1) or None, default=None
        Hold out this last share of every record: evolution and refinement see only the
        rest, the candidates are ranked by their free-run error on the held-out tails, and
        the winner is refined once more on the whole records (with ``refine_by_free_run``).
    selection_rule : {"one_standard_error", "lowest_error"}, default="one_standard_error"
        How the ranked candidates (with ``refine_by_free_run`` or ``validation_fraction``)
        are compared: the smallest candidate whose free-run RMS is within one standard error
        of the best (the standard error from five contiguous blocks of the ranking samples;
        see :mod:`skgp_ehsi.gp.holdout`), or the lowest free-run error. Stable candidates
        come first either way. The default was chosen by ``python -m benchmarks.measured``
        on six measured records: its median validation error was lower or equal on all six.
    ranking : {"in_sample", "blocked_cv"}, default="in_sample"
        What the candidates' free-run errors are measured on (with ``refine_by_free_run``
        and without ``validation_fraction``): the estimation records they were refined on,
        or a 2-fold blocked cross-validation inside them (weights refitted and constants
        refined on one half of every record, free run on the other half, both ways), which
        does not reward a candidate for fitting the records it is scored on. The chosen
        candidate is still refined on the whole records.
    inputs : list of str or None, default=None
        Input columns (commands, measured disturbances) of DataFrame records; None means
        ``["command"]``. With ``fit(X, y)`` every column of ``X`` is an input.
    outputs : str, list of str or None, default=None
        Output column(s) of DataFrame records; None means ``"position"``. A list gives 2-D
        predictions, one column per output.
    speed_columns : str, list of str or None, default=None
        Measured speed column(s) for ``speed="measured"``; None means ``"speed"`` for one
        output, ``"<output>_speed"`` for several.
    time_column : str or None, default="time"
        Time column of DataFrame records, used for the sampling period when present. A
        DataFrame ``X`` of ``fit(X, y)`` holding it raises ``ValueError`` (every column of
        ``X`` is an input there); None lets such a column be an input.
    population_size, generations, n_runs, function_set, metric, parsimony_coefficient, \
init_depth, max_depth, max_size, singularity_check, const_range, require_all_features, \
seed_programs, elitism, selection, tournament_size, p_crossover, p_subtree_mutation, \
p_hoist_mutation, p_point_mutation, p_point_replace, linear_scaling, max_terms, \
const_optimization_share, \
const_optimization_max_nfev, fitness_threshold, n_iter_no_change, tol, model_selection, n_jobs, \
engine, random_state, verbose
        The GP settings, with the meaning and defaults of :class:`~skgp_ehsi.GPRegressor`,
        except ``max_size=None``, ``model_selection="accuracy"``, ``max_terms=8`` (models
        linear in up to 8 evolved terms) and ``engine="auto"`` (compiled where numba is
        installed). These defaults, the ``"auto"`` lags and ``refine_by_free_run`` were
        chosen by their free-run error on measured records (``benchmarks/measured.py``, see
        ``docs/system_identification.md``); the regressor's defaults were chosen on static
        benchmark problems. ``max_terms > 1`` needs ``add`` and ``mul`` in
        ``function_set``; ``max_terms=1``, fixed lags and ``refine_by_free_run=False`` give
        the single-tree identifier of earlier versions.
        Under a simulation fitness, ``metric`` is computed on the simulated outputs, and
        linear scaling and constant fitting stay one-step least squares (see Notes), the
        constants fitted on the numpy tape on either engine.
        ``seed_programs`` use the names of ``feature_names_``. For term models with
        ``refine_by_free_run``, every ranked candidate that lacks a term of the seed programs
        is also ranked with it added and its constants refined by free run.

    Attributes
    ----------
    program_ : Program
        Model of the first output: ``f`` with its linear scaling.
    expression_ : str
        ``program_`` as text, with the names of ``feature_names_``, its constants rounded to
        6 significant digits for reading. A free run of the rounded equation drifts from
        ``predict`` where weights nearly cancel (``1.11737 * y - 1.1209 * y_lag1``); the full
        constants are in ``program_.to_infix(feature_names_[0])`` and the exports.
    programs_, expressions_ : list
        One per output.
    feature_names_ : list of list of str
        The regressors of each output's model, in order.
    best_error_ : float
        Training loss of the first output's model under ``fitness``.
    history_ : pandas.DataFrame
        Per generation of the first output's selected run, with a ``fitness`` column saying
        which loss ranked it.
    histories_ : list of pandas.DataFrame
        One per output.
    n_generations_ : int
        Generations of the first output's selected run.
    stop_reason_ : str
        Why that run stopped.
    candidates_ : list of (pandas.DataFrame or None)
        Per output, with ``refine_by_free_run`` or ``validation_fraction``: the candidates
        ranked (front index, -1 for the model linear in the regressors that term models
        always rank too; size, fitness loss, free-run SSE before and after refinement,
        held-out SSE, the free-run RMS they were ranked by and one standard error above it,
        the largest pole modulus of their linearisation at the records' mean output and
        input, stability, whether the seed programs' terms were added, which one was
        chosen); otherwise None.
    output_lags_, input_lags_ : int
        The lags used: the settings, or those chosen for ``"auto"``.
    speed_ : {"derived", "measured"} or None
        The speed option used: the setting, or the one chosen for ``speed="auto"``.
    orders_ : pandas.DataFrame or None
        With ``"auto"`` lags or speed, the blocked free-run score of every structure tried
        (columns ``speed``, missing for None, ``output_lags``, ``input_lags``,
        ``free_run_rms``, ``fitted``: whether the check model could be fitted on both
        halves, with the samples its parameters need, so that ``inf`` there means a
        diverged free run, and ``output``); otherwise None. Where fewer than half of the
        fitted structures have a finite score, ``fit`` warns
        (:class:`~skgp_ehsi.OrderCheckWarning`).
    structures_ : pandas.DataFrame or None
        The input-lag structures evolved, one row each (columns ``output_lags``,
        ``input_lags``, ``n_regressors``, ``blocked_cv_rms``, NaN where only one was evolved,
        and ``chosen``); None in a model loaded from a file, as ``orders_``.
    max_lag_ : int
        ``max(output_lags_, input_lags_)``; a simulation starts from ``max_lag_ + 1``
        samples.
    sampling_period_ : float
        Sampling period used for the derivatives.
    n_outputs_ : int
        Number of outputs.
    n_features_in_ : int
        Number of inputs.
    feature_names_in_ : ndarray of shape (``n_features_in_``,)
        Input names, when they were DataFrame columns.

    See Also
    --------
    skgp_ehsi.GPRegressor : Static symbolic regression.
    skgp_ehsi.gp.simulation : The simulation-error fitness.

    Notes
    -----
    Several records are never joined: lags, derivatives and segments stay inside each. Several
    outputs get one MISO model each, with that output, its derivatives and lags and all
    inputs as regressors; outputs interact only through the shared inputs. A model whose free
    run leaves ``1000 * max|y_train|`` (1000 if ``y_train`` is all zero) stops there:
    ``predict`` warns and returns NaN from that sample on, and ``score`` returns ``-inf``.

    Examples
    --------
    >>> import numpy as np
    >>> from skgp_ehsi import GPSystemIdentifier
    >>> rng = np.random.default_rng(0)
    >>> u = np.repeat(rng.uniform(-1, 1, 20), 15)[:, None]
    >>> y = np.zeros(300)
    >>> for k in range(299):
    ...     y[k + 1] = 0.9 * y[k] + 0.1 * np.tanh(u[k, 0])
    >>> model = GPSystemIdentifier(speed=None, horizon=20, population_size=60, generations=8,
    ...                            function_set=("add", "sub", "mul", "tanh"),
    ...                            random_state=0).fit(u, y)
    >>> bool(model.score(u, y) > 0.999)  # free-run R^2 from the first measured sample
    True
    >>> model.predict(u).shape
    (300,)
    """

    _parameter_constraints: ClassVar[dict] = {
        **_GP_CONSTRAINTS,
        "output_lags": [Interval(Integral, 0, None, closed="left"), StrOptions({"auto"})],
        "input_lags": [Interval(Integral, 0, None, closed="left"), StrOptions({"auto"})],
        "product_check": ["boolean"],
        "speed": [StrOptions({"auto", "derived", "measured"}), None],
        "acceleration": ["boolean"],
        "speed_time_constant": [Interval(Real, 0, None, closed="left"), None],
        "sampling_period": [Interval(Real, 0, None, closed="neither"), None],
        "target": [StrOptions({"increment", "output", "derivative"})],
        "fitness": [StrOptions({"multiple_shooting", "free_run", "one_step"})],
        "horizon": [Interval(Integral, 1, None, closed="left")],
        "switch_generation": [Interval(Integral, 0, None, closed="left")],
        "divergence_margin": [Interval(Real, 0, None, closed="neither")],
        "one_step_weight": [Interval(Real, 0, 1, closed="left")],
        "refine_by_free_run": ["boolean"],
        "validation_fraction": [Interval(Real, 0, 1, closed="neither"), None],
        "selection_rule": [StrOptions(set(SELECTION_RULES))],
        "ranking": [StrOptions(set(RANKINGS))],
        "inputs": [list, tuple, None],
        "outputs": [str, list, tuple, None],
        "speed_columns": [str, list, tuple, None],
        "time_column": [str, None],
    }

    def __init__(
        self,
        *,
        output_lags="auto",
        input_lags="auto",
        product_check=False,
        speed="derived",
        acceleration=False,
        speed_time_constant=None,
        sampling_period=None,
        target="increment",
        fitness="multiple_shooting",
        horizon=50,
        switch_generation=5,
        divergence_margin=1.0,
        one_step_weight=0.0,
        refine_by_free_run=True,
        validation_fraction=None,
        selection_rule="one_standard_error",
        ranking="in_sample",
        inputs=None,
        outputs=None,
        speed_columns=None,
        time_column="time",
        population_size=500,
        generations=50,
        n_runs=1,
        function_set=DEFAULT_FUNCTION_SET,
        metric="sse",
        parsimony_coefficient=0.0,
        init_depth=(3, 6),
        max_depth=20,
        max_size=None,
        singularity_check=True,
        const_range=(-1.0, 1.0),
        require_all_features=True,
        seed_programs=None,
        elitism=0.2,
        selection="roulette",
        tournament_size=7,
        p_crossover=0.9,
        p_subtree_mutation=0.02,
        p_hoist_mutation=0.0,
        p_point_mutation=0.0,
        p_point_replace=0.05,
        linear_scaling=True,
        max_terms=8,
        const_optimization_share=0.1,
        const_optimization_max_nfev=10,
        fitness_threshold=None,
        n_iter_no_change=None,
        tol=0.0,
        model_selection="accuracy",
        n_jobs=None,
        engine="auto",
        random_state=None,
        verbose=0,
    ):
        self.output_lags = output_lags
        self.input_lags = input_lags
        self.product_check = product_check
        self.speed = speed
        self.acceleration = acceleration
        self.speed_time_constant = speed_time_constant
        self.sampling_period = sampling_period
        self.target = target
        self.fitness = fitness
        self.horizon = horizon
        self.switch_generation = switch_generation
        self.divergence_margin = divergence_margin
        self.one_step_weight = one_step_weight
        self.refine_by_free_run = refine_by_free_run
        self.validation_fraction = validation_fraction
        self.selection_rule = selection_rule
        self.ranking = ranking
        self.inputs = inputs
        self.outputs = outputs
        self.speed_columns = speed_columns
        self.time_column = time_column
        self.population_size = population_size
        self.generations = generations
        self.n_runs = n_runs
        self.function_set = function_set
        self.metric = metric
        self.parsimony_coefficient = parsimony_coefficient
        self.init_depth = init_depth
        self.max_depth = max_depth
        self.max_size = max_size
        self.singularity_check = singularity_check
        self.const_range = const_range
        self.require_all_features = require_all_features
        self.seed_programs = seed_programs
        self.elitism = elitism
        self.selection = selection
        self.tournament_size = tournament_size
        self.p_crossover = p_crossover
        self.p_subtree_mutation = p_subtree_mutation
        self.p_hoist_mutation = p_hoist_mutation
        self.p_point_mutation = p_point_mutation
        self.p_point_replace = p_point_replace
        self.linear_scaling = linear_scaling
        self.max_terms = max_terms
        self.const_optimization_share = const_optimization_share
        self.const_optimization_max_nfev = const_optimization_max_nfev
        self.fitness_threshold = fitness_threshold
        self.n_iter_no_change = n_iter_no_change
        self.tol = tol
        self.model_selection = model_selection
        self.n_jobs = n_jobs
        self.engine = engine
        self.random_state = random_state
        self.verbose = verbose

    # -- fitting -------------------------------------------------------------------------------

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y=None):
        """Evolve one model per output from one or several records.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_inputs), DataFrame record, or list of records
            The inputs of one experiment (with ``y``); or, with ``y=None``, one DataFrame
            record or a list of them holding the time, input and output columns; or a list of
            input arrays, one per experiment (with a list ``y``).
        y : array-like of shape (n_samples,) or (n_samples, n_outputs), list, or None
            Measured outputs, aligned with ``X``.

        Returns
        -------
        self : GPSystemIdentifier
        """
        self._record_mode = is_record_call(X, y)
        records = read_records(self, X, y, reset=True, record_mode=self._record_mode)
        if self.acceleration and self.speed is None:
            raise ValueError("acceleration=True derives it from the speed; set speed too.")
        n_outputs = {y.shape[1] for y in records.outputs}
        if len(n_outputs) != 1:
            raise ValueError(f"the records have different numbers of outputs: {n_outputs}.")
        self.n_outputs_ = n_outputs.pop()
        self._one_dimensional = records.one_dimensional and self.n_outputs_ == 1
        stamped = records.sampling_period
        if (self.sampling_period and stamped
                and abs(stamped - self.sampling_period) > PERIOD_RTOL * self.sampling_period):
            raise ValueError(
                f"sampling_period={self.sampling_period:g} contradicts the records' time "
                f"stamps, {stamped:g} s apart; drop one of the two or resample the records."
            )
        self.sampling_period_ = float(self.sampling_period or stamped or 1.0)
        self._evolve_structures(records)
        self.program_, self.expression_ = self.programs_[0], self.expressions_[0]
        self.history_ = self.histories_[0]
        return self

    def _layout(self, output_lags=None, input_lags=None, *, speed="fitted") -> SimulationLayout:
        n_derivatives = self._n_derivatives(self.speed_ if speed == "fitted" else speed)
        return SimulationLayout(
            n_inputs=self.n_features_in_,
            output_lags=self.output_lags_ if output_lags is None else output_lags,
            input_lags=self.input_lags_ if input_lags is None else input_lags,
            n_derivatives=n_derivatives,
            sampling_period=self.sampling_period_,
            alpha=filter_coefficient(self.sampling_period_, self.speed_time_constant),
            derivative_step=speed_step if n_derivatives else None,
            increment=self.target == "increment",
            continuous=self.target == "derivative",
        )

    def _regressor_names(self) -> list[list[str]]:
        """Each output's regressor names, as the settings and the fitted inputs define them."""
        input_names = (
            list(self.feature_names_in_) if hasattr(self, "feature_names_in_")
            else [f"u{i}" for i in range(self.n_features_in_)]
        )
        return [regressor_names(input_names, output, self._n_derivatives(self.speed_),
                                self.output_lags_, self.input_lags_)
                for output in self._output_names()]

    def _n_derivatives(self, speed) -> int:
        return 0 if speed is None else 1 + bool(self.acceleration)

    def _output_names(self) -> list[str]:
        if self._record_mode:
            outputs = self.outputs if self.outputs is not None else "position"
            return [outputs] if isinstance(outputs, str) else list(outputs)
        return ["y"] if self.n_outputs_ == 1 else [f"y{o}" for o in range(self.n_outputs_)]

    # -- simulation ----------------------------------------------------------------------------

    def _simulate(self, u, initial, initial_speed):
        """Free run of every output model from ``initial`` (n_init, n_out); (N, n_out)."""
        prediction, diverged = free_run(
            self.programs_, self._layout(), u, initial, initial_speed, self.max_lag_,
            self.speed_time_constant, self._band,
        )
        if diverged:
            warnings.warn(
                f"The free run of output(s) {diverged} left +-{self._band[1]:g} and was "
                "stopped; the prediction is NaN from there on.",
                SimulationDivergedWarning,
                stacklevel=3,
            )
        return prediction

    def _free_runs(self, X, y, initial_output, need_outputs):
        """``(prediction, measured or None)`` of every record in ``X``."""
        check_is_fitted(self)
        records = read_records(
            self, X, y, reset=False, record_mode=self._record_mode, need_outputs=need_outputs
        )
        runs = []
        for r, u in enumerate(records.inputs):
            measured = records.outputs[r] if records.outputs is not None else None
            initial = measured
            if initial_output is not None:
                initial = check_initial_output(initial_output, self.n_outputs_,
                                               self.max_lag_)
            speed = records.speeds[r] if records.speeds is not None else None
            runs.append((self._simulate(u, initial, speed), measured))
        return runs

    def predict(self, X, initial_output=None):
        """Simulate in free run: after the initial state, the model sees only its own outputs.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_inputs), DataFrame record or list of records
            Inputs as in :meth:`fit`. A record that holds the output columns gives the
            initial state (its first ``max_lag_ + 1`` samples, and the measured speed with
            ``speed="measured"``).
        initial_output : array-like of shape (n_initial,) or (n_initial, n_outputs), optional
            Outputs at the first samples, oldest first, overriding the record's; None and no
            output columns means starting at rest at 0. At most ``max_lag_ + 1`` samples;
            fewer are padded at the front with the first.

        Returns
        -------
        y_pred : ndarray of shape (n_samples,) or (n_samples, n_outputs), or list of them
            The initial samples, then the simulated outputs (NaN after a divergence).
        """
        several = is_record_list(X)
        runs = self._free_runs(X, None, initial_output, need_outputs=False)
        predictions = [p[:, 0] if self._one_dimensional else p for p, _ in runs]
        return predictions if several else predictions[0]

    def score(self, X, y=None):
        """Free-run R^2 over the simulated samples (initial state excluded).

        Each record is simulated from its own first ``max_lag_ + 1`` measured outputs; the
        samples of all records are pooled and, for several outputs, R^2 is averaged over them
        uniformly. A diverged free run scores ``-inf``.

        Parameters
        ----------
        X : array-like, DataFrame record or list of records
            As in :meth:`fit`.
        y : array-like, list or None
            Measured outputs, as in :meth:`fit`.

        Returns
        -------
        score : float
        """
        runs = self._free_runs(X, y, None, need_outputs=True)
        start = self.max_lag_ + 1
        predicted = np.concatenate([p[start:] for p, _ in runs])
        measured = np.concatenate([m[start:] for _, m in runs])
        if measured.shape[0] == 0:
            raise ValueError(f"nothing to score after the {start} initial sample(s).")
        if not np.all(np.isfinite(predicted)):
            return -np.inf
        return float(r2_score(measured, predicted))

    # -- the model file's hooks (skgp_ehsi.persistence) ---------------------------------------
    def _model_file_state(self) -> dict:
        """The fitted state a model file keeps beyond the public attributes: the free run's
        divergence band and how the training data was given (records or arrays, 1-d y)."""
        return {"band": [float(v) for v in self._band], "record_mode": bool(self._record_mode),
                "one_dimensional": bool(self._one_dimensional)}

    def _restore_model_file_state(self, state: dict) -> None:
        """Set what :meth:`_model_file_state` returned (checked by the model file's reader)."""
        self._band = (float(state["band"][0]), float(state["band"][1]))
        self._record_mode = bool(state["record_mode"])
        self._one_dimensional = bool(state["one_dimensional"])

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        tags.target_tags.multi_output = True
        # Free run of a dynamic model: i.i.d. random rows have no dynamics to reproduce.
        tags.regressor_tags.poor_score = True
        return tags
