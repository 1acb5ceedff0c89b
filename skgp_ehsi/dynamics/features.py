"""Regressor matrices of the one-step model, and the target aligned with them.

The paper's one-step model predicts the next position from ``x1`` (position), ``x2`` (speed) and
``x3`` (command) at the current sample. :class:`DynamicFeatures` builds those columns, plus past
values for NARX models, from a record; :func:`make_one_step_data` cuts the record and its target
so that ``Pipeline([("features", DynamicFeatures()), ("model", regressor)])`` can be fitted and
cross-validated like any other scikit-learn model.
"""

from __future__ import annotations

from numbers import Integral, Real
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pandas as pd
from sklearn.base import BaseEstimator, TransformerMixin, _fit_context, clone
from sklearn.exceptions import NotFittedError
from sklearn.utils._param_validation import Interval, StrOptions
from sklearn.utils.validation import _check_feature_names_in, check_is_fitted, validate_data

from ..gp.simulation import SimulationLayout
from ._records import PERIOD_RTOL, RECORD_COLUMNS, infer_sampling_period, validate_record
from .derivative import derive_speed, speed_step

__all__ = ["DynamicFeatures", "RecordSignals", "feature_layout", "feature_names", "lag_matrix",
           "make_one_step_data"]

#: The paper's features: the current position, speed and command.
FEATURE_NAMES = ("x1", "x2", "x3")
_COLUMN = [str, Interval(Integral, 0, None, closed="left")]


def feature_names(
    *, speed: str | None = "measured", position_lags: int = 0, command_lags: int = 0
) -> list[str]:
    """Names of the features, in the order of the columns :class:`DynamicFeatures` builds.

    ``x1`` is the position, ``x2`` the speed and ``x3`` the command at the current sample;
    ``x1_lag<j>`` and ``x3_lag<j>`` are their values ``j`` samples earlier. Names keep their
    meaning when a feature is left out (no ``x2`` without speed), so an equation reads the same.

    Examples
    --------
    >>> feature_names(position_lags=2, command_lags=1)
    ['x1', 'x2', 'x3', 'x1_lag1', 'x1_lag2', 'x3_lag1']
    >>> feature_names(speed=None)
    ['x1', 'x3']
    """
    position, speed_name, command = FEATURE_NAMES
    layout = feature_layout(speed=speed, position_lags=position_lags, command_lags=command_lags)
    names = [""] * layout.n_features
    names[0] = position
    if layout.n_derivatives:
        names[1] = speed_name
    current, *lagged = layout.input_slots.tolist()
    names[current] = command
    for j, slot in enumerate(lagged, start=1):
        names[slot] = f"{command}_lag{j}"
    for j in range(1, position_lags + 1):
        names[layout.lag_slot + j - 1] = f"{position}_lag{j}"
    return names


def feature_layout(*, speed: str | None, position_lags: int, command_lags: int,
                   sampling_period: float = 1.0, alpha: float = 0.0,
                   increment: bool = True) -> SimulationLayout:
    """The engine's layout of :class:`DynamicFeatures`' columns: the position as the output,
    the speed (if any) as its one derivative, the command as the one input, then the
    position's and the command's lags. The columns are built in its order, so a regressor
    fitted on them steps in :func:`skgp_ehsi.gp.simulation.step_segments` as it is.

    Examples
    --------
    >>> layout = feature_layout(speed="derived", position_lags=1, command_lags=2)
    >>> layout.n_features, layout.lag_slot, layout.input_slots.tolist()
    (6, 3, [2, 4, 5])
    """
    return SimulationLayout(n_inputs=1, output_lags=position_lags, input_lags=command_lags,
                            n_derivatives=int(speed is not None),
                            sampling_period=sampling_period, alpha=alpha,
                            derivative_step=speed_step, increment=increment)


def lag_matrix(values: np.ndarray, n_lags: int) -> np.ndarray:
    """Past values of a series, one column per lag, edge-padded before the first sample.

    Column ``j`` holds ``values[k - j - 1]`` at row ``k``; rows reaching before the record repeat
    ``values[0]``, as if the system had been at rest there.

    Examples
    --------
    >>> lag_matrix(np.array([1.0, 2.0, 3.0]), 2)
    array([[1., 1.],
           [1., 1.],
           [2., 1.]])
    """
    values = np.asarray(values, dtype=float)
    rows = np.arange(values.shape[0])[:, None] - np.arange(1, n_lags + 1)[None, :]
    return values[np.maximum(rows, 0)]


