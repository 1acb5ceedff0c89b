"""Held-out scores and the one-standard-error rule (skgp_ehsi.gp.holdout)."""

import numpy as np
import pytest

from skgp_ehsi.gp.holdout import HOLDOUT_BLOCKS, held_out_score, select_order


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


def test_the_smallest_candidate_within_one_standard_error_goes_first(held_out_score_of):
    score = held_out_score_of
    best_but_large = score(0.010, standard_error=2.1e-5)  # limit sqrt(1e-4 + 2.1e-5) = 0.011
    small_and_close = score(0.0109, 1e-6)
    smaller_but_worse = score(0.0112, 1e-6)
    order = select_order([(best_but_large, 40), (small_and_close, 26), (smaller_but_worse, 13)])
    assert order[0] == 1
    # Then the rule is applied again to what is left: 0.0112 is beyond 0.010's limit.
    assert order == [1, 0, 2]


def test_without_spread_the_lowest_error_wins_whatever_its_size(held_out_score_of):
    score = held_out_score_of
    order = select_order([(score(0.010, 0.0), 40), (score(0.0101, 0.0), 10)])
    assert order == [0, 1]


def test_diverged_candidates_come_last_smallest_first(held_out_score_of):
    score = held_out_score_of
    diverged = held_out_score(np.array([np.nan, 1.0]))
    order = select_order([(diverged, 30), (score(0.02, 0.0), 50), (diverged, 5)])
    assert order == [1, 2, 0]
