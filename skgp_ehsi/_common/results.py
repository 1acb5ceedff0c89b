"""Turning engine results into what a user reads: scaled programs, names, tables.

The engine knows arrays and programs; the estimators expose DataFrames and readable text. The
translation lives here so that every estimator reports in the same shape.
"""

from __future__ import annotations

import keyword
import re
import warnings
from collections.abc import Sequence

import numpy as np
import pandas as pd

from ..gp.evolution import RunState
from ..gp.primitives import BUILTIN_PRIMITIVES, FunctionSet
from ..gp.program import CONSTANT, Program
from ..gp.simplify import simplify

__all__ = [
    "SingularModelWarning",
    "expression_names",
    "front_has_poles",
    "history_frame",
    "merged_front",
    "pareto_frame",
    "runs_frame",
    "scaled_program",
    "select_from_front",
    "unique_name",
    "warn_if_poles",
]

EXPRESSION_PRECISION = 6


def expression_names(feature_names: Sequence[str] | None, n_features: int) -> list[str]:
    """Names valid in expressions: identifiers, unique, neither a Python keyword nor a
    built-in function's name (a column ``tanh`` would print as ``tanh * lambda``); ``x0, x1,
    ...`` without names.

    Examples
    --------
    >>> expression_names(["position [rad]", "speed", "1st", "lambda", "tanh"], 5)
    ['position_rad', 'speed', '_1st', 'lambda_', 'tanh_']
    """
    if feature_names is None:
        return [f"x{i}" for i in range(n_features)]
    names: list[str] = []
    for raw in feature_names:
        name = re.sub(r"\W+", "_", str(raw)).strip("_") or "x"
        if not name.isidentifier():
            name = f"_{name}"
        if keyword.iskeyword(name) or name in BUILTIN_PRIMITIVES:
            name = f"{name}_"
        names.append(unique_name(name, names))
    return names


def unique_name(name: str, taken: Sequence[str]) -> str:
    """``name``, or ``name_1``, ``name_2``, ... the first not in ``taken``.

    Examples
    --------
    >>> unique_name("x", ["x", "x_1"])
    'x_2'
    """
    candidate, k = name, 1
    while candidate in taken:
        candidate, k = f"{name}_{k}", k + 1
    return candidate


def scaled_program(program: Program, intercept: float, slope: float) -> Program:
    """``intercept + slope * program`` as one program, omitting an identity scaling.

    ``add`` and ``mul`` are appended to the function set when it lacks them, so existing codes
    keep their meaning.
    """
    if intercept == 0.0 and slope == 1.0:
        return program
    names = program.function_set.names
    extra = [BUILTIN_PRIMITIVES[n] for n in ("add", "mul") if n not in names]
    function_set = FunctionSet(program.function_set.primitives + tuple(extra))
    add, mul = function_set.code("add"), function_set.code("mul")
    codes, constants = list(program.codes), list(program.constants)
    if slope == 0.0:
        codes, constants = [CONSTANT], [intercept]
    elif slope != 1.0:
        codes, constants = [mul, CONSTANT, *codes], [0.0, slope, *constants]
    if intercept != 0.0 and slope != 0.0:
        codes, constants = [add, CONSTANT, *codes], [0.0, intercept, *constants]
    return Program(codes, constants, function_set)


def history_frame(state: RunState) -> pd.DataFrame:
    return pd.DataFrame(state.history).set_index("generation")


def runs_frame(states: Sequence[RunState], names: Sequence[str]) -> pd.DataFrame:
    rows = []
    for k, state in enumerate(states):
        program = scaled_program(state.best_program, state.best_intercept, state.best_slope)
        rows.append(
            {
                "run": k,
                "best_error": state.best_loss,
                "expression": simplify(program).to_infix(names, EXPRESSION_PRECISION),
                "size": program.size,
                "depth": program.depth,
                "n_generations": state.n_generations,
                "evaluations": state.evaluations,
                "elapsed_seconds": state.elapsed,
                "stop_reason": state.stop_reason,
                "program": program,
            }
        )
    return pd.DataFrame(rows).set_index("run")