class RecordSignals(NamedTuple):
    """The record's signals read by DynamicFeatures (speed is None unless measured; time and
    sampling period are None when the record does not give them)."""

    position: np.ndarray
    command: np.ndarray
    speed: np.ndarray | None
    time: np.ndarray | None
    sampling_period: float | None


class DynamicFeatures(TransformerMixin, BaseEstimator):
    """Build the regressors of the one-step model from a record.

    Each output row belongs to the record row with the same position, so the transformer fits in
    a :class:`~sklearn.pipeline.Pipeline` and under
    :class:`~sklearn.model_selection.TimeSeriesSplit`.
    Columns, in order (names from :meth:`get_feature_names_out`):

    - ``x1``: position at the current sample,
    - ``x2``: speed at the current sample (left out when ``speed=None``),
    - ``x3``: command at the current sample,
    - ``x1_lag1 .. x1_lag<position_lags>``: earlier positions,
    - ``x3_lag1 .. x3_lag<command_lags>``: earlier commands.

    Lagged values before the first row repeat the first row (edge padding), as if the system had
    rested there before the record started; a derived speed likewise starts at 0.

    Parameters
    ----------
    speed : {"measured", "derived"} or None, default="measured"
        Source of ``x2``. ``"measured"`` reads the speed column; ``"derived"`` computes it from
        the position with :func:`~skgp_ehsi.dynamics.derive_speed` and ``speed_time_constant``;
        None leaves speed out.
    position_lags : int, default=0
        Number of earlier positions to add.
    command_lags : int, default=0
        Number of earlier commands to add.
    speed_time_constant : float or None, default=None
        Time constant in seconds of the speed low-pass: the one the logger used for a measured
        speed, or the one to derive with. A free-run simulation filters its own speed with it.
        None means a plain backward difference.
    sampling_period : float or None, default=None
        Sampling period in seconds. If None, it is inferred from the time column, which must then
        be evenly spaced; if given, the time column is not read at all.
    time_column, command_column, position_column, speed_column : str or int
        Where the signals are: a column name for a DataFrame, or a column position (int). For a
        2-D array, names are looked up in the record layout ``(time, command, position, speed)``,
        or in the columns of the DataFrame the transformer was fitted on. ``time_column=None``
        says the record has no time column. Other columns are ignored.

    Attributes
    ----------
    n_features_in_ : int
        Number of columns of the record seen in :meth:`fit`.
    feature_names_in_ : ndarray of shape (``n_features_in_``,)
        Column names of the record seen in :meth:`fit`, if it was a DataFrame.
    max_lag_ : int
        Largest lag, ``max(position_lags, command_lags)``; a free-run simulation takes its initial
        state from the first ``max_lag_ + 1`` measured samples.
    sampling_period_ : float or None
        ``sampling_period`` if given, else the one inferred from the time column, else None (no
        time column, or a single row).

    See Also
    --------
    make_one_step_data : Record rows and the aligned target to fit with.
    simulate_free_run : Run a fitted model on its own predictions.

    Examples
    --------
    >>> import pandas as pd
    >>> from skgp_ehsi.dynamics import DynamicFeatures
    >>> record = pd.DataFrame({"time": [0.0, 0.1, 0.2], "command": [1.0, 1.0, 0.0],
    ...                        "position": [0.0, 0.1, 0.3], "speed": [0.0, 1.0, 2.0]})
    >>> features = DynamicFeatures(position_lags=1).set_output(transform="pandas")
    >>> features.fit_transform(record)
        x1   x2   x3  x1_lag1
    0  0.0  0.0  1.0      0.0
    1  0.1  1.0  1.0      0.0
    2  0.3  2.0  0.0      0.1
    >>> features.max_lag_, features.sampling_period_
    (1, 0.1)
    """

    _parameter_constraints: ClassVar[dict] = {
        "speed": [StrOptions({"measured", "derived"}), None],
        "position_lags": [Interval(Integral, 0, None, closed="left")],
        "command_lags": [Interval(Integral, 0, None, closed="left")],
        "speed_time_constant": [Interval(Real, 0, None, closed="left"), None],
        "sampling_period": [Interval(Real, 0, None, closed="neither"), None],
        "time_column": [*_COLUMN, None],
        "command_column": _COLUMN,
        "position_column": _COLUMN,
        "speed_column": _COLUMN,
    }

    def __init__(
        self,
        *,
        speed: str | None = "measured",
        position_lags: int = 0,
        command_lags: int = 0,
        speed_time_constant: float | None = None,
        sampling_period: float | None = None,
        time_column: str | int | None = "time",
        command_column: str | int = "command",
        position_column: str | int = "position",
        speed_column: str | int = "speed",
    ) -> None:
        self.speed = speed
        self.position_lags = position_lags
        self.command_lags = command_lags
        self.speed_time_constant = speed_time_constant
        self.sampling_period = sampling_period
        self.time_column = time_column
        self.command_column = command_column
        self.position_column = position_column
        self.speed_column = speed_column

    @_fit_context(prefer_skip_nested_validation=True)
    def fit(self, X: Any, y: Any = None) -> DynamicFeatures:
        """Check the record's columns and remember its layout and sampling period.

        Parameters
        ----------
        X : pandas.DataFrame or array-like of shape (n_samples, n_columns)
            A record.
        y : None
            Ignored.

        Returns
        -------
        self : DynamicFeatures
        """
        roles = {"command": self.command_column, "position": self.position_column}
        if self.speed == "measured":
            roles["speed"] = self.speed_column
        if self.time_column is not None and self.sampling_period is None:
            roles["time"] = self.time_column
        if len(set(roles.values())) < len(roles):
            raise ValueError(f"Two signals share a column: {roles}.")
        columns = self._read(X, reset=True)
        self.sampling_period_ = columns.sampling_period  # the parameter, if given
        self.max_lag_ = max(self.position_lags, self.command_lags)
        return self

    def transform(self, X: Any) -> np.ndarray:
        """Build the feature matrix, one row per record row.

        Parameters
        ----------
        X : pandas.DataFrame or array-like of shape (n_samples, n_columns)
            A record with the columns seen in :meth:`fit`.

        Returns
        -------
        features : ndarray of shape (n_samples, n_features_out)
        """
        check_is_fitted(self)
        columns = self._read(X, reset=False)
        layout = feature_layout(speed=self.speed, position_lags=self.position_lags,
                                command_lags=self.command_lags)
        features = np.empty((columns.position.shape[0], layout.n_features))
        features[:, 0] = columns.position
        if self.speed == "measured":
            features[:, 1] = columns.speed
        elif self.speed == "derived":
            dt = columns.sampling_period
            features[:, 1] = derive_speed(columns.position, dt, self.speed_time_constant)
        features[:, layout.input_slots] = np.column_stack(
            [columns.command, lag_matrix(columns.command, self.command_lags)])
        features[:, layout.lag_slot:layout.lag_slot + self.position_lags] = lag_matrix(
            columns.position, self.position_lags)
        return features

    def get_feature_names_out(self, input_features: Any = None) -> np.ndarray:
        """Names of the output features, e.g. ``["x1", "x2", "x3", "x1_lag1"]``.

        Parameters
        ----------
        input_features : array-like of str or None, default=None
            Checked against the columns seen in :meth:`fit`; the output names do not depend on it.

        Returns
        -------
        feature_names_out : ndarray of str objects
        """
        check_is_fitted(self)
        _check_feature_names_in(self, input_features)
        names = feature_names(
            speed=self.speed, position_lags=self.position_lags, command_lags=self.command_lags
        )
        return np.asarray(names, dtype=object)

    def __sklearn_tags__(self):
        tags = super().__sklearn_tags__()
        # Records are dense real signals; a gap must be filled by the user, not imputed here.
        tags.input_tags.allow_nan = False
        tags.input_tags.sparse = False
        tags.transformer_tags.preserves_dtype = ["float64"]
        return tags

    # -- reading records ---------------------------------------------------------------------

    def read_signals(self, X: Any) -> RecordSignals:
        """The signals of a record as this transformer reads them, without building features.

        Fitted, the record is checked against what :meth:`fit` saw (its columns and sampling
        period); unfitted, it is read as :meth:`fit` would read it, and the transformer is
        left unchanged. The sampling period may be None here (``speed="derived"`` needs it only
        to build features).

        Parameters
        ----------
        X : pandas.DataFrame or array-like of shape (n_samples, n_columns)
            A record.

        Returns
        -------
        signals : RecordSignals
            ``position``, ``command``, ``speed``, ``time`` and ``sampling_period``.

        Examples
        --------
        >>> import numpy as np
        >>> from skgp_ehsi.dynamics import DynamicFeatures
        >>> record = np.column_stack([np.arange(4) * 0.01, np.ones(4), np.zeros(4)])
        >>> DynamicFeatures(time_column=0, command_column=1, position_column=2,
        ...                 speed=None).read_signals(record).sampling_period
        0.01
        """
        try:
            check_is_fitted(self)
        except NotFittedError:
            return clone(self)._read(X, reset=True, require_period=False)
        return self._read(X, reset=False, require_period=False)

    def _reads_time(self) -> bool:
        return self.time_column is not None and self.sampling_period is None

    def _read(self, X: Any, *, reset: bool, require_period: bool = True) -> RecordSignals:
        """Validate ``X`` and pull out its signals (the sklearn checks, then the record's)."""
        if isinstance(X, pd.DataFrame):
            validate_data(self, X, reset=reset, skip_check_array=True)
            columns = self._read_frame(X)
        else:
            X = validate_data(self, X, reset=reset, dtype=np.float64)
            columns = self._read_array(X)
        expected = None if reset else self.sampling_period_
        found = columns.sampling_period
        if expected is not None and found is not None:
            if abs(found - expected) > PERIOD_RTOL * expected:
                raise ValueError(
                    f"X is sampled every {found:g} s but {type(self).__name__} was fitted on a "
                    f"record sampled every {expected:g} s; the model's coefficients depend on it."
                )
        elif found is None:
            columns = columns._replace(sampling_period=expected)
        if self.sampling_period is not None:
            columns = columns._replace(sampling_period=float(self.sampling_period))
        if require_period and self.speed == "derived" and columns.sampling_period is None:
            raise ValueError(
                "speed='derived' needs the sampling period: give sampling_period, or a record "
                f"with the time column {self.time_column!r}."
            )
        return columns

    def _read_frame(self, frame: pd.DataFrame) -> RecordSignals:
        def name(column):
            if isinstance(column, Integral):
                if column >= frame.shape[1]:
                    raise ValueError(
                        f"X has {frame.shape[1]} feature(s); there is no column {column}."
                    )
                return frame.columns[column]
            return column

        command, position = name(self.command_column), name(self.position_column)
        required = [command, position]
        if self.speed == "measured":
            speed = name(self.speed_column)
            if speed not in frame.columns:
                raise ValueError(
                    f"speed='measured' needs the speed column {speed!r}, which the record lacks "
                    f"(columns: {', '.join(map(repr, frame.columns))}); use speed='derived' "
                    "with the logger's speed_time_constant to compute it instead."
                )
            required.append(speed)
        time = None
        if self._reads_time() and len(frame) > 1:  # one row has no period to infer
            time = name(self.time_column)
            if self.speed != "derived" and time not in frame.columns:
                time = None  # the period is only needed later, by a simulation
        checked = validate_record(
            frame, required_columns=required, time_column=time, min_rows=1, name="X"
        )
        t = checked[time].to_numpy() if time is not None else None
        return RecordSignals(
            position=checked[position].to_numpy(),
            command=checked[command].to_numpy(),
            speed=checked[required[2]].to_numpy() if self.speed == "measured" else None,
            time=t,
            sampling_period=infer_sampling_period(t, name="X: time") if t is not None else None,
        )

    def _read_array(self, X: np.ndarray) -> RecordSignals:
        names = getattr(self, "feature_names_in_", None)

        def index(column, role, required=True):
            if isinstance(column, Integral):
                position = int(column)
            elif names is not None and column in names:
                position = int(np.flatnonzero(names == column)[0])
            elif column in RECORD_COLUMNS:
                position = RECORD_COLUMNS.index(column)
            else:
                raise ValueError(
                    f"X is an array, so the {role} column {column!r} must be a position (int) or "
                    f"one of the record layout {RECORD_COLUMNS}; or pass a DataFrame."
                )
            if position >= X.shape[1]:
                if not required:
                    return None
                raise ValueError(
                    f"X has {X.shape[1]} feature(s), but the {role} is expected in column "
                    f"{position} (record layout: {', '.join(RECORD_COLUMNS)})."
                )
            return position

        command = X[:, index(self.command_column, "command")]
        position = X[:, index(self.position_column, "position")]
        speed = X[:, index(self.speed_column, "speed")] if self.speed == "measured" else None
        t = period = None
        if self._reads_time() and X.shape[0] > 1:
            it = index(self.time_column, "time", required=self.speed == "derived")
            if it is not None:
                t = X[:, it]
                period = infer_sampling_period(t, name="X: time")
        return RecordSignals(position, command, speed, t, period)


