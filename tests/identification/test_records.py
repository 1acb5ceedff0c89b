"""What GPSystemIdentifier reads: the call shapes turned into records, the columns of a record,
the derivative states, the regressor names, the initial state and the free run of the programs."""

import numpy as np
import pandas as pd
import pytest
import scipy.sparse as sp

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi._identification.records import (
    check_initial_output,
    derivative_states,
    free_run,
    is_record_call,
    is_record_list,
    read_records,
    record_columns,
    regressor_names,
    trajectory,
)
from skgp_ehsi.dynamics import derive_speed, speed_step
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.simulation import SimulationLayout

DT = 0.01


def record(n=6, dt=DT, **extra):
    """A record with a time column, a command and a position, and any ``extra`` columns."""
    frame = pd.DataFrame({"time": np.arange(n) * dt, "command": np.arange(n, dtype=float),
                          "position": 0.5 * np.arange(n)})
    return frame.assign(**extra)


def read(X, y=None, *, record_mode=None, need_outputs=True, **settings):
    """``read_records`` as a fresh identifier with ``settings`` reads it in fit."""
    if record_mode is None:
        record_mode = is_record_call(X, y)
    return read_records(GPSystemIdentifier(**settings), X, y, reset=True,
                        record_mode=record_mode, need_outputs=need_outputs)


# -- the call shapes ------------------------------------------------------------------------------


def test_a_record_list_holds_dataframes_or_2d_arrays():
    assert is_record_list([record(), np.zeros((3, 1))])
    assert is_record_list((record(),))
    assert not is_record_list([])
    assert not is_record_list([np.zeros(3)])  # a 1-D array is one signal, not a record
    assert not is_record_list(np.zeros((3, 2)))
    assert not is_record_list([[1.0, 2.0], [3.0, 4.0]])


def test_a_record_call_is_dataframes_without_y():
    assert is_record_call(record(), None)
    assert is_record_call([record(), record()], None)
    assert not is_record_call(record(), np.zeros(6))
    assert not is_record_call([np.zeros((3, 1))], None)


# -- record_columns -------------------------------------------------------------------------------


def test_the_default_columns_are_command_position_and_speed():
    assert record_columns(GPSystemIdentifier()) == (["command"], ["position"], ["speed"])


def test_several_outputs_get_a_speed_column_each():
    columns = record_columns(GPSystemIdentifier(outputs=["a", "b"]))
    assert columns == (["command"], ["a", "b"], ["a_speed", "b_speed"])


def test_single_names_may_be_given_as_strings():
    columns = record_columns(GPSystemIdentifier(inputs=("u", "d"), outputs="y", speed_columns="v"))
    assert columns == (["u", "d"], ["y"], ["v"])


def test_one_speed_column_per_output_is_required():
    with pytest.raises(ValueError, match=r"speed_columns names 1 column\(s\) for 2 output\(s\)"):
        record_columns(GPSystemIdentifier(outputs=["a", "b"], speed_columns="v"))


def test_a_leaked_speed_column_is_named_in_the_refusal():
    with pytest.raises(ValueError, match=r"include the output or speed column\(s\) \['v'\]"):
        record_columns(GPSystemIdentifier(inputs=["command", "v"], speed_columns="v"))


# -- read_records: refusals that name what to pass ------------------------------------------------


def test_sparse_input_is_refused_with_the_dense_alternative():
    with pytest.raises(TypeError, match=r"does not accept sparse input.*pass X\.toarray\(\)"):
        read(sp.csr_matrix(np.zeros((4, 1))), np.zeros(4), record_mode=False)


def test_a_dict_of_records_is_refused_naming_its_first_three_keys():
    records = {name: record() for name in ("train", "validation", "test", "spare")}
    with pytest.raises(TypeError, match=r"not a dict of records \('train', 'validation', "
                                        r"'test', \.\.\.\)"):
        read(records, record_mode=True)
    with pytest.raises(TypeError, match=r"not a dict of records \('train'\): "):
        read({"train": record()}, record_mode=False)


def test_records_mode_refuses_a_separate_y():
    with pytest.raises(ValueError, match="fitted on records, so pass records holding the output"):
        read(record(), np.zeros(6), record_mode=True)


def test_records_mode_refuses_arrays_by_type():
    with pytest.raises(TypeError, match="pass a DataFrame or a list of them, got ndarray"):
        read(np.zeros((6, 1)), record_mode=True)


def test_a_measured_speed_needs_dataframe_records():
    with pytest.raises(ValueError, match="speed='measured' reads a speed column, so pass"):
        read(np.zeros((6, 1)), np.zeros(6), speed="measured")


