"""The constant-fit benchmark: its settings are the test suite's, its summary counts right."""

import pandas as pd

from benchmarks import constant_fit


def test_the_settings_are_the_identifier_tests_ones():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "test_identifier.py"
    spec = importlib.util.spec_from_file_location("identifier_tests", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert constant_fit.ACTUATOR == module.ACTUATOR


def test_the_summary_counts_the_seeds_where_shooting_simulates_better():
    errors = {  # (constant fit, seed): (multiple shooting, one step)
        ("numpy", 0): (1.0, 2.0), ("numpy", 1): (3.0, 2.0), ("numpy", 12): (1.0, 4.0),
        ("compiled", 0): (2.0, 1.0),
    }
    frame = pd.DataFrame([{"constant_fit": fit, "fitness": fitness, "seed": seed,
                           "free_run_mrad": value}
                          for (fit, seed), pair in errors.items()
                          for fitness, value in zip(constant_fit.FITNESSES, pair, strict=True)])
    table = constant_fit.summary(frame).set_index(["constant fit", "seeds"])
    assert table.loc[("numpy", "0-1"), "seeds where shooting is better"] == "1 of 2"
    assert table.loc[("numpy", "12-12"), "ratio"] == 0.25
    assert table.loc[("numpy", "all 3"), "multiple shooting median"] == 1.0
    assert table.loc[("numpy", "all 3"), "seeds where shooting is better"] == "2 of 3"
    assert table.loc[("compiled", "all 1"), "seeds where shooting is better"] == "0 of 1"


def test_the_rank_test_tells_a_shifted_error_distribution_from_the_same_one():
    rows = [{"constant_fit": fit, "fitness": fitness, "seed": seed,
             "free_run_mrad": seed + (100.0 if (fit, fitness) == ("compiled", "one_step") else 0)}
            for fit in constant_fit.CONSTANT_FITS for fitness in constant_fit.FITNESSES
            for seed in range(12)]
    table = constant_fit.rank_test(pd.DataFrame(rows)).set_index("fitness")
    assert table.loc["multiple_shooting", "Mann-Whitney p"] == 1.0
    assert table.loc["one_step", "Mann-Whitney p"] < 1e-4
    assert table.loc["one_step", "compiled median"] == 105.5
