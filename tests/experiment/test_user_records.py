import numpy as np
import pandas as pd
import pytest

from skgp_ehsi.dynamics import derive_speed
from skgp_ehsi.experiment._user_records import ColumnMap, read_user_records, split_record


def write_record(path, n=200, dt=0.01, **overrides):
    t = np.arange(n) * dt
    frame = pd.DataFrame(
        {"t": t, "u": np.sin(t), "angle": np.cumsum(np.sin(t)) * dt, "rate": np.sin(t)}
    )
    for column, values in overrides.items():
        frame[column] = values
    frame.to_csv(path, index=False)
    return frame


COLUMNS = ColumnMap(command="u", position="angle", speed="rate", time="t")


def test_reads_renamed_columns_into_the_standard_layout(tmp_path):
    frame = write_record(tmp_path / "a.csv")
    records = read_user_records({"train": tmp_path / "a.csv"}, COLUMNS)
    record = records["train"]
    assert list(record.columns) == ["time", "command", "position", "speed"]
    np.testing.assert_allclose(record["position"], frame["angle"])
    np.testing.assert_allclose(record["speed"], frame["rate"])


def test_missing_speed_is_derived_with_the_given_filter(tmp_path):
    frame = write_record(tmp_path / "a.csv").drop(columns="rate")
    frame.to_csv(tmp_path / "a.csv", index=False)
    columns = ColumnMap(command="u", position="angle", speed=None, time="t",
                        speed_time_constant=0.02)
    record = read_user_records({"train": tmp_path / "a.csv"}, columns)["train"]
    np.testing.assert_allclose(record["speed"], derive_speed(frame["angle"], 0.01, 0.02))


def test_a_named_speed_column_that_is_absent_is_an_error(tmp_path):
    write_record(tmp_path / "a.csv").drop(columns="rate").to_csv(tmp_path / "a.csv", index=False)
    with pytest.raises(ValueError, match="no speed column 'rate'"):
        read_user_records({"train": tmp_path / "a.csv"}, COLUMNS)


def test_missing_column_is_named(tmp_path):
    write_record(tmp_path / "a.csv")
    with pytest.raises(ValueError, match="missing column 'position'"):
        columns = ColumnMap(command="u", time="t", speed=None)
        read_user_records({"train": tmp_path / "a.csv"}, columns)


def test_text_in_a_numeric_column_is_named_with_its_row(tmp_path):
    values = np.sin(np.arange(200) * 0.01).astype(object)
    values[17] = "oops"
    write_record(tmp_path / "a.csv", u=values)
    with pytest.raises(ValueError, match=r"'u'.*row 17|row 17.*'u'"):
        read_user_records({"train": tmp_path / "a.csv"}, COLUMNS)


def test_nan_is_named(tmp_path):
    values = np.ones(200)
    values[42] = np.nan
    write_record(tmp_path / "a.csv", angle=values)
    with pytest.raises(ValueError, match="angle"):
        read_user_records({"train": tmp_path / "a.csv"}, COLUMNS)


def test_uneven_sampling_is_refused(tmp_path):
    t = np.arange(200) * 0.01
    t[100:] += 0.005
    write_record(tmp_path / "a.csv", t=t)
    with pytest.raises(ValueError, match="t"):
        read_user_records({"train": tmp_path / "a.csv"}, COLUMNS)


def test_records_are_compared_by_their_mean_step_not_their_first(tmp_path):
    # First steps 0.01009 and 0.00991 s (1.8 % apart), both records sampled at 0.01 s.
    for name, first in (("a.csv", 0.01009), ("b.csv", 0.00991)):
        t = np.arange(200) * 0.01
        t[1] = first
        write_record(tmp_path / name, t=t)
    paths = {"train": tmp_path / "a.csv", "validation_1": tmp_path / "b.csv"}
    records = read_user_records(paths, COLUMNS)
    assert set(records) == {"train", "validation_1"}


def test_records_sampled_differently_are_refused(tmp_path):
    write_record(tmp_path / "a.csv")
    write_record(tmp_path / "b.csv", dt=0.02)
    paths = {"train": tmp_path / "a.csv", "validation_1": tmp_path / "b.csv"}
    with pytest.raises(ValueError, match="sampled differently"):
        read_user_records(paths, COLUMNS)


def test_no_time_column_needs_a_sampling_period(tmp_path):
    write_record(tmp_path / "a.csv")
    with pytest.raises(ValueError, match="sampling period"):
        read_user_records({"train": tmp_path / "a.csv"}, ColumnMap("u", "angle", "rate", None))
    columns = ColumnMap("u", "angle", "rate", None, sampling_period=0.05)
    record = read_user_records({"train": tmp_path / "a.csv"}, columns)["train"]
    assert record["time"].iloc[2] == pytest.approx(0.1)


def test_missing_and_unreadable_files_are_named(tmp_path):
    with pytest.raises(ValueError, match="no such file"):
        read_user_records({"train": tmp_path / "nope.csv"}, COLUMNS)
    (tmp_path / "bin.csv").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ValueError, match=r"bin\.csv"):
        read_user_records({"train": tmp_path / "bin.csv"}, COLUMNS)


def test_split_gives_three_records_each_from_time_zero(tmp_path):
    write_record(tmp_path / "a.csv", n=500)
    record = read_user_records({"train": tmp_path / "a.csv"}, COLUMNS)["train"]
    parts = split_record(record)
    assert [len(p) for p in parts.values()] == [300, 100, 100]
    assert all(p["time"].iloc[0] == 0 for p in parts.values())
    np.testing.assert_array_equal(parts["validation_2"]["position"], record["position"][400:])
    with pytest.raises(ValueError, match="at least 100 rows"):
        split_record(record.iloc[:50])


def test_a_speed_column_in_some_files_only_is_refused(tmp_path):
    write_record(tmp_path / "a.csv")
    write_record(tmp_path / "b.csv").drop(columns="rate").to_csv(tmp_path / "b.csv", index=False)
    columns = ColumnMap(command="u", position="angle", speed="rate", time="t")
    with pytest.raises(ValueError, match=r"a\.csv has a speed column 'rate' and .*b\.csv not"):
        read_user_records({"train": tmp_path / "a.csv", "validation_1": tmp_path / "b.csv"},
                          columns)
