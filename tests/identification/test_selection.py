"""The identifier's reported model: held-out tails, refinement, stability, the candidate table."""

import numpy as np
import pytest
from sklearn.exceptions import DataDimensionalityWarning

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi._identification.selection import (
    POLE_TOLERANCE,
    SELECTION_RULES,
    _blocked_cv_score,
    _least_squares_is_stable,
    _pole_radius,
    _resting_point,
    _stress_runs,
    blocked_cv_folds,
    choose_model,
    preferred_structure,
    split_tails,
    structure_score,
)
from skgp_ehsi.gp.evaluate import evaluate
from skgp_ehsi.gp.holdout import HeldOutScore
from skgp_ehsi.gp.parallel import basis_evaluator
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.simulation import (
    SimulationLayout,
    Trajectory,
    one_step_data,
    output_band,
    simulate,
)
from skgp_ehsi.gp.terms import linear_program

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


@pytest.mark.parametrize("rule", SELECTION_RULES)
def test_a_diverging_candidate_loses_to_a_stable_one_whatever_its_fitness(record, rule):
    u, y = record(240)
    heads, tails = split_tails([_trajectory(u, y)], 0.25, max_lag=0)
    layout = SimulationLayout(n_inputs=1, increment=False)
    front = [(parse(text, ["x0", "x1"], FS), loss, 0.0, 1.0)
             for text, loss in (("1.2 * x0 + x1", 0.1), ("0.8 * x0 + 0.2 * tanh(1.5 * x1)", 0.5))]
    choice = choose_model(front, heads, tails, layout, max_terms=1, refine=True,
                          divergence_margin=1.0, engine="numpy",
                          random_state=np.random.default_rng(0), selection_rule=rule)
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
    assert table["front_index"].iloc[-1] == -1  # the linear baseline, ranked last-added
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


def _noisy_front(first_order_plant):
    """Heads and tails of the plant with output noise, and three candidates: an exact model
    with a negligible extra term (16 nodes), a slightly wrong smaller one (10) and a wrong one."""
    u, y = first_order_plant(0, 40, hold=12, gain=2.0)
    y = y + np.random.default_rng(3).normal(0, 0.01, y.size)
    heads, tails = split_tails([_trajectory(u, y)], 0.3, max_lag=0)
    front = [(parse(text, ["x0", "x1"], FS), 0.1, 0.0, 1.0) for text in (
        "0.9 * x0 + 0.1 * tanh(2 * x1) + 1e-6 * x0 * x1",
        "0.9 * x0 + 0.1 * tanh(1.98 * x1)",
        "0.9 * x0 + 0.1 * tanh(1.5 * x1)")]
    return front, heads, tails


@pytest.mark.parametrize(("rule", "chosen"), [("lowest_error", 0), ("one_standard_error", 1)])
def test_the_one_standard_error_rule_takes_the_smaller_of_two_close_candidates(
        first_order_plant, rule, chosen):
    front, heads, tails = _noisy_front(first_order_plant)
    choice = choose_model(front, heads, tails, SimulationLayout(n_inputs=1, increment=False),
                          max_terms=1, refine=False, divergence_margin=1.0, engine="numpy",
                          random_state=np.random.default_rng(0), selection_rule=rule)
    rows = choice.rows
    # Measured on this noise (seed 3): RMS 0.0102 (limit 0.0109), 0.0106 and 0.067.
    assert rows[0]["ranked_rms"] < rows[1]["ranked_rms"] <= rows[0]["ranked_rms_limit"]
    assert rows[2]["ranked_rms"] > rows[0]["ranked_rms_limit"]
    assert rows[1]["size"] < rows[0]["size"]
    assert [row["chosen"] for row in rows] == [k == chosen for k in range(3)]
    assert choice.program.size == rows[chosen]["size"]


@pytest.mark.parametrize("rule", SELECTION_RULES)
def test_the_linear_baseline_is_ranked_with_the_candidates_and_wins_over_a_wrong_one(
        first_order_plant, rule):
    _, heads, tails = _noisy_front(first_order_plant)
    # An even function of the input cannot follow the odd tanh(2 u); the linear model can.
    wrong = [(parse("0.5 * x0 + 0.3 * tanh(x1 * x1)", ["x0", "x1"], FS), 0.1, 0.0, 1.0)]
    choice = choose_model(wrong, heads, tails, SimulationLayout(n_inputs=1, increment=False),
                          max_terms=8, refine=True, divergence_margin=1.0, engine="numpy",
                          random_state=np.random.default_rng(0), baseline=linear_program(FS, 2),
                          selection_rule=rule)
    rows = choice.rows
    assert [row["front_index"] for row in rows] == [0, -1]
    assert rows[1]["held_out_sse"] < rows[0]["held_out_sse"]
    assert [row["chosen"] for row in rows] == [False, True]
    assert "tanh" not in choice.program.to_infix(["y", "u"])