class SingularModelWarning(UserWarning):
    """The reported model has a pole on the box of the training inputs: no program of the fit
    was bounded there by interval arithmetic (see ``singularity_check``)."""


def warn_if_poles(states: Sequence[RunState]) -> None:
    if front_has_poles(states):
        warnings.warn(
            "Every program on the Pareto front has a pole (a division by, or a log of, a "
            "subtree whose range includes 0) or an overflow on the box of the training inputs, "
            "so the reported model may predict huge values between the samples. Run longer, "
            "or leave div, inv and log out of function_set.",
            SingularModelWarning, stacklevel=_user_stacklevel(),
        )


def _user_stacklevel() -> int:
    """Stack level of the first frame outside this package, for warnings about a fit."""
    import sys

    frame, level = sys._getframe(1), 1
    package = __name__.split(".", 1)[0]
    while frame is not None and (frame.f_globals.get("__name__", "").startswith(package)
                                 or frame.f_globals.get("__name__", "").startswith("sklearn")):
        frame, level = frame.f_back, level + 1
    return level


def front_has_poles(states: Sequence[RunState]) -> bool:
    """True if no run archived a program bounded on the training box (see
    :class:`~skgp_ehsi.gp.pareto.ParetoArchive`)."""
    return all(not state.pareto.best_by_size for state in states) and any(
        state.pareto.front_has_poles for state in states
    )


def merged_front(states: Sequence[RunState]) -> list[tuple[Program, float, float, float]]:
    """The Pareto front of all runs: of their bounded programs, or if there are none, of the
    programs with poles."""
    from ..gp.pareto import ParetoArchive

    poles = front_has_poles(states)
    archive = ParetoArchive()
    for state in states:
        slots = state.pareto.with_poles_by_size if poles else state.pareto.best_by_size
        entries = list(slots.values())
        if entries:
            programs, losses, intercepts, slopes = zip(*entries, strict=True)
            archive.update(programs, np.array(losses), np.array(intercepts), np.array(slopes))
    return archive.front()


def pareto_frame(front, names: Sequence[str], selected: int,
                 states: Sequence[RunState] = ()) -> pd.DataFrame:
    """The front as a table, one row per size; ``selected`` marks the reported model's row.

    ``run`` is the first of ``states`` whose own archive holds the row's program (-1 if none).
    """
    run_of: dict = {}
    for k, state in enumerate(states):
        for slots in (state.pareto.best_by_size, state.pareto.with_poles_by_size):
            for program, _, _, _ in slots.values():
                run_of.setdefault(program, k)
    rows = []
    for k, (program, loss, intercept, slope) in enumerate(front):
        scaled = scaled_program(program, intercept, slope)
        rows.append(
            {
                "complexity": program.size,
                "error": loss,
                # Simplified for reading (the same outputs); the program stays as evolved.
                "expression": simplify(scaled).to_infix(names, EXPRESSION_PRECISION),
                "program": scaled,
                "selected": k == selected,
                "run": run_of.get(program, -1),
            }
        )
    return pd.DataFrame(
        rows, columns=["complexity", "error", "expression", "program", "selected", "run"]
    )


def select_from_front(front, criterion: str) -> int:
    """Index into ``front`` (sorted by size) of the model to report.

    ``"accuracy"``: the lowest error. ``"best"``: among models within 1.5x of the lowest error,
    the one whose error falls most steeply with complexity relative to its simpler neighbour,
    ``-d log(error) / d complexity`` (the criterion PySR documents as "best").
    """
    losses = np.array([entry[1] for entry in front])
    if criterion == "accuracy" or len(front) == 1:
        return int(np.argmin(losses))
    sizes = np.array([entry[0].size for entry in front], dtype=float)
    log_loss = np.log(np.maximum(losses, np.finfo(float).tiny))
    score = np.zeros(len(front))
    score[1:] = -np.diff(log_loss) / np.diff(sizes)
    eligible = losses <= 1.5 * losses.min()
    score[~eligible] = -np.inf
    return int(np.argmax(score))
