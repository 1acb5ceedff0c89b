import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from skgp_ehsi.gp.init import TerminalSpec, random_tree
from skgp_ehsi.gp.pareto import InputBox, ParetoArchive
from skgp_ehsi.gp.primitives import FunctionSet

FS = FunctionSet.from_names(["add", "mul", "div", "sin"])
TERMINALS = TerminalSpec(2, (-1.0, 1.0))
BOX = InputBox(np.array([-1.0, -1.0]), np.array([1.0, 1.0]))


def _one_by_one(archive, programs, losses, skip_dominated=True):
    """The archive's rule applied to each program in turn, as the reference; without
    ``skip_dominated``, every size keeps its best admitted program."""
    for program, loss in zip(programs, losses, strict=True):
        if not np.isfinite(loss):
            continue
        current = archive.best_by_size.get(program.size)
        if current is not None and loss >= current[1]:
            continue
        if skip_dominated and any(size < program.size and slot[1] <= loss
                                  for size, slot in archive.best_by_size.items()):
            continue
        entry = (program, float(loss), 0.0, 1.0)
        if archive.box.admits(program):
            archive.best_by_size[program.size] = entry
        elif not archive.best_by_size:
            slot = archive.with_poles_by_size.get(program.size)
            if slot is None or loss < slot[1]:
                archive.with_poles_by_size[program.size] = entry


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_generation_at_once_archives_what_one_program_at_a_time_would(seed):
    rng = np.random.default_rng(seed)
    archive, reference, every_size = ParetoArchive(BOX), ParetoArchive(BOX), ParetoArchive(BOX)
    for _ in range(4):  # several generations: slots filled earlier must be respected
        programs = [random_tree(rng, int(rng.integers(1, 5)), "grow", FS, TERMINALS)
                    for _ in range(30)]
        # Few distinct losses, so that ties within and across generations are common.
        losses = rng.choice([0.5, 1.0, 2.0, np.inf, np.nan], size=len(programs))
        archive.update(programs, losses, np.zeros(len(programs)), np.ones(len(programs)))
        _one_by_one(reference, programs, losses)
        _one_by_one(every_size, programs, losses, skip_dominated=False)
        # Leaving dominated programs out changes no front.
        assert [entry[0] for entry in archive.front()] == [
            entry[0] for entry in every_size.front()]
        for mine, theirs in ((archive.best_by_size, reference.best_by_size),
                             (archive.with_poles_by_size, reference.with_poles_by_size)):
            assert mine.keys() == theirs.keys()
            assert all(mine[k][0] is theirs[k][0] and mine[k][1] == theirs[k][1]
                       for k in mine)


def test_an_empty_generation_changes_nothing():
    archive = ParetoArchive(BOX)
    archive.update([], np.array([]), np.array([]), np.array([]))
    assert archive.front() == []


def test_a_widened_box_reaches_past_each_range_by_its_own_margin():
    from skgp_ehsi.gp.parse import parse

    box = InputBox(np.array([0.5, -1.0]), np.array([1.0, 3.0]))
    wide = box.widened([1.0, 0.25])
    np.testing.assert_array_equal(wide.lows, [0.0, -2.0])
    np.testing.assert_array_equal(wide.highs, [1.5, 4.0])
    # x1 / x0 has no pole while x0 stays in [0.5, 1], and one at 0 in the widened range.
    assert box.admits(parse("x1 / x0")) and not wide.admits(parse("x1 / x0"))
    assert wide.admits(parse("x0 / (x1 * x1 + 1)"))