def test_an_unknown_selection_rule_is_named(first_order_plant):
    front, heads, tails = _noisy_front(first_order_plant)
    with pytest.raises(ValueError, match="selection_rule must be one of"):
        choose_model(front, heads, tails, SimulationLayout(n_inputs=1, increment=False),
                     max_terms=1, refine=False, divergence_margin=1.0, engine="numpy",
                     random_state=np.random.default_rng(0), selection_rule="smallest")


def test_the_identifier_reports_what_the_one_standard_error_rule_ranked(record):
    u, y = record(300)
    model = GPSystemIdentifier(speed=None, target="output", population_size=40, generations=4,
                               horizon=20, max_terms=3, function_set=("add", "sub", "mul", "tanh"),
                               validation_fraction=0.3, selection_rule="one_standard_error",
                               random_state=0).fit(u, y)
    table = model.candidates_[0]
    assert table["chosen"].sum() == 1
    chosen = table[table["chosen"]].iloc[0]
    stable = table[table["stable"]]
    best = stable.loc[stable["ranked_rms"].idxmin()]
    # Within one standard error of the best stable candidate, and no larger than any other
    # candidate that is.
    assert chosen["ranked_rms"] <= best["ranked_rms_limit"]
    near = stable[stable["ranked_rms"] <= best["ranked_rms_limit"]]
    assert chosen["size"] == near["size"].min()
    with pytest.raises(ValueError, match="selection_rule"):
        GPSystemIdentifier(selection_rule="smallest").fit(u, y)


def test_a_term_models_dead_weight_is_pruned_before_the_ranking(record):
    u, y = record(240)
    layout = SimulationLayout(n_inputs=1, increment=False)
    bloated = parse("0.9 * x0 + 0.1 * tanh(2.0 * x1 + x0 * -1e-111) + x1 * (x0 * 1e-12)",
                    ["x0", "x1"], FS)
    choice = choose_model([(bloated, 0.1, 0.0, 1.0)], [_trajectory(u, y)], None, layout,
                          max_terms=3, refine=False, divergence_margin=1.0, engine="numpy",
                          random_state=np.random.default_rng(0), selection_rule="lowest_error")
    assert choice.rows[0]["size"] < bloated.size
    # Left: the intercept of the least-squares weights (zero up to rounding here), the two
    # weights and the gain inside tanh.
    constants = np.sort(np.abs(choice.program.constants[choice.program.codes == -1]))
    assert constants.size == 4 and constants[0] < 1e-12
    np.testing.assert_allclose(constants[1:], [0.1, 0.9, 2.0], rtol=1e-9)


def test_a_pruned_candidate_keeps_its_scaling_when_one_term_is_left(record):
    # Pruning may hoist "0.92 * x0" to "x0" (the scaling absorbs the weight); the reported
    # model must carry a weight and an intercept back: it is at least as close one step ahead
    # as the least-squares line in x0.
    u, y = record(240)
    layout = SimulationLayout(n_inputs=1, increment=False)
    bloated = parse("0.05 + 0.92 * x0 + tanh(x0 * 1e-15)", ["x0", "x1"], FS)
    choice = choose_model([(bloated, 0.1, 0.0, 1.0)], [_trajectory(u, y)], None, layout,
                          max_terms=3, refine=False, divergence_margin=1.0, engine="numpy",
                          random_state=np.random.default_rng(0), selection_rule="lowest_error")
    assert choice.rows[0]["size"] < bloated.size
    line = np.polyval(np.polyfit(y[:-1], y[1:], 1), y[:-1])
    reported = evaluate(choice.program, np.vstack([y[:-1], u[:-1, 0]]))
    assert np.sum((y[1:] - reported) ** 2) <= np.sum((y[1:] - line) ** 2) * (1 + 1e-9)


# -- ranking="blocked_cv" -----------------------------------------------------------------------
LAYOUT_U = SimulationLayout(n_inputs=1, increment=False)


def _choose(front, trajectories, ranking, rule="lowest_error"):
    return choose_model(front, trajectories, None, LAYOUT_U, max_terms=8, refine=True,
                        divergence_margin=1.0, engine="numpy",
                        random_state=np.random.default_rng(0), selection_rule=rule,
                        ranking=ranking)