def test_several_array_records_need_their_outputs():
    with pytest.raises(ValueError, match=r"need their outputs: fit\(\[X1, X2\], \[y1, y2\]\)"):
        read([np.zeros((5, 1)), np.zeros((4, 1))])
    with pytest.raises(ValueError, match="2 input records but 1 output records"):
        read([np.zeros((5, 1)), np.zeros((4, 1))], [np.zeros(5)])


def test_a_record_list_with_one_output_array_says_y_must_be_a_list():
    with pytest.raises(ValueError, match=r"X is a list of 1 record\(s\), so y must be a list "
                                         r".*got a ndarray of shape \(6,\)"):
        read([np.zeros((6, 1))], np.zeros(6))


def test_an_empty_record_list_is_named():
    with pytest.raises(ValueError, match="X is an empty list: no record was given"):
        read([], [])


@pytest.mark.parametrize("several", [False, True])
def test_the_time_column_among_the_inputs_of_fit_x_y_is_refused(several):
    X = record()[["time", "command"]]
    X, y = ([X, X], [np.zeros(6), np.zeros(6)]) if several else (X, np.zeros(6))
    with pytest.raises(ValueError, match="X has the column 'time', the time_column: in "
                                         r"fit\(X, y\) every column of X is an input"):
        read(X, y)
    assert read(X, y, time_column=None).inputs[0].shape == (6, 2)


def test_one_array_record_without_y_gets_scikit_learns_wording():
    with pytest.raises(ValueError, match="GPSystemIdentifier requires y to be passed"):
        read(np.zeros((5, 1)))


# -- read_records: arrays -------------------------------------------------------------------------


def test_one_array_record_keeps_its_rows_and_a_1d_y_is_remembered():
    X, y = np.arange(10.0).reshape(5, 2), np.arange(5.0)
    records = read(X, y)
    assert len(records.inputs) == 1 and records.speeds is None
    assert records.sampling_period is None and records.one_dimensional
    np.testing.assert_array_equal(records.inputs[0], X)
    np.testing.assert_array_equal(records.outputs[0], y[:, None])  # always (N, n_outputs)


def test_several_array_records_are_kept_apart():
    X = [np.zeros((5, 1)), np.ones((4, 1))]
    records = read(X, [np.zeros(5), np.ones((4, 2))])
    assert [u.shape for u in records.inputs] == [(5, 1), (4, 1)]
    assert [y.shape for y in records.outputs] == [(5, 1), (4, 2)]
    assert not records.one_dimensional  # one of the y is 2-D


def test_inputs_alone_are_read_for_prediction():
    records = read(np.zeros((5, 2)), need_outputs=False)
    assert records.outputs is None and records.inputs[0].shape == (5, 2)
    several = read([np.zeros((5, 2)), np.zeros((3, 2))], need_outputs=False)
    assert several.outputs is None and len(several.inputs) == 2


# -- read_records: DataFrame records --------------------------------------------------------------


def test_dataframe_records_are_not_joined_and_give_the_sampling_period():
    records = read([record(6), record(4)])
    assert [u.shape for u in records.inputs] == [(6, 1), (4, 1)]
    np.testing.assert_array_equal(records.outputs[1][:, 0], 0.5 * np.arange(4))
    assert records.sampling_period == pytest.approx(DT)
    assert records.one_dimensional and records.speeds is None


def test_the_input_columns_become_the_fitted_feature_names():
    estimator = GPSystemIdentifier(inputs=["command", "load"])
    read_records(estimator, record(load=np.ones(6)), reset=True, record_mode=True)
    assert estimator.n_features_in_ == 2
    assert list(estimator.feature_names_in_) == ["command", "load"]


def test_periods_that_differ_by_more_than_rounding_are_refused():
    with pytest.raises(ValueError, match=r"sampled at different periods \(0.01 s and 0.02 s\)"):
        read([record(dt=DT), record(dt=2 * DT)])


def test_periods_that_differ_by_rounding_are_accepted():
    # 0.5 % apart, within the 1 % tolerance; the first record's period is kept.
    records = read([record(dt=DT), record(dt=1.005 * DT)])
    assert records.sampling_period == pytest.approx(DT)


def test_a_record_without_its_default_time_column_has_no_period():
    records = read(record().drop(columns="time"))
    assert records.sampling_period is None and records.outputs[0].shape == (6, 1)


