"""The estimators' input checks: float64 arrays out, and messages that name the bad cell, the
repeated names or the overflowing target."""

import re

import numpy as np
import pandas as pd
import pytest
from sklearn.base import BaseEstimator, RegressorMixin

from skgp_ehsi._common.validation import (
    check_error_is_finite,
    validate_fit_input,
    validate_predict_input,
)
from skgp_ehsi.gp.fitness import BUILTIN_METRICS, make_fitness

X = np.arange(6.0).reshape(3, 2)
Y = np.array([0.5, 1.5, 2.5])


class Estimator(RegressorMixin, BaseEstimator):
    """The least an estimator needs for scikit-learn's validate_data."""


# -- validate_fit_input -------------------------------------------------------------------------


def test_fit_input_comes_back_as_float64_with_unit_weights():
    X_out, y_out, weights = validate_fit_input(Estimator(), X.astype(int), list(Y), None)
    assert X_out.dtype == y_out.dtype == weights.dtype == np.float64
    np.testing.assert_array_equal(X_out, X)
    np.testing.assert_array_equal(y_out, Y)
    np.testing.assert_array_equal(weights, np.ones(3))


def test_fit_input_records_the_feature_count_and_names_on_the_estimator():
    estimator = Estimator()
    validate_fit_input(estimator, pd.DataFrame(X, columns=["p", "q"]), Y, [1, 2, 3])
    assert estimator.n_features_in_ == 2
    assert list(estimator.feature_names_in_) == ["p", "q"]


def test_given_weights_are_kept_as_floats():
    weights = validate_fit_input(Estimator(), X, Y, [1, 2, 3])[2]
    assert weights.dtype == np.float64
    np.testing.assert_array_equal(weights, [1.0, 2.0, 3.0])


def test_numbers_written_as_text_convert_in_X_and_in_y():
    frame = pd.DataFrame({"a": ["0", "2", "4"], "b": ["1", "3", "5"]})
    X_out, y_out, _ = validate_fit_input(Estimator(), frame, ["0.5", "1.5", "2.5"], None)
    np.testing.assert_array_equal(X_out, X)
    np.testing.assert_array_equal(y_out, Y)


def test_a_text_column_is_named_with_its_first_bad_row_and_the_count():
    frame = pd.DataFrame({"a": X[:, 0], "b": ["1", "x", "y"]})
    message = ("X must be numeric, but column 'b', row 1 holds 'x' (2 non-numeric value(s) in "
               "that column); convert or drop the column")
    with pytest.raises(ValueError, match=re.escape(message)):
        validate_fit_input(Estimator(), frame, Y, None)


def test_missing_cells_are_not_counted_as_text():
    # None is a missing value (NaN once converted), not a non-numeric one.
    frame = pd.DataFrame({"a": X[:, 0], "b": ["1", None, "y"]})
    with pytest.raises(ValueError, match=re.escape("row 2 holds 'y' (1 non-numeric value(s)")):
        validate_fit_input(Estimator(), frame, Y, None)


def test_the_first_text_column_is_the_one_named():
    frame = pd.DataFrame({"a": X[:, 0], "b": ["1", "2", "z"], "c": ["w", "2", "3"]})
    with pytest.raises(ValueError, match="column 'b', row 2 holds 'z'"):
        validate_fit_input(Estimator(), frame, Y, None)


def test_text_in_an_array_is_named_by_column_number():
    with pytest.raises(ValueError, match="column 0, row 1 holds 'abc'"):
        validate_fit_input(Estimator(), np.array([["1"], ["abc"], ["2"]]), Y, None)


def test_a_timedelta_column_is_named_rather_than_read_as_nanoseconds():
    frame = pd.DataFrame({"a": X[:, 0], "lag": pd.to_timedelta([1, 2, 3], unit="s")})
    with pytest.raises(ValueError, match=r"column 'lag', row 0 holds Timedelta\(.*\(3 non-num"):
        validate_fit_input(Estimator(), frame, Y, None)


def test_text_in_y_is_named_by_its_position_whatever_the_index():
    y = pd.Series(["1", "2", "high"], index=[10, 11, 12])
    message = "y must be numeric, but row 2 holds 'high' (1 non-numeric value(s) in total)."
    with pytest.raises(ValueError, match=re.escape(message)):
        validate_fit_input(Estimator(), X, y, None)


def test_text_labels_in_a_list_y_are_counted():
    with pytest.raises(ValueError, match=re.escape("row 1 holds 'b' (2 non-numeric value(s)")):
        validate_fit_input(Estimator(), X, ["1", "b", "c"], None)


