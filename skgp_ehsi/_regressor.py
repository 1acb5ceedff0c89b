"""GPRegressor: the tree-based genetic programming of Bamshad et al. (2015) as a regressor."""

from __future__ import annotations

import warnings
from typing import ClassVar

import numpy as np
from sklearn.base import BaseEstimator, RegressorMixin, _fit_context
from sklearn.utils import check_random_state
from sklearn.utils.validation import check_is_fitted

from ._common.params import GP_PARAMETER_CONSTRAINTS, build_config, parse_seed_programs
from ._common.progress import progress_reporter
from ._common.results import (
    EXPRESSION_PRECISION,
    expression_names,
    history_frame,
    merged_front,
    pareto_frame,
    runs_frame,
    scaled_program,
    select_from_front,
    warn_if_poles,
)
from ._common.scaling_terms import supported_scaling
from ._common.validation import check_error_is_finite, validate_fit_input, validate_predict_input
from .gp import compiled
from .gp.evaluate import evaluate, feature_rows
from .gp.fitness import linear_scaling
from .gp.parallel import FitData, basis_evaluator
from .gp.primitives import DEFAULT_FUNCTION_SET
from .gp.pruning import prune_subtrees
from .gp.runs import best_run, run_independent
from .gp.simplify import affine_parts, simplify
from .gp.terms import prune_terms

__all__ = ["FitInterruptedWarning", "GPRegressor", "NonFinitePredictionWarning"]


class FitInterruptedWarning(UserWarning):
    """A fit was stopped early (Ctrl-C); the model holds the best program found so far."""


class NonFinitePredictionWarning(UserWarning):
    """The model produced inf or NaN, typically for inputs far outside the training range."""


