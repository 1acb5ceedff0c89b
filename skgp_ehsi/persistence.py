"""Fitted models as JSON text: saved without pickle, loaded without executing code.

A pickle runs code of the file's choosing when it is loaded, so it is only safe from a trusted
source. A JSON model file holds data only: the selected program as infix text (read back by
:func:`skgp_ehsi.parse`, a parser that never calls ``eval``), its constants at full precision,
the linear scaling, the feature names, the function set by name, the estimator's settings and
the versions that wrote it. A SHA-256 checksum over the canonical form of that content makes a
modified or truncated file fail with :class:`ModelFileError` instead of loading a different
model. A loaded model predicts bit for bit what the saved one predicted.

Both estimators are saved: a :class:`~skgp_ehsi.GPRegressor` and a
:class:`~skgp_ehsi.GPSystemIdentifier` (one program per output, with what its free-run
simulation needs: regressor names, lags, sampling period, the divergence band).

What is left out: ``history_``, ``histories_``, ``runs_``, ``pareto_front_`` and the
populations that ``warm_start`` continues from; a loaded model predicts and scores, and a new
``fit`` starts afresh. Custom primitives (:func:`~skgp_ehsi.make_function`) and custom metrics
(:func:`~skgp_ehsi.make_fitness`) are code, so a model using them cannot be saved this way.

The private fitted state comes only through the estimators' hooks: ``_model_file_state()``,
``_restore_model_file_state(state)`` and the identifier's ``_regressor_names()``.
"""

from __future__ import annotations

import json
import math
import os
import platform
from numbers import Integral, Real
from typing import Any

import numpy as np

from ._common.model_file import (
    FORMAT_NAME,
    FORMAT_VERSION,
    MAX_DIMENSION,
    ModelFileError,
    bounded_program,
    checksum,
    feature_names_in,
    finite,
    read_bounded,
    read_document,
    require,
    write_atomically,
)
from ._common.params import build_config
from ._common.results import EXPRESSION_PRECISION, expression_names, scaled_program
from ._identification.records import record_columns
from ._identifier import GPSystemIdentifier
from ._regressor import GPRegressor
from ._version import __version__
from .gp.fitness import Fitness
from .gp.primitives import BUILTIN_PRIMITIVES, Primitive
from .gp.program import CONSTANT, Program

__all__ = ["FORMAT_VERSION", "ModelFileError", "from_json", "load_model", "save_model", "to_json"]

_PAYLOAD_KEYS = {"estimator", "versions", "settings", "model"}
_SHARED_KEYS = {"feature_names_in", "n_features_in", "best_error", "n_generations",
                "stop_reason"}
_REGRESSOR_KEYS = _SHARED_KEYS | {"expression", "constants", "function_set",
                                  "unscaled_expression", "unscaled_function_set", "intercept",
                                  "slope", "expression_names"}
_IDENTIFIER_KEYS = _SHARED_KEYS | {"expressions", "function_sets", "regressor_names",
                                   "n_outputs", "max_lag", "sampling_period", "band",
                                   "record_mode", "one_dimensional", "lags", "speed"}
# Parameters whose default is a tuple: JSON has only lists, so they are turned back on load.
_TUPLE_PARAMETERS = ("function_set", "init_depth", "const_range")
_ESTIMATORS = {"GPRegressor": GPRegressor, "GPSystemIdentifier": GPSystemIdentifier}
def _builtin_names(functions, what: str) -> list[str]:
    names = []
    for item in functions:
        if isinstance(item, str) and item in BUILTIN_PRIMITIVES:
            names.append(item)
        elif isinstance(item, Primitive) and BUILTIN_PRIMITIVES.get(item.name) == item:
            names.append(item.name)
        else:
            raise TypeError(
                f"{what} holds the custom function {getattr(item, 'name', item)!r}; custom "
                "functions are code and cannot be saved as JSON. Use pickle (or joblib.dump) "
                "for this model, and load it only from a trusted source."
            )
    return names


def _json_value(name: str, value: Any) -> Any:
    """A parameter value in JSON types (tuples as lists, numpy scalars as Python numbers)."""
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, Integral):
        return int(value)
    if isinstance(value, Real):
        return float(value)
    if isinstance(value, list | tuple):
        return [_json_value(name, v) for v in value]
    raise TypeError(f"Parameter {name}={value!r} cannot be saved as JSON.")


