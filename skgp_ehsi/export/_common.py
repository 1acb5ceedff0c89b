"""What every exporter needs first: the program, the input names and the number of inputs."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

from .._common.results import expression_names
from ..gp.parse import parse
from ..gp.program import Program

__all__ = ["Model", "resolve_model"]


class Model(NamedTuple):
    """A program with the names of its inputs, in input order."""

    program: Program
    names: list[str]
    raw_names: list[str]


def resolve_model(model: Any, feature_names: Sequence[str] | None = None) -> Model:
    """The program to export from a fitted estimator, a :class:`Program` or infix text.

    A fitted estimator gives ``program_`` (linear scaling included) and its inputs named as in
    ``expression_``: a ``GPRegressor``'s ``n_features_in_`` features, a
    ``GPSystemIdentifier``'s regressors ``feature_names_[0]`` (the first output's one-step
    model: its lagged outputs, inputs and derivatives in; the next increment or output out, or
    with ``target="derivative"`` the time derivative of its highest state). A
    program or text has as many inputs as ``feature_names``, or as the highest ``x<i>`` it
    uses.
    """
    if hasattr(model, "steps") and hasattr(model, "named_steps"):
        # Exporting only the last step would silently drop the preprocessing before it.
        raise TypeError(
            "Export a fitted GPRegressor, not a Pipeline: pass pipeline[-1] and feed the "
            "exported function the features that step sees (pipeline[:-1].transform(X))."
        )
    if isinstance(model, str):
        model = parse(model, feature_names)
    if isinstance(model, Program):
        n_features = max(model.features_used(), default=-1) + 1
        if feature_names is None:
            names = [f"x{i}" for i in range(n_features)]
        else:
            names = _checked_names(feature_names, n_features)
        return Model(model, expression_names(names, len(names)), list(names))
    if not hasattr(model, "program_"):
        if hasattr(model, "fit"):
            raise ValueError(
                f"This {type(model).__name__} is not fitted yet: call fit before exporting."
            )
        raise TypeError(
            "Expected a fitted GPRegressor, a Program or an expression string, got "
            f"{type(model).__name__}."
        )
    if hasattr(model, "feature_names_"):
        # A dynamic model reads regressors built from the records, not the estimator's inputs.
        regressors = [str(name) for name in model.feature_names_[0]]
        raw = regressors if feature_names is None else _checked_names(
            feature_names, len(regressors), exact=True)
        return Model(model.program_, expression_names(raw, len(raw)), raw)
    n_features = int(model.n_features_in_)
    if feature_names is not None:
        raw = _checked_names(feature_names, n_features, exact=True)
    elif hasattr(model, "feature_names_in_"):
        raw = [str(name) for name in model.feature_names_in_]
    else:
        raw = [f"x{i}" for i in range(n_features)]
    return Model(model.program_, expression_names(raw, n_features), raw)


def _checked_names(feature_names, n_features: int, exact: bool = False) -> list[str]:
    names = [str(name) for name in feature_names]
    too_few = len(names) < n_features
    if too_few or (exact and len(names) != n_features):
        raise ValueError(
            f"feature_names has {len(names)} name(s) but the model reads "
            f"{'at least ' if not exact else ''}{n_features} input(s)."
        )
    return names
