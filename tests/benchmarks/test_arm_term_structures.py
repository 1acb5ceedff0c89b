"""The hand-written arm structures benchmark: a structure is treated as a ranked candidate."""

import numpy as np

from benchmarks import arm_term_structures as bench


def test_a_written_report_scores_every_structure_both_ways(tmp_path, monkeypatch):
    monkeypatch.setattr(bench, "STRUCTURES", {"linear": (), "+ drift": (bench.DRIFT,)})
    output = tmp_path / "structures.md"
    rows = bench.main(["--output", str(output)])
    assert [(row["structure"], row["one-step pruning"]) for row in rows] == [
        ("linear", "no"), ("linear", "yes"), ("+ drift", "no"), ("+ drift", "yes")]
    for row in rows:
        assert all(np.isfinite(row[key]) for key in ("one step", "train free run",
                                                      *bench.RECORDS))
    # Nothing to prune in the linear model; the drift term earns nothing one step ahead, so
    # the one-step pruning drops it and leaves the linear model.
    assert rows[0]["equation"] == rows[1]["equation"] == rows[3]["equation"]
    assert "position * position" in rows[2]["equation"]
    text = output.read_text()
    assert text.count("| linear |") == 2 and "## Equations" in text