def test_blocked_cv_ranks_down_terms_that_fit_the_noise_of_the_records(first_order_plant):
    # A fixed draw of output noise (seed 2) on which four extra terms, refined with the rest,
    # lower the free-run error on the records themselves, but raise it where each half is
    # simulated by the model refitted on the other half: the in-sample ranking takes the
    # larger model, the cross-validated one the plant's own structure.
    u, y = first_order_plant(0, 20, hold=12, gain=2.0)
    y = y + np.random.default_rng(2).normal(0, 0.02, y.size)
    texts = ("0.9 * x0 + 0.1 * tanh(2 * x1)",
             "0.9 * x0 + 0.1 * tanh(2 * x1) + 0.01 * tanh(5 * x0 * x1 * x1)"
             " + 0.01 * x1 * x1 * x1 * x0 * x0 + 0.01 * tanh(9 * x0 - 3 * x1)")
    front = [(parse(text, ["x0", "x1"], FS), 0.1, 0.0, 1.0) for text in texts]
    in_sample = _choose(front, [_trajectory(u, y)], "in_sample").rows
    crossed = _choose(front, [_trajectory(u, y)], "blocked_cv").rows
    assert in_sample[1]["size"] > in_sample[0]["size"]  # the extra terms survived pruning
    assert in_sample[1]["ranked_rms"] < in_sample[0]["ranked_rms"]
    assert [row["chosen"] for row in in_sample] == [False, True]
    assert crossed[0]["ranked_rms"] < crossed[1]["ranked_rms"]
    assert [row["chosen"] for row in crossed] == [True, False]
    # Each half is simulated by a model that never saw it: worse than in sample.
    assert all(c["ranked_rms"] > s["ranked_rms"] for c, s in zip(crossed, in_sample, strict=True))


def test_blocked_cv_of_the_exact_structure_on_noise_free_records_is_exact(first_order_plant):
    u, y = first_order_plant(1, 20, hold=12, gain=2.0)
    front = [(parse("0.5 * x0 + 0.3 * tanh(2 * x1)", ["x0", "x1"], FS), 0.1, 0.0, 1.0)]
    (row,) = _choose(front, [_trajectory(u, y)], "blocked_cv").rows
    # Wrong weights, right terms: refitted on either half they are the plant's.
    assert row["ranked_rms"] < 1e-9


def test_blocked_cv_needs_two_halves_that_hold_the_lags(first_order_plant):
    u, y = first_order_plant(0, 1, hold=5, gain=2.0)
    front = [(parse("0.9 * x0 + 0.1 * x1", ["x0", "x1"], FS), 0.1, 0.0, 1.0)]
    with pytest.raises(ValueError, match=r"ranking='blocked_cv' needs every record to hold "
                                         r"at least 4 samples"):
        _choose(front, [_trajectory(u[:3], y[:3])], "blocked_cv")
    with pytest.raises(ValueError, match="ranking must be one of"):
        _choose(front, [_trajectory(u, y)], "k_fold")


def test_the_identifier_refuses_records_too_short_to_halve_before_it_evolves(record):
    u, y = record(7)
    model = GPSystemIdentifier(ranking="blocked_cv", speed=None, output_lags=2, input_lags=0,
                               population_size=10, generations=2, random_state=0)
    with pytest.raises(ValueError, match=r"needs every record to hold at least 8 samples"):
        model.fit(u, y)
    assert not hasattr(model, "history_")  # refused before evolution, not after it
    with pytest.warns(DataDimensionalityWarning, match="4 one-step row"):  # 5 weights
        model.set_params(ranking="in_sample").fit(u, y)  # the same records fit in sample


def test_blocked_cv_errors_run_record_after_record_in_time_order(first_order_plant):
    # Two records, the second with a constant offset the model lacks: its errors, and only
    # its, are large: in record order the first blocks are the first record's.
    u, y = first_order_plant(0, 20, hold=12, gain=2.0)
    shifted = y + 0.5
    records = [_trajectory(u, y), _trajectory(u, shifted)]
    program = parse("0.9 * x0 + 0.1 * tanh(2 * x1)", ["x0", "x1"], FS)
    score = _blocked_cv_score(program, blocked_cv_folds(records, 0), LAYOUT_U,
                              output_band(records, 1.0), max_terms=1, refine=False,
                              engine="numpy")
    blocks = score.block_mse  # five blocks over 4 equal halves: the third straddles records
    assert np.all(blocks[:2] < 1e-12) and np.all(blocks[-2:] > 1e-3)


