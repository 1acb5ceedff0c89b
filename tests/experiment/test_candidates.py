import numpy as np
import pytest

from skgp_ehsi.experiment._candidates import (
    HOLDOUT_BLOCKS,
    HeldOutScore,
    choice_stability,
    held_out_score,
    select_order,
)


def score(rms, standard_error):
    """A HeldOutScore whose blocks give exactly ``standard_error`` (two blocks, equal size)."""
    # Two blocks m +- d: the std (ddof=1) is d * sqrt(2), the standard error d.
    mse = rms**2
    return HeldOutScore(rms, np.array([mse - standard_error, mse + standard_error]))


def test_held_out_score_splits_the_tail_into_contiguous_blocks():
    error = np.concatenate([np.full(10, 1.0), np.full(10, 3.0)])
    result = held_out_score(error, n_blocks=2)
    assert result.rms == pytest.approx(np.sqrt(5.0))
    np.testing.assert_allclose(result.block_mse, [1.0, 9.0])
    assert result.standard_error == pytest.approx(4.0)
    assert held_out_score(np.ones(50)).block_mse.size == HOLDOUT_BLOCKS


def test_a_diverged_candidate_scores_inf_with_no_standard_error():
    result = held_out_score(np.array([0.1, np.inf, 0.2]))
    assert result.rms == np.inf and result.standard_error == 0.0


def test_the_smallest_candidate_within_one_standard_error_goes_first():
    best_but_large = score(0.010, standard_error=2.1e-5)  # limit sqrt(1e-4 + 2.1e-5) = 0.011
    small_and_close = score(0.0109, 1e-6)
    smaller_but_worse = score(0.0112, 1e-6)
    order = select_order([(best_but_large, 40), (small_and_close, 26), (smaller_but_worse, 13)])
    assert order[0] == 1
    # Then the rule is applied again to what is left: 0.0112 is beyond 0.010's limit.
    assert order == [1, 0, 2]


def test_without_spread_the_lowest_error_wins_whatever_its_size():
    order = select_order([(score(0.010, 0.0), 40), (score(0.0101, 0.0), 10)])
    assert order == [0, 1]


def test_diverged_candidates_come_last_smallest_first():
    diverged = held_out_score(np.array([np.nan, 1.0]))
    order = select_order([(diverged, 30), (score(0.02, 0.0), 50), (diverged, 5)])
    assert order == [1, 2, 0]


def test_choice_stability_counts_near_ties_and_the_runs_that_agree():
    scored = [(score(0.010, 2.1e-5), 40),   # run 0's best: the lowest error, limit 0.011
              (score(0.0109, 1e-6), 26),    # a seed within one standard error, smaller: GP 1
              (score(0.0200, 1e-6), 20),    # run 1's best, far off
              (score(0.0105, 1e-6), 30)]    # run 2's front member, within too
    origins = ["run 0 best", "seed: linear", "run 1 best", "run 2 front"]
    stability = choice_stability(scored, origins, n_runs=4)
    assert stability["pick_origin"] == "seed: linear"
    assert stability["near_ties"] == 3
    # Run 0 alone with the seeds: the seed (smaller, within); run 1: the seed (better); run 2:
    # its own 0.0105, whose smaller standard error puts the seed beyond its limit (0.01055);
    # run 3 has no candidate of its own: the seed alone.
    assert stability["runs_agreeing"] == 3 and stability["n_runs"] == 4


def test_a_pick_that_only_one_run_found_is_chosen_by_that_run_alone():
    scored = [(score(0.010, 0.0), 12), (score(0.020, 0.0), 9), (score(0.030, 0.0), 8)]
    stability = choice_stability(scored, ["run 1 front", "seed: linear", "run 0 best"], 3)
    assert stability == {"pick_origin": "run 1 front", "near_ties": 1, "runs_agreeing": 1,
                         "n_runs": 3}
