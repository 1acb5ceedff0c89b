from pathlib import Path

import pytest

from benchmarks import main_job

TREE = Path(__file__).resolve().parents[2]


def test_each_tree_runs_every_seed_and_the_ratio_is_to_the_first(tmp_path):
    output = tmp_path / "main_job.md"
    rows = main_job.main(["--trees", f"{TREE},{TREE}", "--seeds", "3",
                          "--args", "--runs 1 --population 12 --generations 2 --no-figures",
                          "--output", str(output)])
    assert [(row["tree"], row["seed"]) for row in rows] == [(str(TREE), 3)] * 2
    assert all(row["wall_s"] > 0 for row in rows)
    text = output.read_text()
    assert text.count(f"| {TREE} | 3 |") == 2
    assert "first tree's median / this one's" in text


def test_a_folder_without_the_package_is_refused(tmp_path):
    with pytest.raises(SystemExit):
        main_job.main(["--trees", str(tmp_path), "--output", str(tmp_path / "x.md")])