def test_a_structure_scores_its_outputs_blocked_cross_validation_pooled(first_order_plant):
    u, y = first_order_plant(0, 20, hold=12, gain=2.0)
    exact = parse("0.9 * x0 + 0.1 * tanh(2 * x1)", ["x0", "x1"], FS)
    wrong = parse("0.5 * x0 + 0.1 * x1 * x1", ["x0", "x1"], FS)
    records = [_trajectory(u, y)]
    options = dict(divergence_margin=1.0, max_terms=1, refine=False, engine="numpy")
    alone = [structure_score([program], [records], LAYOUT_U, **options)
             for program in (exact, wrong)]
    both = structure_score([exact, wrong], [records, records], LAYOUT_U, **options)
    assert alone[0].rms < 1e-9 < alone[1].rms
    assert both.rms == pytest.approx(np.sqrt((alone[0].rms**2 + alone[1].rms**2) / 2))
    assert both.block_mse.size == alone[0].block_mse.size + alone[1].block_mse.size
    # A record too short to halve for the lags cannot vouch for a structure.
    short = [_trajectory(u[:3], y[:3])]
    assert np.isinf(structure_score([exact], [short], LAYOUT_U, **options).rms)


def test_the_larger_structure_must_win_by_more_than_one_standard_error():
    def score(rms, spread):
        return HeldOutScore(rms, rms**2 + spread * np.array([-1.0, 1.0, -1.0, 1.0, 0.0]))

    close = [(score(0.50, 0.0), 5), (score(0.49, 0.05), 11)]
    apart = [(score(0.50, 0.0), 5), (score(0.30, 0.001), 11)]
    assert preferred_structure(close, "one_standard_error") == 0
    assert preferred_structure(close, "lowest_error") == 1
    assert preferred_structure(apart, "one_standard_error") == 1
    assert preferred_structure([(score(0.5, 0.0), 5), (score(0.5, 0.0), 11)],
                               "lowest_error") == 0