def _settings(estimator: GPRegressor | GPSystemIdentifier) -> dict:
    params = estimator.get_params(deep=False)
    params["function_set"] = _builtin_names(params["function_set"], "function_set")
    if isinstance(params["metric"], Fitness):
        raise TypeError(
            f"metric is the custom metric {params['metric'].name!r}; custom metrics are code "
            "and cannot be saved as JSON. Use pickle (or joblib.dump) for this model."
        )
    if not (params["random_state"] is None or isinstance(params["random_state"], Integral)):
        # A RandomState or Generator object has no JSON form; the fitted model does not need it.
        params["random_state"] = None
    return {name: _json_value(name, value) for name, value in params.items()}


def _model(estimator: GPRegressor) -> dict:
    program: Program = estimator.program_
    state = estimator._model_file_state()
    names, raw = state["expression_names"], state["unscaled_program"]
    feature_names = getattr(estimator, "feature_names_in_", None)
    return {
        "expression": program.to_infix(names),  # full precision: parses back exactly
        "constants": [float(c) for c in program.constants[program.codes == CONSTANT]],
        "function_set": _builtin_names(program.function_set.primitives, "The program"),
        "unscaled_expression": raw.to_infix(names),
        "unscaled_function_set": _builtin_names(raw.function_set.primitives, "The program"),
        "intercept": state["intercept"],
        "slope": state["slope"],
        "expression_names": names,
        "feature_names_in": None if feature_names is None else [str(n) for n in feature_names],
        "n_features_in": int(estimator.n_features_in_),
        "best_error": float(estimator.best_error_),
        "n_generations": int(estimator.n_generations_),
        "stop_reason": str(estimator.stop_reason_),
    }


def _identifier_model(estimator: GPSystemIdentifier) -> dict:
    feature_names = getattr(estimator, "feature_names_in_", None)
    return estimator._model_file_state() | {
        # Full precision: each expression parses back to the very program.
        "expressions": [
            program.to_infix(names)
            for program, names in zip(estimator.programs_, estimator.feature_names_, strict=True)
        ],
        "function_sets": [
            _builtin_names(program.function_set.primitives, "The program")
            for program in estimator.programs_
        ],
        "regressor_names": [list(names) for names in estimator.feature_names_],
        "n_outputs": int(estimator.n_outputs_),
        "max_lag": int(estimator.max_lag_),
        "lags": [int(estimator.output_lags_), int(estimator.input_lags_)],
        "speed": estimator.speed_,
        "sampling_period": float(estimator.sampling_period_),
        "feature_names_in": None if feature_names is None else [str(n) for n in feature_names],
        "n_features_in": int(estimator.n_features_in_),
        "best_error": float(estimator.best_error_),
        "n_generations": int(estimator.n_generations_),
        "stop_reason": str(estimator.stop_reason_),
    }


def to_json(estimator: GPRegressor | GPSystemIdentifier) -> str:
    """A fitted :class:`~skgp_ehsi.GPRegressor` or :class:`~skgp_ehsi.GPSystemIdentifier`
    as JSON text.

    Parameters
    ----------
    estimator : GPRegressor or GPSystemIdentifier
        A fitted estimator whose function set and metric are built-in.

    Returns
    -------
    text : str
        The model file's content; :func:`from_json` reads it back.

    Raises
    ------
    TypeError
        If the estimator uses a custom function or metric, or a parameter has no JSON form.
    sklearn.exceptions.NotFittedError
        If the estimator is not fitted.

    Examples
    --------
    >>> import numpy as np
    >>> from skgp_ehsi import GPRegressor, from_json, to_json
    >>> X = np.linspace(-1, 1, 40).reshape(-1, 2)
    >>> model = GPRegressor(population_size=20, generations=2, random_state=0)
    >>> model = model.fit(X, X[:, 0] - 2 * X[:, 1])
    >>> loaded = from_json(to_json(model))
    >>> bool(np.array_equal(loaded.predict(X), model.predict(X)))
    True
    """
    from sklearn.utils.validation import check_is_fitted

    kind = type(estimator).__name__
    if _ESTIMATORS.get(kind) is not type(estimator):
        raise TypeError(
            f"Only a GPRegressor or a GPSystemIdentifier can be saved, got {kind}."
        )
    check_is_fitted(estimator)

    payload = {
        "estimator": kind,
        "versions": {
            "skgp_ehsi": __version__,
            "numpy": np.__version__,
            "python": platform.python_version(),
        },
        "settings": _settings(estimator),
        "model": _model(estimator) if kind == "GPRegressor" else _identifier_model(estimator),
    }
    document = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "sha256": checksum(payload),
        "payload": payload,
    }
    return json.dumps(document, indent=1, sort_keys=True, ensure_ascii=False, allow_nan=False)


