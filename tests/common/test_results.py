from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from skgp_ehsi import SingularModelWarning
from skgp_ehsi._common.results import (
    expression_names,
    front_has_poles,
    merged_front,
    warn_if_poles,
)
from skgp_ehsi.gp.pareto import InputBox, ParetoArchive
from skgp_ehsi.gp.parse import parse

BOX = InputBox(np.array([-1.0, -1.0]), np.array([1.0, 1.0]))


def _run(*texts_and_losses):
    archive = ParetoArchive(BOX)
    for text, loss in texts_and_losses:
        archive.update([parse(text)], np.array([loss]), np.zeros(1), np.ones(1))
    return SimpleNamespace(pareto=archive)


def test_a_bounded_program_of_any_run_wins_over_poles_of_the_others():
    runs = [_run(("x1 / x0", 0.1)), _run(("x0 * x1", 0.4), ("x1 / x0", 0.05))]
    assert not front_has_poles(runs)
    assert [str(entry[0]) for entry in merged_front(runs)] == ["x0 * x1"]


def test_poles_everywhere_are_reported_and_warned_about():
    runs = [_run(("x1 / x0", 0.1)), _run(("x0 / x1", 0.2))]
    assert front_has_poles(runs)
    assert [str(entry[0]) for entry in merged_front(runs)] == ["x1 / x0"]
    with pytest.warns(SingularModelWarning, match="has a pole"):
        warn_if_poles(runs)


def test_the_pole_warning_points_at_the_callers_line():
    # Called through a frame of another skgp_ehsi module, as GPRegressor.fit calls it.
    runs = [_run(("x1 / x0", 0.1))]
    namespace = {"__name__": "skgp_ehsi._regressor", "warn_if_poles": warn_if_poles}
    exec(compile("def fit(runs):\n    warn_if_poles(runs)\n", "<package>", "exec"), namespace)
    with pytest.warns(SingularModelWarning) as caught:
        namespace["fit"](runs)
    assert caught[0].filename == __file__



def test_columns_named_like_keywords_or_functions_are_renamed_in_expressions():
    from skgp_ehsi import GPRegressor
    from skgp_ehsi.gp.evaluate import evaluate, feature_rows

    assert expression_names(["tanh", "lambda", "tanh_"], 3) == ["tanh_", "lambda_", "tanh__1"]
    rng = np.random.default_rng(0)
    X = pd.DataFrame({"tanh": rng.uniform(-1, 1, 100), "lambda": rng.uniform(-1, 1, 100)})
    model = GPRegressor(population_size=30, generations=3, random_state=0)
    model.fit(X, X["tanh"] * X["lambda"])
    printed = parse(model.expression_, ["tanh_", "lambda_"])  # the text reads back
    np.testing.assert_allclose(evaluate(printed, feature_rows(X.to_numpy())), model.predict(X),
                               rtol=1e-5, atol=1e-9)


def test_the_tables_print_programs_simplified_and_keep_them_as_evolved():
    from skgp_ehsi._common.results import runs_frame

    program = parse("x0 * tanh(1e15) + (0.5 - 0.25)")
    state = SimpleNamespace(best_program=program, best_intercept=0.0, best_slope=1.0,
                            best_loss=1.0, n_generations=1, evaluations=1, elapsed=0.0,
                            stop_reason="generations")
    row = runs_frame([state], ["x0"]).iloc[0]
    assert row["expression"] == "x0 + 0.25" and row["program"] is program
    assert row["size"] == program.size