def test_records_without_the_output_columns_are_named():
    with pytest.raises(ValueError, match=r"the records lack the output column\(s\) \['load'\]"):
        read(record(), outputs=["position", "load"])


def test_records_without_outputs_are_read_for_prediction():
    records = read(record().drop(columns="position"), need_outputs=False)
    assert records.outputs is None and records.inputs[0].shape == (6, 1)


def test_several_outputs_are_read_in_their_order():
    records = read(record(load=np.ones(6)), outputs=["load", "position"])
    np.testing.assert_array_equal(records.outputs[0], np.c_[np.ones(6), 0.5 * np.arange(6)])
    assert not records.one_dimensional


def test_a_measured_speed_is_read_from_its_column():
    records = read(record(speed=np.full(6, 2.0)), speed="measured")
    np.testing.assert_array_equal(records.speeds[0], np.full((6, 1), 2.0))


def test_a_missing_measured_speed_suggests_deriving_it():
    with pytest.raises(ValueError, match=r"reads the column\(s\) \['speed'\], which record 0 lacks"
                                         r"; use speed='derived'"):
        read(record(), speed="measured")


def test_a_fit_record_needs_two_rows():
    with pytest.raises(ValueError, match=r"record 0 has 1 row\(s\); at least 2 are needed"):
        read(record(1))


# -- derivative states and trajectories -----------------------------------------------------------


def test_no_derivatives_give_an_empty_state_of_the_records_length():
    assert derivative_states(np.arange(4.0), None, 0, DT, None).shape == (0, 4)


def test_speed_is_derived_and_acceleration_is_derived_from_the_speed():
    y = np.array([0.0, 1.0, 3.0, 6.0])
    # Backward differences at dt = 1: speed 0, 1, 2, 3, acceleration 0, 1, 1, 1.
    np.testing.assert_array_equal(derivative_states(y, None, 2, 1.0, None),
                                  [[0.0, 1.0, 2.0, 3.0], [0.0, 1.0, 1.0, 1.0]])


def test_the_derived_speed_uses_the_filter_time_constant():
    y = np.sin(np.arange(30) / 5.0)
    np.testing.assert_array_equal(derivative_states(y, None, 1, DT, 0.05)[0],
                                  derive_speed(y, DT, 0.05))


def test_a_measured_speed_is_used_as_it_is_and_differentiated_for_acceleration():
    y, speed = np.zeros(4), np.array([1.0, 3.0, 3.0, 2.0])
    states = derivative_states(y, speed, 2, 0.5, None)
    np.testing.assert_array_equal(states, [speed, [0.0, 4.0, 0.0, -2.0]])


def test_a_trajectory_holds_the_inputs_one_row_per_input():
    u = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    path = trajectory(u, np.array([0.0, 1.0, 3.0]), None, 1, 1.0, None)
    np.testing.assert_array_equal(path.inputs, [[1.0, 3.0, 5.0], [2.0, 4.0, 6.0]])
    assert path.inputs.flags.c_contiguous
    np.testing.assert_array_equal(path.derivatives, [[0.0, 1.0, 2.0]])


# -- regressor_names ------------------------------------------------------------------------------


def test_regressor_names_follow_the_simulation_layout():
    names = regressor_names(["u", "d"], "y", 1, 2, 1)
    assert names == ["y", "y_speed", "u", "d", "y_lag1", "y_lag2", "u_lag1", "d_lag1"]
    assert len(names) == SimulationLayout(n_inputs=2, output_lags=2, input_lags=1,
                                          n_derivatives=1, derivative_step=speed_step).n_features


def test_regressor_names_are_identifiers_and_unique():
    names = regressor_names(["u", "cmd [V]"], "u", 2, 1, 1)
    assert len(set(names)) == len(names) == 8
    assert all(name.isidentifier() for name in names)
    assert names[:3] == ["u", "u_speed", "u_accel"] and "cmd_V" in names


# -- check_initial_output -------------------------------------------------------------------------


def test_a_1d_initial_state_of_one_output_becomes_a_column():
    initial = check_initial_output([0.1, 0.2], 1, 1)
    assert initial.shape == (2, 1) and initial.dtype == np.float64


def test_an_initial_state_of_several_outputs_is_a_row_per_sample():
    np.testing.assert_array_equal(check_initial_output([[1.0, 2.0]], 2, 0), [[1.0, 2.0]])
    # A 1-D state is ambiguous for two outputs, so only the 2-D shape is offered.
    with pytest.raises(ValueError, match=r"must have shape \(n_initial, 2\), got \(2,\)"):
        check_initial_output([1.0, 2.0], 2, 3)


