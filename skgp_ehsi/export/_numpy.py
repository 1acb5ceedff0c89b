"""A plain NumPy callable of a model: no estimator around it, and no ``eval``."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from .._common.results import expression_names
from ..gp.evaluate import evaluate, feature_rows
from ..gp.program import Program
from ._common import resolve_model

__all__ = ["NumpyModel", "to_numpy_function"]


class NumpyModel:
    """A model as a function of a sample matrix, evaluated by the engine's interpreter.

    Calling it runs the same kernels in the same order as ``GPRegressor.predict``, so the two
    agree bit for bit. It pickles, and holds only the program and the input names.

    Parameters
    ----------
    program : Program
        The expression tree, linear scaling included.
    feature_names : list of str
        Names of the inputs in column order; a DataFrame passed in is read by these names.
    """

    def __init__(self, program: Program, feature_names: Sequence[str]):
        self.program = program
        self.feature_names = list(feature_names)

    @property
    def n_features(self) -> int:
        return len(self.feature_names)

    def __call__(self, X: Any) -> np.ndarray | float:
        """Evaluate on ``X`` of shape (n_samples, n_features), or one sample of shape (n_features,).

        A DataFrame is read by column name. One sample gives a float.
        """
        if hasattr(X, "columns"):
            missing = [name for name in self.feature_names if name not in X.columns]
            if missing:
                raise ValueError(f"X lacks the column(s) {missing}.")
            X = X[self.feature_names]
        X = np.asarray(X, dtype=np.float64)
        single = X.ndim == 1
        X = np.atleast_2d(X)
        if X.ndim != 2 or X.shape[1] != self.n_features:
            raise ValueError(
                f"X must have shape (n_samples, {self.n_features}) or ({self.n_features},), "
                f"got {np.shape(X)}; inputs are {self.feature_names}."
            )
        y = evaluate(self.program, feature_rows(X))
        return float(y[0]) if single else y

    def __repr__(self) -> str:
        return f"NumpyModel({self.program.to_infix(_identifiers(self))!r})"


def _identifiers(model: NumpyModel) -> list[str]:
    return expression_names(model.feature_names, model.n_features)


def to_numpy_function(model: Any, *, feature_names: Sequence[str] | None = None) -> NumpyModel:
    """A NumPy callable that predicts exactly as the fitted model does.

    Parameters
    ----------
    model : GPRegressor, GPSystemIdentifier, Program or str
        A fitted estimator (its ``program_``, linear scaling included; for an identifier the
        first output's one-step model of the regressors ``feature_names_[0]``), a program, or infix
        text such as ``"x0 * tanh(x1)"``.
    feature_names : sequence of str, optional
        Names of the inputs in column order; default the estimator's ``feature_names_in_``
        (or ``x0, x1, ...``).

    Returns
    -------
    function : NumpyModel
        ``function(X)`` for ``X`` of shape (n_samples, n_features) returns the predictions;
        for one sample of shape (n_features,) a float. Equal to ``model.predict(X)`` bit for
        bit.

    Examples
    --------
    >>> import numpy as np
    >>> f = to_numpy_function("x0 / x1 + 1.5")
    >>> f(np.array([[1.0, 2.0], [3.0, 0.0]]))  # protected division: 1 where |x1| < 1e-6
    array([2. , 2.5])
    >>> f([1.0, 4.0])
    1.75
    """
    resolved = resolve_model(model, feature_names)
    return NumpyModel(resolved.program, resolved.raw_names)
