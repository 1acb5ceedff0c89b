"""find_steps: the held jumps of a staircase, and nothing else."""

import numpy as np
import pytest

from skgp_ehsi.dynamics.steps import Step, find_steps


def test_a_staircase_gives_each_held_jump_with_its_size_and_hold():
    levels, holds = [0.0, 2.0, -1.0, -1.5, 3.0], [15, 12, 30, 20, 10]
    u = np.repeat(levels, holds)
    expected = [Step(15, 0.0, 2.0, 12), Step(27, 2.0, -3.0, 30), Step(57, -1.0, -0.5, 20),
                Step(77, -1.5, 4.5, 10)]
    assert find_steps(u, min_size=0.1, min_hold=10) == expected
    # 0.5 is 0.11 of the range 4.5: a larger min_size leaves that jump out.
    assert [s.index for s in find_steps(u, min_size=0.2, min_hold=10)] == [15, 27, 77]
    # The last holds 10 samples after it; the first 12 after and the second 12 before.
    assert [s.index for s in find_steps(u, min_size=0.1, min_hold=11)] == [15, 27, 57]
    assert [s.index for s in find_steps(u, min_size=0.1, min_hold=13)] == [57]


def test_noise_within_the_tolerance_keeps_a_step_and_a_short_pulse_is_not_one():
    rng = np.random.default_rng(0)
    u = np.repeat([0.0, 1.0, 0.0], [20, 20, 20]) + rng.uniform(-0.004, 0.004, 60)
    assert [s.index for s in find_steps(u, tolerance=0.01)] == [20, 40]
    pulse = np.repeat([0.0, 1.0, 0.0], [20, 3, 20])
    assert find_steps(pulse) == []
    assert find_steps(np.full(50, 2.0)) == []


@pytest.mark.parametrize("kwargs, message", [
    (dict(u=np.zeros((5, 2))), "one finite input of shape"),
    (dict(u=[0.0, np.nan, 1.0]), "non-finite values"),
    (dict(u=[0.0, 1.0], min_size=0.0), "min_size must be in"),
    (dict(u=[0.0, 1.0], min_hold=2.5), "min_hold must be a positive integer"),
    (dict(u=[0.0, 1.0], tolerance=0.2), "tolerance must be in"),
])
def test_bad_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        find_steps(**kwargs)
