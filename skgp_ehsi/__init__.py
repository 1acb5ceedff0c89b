"""skgp_ehsi: system identification with tree-based genetic programming.

The public API: :class:`GPRegressor`, the paper's settings :data:`PAPER_SETTINGS`, and the
factories :func:`make_function` and :func:`make_fitness` for custom primitives and metrics, and
JSON model files (:func:`save_model`, :func:`load_model`, :func:`to_json`, :func:`from_json`).

The layout: the estimators and the public entry points at this level (``_regressor``,
``_identifier``, ``persistence``, ``cli``); what both estimators share in ``_common`` (the GP
parameter table, validation, results); the identifier's steps in ``_identification``; the
engine in ``gp`` (no scikit-learn); time-series features, free run and linearisation in
``dynamics``; the arm simulator and bundled records in ``datasets``; ``export`` and
``plotting``; the paper's main job in ``experiment``, driven by ``cli``.
"""

from ._common.params import PAPER_SETTINGS
from ._common.results import SingularModelWarning
from ._identification.orders import OrderCheckWarning
from ._identifier import GPSystemIdentifier
from ._regressor import FitInterruptedWarning, GPRegressor, NonFinitePredictionWarning
from ._version import __version__
from .gp.fitness import make_fitness
from .gp.parse import ExpressionSyntaxError, parse
from .gp.primitives import make_function
from .persistence import ModelFileError, from_json, load_model, save_model, to_json

__all__ = [
    "PAPER_SETTINGS",
    "ExpressionSyntaxError",
    "FitInterruptedWarning",
    "GPRegressor",
    "GPSystemIdentifier",
    "ModelFileError",
    "NonFinitePredictionWarning",
    "OrderCheckWarning",
    "SingularModelWarning",
    "__version__",
    "from_json",
    "load_model",
    "make_fitness",
    "make_function",
    "parse",
    "save_model",
    "to_json",
]
