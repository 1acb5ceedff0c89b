"""Plots of what a fit found: its fitness history, its Pareto front and its expression tree."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd
from sklearn.utils.validation import check_is_fitted

from .._common.results import expression_names
from ..gp.program import CONSTANT, Program
from ._base import metric_label, new_axes

__all__ = ["plot_history", "plot_pareto_front", "plot_tree"]

_HISTORY_STYLE = {
    "best_error": ("best", "-"),
    "mean_error": ("mean", "--"),
    "median_error": ("median", ":"),
}


def _frame(model_or_frame: Any, attribute: str) -> pd.DataFrame:
    if isinstance(model_or_frame, pd.DataFrame):
        return model_or_frame
    if hasattr(model_or_frame, attribute):
        return getattr(model_or_frame, attribute)
    if hasattr(model_or_frame, "fit"):
        check_is_fitted(model_or_frame)  # scikit-learn's NotFittedError if it is not
        raise TypeError(
            f"A fitted {type(model_or_frame).__name__} has no {attribute}; this plot needs one."
        )
    raise TypeError(
        f"Expected a fitted GPRegressor or its {attribute} DataFrame, got "
        f"{type(model_or_frame).__name__}."
    )


def plot_history(
    model_or_history: Any,
    ax: Any = None,
    *,
    columns: Sequence[str] = ("best_error", "mean_error", "median_error"),
    log: bool = True,
    title: str | None = "Fitness history",
):
    """Best, mean and median training error against generation (as in the paper's Fig. 8).

    Parameters
    ----------
    model_or_history : GPRegressor or pandas.DataFrame
        A fitted estimator (its ``history_``) or a history frame indexed by generation.
    ax : matplotlib Axes, optional
        Where to draw; default a new figure.
    columns : sequence of str, default=("best_error", "mean_error", "median_error")
        History columns to draw.
    log : bool, default=True
        Logarithmic error axis: the mean is often orders of magnitude above the best.
    title : str or None, default="Fitness history"

    Returns
    -------
    ax : matplotlib Axes

    Examples
    --------
    >>> import pandas as pd
    >>> history = pd.DataFrame({"best_error": [4.0, 2.0, 1.0], "mean_error": [40.0, 9.0, 5.0],
    ...                         "median_error": [20.0, 6.0, 3.0]})
    >>> ax = plot_history(history)
    >>> [line.get_label() for line in ax.get_lines()]
    ['best', 'mean', 'median']
    >>> import matplotlib.pyplot as plt; plt.close(ax.figure)
    """
    history = _frame(model_or_history, "history_")
    missing = [c for c in columns if c not in history.columns]
    if missing:
        raise ValueError(f"history lacks the column(s) {missing}; it has {list(history.columns)}.")
    (ax,) = new_axes(ax, figsize=(6.4, 4.0))
    generation = np.asarray(history.index, dtype=float)
    for column in columns:
        label, style = _HISTORY_STYLE.get(column, (column, "-"))
        values = history[column].to_numpy(dtype=float)
        # Generations where no program scored are gaps, not zeros.
        values = np.where(np.isfinite(values), values, np.nan)
        ax.plot(generation, values, style, label=label, drawstyle="steps-post"
                if column == "best_error" else "default")
    if log:
        ax.set_yscale("log")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # generations are whole numbers
    ax.set_xlabel("generation")
    ax.set_ylabel(metric_label(model_or_history))
    if title:
        ax.set_title(title)
    ax.grid(True, which="major", alpha=0.3)
    ax.legend()
    return ax


def plot_pareto_front(
    model_or_front: Any,
    ax: Any = None,
    *,
    log: bool = True,
    annotate: bool = True,
    title: str | None = "Pareto front: error against complexity",
    selected_label: str = "selected model",
    others: Mapping[str, tuple[float, float]] | None = None,
):
    """Training error against complexity of the non-dominated programs, the selected one marked.

    Parameters
    ----------
    model_or_front : GPRegressor or pandas.DataFrame
        A fitted estimator (its ``pareto_front_``, with the reported model marked) or a frame
        with ``complexity`` and ``error`` columns.
    ax : matplotlib Axes, optional
        Where to draw; default a new figure.
    log : bool, default=True
        Logarithmic error axis.
    annotate : bool, default=True
        Write the expression of the selected model beside it (shortened beyond 60 characters).
    title : str or None
    selected_label : str, default="selected model"
        Legend entry of the star (the estimator's reported model).
    others : dict of str to (complexity, error), optional
        Further models to mark, each with its own marker and legend entry (for instance
        models chosen after the search, placed by the same training error).

    Returns
    -------
    ax : matplotlib Axes

    Examples
    --------
    >>> import pandas as pd
    >>> front = pd.DataFrame({"complexity": [1, 3, 7], "error": [9.0, 2.0, 0.5]})
    >>> ax = plot_pareto_front(front, others={"refitted": (5, 0.8)})
    >>> ax.get_xlabel()
    'complexity (nodes of the evolved tree)'
    >>> ax.get_legend_handles_labels()[1]
    ['non-dominated programs', 'refitted (5 nodes)']
    >>> import matplotlib.pyplot as plt; plt.close(ax.figure)
    """
    front = _frame(model_or_front, "pareto_front_").sort_values("complexity")
    (ax,) = new_axes(ax, figsize=(6.4, 4.0))
    size = front["complexity"].to_numpy(dtype=float)
    error = front["error"].to_numpy(dtype=float)
    ax.plot(size, error, "o-", drawstyle="steps-post", label="non-dominated programs")
    selected = _selected_row(model_or_front, front)
    if selected is not None:
        ax.plot(size[selected], error[selected], "*", color="C3", markersize=14,
                label=selected_label, zorder=3)
        if annotate and "expression" in front.columns:
            # The model's own expression: the front row's may carry scaling terms the
            # reported model dropped.
            text = str(getattr(model_or_front, "expression_", front["expression"].iloc[selected]))
            text = text if len(text) <= 60 else text[:57] + "..."
            # Above the star, on a white box so the front stays legible, and towards the
            # wider side of the plot, so that the box does not run over the axis labels.
            middle = 0.5 * (size.min() + size.max())
            right = size[selected] <= middle
            ax.annotate(text, (size[selected], error[selected]), xytext=(12 if right else -12, 28),
                        textcoords="offset points", ha="left" if right else "right",
                        fontsize=8, color="C3", annotation_clip=False,
                        bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": "C3",
                              "alpha": 0.9},
                        arrowprops={"arrowstyle": "-", "color": "C3", "lw": 0.8})
    for k, (name, (complexity, value)) in enumerate((others or {}).items()):
        ax.plot(complexity, value, "DsP^v"[k % 5], color=f"C{k + 4}", markersize=9,
                markeredgecolor="black", label=f"{name} ({complexity:g} nodes)", zorder=4)
    if log:
        ax.set_yscale("log")
    ax.margins(x=0.05, y=0.12)  # keep the end markers off the frame
    ax.set_xlabel("complexity (nodes of the evolved tree)")
    ax.set_ylabel(metric_label(model_or_front))
    if title:
        ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return ax


def _selected_row(model: Any, front: pd.DataFrame) -> int | None:
    if "selected" in front.columns and front["selected"].any():
        return int(np.flatnonzero(front["selected"].to_numpy())[0])
    program = getattr(model, "program_", None)
    if program is None or "program" not in front.columns:
        return None
    for k, candidate in enumerate(front["program"]):
        if candidate == program:
            return k
    return None


# Typographic minus, times and division signs: they read better in a drawing than - * /.
_MINUS, _TIMES, _DIVIDE = "\u2212", "\u00d7", "\u00f7"
_SYMBOLS = {"add": "+", "sub": _MINUS, "mul": _TIMES, "div": _DIVIDE, "neg": _MINUS}
_STYLES = {
    "function": {"facecolor": "#dbe9f6", "edgecolor": "#3b6ea5"},
    "feature": {"facecolor": "#e3f2d9", "edgecolor": "#4c8a2b"},
    "constant": {"facecolor": "#eeeeee", "edgecolor": "#888888"},
}


def _tree_layout(program: Program):
    """Children lists and (x, level) of every node: leaves at successive x, parents centred."""
    arities = program.arities()
    children: list[list[int]] = [[] for _ in range(program.size)]
    open_nodes: list[int] = []  # functions still waiting for children, innermost last
    for i, arity in enumerate(arities):
        if open_nodes:
            parent = open_nodes[-1]
            children[parent].append(i)
            if len(children[parent]) == arities[parent]:
                open_nodes.pop()
        if arity:
            open_nodes.append(i)
    depth = program.node_depths()
    x = np.zeros(program.size)
    next_leaf = 0.0
    for i in range(program.size):
        if not children[i]:
            x[i], next_leaf = next_leaf, next_leaf + 1.0
    # Prefix order puts children after their parent, so a reverse sweep places parents last.
    for i in range(program.size - 1, -1, -1):
        if children[i]:
            x[i] = 0.5 * (x[children[i][0]] + x[children[i][-1]])
    return children, x, depth, int(next_leaf)


def plot_tree(
    model: Any,
    ax: Any = None,
    *,
    feature_names: Sequence[str] | None = None,
    precision: int = 3,
    fontsize: float | None = None,
    title: str | None = None,
):
    """Draw the expression tree, root at the top, one row per level (matplotlib only).

    Functions are blue boxes (``+ − × ÷`` for the arithmetic ones), inputs green, constants
    grey. A fitted estimator's tree includes the linear scaling at the top.

    Parameters
    ----------
    model : GPRegressor, GPSystemIdentifier, Program or str
        A fitted estimator (its ``program_``; for an identifier the first output's one-step
        model of the regressors ``feature_names_[0]``), a program, or infix text.
    ax : matplotlib Axes, optional
        Where to draw; default a new figure sized to the tree.
    feature_names : sequence of str, optional
        Input names; default the estimator's (or ``x0, x1, ...``).
    precision : int, default=3
        Significant digits of the constants shown.
    fontsize : float, optional
        Default: smaller for wider trees.
    title : str, optional
        Default: the tree's size and depth.

    Returns
    -------
    ax : matplotlib Axes

    Examples
    --------
    >>> ax = plot_tree("0.5 * x0 + tanh(x1 - 2.0)")
    >>> sorted(text.get_text() for text in ax.texts)
    ['+', '0.5', '2', 'tanh', 'x0', 'x1', '×', '−']
    >>> import matplotlib.pyplot as plt; plt.close(ax.figure)
    """
    from ..export._common import resolve_model

    resolved = resolve_model(model, feature_names)
    program = resolved.program
    names = expression_names(resolved.raw_names, len(resolved.raw_names))
    children, x, depth, n_leaves = _tree_layout(program)
    n_levels = int(depth.max())
    if ax is None:
        width = min(max(4.0, 0.75 * n_leaves + 1.0), 30.0)
        (ax,) = new_axes(None, figsize=(width, min(max(2.5, 0.85 * n_levels + 0.8), 20.0)))
    else:
        (ax,) = new_axes(ax)
    if fontsize is None:
        fontsize = 10.0 if n_leaves <= 24 else max(5.0, 10.0 * 24 / n_leaves)
    for i, kids in enumerate(children):
        for child in kids:
            ax.plot([x[i], x[child]], [-depth[i], -depth[child]], color="#777777", lw=1.0,
                    zorder=1)
    for i, code in enumerate(program.codes):
        code = int(code)
        if code >= 0:
            name = program.function_set[code].name
            label, kind = _SYMBOLS.get(name, name), "function"
        elif code == CONSTANT:
            label, kind = f"{program.constants[i]:.{precision}g}", "constant"
        else:
            label, kind = names[-code - 2], "feature"
        ax.text(x[i], -depth[i], label, ha="center", va="center", fontsize=fontsize, zorder=2,
                bbox={"boxstyle": "round,pad=0.3", **_STYLES[kind]})
    ax.set_xlim(-0.7, max(n_leaves - 1, 0) + 0.7)
    ax.set_ylim(-n_levels - 0.6, -0.4)
    ax.set_axis_off()
    if title is None:
        title = f"Expression tree: {program.size} nodes, depth {program.depth}"
    if title:
        ax.set_title(title)
    return ax