def _second_order_records(pole_product: float, n: int = 240):
    """A record of y[k+1] = 1.6 y[k] - pole_product y[k-1] + 0.2 u[k] under a staircase
    (poles of modulus sqrt(pole_product)), and its layout (regressors y, u0, y_lag1)."""
    rng = np.random.default_rng(0)
    u = np.repeat(rng.uniform(-1, 1, n // 10 + 1), 10)[:n, None]
    y = np.zeros(n)
    for k in range(1, n - 1):
        y[k + 1] = 1.6 * y[k] - pole_product * y[k - 1] + 0.2 * u[k, 0]
    return [_trajectory(u, y)], SimulationLayout(n_inputs=1, output_lags=1, increment=False)


def test_least_squares_tells_a_stable_plant_from_an_unstable_one():
    for pole_product, stable in ((0.8, True), (1.05, False)):
        records, layout = _second_order_records(pole_product, n=60)
        one_step = one_step_data(records, layout)
        bases = basis_evaluator(one_step.rows, "numpy")
        rest = _resting_point(records)
        assert _least_squares_is_stable(linear_program(FS, 3), layout, bases, one_step,
                                        rest) is stable


def test_a_pole_outside_the_circle_is_unstable_where_the_records_say_the_plant_is_stable():
    records, layout = _second_order_records(0.8)
    names = ["x0", "x1", "x2"]
    outside = parse("1.6 * x0 + 0.2 * x1 - 1.002 * x2", names, FS)  # |poles| = sqrt(1.002)
    # Further from the plant than the one outside, so only stability ranks it first.
    inside = parse("1.6 * x0 + 0.2 * x1 - 0.7 * x2", names, FS)
    # The stress input alone keeps the one outside in the band: only its pole demotes it.
    stress = _stress_runs(records, layout, output_band(records, 1.0), np.random.default_rng(0))
    assert simulate(outside, 0.0, 1.0, stress) is not None
    front = [(outside, 0.1, 0.0, 1.0), (inside, 0.5, 0.0, 1.0)]
    # max_terms=1 keeps the candidates' weights (term models get them refitted by least
    # squares, which would move the outside pole back in) while the baseline says whether
    # the plant is stable.
    choice = choose_model(front, records, None, layout, max_terms=1, refine=False,
                          divergence_margin=1.0, engine="numpy",
                          random_state=np.random.default_rng(0), baseline=linear_program(FS, 3),
                          selection_rule="lowest_error")
    rows = choice.rows
    np.testing.assert_allclose(rows[0]["pole_radius"], np.sqrt(1.002), rtol=1e-9)
    np.testing.assert_allclose(rows[1]["pole_radius"], np.sqrt(0.7), rtol=1e-9)
    assert rows[1]["refined_sse"] > rows[0]["refined_sse"]
    assert [row["stable"] for row in rows[:2]] == [False, True]
    assert rows[1]["chosen"]
    # Without a baseline to say the plant is stable, the pole is left to the stress input.
    alone = choose_model(front, records, None, layout, max_terms=1, refine=False,
                         divergence_margin=1.0, engine="numpy",
                         random_state=np.random.default_rng(0), selection_rule="lowest_error")
    assert [row["stable"] for row in alone.rows] == [True, True]
    assert alone.rows[0]["chosen"]


def test_a_primitive_without_a_derivative_leaves_the_poles_unknown_and_the_model_ranked():
    from skgp_ehsi.gp.primitives import make_function

    cube = make_function(lambda x: x * x * x, "cube", 1)
    functions = FunctionSet.from_names(["add", "sub", "mul", cube])
    records, layout = _second_order_records(0.8)
    model = parse("1.6 * x0 + 0.2 * cube(x1) - 0.8 * x2", ["x0", "x1", "x2"], functions)
    assert np.isnan(_pole_radius(model, layout, _resting_point(records)))
    choice = choose_model([(model, 0.1, 0.0, 1.0)], records, None, layout, max_terms=1,
                          refine=False, divergence_margin=1.0, engine="numpy",
                          random_state=np.random.default_rng(0),
                          baseline=linear_program(functions, 3), selection_rule="lowest_error")
    assert choice.rows[0]["stable"]


def test_an_integrators_pole_on_the_circle_is_allowed():
    records, layout = _second_order_records(0.8)
    # y[k+1] = y[k] + 0.5 (y[k] - y[k-1]) + 0.2 u: poles 1 and 0.5.
    integrator = parse("1.5 * x0 + 0.2 * x1 - 0.5 * x2", ["x0", "x1", "x2"], FS)
    np.testing.assert_allclose(_pole_radius(integrator, layout, _resting_point(records)), 1.0,
                               atol=POLE_TOLERANCE)
    assert _pole_radius(integrator, layout, _resting_point(records)) <= 1.0 + POLE_TOLERANCE


# -- seed terms offered to every candidate --------------------------------------------------------
def _seeded_choice(record, front_text, seeds, rule="one_standard_error"):
    u, y = record(240)
    front = [(parse(front_text, ["x0", "x1"], FS), 0.1, 0.0, 1.0)]
    return choose_model(front, [_trajectory(u, y)], None, LAYOUT_U, max_terms=8, refine=True,
                        divergence_margin=1.0, engine="numpy",
                        random_state=np.random.default_rng(0), selection_rule=rule,
                        seed_terms=[parse(text, ["x0", "x1"], FS) for text in seeds])


@pytest.mark.parametrize("rule", SELECTION_RULES)
def test_a_candidate_without_the_seeds_term_is_ranked_again_with_it_refined(record, rule):
    # The plant is 0.9 y + 0.1 tanh(2 u): the linear candidate lacks the tanh, and the seed's
    # tanh(1.5 u) earns its place once free run refines its gain to 2.
    choice = _seeded_choice(record, "0.9 * x0 + 0.05 * x1", ["tanh(1.5 * x1)"], rule)
    rows = choice.rows
    assert [row["seed_terms_added"] for row in rows] == [False, True]
    assert rows[1]["refined_sse"] < 1e-4 * rows[0]["refined_sse"]
    assert [row["chosen"] for row in rows] == [False, True]
    inner = choice.program.constants[choice.program.codes == -1]
    assert np.min(np.abs(np.abs(inner) - 2.0)) < 1e-2  # 1.996 here: LM stops near it


def test_a_candidate_that_holds_the_seeds_term_is_ranked_once(record):
    # Compared by structure: tanh(0.7 u) is the seed's tanh(c u) whatever c.
    choice = _seeded_choice(record, "0.9 * x0 + 0.2 * tanh(0.7 * x1)", ["tanh(1.5 * x1)"])
    assert [row["seed_terms_added"] for row in choice.rows] == [False]


def test_only_the_seed_terms_a_candidate_lacks_are_added(record):
    choice = _seeded_choice(record, "0.9 * x0 + 0.2 * tanh(0.7 * x1)",
                            ["tanh(1.5 * x1) + x0 * x1"])
    assert [row["seed_terms_added"] for row in choice.rows] == [False, True]
    assert choice.rows[1]["size"] > choice.rows[0]["size"]
    assert choice.program.to_infix(["y", "u"]).count("tanh") == 1
