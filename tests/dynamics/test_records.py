"""Record validation: every way a user's CSV goes wrong gets a message naming where."""

import io

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skgp_ehsi.dynamics import infer_sampling_period, validate_record

REQUIRED = ["command", "position"]


def make_record(n=6, dt=0.01):
    return pd.DataFrame(
        {
            "time": np.arange(n) * dt,
            "command": np.linspace(-1.0, 1.0, n),
            "position": np.linspace(0.0, 0.5, n),
            "speed": np.ones(n),
        }
    )


def test_valid_record_returns_float_columns_in_order():
    record = make_record()
    record["command"] = np.arange(6)  # integers are fine
    record["split"] = "estimation"  # columns not asked for may hold anything
    checked = validate_record(
        record, required_columns=REQUIRED, optional_columns=["speed"], time_column="time"
    )
    assert list(checked.columns) == ["time", "command", "position", "speed"]
    assert all(dtype == np.float64 for dtype in checked.dtypes)
    np.testing.assert_array_equal(checked["command"], np.arange(6.0))
    assert checked.index.equals(record.index)


def test_absent_optional_column_is_left_out():
    checked = validate_record(
        make_record().drop(columns="speed"), required_columns=REQUIRED, optional_columns=["speed"]
    )
    assert list(checked.columns) == REQUIRED


def test_missing_column_is_named_with_the_available_ones():
    record = make_record().drop(columns="position")
    with pytest.raises(ValueError, match="missing column 'position'") as info:
        validate_record(record, required_columns=REQUIRED)
    assert "available columns: 'time', 'command', 'speed'" in str(info.value)


def test_several_missing_columns_are_all_named():
    with pytest.raises(ValueError, match="missing columns 'velocity', 'force'"):
        validate_record(make_record(), required_columns=["velocity", "force"])


def test_missing_time_column_is_reported():
    with pytest.raises(ValueError, match="missing column 't'"):
        validate_record(make_record(), required_columns=REQUIRED, time_column="t")


def test_non_numeric_column_names_the_offending_value_and_row():
    record = make_record()
    record["position"] = record["position"].astype(object)
    record.loc[3, "position"] = "n/a"
    with pytest.raises(ValueError, match=r"column 'position' is not numeric: row 3 holds 'n/a'"):
        validate_record(record, required_columns=REQUIRED)


def test_text_column_that_parses_as_numbers_is_accepted():
    record = make_record()
    record["command"] = record["command"].map(repr)  # e.g. a column read as text
    checked = validate_record(record, required_columns=REQUIRED)
    np.testing.assert_allclose(checked["command"], make_record()["command"])


def test_bad_csv_cell_is_found_by_row():
    csv = "time,command,position\n0.00,0.1,0.0\n0.01,0.1,0.0\n0.02,0.1O,0.1\n0.03,0.1,0.2\n"
    record = pd.read_csv(io.StringIO(csv))
    with pytest.raises(ValueError, match=r"'command' is not numeric: row 2 holds '0.1O'"):
        validate_record(record, required_columns=REQUIRED, time_column="time", name="run.csv")


def test_empty_csv_cell_is_reported_as_nan_with_its_row():
    csv = "time,command,position\n0.00,0.1,0.0\n0.01,0.1,\n0.02,0.1,0.1\n"
    record = pd.read_csv(io.StringIO(csv))
    with pytest.raises(ValueError, match=r"run.csv: column 'position' holds nan at row 1"):
        validate_record(record, required_columns=REQUIRED, name="run.csv")


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_value_names_column_first_row_and_count(bad):
    record = make_record()
    record.loc[[2, 4], "speed"] = bad
    with pytest.raises(ValueError, match=rf"'speed' holds {bad} at row 2 \(2 NaN or infinite"):
        validate_record(record, required_columns=REQUIRED, optional_columns=["speed"])


def test_row_is_described_by_index_label_when_it_differs():
    record = make_record().set_index(pd.Index(list("abcdef")))
    record.loc["c", "position"] = np.nan
    with pytest.raises(ValueError, match=r"row 2 \(index 'c'\)"):
        validate_record(record, required_columns=REQUIRED)


def test_unsorted_time_says_which_row_and_by_how_much():
    record = make_record()
    record.loc[4, "time"] = 0.025
    with pytest.raises(ValueError, match=r"at row 4 the time 0.025 goes back by 0.005"):
        validate_record(record, required_columns=REQUIRED, time_column="time")