def test_a_scalar_initial_state_is_refused_with_its_shape():
    with pytest.raises(ValueError, match=r"\(n_initial,\) or \(n_initial, 1\), got \(\)"):
        check_initial_output(0.5, 1, 3)


def test_the_initial_state_may_be_as_long_as_max_lag_plus_one():
    assert check_initial_output([1.0, 2.0, 3.0], 1, 2).shape == (3, 1)
    with pytest.raises(ValueError, match=r"pass the outputs of the first 1 sample\(s\)"):
        check_initial_output([1.0, 2.0], 1, 0)


def test_an_infinite_initial_state_is_refused():
    with pytest.raises(ValueError, match="initial_output contains NaN or infinity"):
        check_initial_output([[np.inf]], 1, 0)


# -- free_run -------------------------------------------------------------------------------------

BAND = (-10.0, 10.0)


def test_a_free_run_from_rest_follows_the_program_by_hand():
    # Increment 0.5 u per step from y = 0.
    layout = SimulationLayout(n_inputs=1)
    program = parse("0.5 * u0", ["y", "u0"])
    prediction, diverged = free_run([program], layout, np.ones((5, 1)), None, None, 0, None, BAND)
    np.testing.assert_allclose(prediction[:, 0], [0.0, 0.5, 1.0, 1.5, 2.0], rtol=0, atol=1e-15)
    assert diverged == []


def test_a_short_initial_state_is_padded_at_the_front_with_its_first_sample():
    layout = SimulationLayout(n_inputs=1, output_lags=2)
    program = parse("0.5 * u0 + 0 * y_lag2", ["y", "u0", "y_lag1", "y_lag2"])
    prediction, _ = free_run([program], layout, np.ones((6, 1)), np.array([[0.3]]), None, 2,
                             None, BAND)
    np.testing.assert_allclose(prediction[:, 0], [0.3, 0.3, 0.3, 0.8, 1.3, 1.8], atol=1e-15)


def test_a_run_no_longer_than_the_initial_state_is_the_initial_state():
    layout = SimulationLayout(n_inputs=1, output_lags=2)
    program = parse("u0", ["y", "u0", "y_lag1", "y_lag2"])
    initial = np.array([[0.1], [0.2], [0.4]])
    prediction, diverged = free_run([program], layout, np.ones((2, 1)), initial, None, 2, None,
                                    BAND)
    np.testing.assert_array_equal(prediction[:, 0], [0.1, 0.2])
    assert diverged == []


def test_a_measured_initial_speed_starts_the_speed_state():
    # y[k+1] = y[k] + v[k], v the backward difference (dt = 1): a ramp of the initial speed.
    layout = SimulationLayout(n_inputs=1, n_derivatives=1, derivative_step=speed_step)
    program = parse("y_speed", ["y", "y_speed", "u0"])
    u, initial = np.zeros((4, 1)), np.array([[1.0]])
    measured, _ = free_run([program], layout, u, initial, np.array([[2.0]]), 0, None, BAND)
    np.testing.assert_array_equal(measured[:, 0], [1.0, 3.0, 5.0, 7.0])
    # Without it the speed is derived from the single initial sample: at rest.
    derived, _ = free_run([program], layout, u, initial, None, 0, None, BAND)
    np.testing.assert_array_equal(derived[:, 0], [1.0, 1.0, 1.0, 1.0])


def test_each_output_diverges_on_its_own_and_is_nan_from_there():
    layout = SimulationLayout(n_inputs=1)
    doubling = parse("y + 1", ["y", "u0"])  # y[k+1] = 2 y[k] + 1: 0, 1, 3, 7, ...
    steady = parse("0 * u0", ["y", "u0"])
    prediction, diverged = free_run([doubling, steady], layout, np.ones((6, 1)), None, None, 0,
                                    None, (-5.0, 5.0))
    assert diverged == [0]
    np.testing.assert_array_equal(prediction[:3, 0], [0.0, 1.0, 3.0])
    assert np.all(np.isnan(prediction[3:, 0]))
    np.testing.assert_array_equal(prediction[:, 1], np.zeros(6))


def test_a_one_row_record_is_read_for_prediction():
    # One stamp has no step to check: a one-row frame is as valid as a one-row array.
    frame = pd.DataFrame({"time": [0.0], "command": [1.0]})
    records = read_records(GPSystemIdentifier(), frame, reset=True, record_mode=True,
                           need_outputs=False)
    assert records.inputs[0].shape == (1, 1)
    np.testing.assert_array_equal(records.inputs[0], [[1.0]])
