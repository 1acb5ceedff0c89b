"""What every plot needs: matplotlib imported lazily, and axes made or checked."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._extras import install_hint

__all__ = ["as_text", "metric_label", "new_axes", "panel_result", "pyplot"]

_INSTALL = install_hint("plot")


def pyplot():
    """``matplotlib.pyplot``, or an ImportError that names the extra to install."""
    try:
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise ImportError(
            f"Plotting needs the optional dependency matplotlib: {_INSTALL}"
        ) from exc
    return plt


def new_axes(ax: Any, n: int = 1, *, figsize: tuple[float, float] | None = None) -> list:
    """``n`` axes: the ones given (one Axes, or a sequence of ``n``), else a new figure's."""
    if ax is None:
        plt = pyplot()
        if figsize is None:
            figsize = (8.0, 3.2 + 2.6 * (n - 1))
        _, axes = plt.subplots(n, 1, figsize=figsize, squeeze=False, layout="constrained")
        return list(axes[:, 0])
    axes = list(np.ravel(np.asarray(ax, dtype=object)))
    if len(axes) != n:
        raise ValueError(f"ax must hold {n} Axes (one per panel), got {len(axes)}.")
    return axes


def with_unit(text: str, unit: str | None) -> str:
    """``"position [rad]"``, or the bare text when the unit is not known."""
    return as_text(f"{text} [{unit}]" if unit else text)


def amount(value: float, unit: str | None) -> str:
    """``"0.012 rad"``, or the bare number when the unit is not known."""
    return as_text(f"{value:.3g} {unit}" if unit else f"{value:.3g}")


def as_text(text: str) -> str:
    # A user's name or unit is text, never matplotlib mathtext: "$" is escaped.
    return text.replace("$", r"\$")


def metric_label(model: Any) -> str:
    """``"training error (sse)"`` for an estimator with a named metric, else ``"error"``."""
    metric = getattr(model, "metric", None)
    name = metric if isinstance(metric, str) else getattr(metric, "name", None)
    if name == "r2":
        name = "1 - R²"  # the loss the fit minimises for metric="r2"
    return f"training error ({name})" if name else "error"


def panel_result(axes: list):
    """One Axes for one panel, an array of Axes for several."""
    return axes[0] if len(axes) == 1 else np.array(axes, dtype=object)
