"""The GP parameters shared by every estimator: one declarative table and its translation.

The constraint objects come from ``sklearn.utils._param_validation``, scikit-learn's own
(private) validation; pyproject.toml pins the scikit-learn range this is tested with.
Checks that tie several parameters together, which the table cannot express, are in
:func:`build_config` and raise ``ValueError`` naming the parameters.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import Any, NamedTuple

import numpy as np
from sklearn.utils._param_validation import Interval, StrOptions

from ..gp.evolution import EvolutionConfig
from ..gp.fitness import BUILTIN_METRICS, Fitness
from ..gp.init import BINARY_TOP_LEVELS
from ..gp.parse import ExpressionSyntaxError, parse
from ..gp.primitives import DEFAULT_FUNCTION_SET, FunctionSet
from ..gp.terms import TERM_FUNCTIONS

__all__ = [
    "GP_PARAMETERS",
    "GP_PARAMETER_CONSTRAINTS",
    "IDENTIFIER_DEFAULTS",
    "IDENTIFIER_EXCLUDED",
    "PAPER_SETTINGS",
    "GPParameter",
    "build_config",
    "resolved_engine",
]

_probability = [Interval(Real, 0, 1, closed="both")]


class GPParameter(NamedTuple):
    """One GP parameter: its default (``GPRegressor``'s) and its scikit-learn constraints."""

    default: Any
    constraints: list


#: The one table of the GP parameters both estimators share: name, default, constraints.
#: ``GPRegressor``'s signature and docstring, and ``GPSystemIdentifier``'s shared part, are
#: checked against it (tests/common/test_params.py).
GP_PARAMETERS: dict[str, GPParameter] = {
    "population_size": GPParameter(500, [Interval(Integral, 2, None, closed="left")]),
    "generations": GPParameter(50, [Interval(Integral, 1, None, closed="left")]),
    "n_runs": GPParameter(1, [Interval(Integral, 1, None, closed="left")]),
    "function_set": GPParameter(DEFAULT_FUNCTION_SET, [list, tuple]),
    "metric": GPParameter("sse", [StrOptions(set(BUILTIN_METRICS)), Fitness]),
    "parsimony_coefficient": GPParameter(0.0, [Interval(Real, 0, None, closed="left")]),
    "init_depth": GPParameter((3, 6), [tuple, list]),
    "max_depth": GPParameter(20, [Interval(Integral, 1, None, closed="left")]),
    "max_size": GPParameter(50, [Interval(Integral, 1, None, closed="left"), None]),
    "singularity_check": GPParameter(True, ["boolean"]),
    "const_range": GPParameter((-1.0, 1.0), [tuple, list, None]),
    "require_all_features": GPParameter(True, ["boolean"]),
    "seed_programs": GPParameter(None, [list, tuple, None]),
    "elitism": GPParameter(0.2, [Interval(Real, 0, 1, closed="left")]),
    "selection": GPParameter("roulette", [StrOptions({"roulette", "tournament"})]),
    "tournament_size": GPParameter(7, [Interval(Integral, 1, None, closed="left")]),
    "p_crossover": GPParameter(0.9, _probability),
    "p_subtree_mutation": GPParameter(0.02, _probability),
    "p_hoist_mutation": GPParameter(0.0, _probability),
    "p_point_mutation": GPParameter(0.0, _probability),
    "p_point_replace": GPParameter(0.05, _probability),
    "linear_scaling": GPParameter(True, ["boolean"]),
    "max_terms": GPParameter(1, [Interval(Integral, 1, None, closed="left")]),
    "const_optimization_share": GPParameter(0.1, _probability),
    "const_optimization_max_nfev": GPParameter(10, [Interval(Integral, 1, None,
                                                             closed="left")]),
    "fitness_threshold": GPParameter(None, [Interval(Real, None, None, closed="neither"),
                                            None]),
    "n_iter_no_change": GPParameter(None, [Interval(Integral, 1, None, closed="left"), None]),
    "tol": GPParameter(0.0, [Interval(Real, 0, None, closed="left")]),
    "model_selection": GPParameter("best", [StrOptions({"accuracy", "best"})]),
    # joblib's meaning: 1, 2, ... workers, or -1, -2, ... for all cores but |n| - 1; 0 is none.
    "n_jobs": GPParameter(None, [Interval(Integral, None, -1, closed="right"),
                                 Interval(Integral, 1, None, closed="left"), None]),
    "engine": GPParameter("numpy", [StrOptions({"numpy", "compiled", "auto"})]),
    "random_state": GPParameter(None, ["random_state"]),
    "verbose": GPParameter(0, ["verbose"]),
    "warm_start": GPParameter(False, ["boolean"]),
}

GP_PARAMETER_CONSTRAINTS: dict = {name: p.constraints for name, p in GP_PARAMETERS.items()}

#: ``GPSystemIdentifier``'s departures from the table: its free-run results on measured
#: records were measured with these defaults (``benchmarks/measured.py``; the regressor's were
#: chosen on static benchmark problems), and it has no ``warm_start`` (continuing a fit across
#: its one-step/simulation switch is not defined).
IDENTIFIER_DEFAULTS: dict = {"max_size": None, "model_selection": "accuracy", "max_terms": 8,
                             "engine": "auto"}
IDENTIFIER_EXCLUDED: frozenset = frozenset({"warm_start"})

#: Bamshad, Jegal & Yang (2015): population 50, 300 generations, initial trees of 3 to 10
#: levels, a 20-level limit, 20 % elitism, roulette wheel, crossover 0.9, mutation 0.02, tanh in
#: the library, SSE fitness, and no linear scaling or constant fitting (the paper has neither).
PAPER_SETTINGS: dict = {
    "population_size": 50,
    "generations": 300,
    "function_set": ("add", "sub", "mul", "div", "tanh"),
    "metric": "sse",
    "init_depth": (3, 10),
    "max_depth": 20,
    "max_size": None,
    "singularity_check": False,
    "model_selection": "accuracy",
    "elitism": 0.2,
    "selection": "roulette",
    "p_crossover": 0.9,
    "p_subtree_mutation": 0.02,
    "p_hoist_mutation": 0.0,
    "p_point_mutation": 0.0,
    "linear_scaling": False,
    "const_optimization_share": 0.0,
}


def _int_pair(value, name: str) -> tuple[int, int]:
    if (
        len(value) != 2
        or not all(isinstance(v, Integral) and not isinstance(v, bool) for v in value)
    ):
        raise ValueError(f"{name} must be a pair of integers (low, high), got {value!r}.")
    return int(value[0]), int(value[1])


def parse_seed_programs(seed_programs, feature_names, function_set: FunctionSet, max_depth,
                        max_size=None):
    """Programs of prior knowledge, parsed with the estimator's feature names."""
    programs = []
    for text in seed_programs or ():
        if not isinstance(text, str):
            raise TypeError(f"seed_programs must hold strings, got {type(text).__name__}.")
        try:
            program = parse(text, feature_names, function_set)
        except ExpressionSyntaxError as exc:
            raise ValueError(f"Cannot parse seed program {text!r}: {exc}") from exc
        if program.depth > max_depth:
            raise ValueError(
                f"Seed program {text!r} has {program.depth} levels, more than "
                f"max_depth={max_depth}."
            )
        if max_size is not None and program.size > max_size:
            raise ValueError(
                f"Seed program {text!r} has {program.size} nodes, more than "
                f"max_size={max_size}."
            )
        programs.append(program)
    return programs


def _check_max_size_admits_initial_trees(params, low, function_set) -> None:
    # max_size bounds what variation builds, not generation 0 (whose trees may be larger, for
    # instance to hold every one of many inputs). A limit below the smallest tree that
    # init_depth allows would never hold for any program, so it is refused.
    max_size = params["max_size"]
    smallest = 2 ** (BINARY_TOP_LEVELS + 1) - 1
    binary_top = low > BINARY_TOP_LEVELS and function_set.codes_of_arity(2).size
    if max_size is not None and binary_top and max_size < smallest:
        raise ValueError(
            f"max_size={max_size} is below the smallest initial tree: trees of "
            f"init_depth[0]={low} or more levels start with {BINARY_TOP_LEVELS} levels of "
            f"binary functions, {smallest} nodes. Raise max_size or lower init_depth[0] to "
            f"{BINARY_TOP_LEVELS}."
        )


def build_config(params: dict, n_features: int, *,
                 compiled_constant_fit: bool = False) -> EvolutionConfig:
    """The engine's configuration from validated estimator parameters.

    ``compiled_constant_fit``: on the compiled engine, fit constants with the compiled tape
    too (:class:`~skgp_ehsi.gp.compiled.CompiledTape`); otherwise the numpy tape fits them on
    either engine.
    """
    function_set = FunctionSet.from_names(params["function_set"])
    low, high = _int_pair(params["init_depth"], "init_depth")
    if not 1 <= low <= high <= params["max_depth"]:
        raise ValueError(
            f"init_depth=({low}, {high}) must satisfy 1 <= low <= high <= "
            f"max_depth={params['max_depth']}."
        )
    const_range = params["const_range"]
    if const_range is not None:
        if len(const_range) != 2 or not all(isinstance(v, Real) for v in const_range):
            raise ValueError(f"const_range must be None or (low, high), got {const_range!r}.")
        const_range = (float(const_range[0]), float(const_range[1]))
        if not (np.all(np.isfinite(const_range)) and const_range[0] <= const_range[1]):
            raise ValueError(f"const_range must be finite with low <= high, got {const_range}.")
    p_names = ("p_crossover", "p_subtree_mutation", "p_hoist_mutation", "p_point_mutation")
    total = sum(params[name] for name in p_names)
    if total > 1 + 1e-12:
        raise ValueError(
            f"The operator probabilities {', '.join(p_names)} add up to {total:g}; they must "
            "add up to at most 1 (the rest is reproduction)."
        )
    tournament = params["selection"] == "tournament"
    if tournament and params["tournament_size"] > params["population_size"]:
        raise ValueError(
            f"tournament_size={params['tournament_size']} exceeds "
            f"population_size={params['population_size']}."
        )
    _check_max_size_admits_initial_trees(params, low, function_set)
    missing = [name for name in TERM_FUNCTIONS if name not in function_set.names]
    if params["max_terms"] > 1 and missing:
        raise ValueError(
            f"max_terms={params['max_terms']} writes the model as a weighted sum, which needs "
            f"{' and '.join(TERM_FUNCTIONS)} in function_set; {missing} missing. Add them, or "
            "set max_terms=1 for a single tree."
        )
    metric = params["metric"]
    fitness = BUILTIN_METRICS[metric] if isinstance(metric, str) else metric
    engine = resolved_engine(params["engine"])
    return EvolutionConfig(
        function_set=function_set,
        n_features=n_features,
        fitness=fitness,
        population_size=params["population_size"],
        generations=params["generations"],
        init_depth=(low, high),
        max_depth=params["max_depth"],
        max_size=params["max_size"],
        singularity_check=params["singularity_check"],
        const_range=const_range,
        require_all_features=params["require_all_features"],
        elitism=params["elitism"],
        selection=params["selection"],
        tournament_size=params["tournament_size"],
        p_crossover=params["p_crossover"],
        p_subtree_mutation=params["p_subtree_mutation"],
        p_hoist_mutation=params["p_hoist_mutation"],
        p_point_mutation=params["p_point_mutation"],
        p_point_replace=params["p_point_replace"],
        parsimony_coefficient=params["parsimony_coefficient"],
        linear_scaling=params["linear_scaling"],
        max_terms=params["max_terms"],
        constant_optimization_share=params["const_optimization_share"],
        constant_optimization_max_nfev=params["const_optimization_max_nfev"],
        fitness_threshold=params["fitness_threshold"],
        n_iter_no_change=params["n_iter_no_change"],
        tol=params["tol"],
        engine=engine,
        constant_fit_engine=engine if compiled_constant_fit else "numpy",
    )


def resolved_engine(name: str) -> str:
    """The interpreter ``engine`` names: "auto" is the compiled one where numba is installed."""
    from ..gp.compiled import is_available

    if name == "auto":
        return "compiled" if is_available() else "numpy"
    if name == "compiled" and not is_available():
        from .._extras import install_hint

        raise ImportError(f"engine='compiled' needs numba: {install_hint('fast')}")
    return name