def make_one_step_data(
    record: Any,
    *,
    target: str = "position",
    position_column: str | int = "position",
    time_column: str | int | None = "time",
) -> tuple[Any, Any]:
    """Record rows and the one-step target aligned with them.

    Row ``k`` of the returned record (``k = 0 .. n-2``) is paired with the position at ``k + 1``,
    or with the increment ``position[k + 1] - position[k]``. Fitting the increment keeps the
    trivial model ``y = x1`` from dominating the fitness at fast sampling rates; a simulation then
    adds the predicted increment to the current position (``target="increment"`` there too).

    Parameters
    ----------
    record : pandas.DataFrame or array-like of shape (n_samples, n_columns)
        A record, at least two rows; a 2-D array follows the layout
        ``(time, command, position, speed)``.
    target : {"position", "increment"}, default="position"
        What to predict.
    position_column : str or int, default="position"
        The position column: a name, or a column position.
    time_column : str, int or None, default="time"
        If the record has it, its stamps are checked to increase evenly, because the target is
        only the next sample when the rows are in time order. None skips the check.

    Returns
    -------
    X : pandas.DataFrame or ndarray
        The record without its last row, same type as ``record``.
    y : pandas.Series or ndarray of shape (n_samples - 1,)
        The target; a Series shares the index of ``X``.

    Examples
    --------
    >>> import pandas as pd
    >>> from sklearn.linear_model import LinearRegression
    >>> from sklearn.pipeline import make_pipeline
    >>> from skgp_ehsi.dynamics import DynamicFeatures, make_one_step_data
    >>> record = pd.DataFrame({"time": [0.0, 0.1, 0.2, 0.3], "command": [1.0, 1.0, 0.0, 0.0],
    ...                        "position": [0.0, 0.1, 0.3, 0.4], "speed": [0.0, 1.0, 2.0, 1.0]})
    >>> X, y = make_one_step_data(record, target="increment")
    >>> y.round(6).tolist()
    [0.1, 0.2, 0.1]
    >>> model = make_pipeline(DynamicFeatures(), LinearRegression()).fit(X, y)
    """
    if target not in ("position", "increment"):
        raise ValueError(f"target must be 'position' or 'increment', got {target!r}.")
    if isinstance(record, pd.DataFrame):
        frame = record
    else:
        array = np.asarray(record)
        if array.ndim != 2:
            raise ValueError(f"record must be 2-D, got shape {array.shape}.")
        frame = pd.DataFrame(array)

    def name(column):
        if isinstance(column, Integral):
            return frame.columns[column] if column < frame.shape[1] else column
        if frame is not record:  # an array: names come from the record layout
            return RECORD_COLUMNS.index(column) if column in RECORD_COLUMNS else column
        return column

    position = name(position_column)
    time = name(time_column) if time_column is not None else None
    if time is not None and time not in frame.columns:
        time = None
    checked = validate_record(frame, required_columns=[position], time_column=time, min_rows=2)
    p = checked[position].to_numpy()
    y = p[1:] if target == "position" else np.diff(p)
    if frame is record:
        label = f"{position}_next" if target == "position" else f"{position}_increment"
        return record.iloc[:-1], pd.Series(y, index=record.index[:-1], name=label)
    return np.asarray(record)[:-1], y