def test_an_object_that_is_no_number_keeps_its_own_type_error():
    # Not text and not a date: there is no cell to explain, so the original error stands.
    with pytest.raises(TypeError, match="not 'dict'"):
        validate_fit_input(Estimator(), [[1.0, {}]] * 3, Y, None)


def test_every_repeated_column_name_is_listed_once_in_order():
    frame = pd.DataFrame(np.zeros((3, 4)), columns=["b", "a", "b", "a"])
    with pytest.raises(ValueError, match=re.escape("X has duplicate column names 'a', 'b'; each")):
        validate_fit_input(Estimator(), frame, Y, None)


def test_nan_is_left_to_scikit_learns_message():
    with pytest.raises(ValueError, match="Input X contains NaN"):
        validate_fit_input(Estimator(), np.array([[1.0], [np.nan], [2.0]]), Y, None)


# -- validate_predict_input ---------------------------------------------------------------------


@pytest.fixture
def fitted():
    estimator = Estimator()
    validate_fit_input(estimator, pd.DataFrame(X, columns=["p", "q"]), Y, None)
    return estimator


def test_predict_input_comes_back_as_float64(fitted):
    X_out = validate_predict_input(fitted, pd.DataFrame({"p": [1, 2], "q": ["3", "4"]}))
    assert X_out.dtype == np.float64
    np.testing.assert_array_equal(X_out, [[1.0, 3.0], [2.0, 4.0]])


def test_predict_names_a_text_cell(fitted):
    frame = pd.DataFrame({"p": [1.0, 2.0], "q": ["1", "?"]})
    with pytest.raises(ValueError, match=r"column 'q', row 1 holds '\?'"):
        validate_predict_input(fitted, frame)


def test_predict_refuses_repeated_names_before_comparing_them(fitted):
    with pytest.raises(ValueError, match="X has duplicate column names 'p'"):
        validate_predict_input(fitted, pd.DataFrame(X, columns=["p", "p"]))


def test_predict_checks_the_feature_count_of_fit():
    estimator = Estimator()
    validate_fit_input(estimator, X, Y, None)
    with pytest.raises(ValueError, match="X has 3 features, but Estimator is expecting 2"):
        validate_predict_input(estimator, np.zeros((2, 3)))


def test_predict_checks_the_names_of_fit_rather_than_taking_new_ones(fitted):
    with pytest.raises(ValueError, match="The feature names should match"):
        validate_predict_input(fitted, pd.DataFrame(X, columns=["q", "p"]))
    assert list(fitted.feature_names_in_) == ["p", "q"]


# -- check_error_is_finite ----------------------------------------------------------------------


@pytest.mark.parametrize("name", ["sse", "mse", "rmse", "r2"])
def test_a_target_whose_squared_error_overflows_is_refused(name):
    y = np.array([1e200, -1e200, 0.0])
    message = f"The {name!r} error of a constant model is not finite for this y (|y| up to 1e+200)"
    with pytest.raises(ValueError, match=re.escape(message)):
        check_error_is_finite(BUILTIN_METRICS[name], y, np.ones(3))


def test_the_absolute_error_does_not_overflow_at_the_same_scale():
    check_error_is_finite(BUILTIN_METRICS["mae"], np.array([1e200, -1e200, 0.0]), np.ones(3))


def test_a_huge_constant_target_is_fitted_exactly_by_its_mean():
    # The error of the best constant is zero, whatever the scale.
    check_error_is_finite(BUILTIN_METRICS["sse"], np.full(4, 1e160), np.ones(4))


def test_a_moderate_target_passes_and_the_weighted_mean_is_the_constant():
    seen = {}

    def record(y, y_pred, w):
        seen["constant"] = y_pred[0]
        return float(np.sum(w * (y - y_pred) ** 2))

    fitness = make_fitness(record, greater_is_better=False, name="recorded")
    check_error_is_finite(fitness, np.array([0.0, 4.0]), np.array([3.0, 1.0]))
    assert seen["constant"] == 1.0  # (3 * 0 + 1 * 4) / 4


@pytest.mark.parametrize("y", [[0, 1, 2], np.array([True, False, True])])
def test_integer_and_boolean_targets_come_back_as_float64(y):
    _, converted, _ = validate_fit_input(Estimator(), np.arange(6.0).reshape(3, 2), y, None)
    assert converted.dtype == np.float64
    np.testing.assert_array_equal(converted, np.asarray(y, dtype=float))