def _checked_settings(kind: str, settings: dict, n_features: int):
    """The estimator of ``settings``, refused as a fit would refuse them."""
    for name in _TUPLE_PARAMETERS:
        if isinstance(settings.get(name), list):
            settings[name] = tuple(settings[name])
    try:
        estimator = _ESTIMATORS[kind](**settings)
        # The estimator's own parameter table, as fit checks it.
        estimator._validate_params()
        build_config(estimator.get_params(deep=False), max(n_features, 1))
    except (ValueError, TypeError) as exc:
        raise ModelFileError(f"The model file's settings are refused: {exc}") from None
    return estimator


def from_json(text: str) -> GPRegressor | GPSystemIdentifier:
    """Rebuild a fitted estimator from :func:`to_json` text.

    Parameters
    ----------
    text : str
        The content of a model file.

    Returns
    -------
    estimator : GPRegressor or GPSystemIdentifier
        Fitted: ``predict``, ``score``, ``program_``, ``expression_`` and ``best_error_`` work
        (and ``programs_``, ``expressions_`` for an identifier) and predict exactly as the
        saved estimator did.

    Raises
    ------
    ModelFileError
        If the text is not complete JSON, not a model file, of a newer format, or its checksum
        or its program does not match its content.

    Examples
    --------
    See :func:`to_json`.
    """
    try:
        return _from_payload(read_document(text))
    except ModelFileError:
        raise
    except TypeError:
        if not isinstance(text, str):
            raise
        raise ModelFileError("The model file holds a value of the wrong type.") from None
    except (ValueError, KeyError, IndexError, AttributeError, OverflowError,
            RecursionError, MemoryError) as exc:
        # Whatever the checks above did not foresee: never a low-level error from a file.
        raise ModelFileError(
            f"The model file cannot be read ({type(exc).__name__}: {exc})."
        ) from None


def _from_payload(payload: dict) -> GPRegressor | GPSystemIdentifier:
    kind = payload.get("estimator")
    if not isinstance(kind, str) or kind not in _ESTIMATORS:
        raise ModelFileError(f"Unknown estimator {kind!r} in the model file.")
    settings = dict(require(payload, "settings", dict, ""))
    model = require(payload, "model", dict, "")
    unknown = sorted(set(settings) - set(_ESTIMATORS[kind]().get_params()))
    if unknown:
        raise ModelFileError(f"The model file has unknown settings {unknown}.")
    expected_keys = _IDENTIFIER_KEYS if kind == "GPSystemIdentifier" else _REGRESSOR_KEYS
    unknown_keys = sorted(set(model) - expected_keys) + sorted(set(payload) - _PAYLOAD_KEYS)
    if unknown_keys:
        raise ModelFileError(f"The model file has unknown fields {unknown_keys}.")
    n_features = require(model, "n_features_in", int, "model ")
    if not 1 <= n_features <= MAX_DIMENSION:
        raise ModelFileError(f"The model file's n_features_in {n_features} is out of range.")
    estimator = _checked_settings(kind, settings, n_features)
    settings = estimator.get_params(deep=False)
    if kind == "GPSystemIdentifier":
        return _load_identifier(estimator, model, settings, n_features)

    names = require(model, "expression_names", list, "model ")
    program = bounded_program(
        require(model, "expression", str, "model "), names,
        require(model, "function_set", list, "model "), settings,
    )
    raw = bounded_program(
        require(model, "unscaled_expression", str, "model "), names,
        require(model, "unscaled_function_set", list, "model "), settings,
    )
    intercept = finite(require(model, "intercept", float, "model "), "intercept")
    slope = finite(require(model, "slope", float, "model "), "slope")
    constants = require(model, "constants", list, "model ")
    found = program.constants[program.codes == CONSTANT]
    # Belt and braces beyond the checksum: the text, the constants and the scaling must agree.
    if found.tolist() != constants or scaled_program(raw, intercept, slope) != program:
        raise ModelFileError(
            "The model file's expression disagrees with its constants or linear scaling."
        )
    feature_names = feature_names_in(model, n_features)
    expected = expression_names(None if feature_names is None else list(feature_names),
                                n_features)
    if names != expected:
        raise ModelFileError("The model file's expression names do not match its feature "
                             f"names: {names[:5]} against {expected[:5]}.")

    estimator.program_ = program
    estimator.expression_ = program.to_infix(names, EXPRESSION_PRECISION)
    _set_run_attributes(estimator, model, n_features, feature_names)
    estimator._restore_model_file_state({"expression_names": names, "unscaled_program": raw,
                                         "intercept": intercept, "slope": slope})
    return estimator


