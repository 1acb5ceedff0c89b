"""Time-series side of system identification: features, simulation, metrics, record checks.

Build the one-step regressors of a record with :class:`DynamicFeatures` and the aligned target
with :func:`make_one_step_data`; fit any scikit-learn regressor on them; then judge it where it
matters, in free run (:func:`simulate_record`, :func:`simulate_free_run`) or k steps ahead
(:func:`predict_k_step`), with :func:`rms_error`, :func:`nrmse` and :func:`fit_percent`; take
the linear model of an identified system around an operating point with :func:`linearize`
(``GPSystemIdentifier.linearize``) and its equilibria with :func:`equilibria`; find the held
steps of a measured input with :func:`find_steps`.
"""

from ._records import LINE_INDEX, RECORD_COLUMNS, infer_sampling_period, validate_record
from .derivative import derive_speed, filter_coefficient, speed_step
from .features import DynamicFeatures, RecordSignals, feature_names, lag_matrix, make_one_step_data
from .linearization import Linearization, equilibria, linearize
from .metrics import fit_percent, nrmse, rms_error
from .simulate import (
    KStepPrediction,
    SimulationDivergedWarning,
    SimulationResult,
    predict_k_step,
    simulate_free_run,
    simulate_record,
)
from .steps import Step, find_steps

__all__ = [
    "LINE_INDEX",
    "RECORD_COLUMNS",
    "DynamicFeatures",
    "KStepPrediction",
    "Linearization",
    "RecordSignals",
    "SimulationDivergedWarning",
    "SimulationResult",
    "Step",
    "derive_speed",
    "equilibria",
    "feature_names",
    "filter_coefficient",
    "find_steps",
    "fit_percent",
    "infer_sampling_period",
    "lag_matrix",
    "linearize",
    "make_one_step_data",
    "nrmse",
    "predict_k_step",
    "rms_error",
    "simulate_free_run",
    "simulate_record",
    "speed_step",
    "validate_record",
]
