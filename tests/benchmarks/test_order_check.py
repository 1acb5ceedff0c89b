"""The order-check benchmark: counts of the structures scored, and the warning."""

from benchmarks import order_check as bench


def test_the_bundled_arm_is_checked_without_a_warning(tmp_path):
    output = tmp_path / "order_check.md"
    (row,) = bench.main(["--records", bench.ARM, "--output", str(output)])
    assert row["structures"] == row["fitted"] == row["scored"] == 81
    assert row["warned"] == "no"
    assert f"| {bench.ARM} | 81 |" in output.read_text()