class GPRegressor(RegressorMixin, BaseEstimator):
    """Symbolic regression by tree-based genetic programming.

    Evolves expression trees over the input features with the method of Bamshad, Jegal & Yang
    (2015), "System identification using genetic programming for electro-hydraulic actuator":
    random initial trees of ``init_depth`` levels that contain every input, elitism, roulette
    wheel (or tournament) selection, subtree crossover and mutations under a depth limit,
    SSE fitness, stopping on a generation count, a fitness threshold or convergence, and
    several independent runs with the best kept. By default each program is linearly scaled
    (Keijzer 2003) and the constants of the best programs are fitted by least squares; both are
    modern additions that :data:`PAPER_SETTINGS` turns off.

    Parameters
    ----------
    population_size : int, default=500
        Programs per generation.
    generations : int, default=50
        Populations evaluated per run, the initial one included (with ``warm_start``, the total).
    n_runs : int, default=1
        Independent runs; the one with the lowest training error is kept.
    function_set : sequence of str or Primitive, default=("add", "sub", "mul", "div", "tanh")
        Built-in names (add, sub, mul, div, inv, neg, square, sqrt, log, exp, sin, cos,
        tanh, abs, sat, deadzone; protected rules and the scaling of sat and deadzone in
        :mod:`skgp_ehsi.gp.primitives`) or primitives from
        :func:`make_function`.
    metric : {"sse", "mse", "rmse", "mae", "r2"} or Fitness, default="sse"
        Fitness to minimise; ``"r2"`` minimises ``1 - R^2``. See :func:`make_fitness`.
    parsimony_coefficient : float, default=0.0
        Added to the error per node, for selection only (bloat control).
    init_depth : (int, int), default=(3, 6)
        Levels of the initial trees (root = level 1); the top two levels are binary functions.
        The paper's (3, 10) is in :data:`PAPER_SETTINGS`; with many inputs it starts from
        trees of hundreds of nodes, so the default is shallower.
    max_depth : int, default=20
        Deepest tree allowed; deeper offspring are refused and the operator retries. It must
        be at least ``init_depth``'s upper bound (6 by default): a grid over ``max_depth``
        below that needs ``init_depth`` lowered with it.
    max_size : int or None, default=50
        Largest tree allowed, in nodes (before linear scaling adds its two constants);
        larger offspring are refused and the operator retries, as for ``max_depth``. None: no
        limit beyond the depth (the paper's rule, in :data:`PAPER_SETTINGS`). Initial trees
        are bounded by ``init_depth`` only; a ``max_size`` below the smallest tree it allows
        (7 nodes from 3 levels on) is refused. 50 is Operon's default ``max_length``; with
        the other defaults the reported models of the 24 benchmark problems have a median
        of 23.5 nodes and a mean test R^2 of 0.978 over seeds 0-4 (the user guide's "GP
        concepts", written by ``python -m benchmarks.run --families throughput,accuracy
        --seeds 0,1,2,3,4``).
    singularity_check : bool, default=True
        Report only programs whose output interval arithmetic bounds on the box of the
        training inputs (Keijzer 2003): a protected division by, or a logarithm of, a subtree
        whose range there includes zero is a pole between the samples, where predictions run
        off to huge values. Such programs still evolve; they are kept out of the Pareto front
        and so out of the reported model, unless no program of the fit is bounded (then the
        front is of programs with poles and :class:`SingularModelWarning` says so).
        ``history_``, ``runs_``, ``best_error_`` and ``fitness_threshold`` concern the whole
        search, programs with poles included. See :mod:`skgp_ehsi.gp.intervals`.
    const_range : (float, float) or None, default=(-1.0, 1.0)
        Range of random constants; None for no constants.
    require_all_features : bool, default=True
        Every initial random tree contains every input.
    seed_programs : list of str, default=None
        Expressions of prior knowledge placed in the initial population (with the feature
        names of ``X``, or ``x0, x1, ...``).
    elitism : float, default=0.2
        Share of the best programs copied unchanged to the next generation.
    selection : {"roulette", "tournament"}, default="roulette"
        Parent selection. Roulette is fitness-proportionate on a scale-free transform of the
        error (see :func:`skgp_ehsi.gp.selection.roulette_probabilities`).
    tournament_size : int, default=7
        Contestants per tournament.
    p_crossover : float, default=0.9
        Probability that a child is made by subtree crossover.
    p_subtree_mutation : float, default=0.02
        Probability of subtree mutation.
    p_hoist_mutation : float, default=0.0
        Probability of hoist mutation.
    p_point_mutation : float, default=0.0
        Probability of point mutation; the remaining probability is reproduction.
    p_point_replace : float, default=0.05
        Per-node replacement probability within a point mutation.
    linear_scaling : bool, default=True
        Score each program as ``a + b f(x)`` with least-squares ``a, b``; the reported model
        includes them.
    max_terms : int, default=1
        Above 1, a program is a linear-in-parameters model: its root is split at ``+`` and
        ``-`` into up to ``max_terms`` terms, each weighted by least squares with an intercept
        (multi-gene GP; see :mod:`skgp_ehsi.gp.terms`), and the weights are written into the
        program. 1 keeps one tree with ``linear_scaling``.
    const_optimization_share : float, default=0.1
        Share of the population (the best new programs with constants) whose constants are
        fitted by nonlinear least squares each generation; 0 switches it off.
    const_optimization_max_nfev : int, default=10
        Function-evaluation budget of each constant fit.
    fitness_threshold : float, default=None
        Stop once the best error is at or below it.
    n_iter_no_change : int, default=None
        Stop after this many generations without an improvement larger than ``tol``.
    tol : float, default=0.0
        Improvement that counts for ``n_iter_no_change``.
    model_selection : {"accuracy", "best"}, default="best"
        Report the most accurate program, or the best accuracy-for-complexity trade-off of the
        Pareto front (see ``pareto_front_``): among the programs within 1.5 times the lowest
        training error, the one whose error falls most steeply with complexity (PySR's
        default criterion). ``"best"`` resists fitting noise with bloat; ``"accuracy"`` is
        the paper's choice (in :data:`PAPER_SETTINGS`).
    n_jobs : int, default=None
        Joblib workers: independent runs in parallel when ``n_runs > 1``, otherwise batches of
        programs scored in parallel (serial when the problem is too small to pay off). The
        result does not depend on ``n_jobs``.
    engine : {"numpy", "compiled", "auto"}, default="numpy"
        The interpreter that evaluates programs for one-step scoring: the numpy reference,
        or the compiled one (numba, the ``fast`` extra: ``pip install "skgp_ehsi[fast]"``),
        which evaluates a block of programs in one call; ``"auto"`` takes the compiled one
        where numba is installed. Outputs agree to 1e-12 relative (the C library's
        transcendental functions may differ from numpy's in the last bit), so fitted models
        may differ between engines; within an engine the same seed gives the same model.
        On the compiled engine the constants are fitted on the compiled tape as well (the
        numpy solver's steps, within rounding of the numpy tape's).
    random_state : int, RandomState instance or None, default=None
        Seed of every random choice.
    verbose : int, default=0
        0: quiet. 1: print a table row per generation. 2 or more: show a progress bar
        (generation, best error, time left; needs tqdm, ``pip install "skgp_ehsi[progress]"``).
    warm_start : bool, default=False
        Continue the previous populations up to ``generations`` instead of starting anew.
        The continued fit needs the earlier fit's features (their number, and their names
        where it had names): other ``X`` raises ``ValueError``.

    Attributes
    ----------
    program_ : Program
        The selected program, linear scaling included: its intercept and slope, each unless
        the training data do not support it by the Bayesian information criterion (then 0
        and 1, the other refitted alone), so that a law found exactly on noisy data is not
        reported with offset and gain fitted to the noise; simplified without changing its
        outputs (constant subtrees folded, ``x - x`` and the like removed; see
        :mod:`skgp_ehsi.gp.simplify`); and pruned of subtrees that do not earn their place
        (replaced by their mean or by one of their children, chains of constants merged, as
        long as the training squared error rises by less than 1e-5 of the target's variance
        and 1 % of its own; see :mod:`skgp_ehsi.gp.pruning`). ``pareto_front_`` lists the
        programs as scored, both terms included.
    expression_ : str
        ``program_`` as readable text (6 significant digits) with the feature names.
    best_error_ : float
        Training error (the metric's loss) of the most accurate program.
    history_ : pandas.DataFrame
        One row per generation of the selected run: best, best-ever, mean and median error,
        best size and depth, mean size, invalid programs, cumulative evaluations, seconds.
    n_generations_ : int
        Generations evaluated in the selected run.
    runs_ : pandas.DataFrame
        One row per run: best error, expression, size, depth, generations, stop reason and
        ``program`` (the run's best, both scaling terms included). In this table and in
        ``pareto_front_`` the expression is the program simplified for reading (constant
        subtrees folded; the same outputs), its size and ``program`` as evolved.
    pareto_front_ : pandas.DataFrame
        Error against complexity (size) over all runs and generations, non-dominated only:
        columns ``complexity``, ``error``, ``expression``, ``program`` (both scaling terms
        included), ``selected`` (True on the row ``program_`` comes from) and ``run`` (the
        first run whose own front holds it).
    stop_reason_ : str
        Why the selected run stopped: "generations", "fitness_threshold",
        "n_iter_no_change" or "interrupted".
    n_features_in_ : int
        Number of features seen during fit.
    feature_names_in_ : ndarray of shape (``n_features_in_``,)
        Names of features seen during fit, when ``X`` has string column names.

    See Also
    --------
    PAPER_SETTINGS : the paper's exact settings, ``GPRegressor(**PAPER_SETTINGS)``.

    Examples
    --------
    >>> import numpy as np
    >>> from skgp_ehsi import GPRegressor
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-1, 1, size=(200, 2))
    >>> y = 3 * X[:, 0] + np.tanh(X[:, 1])
    >>> model = GPRegressor(population_size=100, generations=10, random_state=0).fit(X, y)
    >>> model.score(X, y) > 0.999
    True

    The paper's exact settings are one call away:

    >>> from skgp_ehsi import PAPER_SETTINGS
    >>> paper = GPRegressor(**PAPER_SETTINGS, random_state=0)
    >>> paper.population_size, paper.generations
    (50, 300)
    """

    _parameter_constraints: ClassVar[dict] = dict(GP_PARAMETER_CONSTRAINTS)

    def __init__(
        self,
        *,
        population_size=500,
        generations=50,
        n_runs=1,
        function_set=DEFAULT_FUNCTION_SET,
        metric="sse",
        parsimony_coefficient=0.0,
        init_depth=(3, 6),
        max_depth=20,
        max_size=50,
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
        max_terms=1,
        const_optimization_share=0.1,
        const_optimization_max_nfev=10,
        fitness_threshold=None,
        n_iter_no_change=None,
        tol=0.0,
        model_selection="best",
        n_jobs=None,
        engine="numpy",
        random_state=None,
        verbose=0,
        warm_start=False,
    ):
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
        self.warm_start = warm_start

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X, y, sample_weight=None):
        """Evolve programs that predict ``y`` from ``X``.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)
            Inputs; a DataFrame's column names appear in the expression.
        y : array-like of shape (n_samples,)
            Target.
        sample_weight : array-like of shape (n_samples,), default=None
            Non-negative weights of the samples in the fitness.

        Returns
        -------
        self : GPRegressor
        """
        # A warm start continues populations over the earlier fit's features: X must have them.
        continuing = self.warm_start and hasattr(self, "_run_states")
        X, y, sample_weight = validate_fit_input(self, X, y, sample_weight, reset=not continuing)
        self._fit_data(X, y, sample_weight)
        return self

    def _fit_data(self, X: np.ndarray, y: np.ndarray, sample_weight: np.ndarray) -> None:
        names = expression_names(getattr(self, "feature_names_in_", None), X.shape[1])
        params = self.get_params(deep=False)
        config = build_config(params, X.shape[1], compiled_constant_fit=True)
        check_error_is_finite(config.fitness, y, sample_weight)
        seeds = parse_seed_programs(
            self.seed_programs, names, config.function_set, config.max_depth, config.max_size
        )
        continuing = self.warm_start and hasattr(self, "_run_states")
        if continuing:
            states, seed = self._run_states, self._seed
        else:
            states, seed = None, int(check_random_state(self.random_state).randint(2**31 - 1))
        data = FitData(feature_rows(X), np.ascontiguousarray(y), sample_weight)
        with progress_reporter(self.verbose, self.n_runs, config.generations) as report:
            states = run_independent(
                config, data, seed, self.n_runs, seeds=seeds, states=states, n_jobs=self.n_jobs,
                callback_factory=report,
            )
        self._run_states, self._seed = states, seed
        self._set_results(states, names, data)

    def _set_results(self, states, names, data: FitData) -> None:
        chosen = best_run(states)
        state = states[chosen]
        front = merged_front(states)
        if front:
            warn_if_poles(states)
        if not front:
            metric = getattr(self.metric, "name", self.metric)
            raise ValueError(
                f"No program reached a finite {metric!r} error in {state.n_generations} "
                "generation(s): every output or error overflowed or "
                "was NaN. Rescale X and y, or allow constants and linear scaling."
            )
        index = select_from_front(front, self.model_selection)
        program, _, intercept, slope = front[index]
        program = simplify(program)  # the same outputs, without evolution's dead weight
        # A term model's weights are refitted below: it is pruned as if linearly scaled.
        scaled = self.linear_scaling or self.max_terms > 1
        pruned = prune_subtrees(program, data.rows, data.y, data.sample_weight, scaled)
        if pruned is not program and scaled:
            intercept, slope = linear_scaling(evaluate(pruned, data.rows), data.y,
                                              data.sample_weight)
        program = pruned
        if self.max_terms > 1:  # one flat sum, without the terms that do not earn their place
            program = prune_terms(scaled_program(program, intercept, slope), None,
                                  basis_evaluator(data.rows, "numpy"), data.y,
                                  data.sample_weight)
            intercept, slope = 0.0, 1.0  # in the weights now
        intercept, slope = supported_scaling(
            evaluate(program, data.rows), data.y, data.sample_weight, intercept, slope
        )
        if slope != 0.0 and (intercept != 0.0 or slope != 1.0):
            # One offset and one factor in the report, not the scaling's and the program's.
            offset, gain, core = affine_parts(program)
            program, intercept, slope = core, intercept + slope * offset, slope * gain
        self.program_ = scaled_program(program, intercept, slope)
        # Kept for the JSON export, which records the scaling apart from the program.
        self._linear_scaling = (program, float(intercept), float(slope))
        self.expression_ = self.program_.to_infix(names, EXPRESSION_PRECISION)
        self.best_error_ = float(state.best_loss)
        self.history_ = history_frame(state)
        self.n_generations_ = state.n_generations
        self.runs_ = runs_frame(states, names)
        self.pareto_front_ = pareto_frame(front, names, index, states)
        self.stop_reason_ = state.stop_reason
        self._expression_names = names
        if any(s.interrupted for s in states) or len(states) < self.n_runs:
            warnings.warn(
                f"Fit interrupted after {state.n_generations} generation(s) of run {chosen}; "
                "the model holds the best program found so far. Set warm_start=True and call "
                "fit again to continue.",
                FitInterruptedWarning,
                stacklevel=3,
            )

    def predict(self, X):
        """Evaluate the selected program.

        Parameters
        ----------
        X : array-like of shape (n_samples, n_features)

        Returns
        -------
        y_pred : ndarray of shape (n_samples,)
        """
        check_is_fitted(self)
        X = validate_predict_input(self, X)
        y_pred = evaluate(self.program_, feature_rows(X))
        if not np.all(np.isfinite(y_pred)):
            warnings.warn(
                f"{int(np.sum(~np.isfinite(y_pred)))} of {y_pred.size} predictions are not "
                "finite (inputs far outside the training range?).",
                NonFinitePredictionWarning,
                stacklevel=2,
            )
        return y_pred

    def _stepping_program(self) -> tuple:
        """The selected program and the engine, for the simulator's loop
        (:func:`~skgp_ehsi.dynamics.simulate_record`): the values of :meth:`predict`, without
        its input checks at every step."""
        check_is_fitted(self)
        # A model that was fitted compiled still steps where numba is gone: on numpy.
        usable = self.engine != "numpy" and compiled.is_available()
        return self.program_, "compiled" if usable else "numpy"

    # -- the model file's hooks (skgp_ehsi.persistence) ---------------------------------------
    def _model_file_state(self) -> dict:
        """The fitted state a model file keeps beyond the public attributes: the names the
        expression uses, and the program before its linear scaling with that scaling."""
        raw, intercept, slope = getattr(self, "_linear_scaling", (self.program_, 0.0, 1.0))
        return {"expression_names": list(self._expression_names), "unscaled_program": raw,
                "intercept": float(intercept), "slope": float(slope)}

    def _restore_model_file_state(self, state: dict) -> None:
        """Set what :meth:`_model_file_state` returned (checked by the model file's reader)."""
        self._expression_names = list(state["expression_names"])
        self._linear_scaling = (state["unscaled_program"], float(state["intercept"]),
                                float(state["slope"]))

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        tags.input_tags.allow_nan = False
        return tags
