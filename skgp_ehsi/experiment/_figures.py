"""The main job's figures: the paper's Figs. 8-11 for an experiment, as PNG files."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ._run import ExperimentResult

__all__ = ["FIGURE_NAMES", "write_figures"]

#: The files :func:`write_figures` writes.
FIGURE_NAMES = ("fitness_history.png", "free_run.png", "commands.png", "pareto_front.png")


def write_figures(result: ExperimentResult, directory: Path, quantity: str = "position",
                  unit: str | None = "rad", command_unit: str | None = "V") -> list[Path]:
    """Fitness history, free run against measurement per record, commands, Pareto front.

    ``quantity`` and ``unit`` name the output on the axes, ``command_unit`` the command's
    unit (no unit where None); the command is labelled by the equations' name for it.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ..gp.fitness import BUILTIN_METRICS
    from ..plotting import plot_commands, plot_history, plot_pareto_front, plot_trajectories

    estimator = result.estimator
    names = list(result.records)
    panels = [{report.name: report.simulations[name] for report in result.models}
              for name in names]
    titles = [f"{name} ({'training' if name == result.train_record else 'validation'}), "
              "free run" for name in names]
    shown = int(estimator.runs_["best_error"].to_numpy().argmin())
    metric = BUILTIN_METRICS.get(estimator.metric, estimator.metric)
    X, increment = result.train_data
    # GP 1 and GP 2 were chosen after the search, in free run, with refitted constants: they
    # are placed by the search's own one-step error, to show where they sit beside its front.
    chosen = {f"{report.name}, refitted to free run": (report.complexity,
                            metric.loss(increment, report.model.predict(X), np.ones(len(X))))
              for report in result.models if report.name != "ARX"}
    drawings = {
        "fitness_history.png": lambda: plot_history(
            estimator, title=f"Fitness history of run {shown}, the lowest final error of "
                             f"{estimator.n_runs} runs"),
        "free_run.png": lambda: plot_trajectories(panels, titles=titles, quantity=quantity,
                                                  unit=unit),
        "commands.png": lambda: plot_commands(result.records, unit=command_unit,
                                              label=result.variable_names[2]),
        "pareto_front.png": lambda: plot_pareto_front(
            estimator, title="One-step GP search: Pareto front and the reported models",
            selected_label="the search's own pick (model_selection)", others=chosen),
    }
    written = []
    for file_name, draw in drawings.items():
        axes = draw()
        figure = getattr(axes, "figure", None) or axes.flat[0].figure
        path = directory / file_name
        figure.savefig(path, dpi=110, bbox_inches="tight")
        plt.close(figure)
        written.append(path)
    return written