def _set_run_attributes(estimator, model: dict, n_features: int, feature_names) -> None:
    """The fitted attributes both estimators share: the run's record and the input names."""
    estimator.best_error_ = require(model, "best_error", float, "model ")
    estimator.n_generations_ = require(model, "n_generations", int, "model ")
    if estimator.n_generations_ < 0 or not estimator.best_error_ >= 0:
        raise ModelFileError("The model file's n_generations or best_error is negative.")
    estimator.stop_reason_ = require(model, "stop_reason", str, "model ")
    estimator.n_features_in_ = n_features
    if feature_names is not None:
        estimator.feature_names_in_ = feature_names


def _load_identifier(estimator: GPSystemIdentifier, model: dict, settings: dict,
                     n_features: int) -> GPSystemIdentifier:
    expressions = require(model, "expressions", list, "model ")
    function_sets = require(model, "function_sets", list, "model ")
    regressor_names = require(model, "regressor_names", list, "model ")
    n_outputs = require(model, "n_outputs", int, "model ")
    if not 1 <= n_outputs <= MAX_DIMENSION or not (
        len(expressions) == len(function_sets) == len(regressor_names) == n_outputs
    ):
        raise ModelFileError("The model file's programs do not match n_outputs.")
    band = require(model, "band", list, "model ")
    if (len(band) != 2 or not all(isinstance(v, float) and math.isfinite(v) for v in band)
            or band[0] >= band[1]):
        raise ModelFileError("The model file's divergence band is not two increasing floats.")
    programs = [
        bounded_program(text, names, functions, settings)
        for text, names, functions in zip(expressions, regressor_names, function_sets,
                                          strict=True)
    ]
    feature_names = feature_names_in(model, n_features)
    lags = _model_lags(model, settings)
    max_lag = require(model, "max_lag", int, "model ")
    if max_lag != max(lags):
        raise ModelFileError(
            f"The model file's max_lag {max_lag} contradicts its lags (output, input) {lags}."
        )
    sampling_period = require(model, "sampling_period", float, "model ")
    if not (math.isfinite(sampling_period) and sampling_period > 0):
        raise ModelFileError(f"The model file's sampling_period {sampling_period} is not a "
                             "positive number.")
    estimator.programs_ = programs
    estimator.feature_names_ = [list(names) for names in regressor_names]
    estimator.n_outputs_ = n_outputs
    estimator.output_lags_, estimator.input_lags_ = lags
    estimator.speed_ = _model_speed(model, settings)
    estimator.orders_ = estimator.structures_ = None  # the search's tables are not saved
    estimator.candidates_ = [None] * n_outputs
    estimator.max_lag_ = max_lag
    estimator.sampling_period_ = sampling_period
    record_mode = require(model, "record_mode", bool, "model ")
    one_dimensional = require(model, "one_dimensional", bool, "model ")
    if one_dimensional and n_outputs != 1:
        raise ModelFileError("The model file says one-dimensional output with "
                             f"{n_outputs} outputs.")
    estimator._restore_model_file_state({"band": band, "record_mode": record_mode,
                                         "one_dimensional": one_dimensional})
    _set_run_attributes(estimator, model, n_features, feature_names)
    if record_mode:
        try:  # what fit refuses: an output or speed column among the inputs (a leak)
            record_columns(estimator)
        except ValueError as exc:
            raise ModelFileError(f"The model file's settings are refused: {exc}") from None
    # The layout the settings define must be the programs' own: lags, derivatives (the speed
    # setting), inputs and outputs all show in the regressor names.
    expected = estimator._regressor_names()
    if estimator.feature_names_ != expected:
        raise ModelFileError(
            "The model file's regressor names contradict its settings (speed, lags, inputs "
            f"or outputs): {estimator.feature_names_[0][:6]} against {expected[0][:6]}."
        )
    estimator.expressions_ = [
        program.to_infix(names, EXPRESSION_PRECISION)
        for program, names in zip(programs, estimator.feature_names_, strict=True)
    ]
    estimator.program_, estimator.expression_ = programs[0], estimator.expressions_[0]
    return estimator


