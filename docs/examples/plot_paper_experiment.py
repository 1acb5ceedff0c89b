"""
The paper's experiment, on a small budget
=========================================

Bamshad, Jegal & Yang (2015) identify an electro-hydraulic actuator with GP: they fit the next
position from the current position ``x1``, speed ``x2`` and command ``x3`` on one record, and
report the RMS error (their Eq. 3) of the best equations on the training record and on two
validation records driven by other commands (their Table I and Figs. 8-11).
:func:`skgp_ehsi.experiment.run_experiment` runs the same experiment on any records, beside a
linear ARX baseline, and scores every model one step ahead and in free run. The ``skgp-ehsi``
command line runs it with a realistic budget and writes these figures as PNG files; this example
runs it on a budget small enough for the documentation build.
"""

# %%
# The experiment
# --------------
# The GP fits the increment of the position, and the equations are reported for the next
# position, ``x1 + f(x1, x2, x3)``. The candidates (the best program of every run, small
# Pareto-front members and the prior-knowledge seeds) have their constants refitted to the
# free-run error on the first 70 % of the *training* record and are chosen on its last 30 %;
# the validation records are only scored. ``MAIN_JOB_SETTINGS`` are the command line's function
# library (no division) and size rule.
import pandas as pd

from skgp_ehsi import PAPER_SETTINGS, GPRegressor
from skgp_ehsi.datasets import load_actuator, load_actuator_records
from skgp_ehsi.dynamics import DynamicFeatures
from skgp_ehsi.experiment import MAIN_JOB_SETTINGS, compare_table, run_experiment
from skgp_ehsi.plotting import plot_commands, plot_history, plot_pareto_front, plot_trajectories

records = load_actuator_records()
features = DynamicFeatures(speed_time_constant=load_actuator().speed_time_constant)
estimator = GPRegressor(population_size=100, generations=10, n_runs=2, random_state=0,
                        **MAIN_JOB_SETTINGS)
result = run_experiment(records, estimator, features=features, n_models=2)

with pd.option_context("display.width", 120, "display.float_format", "{:.4g}".format):
    print("RMS error [rad], one step ahead and in free run:")
    print(compare_table(result).to_string())
for report in result.models:
    print(f"{report.name}: y = {report.equation}")

# %%
# The commands (the paper's Fig. 11)
# ----------------------------------
# The training record is an amplitude-modulated PRBS followed by step doublets; the
# validation records are sines and larger steps with a chirp, beyond the training amplitude.
plot_commands(records)

# %%
# The fitness history (Fig. 8)
# ----------------------------
# Best, mean and median training error per generation of the selected run.
plot_history(result.estimator, title=f"Fitness history (selected run of {estimator.n_runs})")

# %%
# Free run against the measurement (Figs. 9-10)
# ---------------------------------------------
# Each model is simulated from the first measured sample of each record, on its own
# predictions.
panels = [{report.name: report.simulations[name] for report in result.models} for name in records]
titles = [
    f"{name} ({'training' if name == result.train_record else 'validation'}), free run"
    for name in records
]
axes = plot_trajectories(panels, titles=titles)
axes.flat[0].figure.set_size_inches(8, 9)
# sphinx_gallery_thumbnail_number = 3

# %%
# Accuracy against complexity
# ---------------------------
plot_pareto_front(result.estimator)

# %%
# The paper's own settings
# ------------------------
# :data:`~skgp_ehsi.PAPER_SETTINGS` has no linear scaling and no constant fitting, which the
# paper did not use. Here it runs with 30 instead of 300 generations, to stay fast; compare
# its one-step errors with those above: without a fitted scale, GP has to build the tiny
# per-sample coefficients from random constants.
paper = GPRegressor(**{**PAPER_SETTINGS, "generations": 30}, random_state=0)
paper_result = run_experiment(records, paper, features=features, n_models=2)
with pd.option_context("display.width", 120, "display.float_format", "{:.4g}".format):
    print(compare_table(paper_result).to_string())
