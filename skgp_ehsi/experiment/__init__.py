"""The paper's experiment: identify the actuator on one record, validate on two others.

Bamshad, Jegal & Yang (2015) fit the next position from the current position ``x1``, speed
``x2`` and command ``x3`` on a training record, then report the RMS error (their Eq. 3) of the
best solutions on the training record and on two validation records made with different
commands (their Table I, Figs. 9-11). :func:`run_experiment` does the same for any records,
beside a linear ARX model fitted on the same features, and scores every model both one step
ahead and in free run (the model fed its own predictions), because free run is how a control
engineer uses the equation.

Decisions (also in README):

- The GP fits the increment ``y - x1`` (``target="increment"``); the reported equation is the
  next position ``x1 + f(x1, x2, x3)``. Fitting ``y`` itself lets the trivial ``y = x1`` take
  almost all the variance at a 10 ms sampling period.
- The two reported GP equations are chosen among the best program of every run and the Pareto
  front of all runs by their free-run RMS error on the *training* record; the validation
  records are never used to choose, so their errors stay honest estimates.

The package's modules: ``_run`` (:func:`run_experiment` and its result), ``_candidates`` and
``_refine`` (the models compared and their output-error refit), ``_user_records`` (a user's
CSV files in), ``_outputs``, ``_figures``, ``_report`` and ``_output_folder`` (tables,
figures, ``report.html`` and the folder they are written to); ``skgp_ehsi.cli`` drives them.
"""

from ._candidates import stability_sentence
from ._run import (
    FUNCTION_SET,
    MAIN_JOB_SETTINGS,
    ExperimentInterrupted,
    ExperimentResult,
    ModelReport,
    ProgramModel,
    compare_table,
    prior_knowledge_seeds,
    run_experiment,
)

__all__ = [
    "FUNCTION_SET",
    "MAIN_JOB_SETTINGS",
    "ExperimentInterrupted",
    "ExperimentResult",
    "ModelReport",
    "ProgramModel",
    "compare_table",
    "prior_knowledge_seeds",
    "run_experiment",
    "stability_sentence",
]