def _model_lags(model: dict, settings: dict) -> tuple[int, int]:
    """The (output, input) lags: the file's record of them, which must agree with every
    setting that is not ``"auto"`` (files written before ``"auto"`` existed lack it)."""
    settled = tuple(settings[k] for k in ("output_lags", "input_lags"))
    if any(s != "auto" and s > MAX_DIMENSION for s in settled):
        raise ModelFileError(f"The model file's lags exceed {MAX_DIMENSION}.")
    lags = model.get("lags", list(settled))
    if (not isinstance(lags, list) or len(lags) != 2
            or not all(isinstance(v, int) and not isinstance(v, bool) for v in lags)):
        raise ModelFileError("The model file's lags are not two integers.")
    if not all(0 <= v <= MAX_DIMENSION for v in lags):
        raise ModelFileError(f"The model file's lags exceed {MAX_DIMENSION} or are negative.")
    if any(s != "auto" and s != v for s, v in zip(settled, lags, strict=True)):
        raise ModelFileError(
            f"The model file's lags {lags} contradict its settings output_lags="
            f"{settled[0]} and input_lags={settled[1]}."
        )
    return lags[0], lags[1]


def _model_speed(model: dict, settings: dict) -> str | None:
    """The speed option used: the file's record of it, which must agree with the setting
    unless that is ``"auto"`` (files written before ``"auto"`` existed lack it)."""
    speed = model.get("speed", settings["speed"])
    if speed not in ("derived", "measured", None):
        raise ModelFileError(f"The model file's speed {speed!r} is not 'derived', 'measured' "
                             "or null.")
    if settings["speed"] not in ("auto", speed):
        raise ModelFileError(f"The model file's speed {speed!r} contradicts its setting "
                             f"speed={settings['speed']!r}.")
    return speed


def save_model(estimator: GPRegressor | GPSystemIdentifier, path: str | os.PathLike) -> None:
    """Write :func:`to_json` of ``estimator`` to ``path`` (UTF-8).

    The text is written to a temporary file beside ``path`` and moved over it, so an
    interrupted save never leaves a half-written model under the final name.

    Parameters
    ----------
    estimator : GPRegressor or GPSystemIdentifier
        A fitted estimator.
    path : str or path-like
        Destination file, conventionally ``*.json``.

    Examples
    --------
    >>> import os, tempfile
    >>> import numpy as np
    >>> from skgp_ehsi import GPRegressor, load_model, save_model
    >>> X = np.linspace(-1, 1, 40).reshape(-1, 2)
    >>> model = GPRegressor(population_size=20, generations=2, random_state=0)
    >>> model = model.fit(X, X[:, 0] * X[:, 1])
    >>> with tempfile.TemporaryDirectory() as folder:
    ...     path = os.path.join(folder, "model.json")
    ...     save_model(model, path)
    ...     loaded = load_model(path)
    >>> loaded.expression_ == model.expression_
    True
    """
    write_atomically(os.fspath(path), to_json(estimator))


def load_model(path: str | os.PathLike) -> GPRegressor | GPSystemIdentifier:
    """Read a model written by :func:`save_model`; see :func:`from_json`.

    Parameters
    ----------
    path : str or path-like
        The model file.

    Returns
    -------
    estimator : GPRegressor or GPSystemIdentifier

    Examples
    --------
    See :func:`save_model`.
    """
    path = os.fspath(path)
    try:
        return from_json(read_bounded(path))
    except ModelFileError as exc:
        message = str(exc)
        raise ModelFileError(message if message.startswith(path) else f"{path}: {message}"
                             ) from None
