"""Figures of a fit and of its system-identification results, drawn with matplotlib.

matplotlib is an optional dependency: ``pip install "skgp_ehsi[plot]"``. Every function draws
into ``ax`` when given (one Axes, or one per panel) or into a new figure, and returns the Axes.

- :func:`plot_history`: best, mean and median error per generation (the paper's Fig. 8).
- :func:`plot_pareto_front`: error against complexity, the selected model marked.
- :func:`plot_tree`: the expression tree.
- :func:`plot_trajectories`: measured against one-step or free-run output (Figs. 9-10).
- :func:`plot_residuals`: measured minus model output.
- :func:`plot_commands`: the commands of several records (Fig. 11).
- :func:`plot_bode`: frequency responses of linearisations at operating points.
- :func:`plot_static_gain`: an identified model's equilibria against a constant input.
- :func:`plot_step_response`: an identified model's step response against its linearisation's.
- :func:`plot_measured_steps`: an identified model against a measured record at its steps.
"""

from ._linear import plot_bode, plot_measured_steps, plot_static_gain, plot_step_response
from ._model import plot_history, plot_pareto_front, plot_tree
from ._series import plot_commands, plot_residuals, plot_trajectories

__all__ = [
    "plot_bode",
    "plot_commands",
    "plot_history",
    "plot_measured_steps",
    "plot_pareto_front",
    "plot_residuals",
    "plot_static_gain",
    "plot_step_response",
    "plot_trajectories",
    "plot_tree",
]
