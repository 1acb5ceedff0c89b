"""The GP engine: numpy arrays and a ``numpy.random.Generator`` in, programs and numbers out.

It imports neither scikit-learn nor pandas nor matplotlib; the estimators are thin glue over it.
Its modules, in the order data flows through them:

- ``primitives``: the function library (kernels, protected rules, derivatives, export names);
- ``program``, ``parse``, ``printing``, ``simplify``: the flat prefix encoding, text in and out,
  and exact simplification of reported programs;
- ``intervals``: interval arithmetic on the training box (poles between the samples);
- ``init``, ``variation``, ``selection``: initial trees, crossover and mutations, parents;
- ``evaluate``: the interpreter and its reverse-mode Jacobian;
- ``fitness``, ``lsq``, ``constants``, ``terms``: metrics, linear scaling, the one damped
  least-squares solver, constant fitting with it, and models linear in their parameters (a
  weight per term);
- ``parallel``, ``scatter``: scoring a generation serially or in joblib/dask batches;
- ``simulation``, ``simulation_scoring``, ``schedule``, ``output_error``: the stepping loop,
  simulation-error fitness, the one-step-then-simulation switch, and constants refined by
  the simulation error;
- ``pareto``, ``evolution``, ``runs``: the archive of the front, the generation loop, and
  independent runs with the best kept.

The names below are the ones most uses need; each module documents the rest in its
``__all__``.
"""

from .evaluate import evaluate, feature_rows
from .fitness import BUILTIN_METRICS, Fitness, make_fitness
from .parse import ExpressionSyntaxError, parse
from .primitives import BUILTIN_PRIMITIVES, FunctionSet, Primitive, make_function
from .program import Program

__all__ = [
    "BUILTIN_METRICS",
    "BUILTIN_PRIMITIVES",
    "ExpressionSyntaxError",
    "Fitness",
    "FunctionSet",
    "Primitive",
    "Program",
    "evaluate",
    "feature_rows",
    "make_fitness",
    "make_function",
    "parse",
]