def test_repeated_time_stamp_is_reported():
    record = make_record()
    record.loc[3, "time"] = record.loc[2, "time"]
    with pytest.raises(ValueError, match=r"at row 3 the time 0.02 repeats"):
        validate_record(record, required_columns=REQUIRED, time_column="time")


def test_dropped_sample_is_reported_as_uneven_step():
    record = make_record(n=10).drop(index=5).reset_index(drop=True)
    with pytest.raises(ValueError, match=r"uneven: the step before row 5 is 0.02, 100% off"):
        validate_record(record, required_columns=REQUIRED, time_column="time")


def test_small_jitter_is_accepted_and_tolerance_is_configurable():
    record = make_record(n=10)
    record.loc[5, "time"] += 0.00005  # 0.5 % of the period
    validate_record(record, required_columns=REQUIRED, time_column="time")
    record.loc[5, "time"] += 0.00015  # 2 %: steps 2 % off, the stamp 2 % off the grid
    validate_record(record, required_columns=REQUIRED, time_column="time")
    with pytest.raises(ValueError, match=r"tolerance 0\.1%"):  # the grid's tolerance 1 %
        validate_record(record, required_columns=REQUIRED, time_column="time", time_rtol=1e-3)


def test_stamps_rounded_to_the_loggers_resolution_are_accepted_and_a_gap_is_not():
    rounded = np.round(np.arange(600) / 300, 4)  # 300 Hz to 0.1 ms: steps 3.3 and 3.4 ms
    assert infer_sampling_period(rounded) == pytest.approx(1 / 300, rel=1e-4)
    with pytest.raises(ValueError, match=r"step before row 299 is 0\.0067"):
        infer_sampling_period(np.delete(rounded, 299))  # one sample dropped


def test_too_few_rows():
    with pytest.raises(ValueError, match="record has 1 row"):
        validate_record(make_record(n=1), required_columns=REQUIRED)
    with pytest.raises(ValueError, match="has 0 row"):
        validate_record(make_record(n=0), required_columns=REQUIRED, min_rows=1)


def test_not_a_dataframe():
    with pytest.raises(TypeError, match="must be a pandas DataFrame, got ndarray"):
        validate_record(np.zeros((3, 3)), required_columns=REQUIRED)


def test_duplicated_column_name():
    record = pd.concat([make_record(), make_record()[["position"]]], axis=1)
    with pytest.raises(ValueError, match="column 'position' appears 2 times"):
        validate_record(record, required_columns=REQUIRED)


def test_complex_column_is_rejected():
    record = make_record()
    record["position"] = record["position"] + 1j
    with pytest.raises(ValueError, match="'position' is complex"):
        validate_record(record, required_columns=REQUIRED)


def test_infer_sampling_period_is_the_mean_step_of_rounded_stamps():
    time = np.round(np.arange(301) / 3.0, 3)  # stamps rounded to the millisecond
    assert infer_sampling_period(time) == pytest.approx(1 / 3, rel=1e-5)


@pytest.mark.parametrize(
    ("time", "message"),
    [
        ([0.0], "at least 2 time stamps"),
        ([[0.0, 1.0]], "must be 1-D"),
        ([0.0, np.nan, 2.0], "holds nan at row 1"),
        ([0.0, 1.0, 0.5], "goes back by 0.5"),
    ],
)
def test_infer_sampling_period_errors(time, message):
    with pytest.raises(ValueError, match=message):
        infer_sampling_period(time)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(
    dt=st.floats(1e-5, 10.0),
    n=st.integers(2, 500),
    start=st.floats(-1e3, 1e3),
)
def test_infer_sampling_period_recovers_any_even_grid(dt, n, start):
    time = start + np.arange(n) * dt
    assert infer_sampling_period(time) == pytest.approx(dt, rel=1e-6)


@settings(max_examples=50, deadline=None, derandomize=True)
@given(rows=st.lists(st.integers(0, 19), min_size=1, max_size=5))
def test_first_non_finite_row_is_the_one_reported(rows):
    record = make_record(n=20)
    record.loc[rows, "position"] = np.nan
    with pytest.raises(ValueError, match=rf"at row {min(rows)} \({len(set(rows))} NaN"):
        validate_record(record, required_columns=REQUIRED)
