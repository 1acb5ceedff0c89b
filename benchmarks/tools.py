"""One interface over skgp_ehsi, gplearn and pyoperon: fit under a budget, then read the model.

Each adapter's :meth:`Tool.fit` takes the population, the number of generations, a function set
by skgp_ehsi's names and a seed, runs on one core, and returns a :class:`Fitted` with the CPU
and wall time of the fit, the programs evaluated, the node evaluations, the model's size and a
sympy-parsable expression. ``fit_for_time`` keeps adding generations (warm start) until a time
budget is spent, for the equal-time comparison. gplearn and pyoperon are optional: ``available``
says which tools can run here.
"""

from __future__ import annotations

import importlib.util
import time
from dataclasses import dataclass, field

import numpy as np

TOOLS = ("skgp_ehsi", "gplearn", "pyoperon")
#: Options every skgp_ehsi fit gets unless the caller's own override them (``benchmarks.run
#: --engine`` puts the engine here).
SKGP_OPTIONS: dict = {}


@dataclass
class Fitted:
    """What one fit produced and cost."""

    tool: str
    model: object
    predict: object
    cpu_seconds: float
    wall_seconds: float
    programs: int  # population x generations actually run
    evaluations: int  # as the tool counts them (skgp_ehsi and Operon include local search)
    node_evaluations: float  # sum over evaluated programs of size x n_samples (estimated)
    size: int
    expression: str  # sympy-parsable, features named x0, x1, ...
    extra: dict = field(default_factory=dict)


def available() -> dict[str, bool]:
    """Which tools are importable."""
    return {
        "skgp_ehsi": True,
        "gplearn": importlib.util.find_spec("gplearn") is not None,
        "pyoperon": importlib.util.find_spec("pyoperon") is not None,
    }


def versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in ("skgp_ehsi", "gplearn", "pyoperon", "numpy", "scipy", "scikit-learn",
                 "joblib", "sympy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


class _Clock:
    def __enter__(self):
        self.cpu, self.wall = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.cpu = time.process_time() - self.cpu
        self.wall = time.perf_counter() - self.wall


# -- skgp_ehsi ----------------------------------------------------------------------------------
def _skgp(population, generations, functions, seed, options):
    from skgp_ehsi import GPRegressor

    return GPRegressor(
        population_size=population, generations=generations, function_set=tuple(functions),
        random_state=seed, n_jobs=1, **{**SKGP_OPTIONS, **options},
    )


def _skgp_result(model, X, cpu, wall, population):
    history = model.history_
    n = X.shape[0]
    # Programs scored per generation: the population at generation 0, then the non-elites.
    node_evals = float(np.sum(history["mean_size"]) * population * n)
    return Fitted(
        "skgp_ehsi", model, model.predict, cpu, wall,
        programs=population * model.n_generations_,
        evaluations=int(history["evaluations"].iloc[-1]),
        node_evaluations=node_evals, size=int(model.program_.size),
        expression=model.program_.to_infix(),
    )


# -- gplearn ------------------------------------------------------------------------------------
def _gplearn_exp(a):
    with np.errstate(over="ignore"):
        return np.exp(np.minimum(a, 50.0))


_GPLEARN_NAMES = {"add": "add", "sub": "sub", "mul": "mul", "div": "div", "sin": "sin",
                  "cos": "cos", "log": "log", "sqrt": "sqrt", "neg": "neg", "inv": "inv",
                  "abs": "abs"}


def _gplearn_functions(functions):
    from gplearn.functions import make_function

    out = []
    for name in functions:
        if name in _GPLEARN_NAMES:
            out.append(_GPLEARN_NAMES[name])
        elif name == "exp":
            out.append(make_function(function=_gplearn_exp, name="exp", arity=1))
        elif name == "tanh":
            out.append(make_function(function=np.tanh, name="tanh", arity=1))
        else:
            raise ValueError(f"gplearn adapter has no {name!r}")
    return out


def _gplearn(population, generations, functions, seed, options):
    from gplearn.genetic import SymbolicRegressor

    return SymbolicRegressor(
        population_size=population, generations=generations,
        function_set=_gplearn_functions(functions), random_state=seed, n_jobs=1, **options,
    )


def _gplearn_expression(program) -> str:
    return str(program)  # prefix calls add(...), mul(...), features X0..; see recovery.py


def _gplearn_result(model, X, cpu, wall, population):
    details = model.run_details_
    n_gen = len(details["generation"])
    node_evals = float(np.sum(details["average_length"]) * population * X.shape[0])
    return Fitted(
        "gplearn", model, model.predict, cpu, wall, programs=population * n_gen,
        evaluations=population * n_gen, node_evaluations=node_evals,
        size=int(model._program.length_), expression=_gplearn_expression(model._program),
    )


# -- pyoperon -----------------------------------------------------------------------------------
_OPERON_NAMES = {"add", "sub", "mul", "div", "sin", "cos", "exp", "log", "sqrt", "tanh",
                 "square", "abs"}


def _operon(population, generations, functions, seed, options):
    from pyoperon.sklearn import SymbolicRegressor

    symbols = [f for f in functions if f in _OPERON_NAMES]
    options = dict(options)
    options.setdefault("max_evaluations", 10**9)  # generations, not evaluations, stop it
    return SymbolicRegressor(
        population_size=population, generations=generations,
        allowed_symbols=",".join([*symbols, "constant", "variable"]), n_threads=1,
        random_state=seed, **options,
    )


def _operon_expression(model) -> str:
    text = model.get_model_string(model.model_, 12)
    # Operon names features X1..Xn; rename to x0..x{n-1}, highest index first.
    for j in range(model.n_features_in_, 0, -1):
        text = text.replace(f"X{j}", f"x{j - 1}")
    return text


def _operon_result(model, X, cpu, wall, population):
    stats = model.stats_
    n_gen = int(stats.get("generations", 0))
    evaluations = int(stats.get("evaluation_count", population * n_gen))
    # Operon does not report its mean size; the final model's length stands in for it.
    node_evals = float(evaluations * model.model_.Length * X.shape[0])
    return Fitted(
        "pyoperon", model, model.predict, cpu, wall, programs=population * n_gen,
        evaluations=evaluations, node_evaluations=node_evals, size=int(model.model_.Length),
        expression=_operon_expression(model),
        extra={"residual_evaluations": stats.get("residual_evaluations"),
               "jacobian_evaluations": stats.get("jacobian_evaluations")},
    )


_MAKERS = {"skgp_ehsi": (_skgp, _skgp_result), "gplearn": (_gplearn, _gplearn_result),
           "pyoperon": (_operon, _operon_result)}


def fit(tool, X, y, *, population, generations, functions, seed, options=None) -> Fitted:
    """Fit ``tool`` at the given settings on one core and time it (CPU and wall)."""
    make, result = _MAKERS[tool]
    model = make(population, generations, functions, seed, options or {})
    with np.errstate(all="ignore"), _Clock() as clock:
        model.fit(X, y)
    return result(model, X, clock.cpu, clock.wall, population)


def fit_for_time(tool, X, y, *, seconds, population, functions, seed, step=5,
                 options=None) -> Fitted:
    """Fit with as many generations as ``seconds`` of CPU time allow (checked every ``step``).

    skgp_ehsi and gplearn continue by warm start, ``step`` generations at a time, and stop at
    the first check past the budget; pyoperon gets the budget as its own ``max_time`` (whole
    seconds of wall time, at least 1), with a generation count it cannot reach.
    """
    make, result = _MAKERS[tool]
    options = dict(options or {})
    if tool == "pyoperon":
        options["max_time"] = max(1, round(seconds))
        model = make(population, 100_000, functions, seed, options)
        with np.errstate(all="ignore"), _Clock() as clock:
            model.fit(X, y)
        return result(model, X, clock.cpu, clock.wall, population)
    generations = step
    model = make(population, generations, functions, seed, {**options, "warm_start": True})
    with np.errstate(all="ignore"), _Clock() as clock:
        start = time.process_time()
        while True:
            model.set_params(generations=generations)
            model.fit(X, y)
            if time.process_time() - start >= seconds:
                break
            generations += step
    return result(model, X, clock.cpu, clock.wall, population)
