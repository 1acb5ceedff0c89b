"""The identifier's reported model: held-out tails, refinement, stability, the candidate table."""

import numpy as np
import pytest

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi._identifier_selection import choose_model, split_tails
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.simulation import SimulationLayout, Trajectory

FS = FunctionSet.from_names(["add", "sub", "mul", "tanh"])


def _trajectory(u, y):
    return Trajectory(y, np.zeros((0, y.size)), u.T)


@pytest.fixture
def record(first_order_plant):
    """``(u, y)`` of y[k+1] = 0.9 y[k] + 0.1 tanh(2 u[k]), ``n`` samples."""
    def make(n):
        u, y = first_order_plant(0, n // 12 + 1, hold=12, gain=2.0)
        return u[:n], y[:n]
    return make


def test_tails_overlap_their_heads_by_the_initial_state(record):
    u, y = record(100)
    heads, tails = split_tails([_trajectory(u, y)], 0.25, max_lag=2)
    assert heads[0].n_samples == 75 and tails[0].n_samples == 25 + 3
    np.testing.assert_array_equal(tails[0].y[:3], heads[0].y[-3:])


def test_a_tail_too_short_for_the_lags_is_refused(record):
    u, y = record(20)
    with pytest.raises(ValueError, match=r"validation_fraction=0\.01 leaves record 0"):
        split_tails([_trajectory(u, y)], 0.01, max_lag=3)


def test_a_diverging_candidate_loses_to_a_stable_one_whatever_its_fitness(record):
    u, y = record(240)
    heads, tails = split_tails([_trajectory(u, y)], 0.25, max_lag=0)
    layout = SimulationLayout(n_inputs=1, increment=False)
    front = [(parse(text, ["x0", "x1"], FS), loss, 0.0, 1.0)
             for text, loss in (("1.2 * x0 + x1", 0.1), ("0.8 * x0 + 0.2 * tanh(1.5 * x1)", 0.5))]
    choice = choose_model(front, heads, tails, layout, max_terms=1, refine=True,
                          divergence_margin=1.0, engine="numpy",
                          random_state=np.random.default_rng(0))
    assert [row["stable"] for row in choice.rows] == [False, True]
    assert [row["chosen"] for row in choice.rows] == [False, True]
    constants = np.sort(choice.program.constants[choice.program.codes == -1])
    np.testing.assert_allclose(constants, [0.1, 0.9, 2.0], rtol=1e-4)


def test_the_identifier_reports_its_candidates_and_never_fits_the_held_out_tail(record):
    u, y = record(300)
    settings = dict(speed=None, target="output", population_size=40, generations=4,
                    horizon=20, max_terms=3, function_set=("add", "sub", "mul", "tanh"),
                    random_state=0)
    model = GPSystemIdentifier(refine_by_free_run=True, validation_fraction=0.3, **settings)
    model.fit(u, y)
    table = model.candidates_[0]
    assert table["chosen"].sum() == 1
    assert np.isfinite(table["held_out_sse"]).all()
    assert model.score(u, y) > 0.99
    # The evolution saw only the head: changing the tail changes nothing before the ranking.
    tail_changed = y.copy()
    tail_changed[220:] += 0.05
    other = GPSystemIdentifier(refine_by_free_run=False, validation_fraction=0.3, **settings)
    first = other.fit(u, y).candidates_[0]
    second = GPSystemIdentifier(refine_by_free_run=False, validation_fraction=0.3,
                                **settings).fit(u, tail_changed).candidates_[0]
    np.testing.assert_array_equal(first["fitness_loss"], second["fitness_loss"])
    assert not np.array_equal(first["held_out_sse"], second["held_out_sse"])
