from skgp_ehsi.experiment._candidates import choice_stability


def test_choice_stability_counts_near_ties_and_the_runs_that_agree(held_out_score_of):
    score = held_out_score_of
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


def test_a_pick_that_only_one_run_found_is_chosen_by_that_run_alone(held_out_score_of):
    score = held_out_score_of
    scored = [(score(0.010, 0.0), 12), (score(0.020, 0.0), 9), (score(0.030, 0.0), 8)]
    stability = choice_stability(scored, ["run 1 front", "seed: linear", "run 0 best"], 3)
    assert stability == {"pick_origin": "run 1 front", "near_ties": 1, "runs_agreeing": 1,
                         "n_runs": 3}
