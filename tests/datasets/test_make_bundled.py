"""The recipe of the bundled records: it rebuilds the shipped files byte for byte."""

from __future__ import annotations

import gzip
import io
from importlib import resources

import numpy as np
import pandas as pd
import pytest

from skgp_ehsi.datasets import ArmParameters, ArmSimulator, load_actuator_records
from skgp_ehsi.datasets._loader import _exact_float_option
from skgp_ehsi.datasets._make_bundled import (
    SAMPLING_PERIOD,
    SHIPPED_COLUMNS,
    _reflect_in_band,
    make_bundled_commands,
    make_bundled_records,
    record_bytes,
    write_bundled_records,
)

NAMES = ("train", "validation_1", "validation_2")


@pytest.fixture(scope="module")
def shipped():
    return load_actuator_records()


@pytest.fixture(scope="module")
def regenerated():
    return make_bundled_records()


def test_recipe_regenerates_the_shipped_files_exactly(shipped, regenerated):
    assert set(shipped) == set(regenerated) == set(NAMES)
    for name in NAMES:
        assert tuple(shipped[name].columns) == SHIPPED_COLUMNS
        for column in SHIPPED_COLUMNS:
            assert np.array_equal(shipped[name][column].to_numpy(),
                                  regenerated[name][column].to_numpy()), (name, column)
        # Byte for byte too: the gzip is deterministic (no time stamp, no file name).
        source = resources.files("skgp_ehsi.datasets").joinpath(
            "data", f"actuator_{name}.csv.gz")
        assert source.read_bytes() == record_bytes(regenerated[name]), name


def test_pressures_are_whole_pascals_and_commands_whole_millivolts(regenerated):
    for record in regenerated.values():
        for column in ("pressure_a", "pressure_b"):
            assert np.array_equal(record[column], np.round(record[column]))
        millivolts = record["command"].to_numpy() * 1e3
        np.testing.assert_allclose(millivolts, np.round(millivolts), rtol=0, atol=1e-9)


def test_the_commands_are_the_records_and_the_same_on_every_call(regenerated):
    commands = make_bundled_commands()
    assert set(commands) == set(NAMES)
    for name in NAMES:
        assert np.array_equal(commands[name], regenerated[name]["command"].to_numpy())


def test_every_record_starts_at_rest_on_the_holding_command():
    hold = ArmSimulator(ArmParameters(), SAMPLING_PERIOD).equilibrium(0.0).command
    rest = round(0.5 / SAMPLING_PERIOD)
    commands = make_bundled_commands()
    for name, command in commands.items():
        assert np.all(command[:rest] == command[0]), name
        assert command[0] == pytest.approx(hold, abs=5e-4), name
    # The training record ends with 1.5 s of zero command, in which the payload sags.
    assert np.all(commands["train"][-round(1.5 / SAMPLING_PERIOD):] == 0.0)


def test_record_bytes_are_a_gzip_without_time_stamp_or_name_that_reads_back_exactly():
    frame = pd.DataFrame({"time": [0.0, 0.01, 0.02], "command": [0.1 + 0.2, -1e-300, 5.0],
                          "position": [np.pi, -0.0, 123456.789]})
    data = record_bytes(frame)
    assert data == record_bytes(frame.copy())
    assert data[:2] == b"\x1f\x8b"
    assert data[4:8] == b"\0\0\0\0"  # mtime
    assert not data[3] & 0x08  # no FNAME field
    assert gzip.decompress(data).decode("ascii").splitlines()[0] == "time,command,position"
    # round_trip: pandas 2.0's default parser can miss the last bit of what was written.
    back = pd.read_csv(io.BytesIO(data), compression="gzip", **_exact_float_option())
    pd.testing.assert_frame_equal(back, frame, check_exact=True)


def test_write_bundled_records_writes_one_file_per_record_where_asked(tmp_path):
    frames = {"a": pd.DataFrame({"time": [0.0, 0.01], "position": [1.0, 2.0]}),
              "b": pd.DataFrame({"time": [0.0], "position": [3.5]})}
    paths = write_bundled_records(tmp_path, frames)
    assert paths == [tmp_path / "actuator_a.csv.gz", tmp_path / "actuator_b.csv.gz"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [p.name for p in paths]
    for name, path in zip(frames, paths, strict=True):
        assert path.read_bytes() == record_bytes(frames[name])


def test_a_run_that_would_leave_the_band_is_played_with_the_opposite_sign():
    params = ArmParameters()
    # 4 s at +1 V ends near 0.4 rad; 4 s more at +1.5 V would end near 1 rad, beyond 0.55.
    command = np.concatenate([np.full(400, 1.0), np.full(400, 1.5), np.full(200, -0.5)])
    reflected = _reflect_in_band(command, 0.0, params, band=0.55)
    np.testing.assert_array_equal(reflected[:400], 1.0)
    np.testing.assert_array_equal(reflected[400:800], -1.5)
    np.testing.assert_array_equal(reflected[800:], -0.5)
    assert np.array_equal(command[:3], [1.0, 1.0, 1.0])  # the input is not changed
    # Around an offset only the deviation flips; runs that stay in the band are kept.
    around = _reflect_in_band(command + 0.4, 0.4, params, band=0.55)
    np.testing.assert_allclose(around, reflected + 0.4, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(_reflect_in_band(command[:400], 0.0, params, 0.55),
                                  command[:400])
