import numpy as np
import pytest

from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.variation import MAX_RETRIES, P_FUNCTION_NODE, crossover

pytestmark = pytest.mark.needs_numba

FS = FunctionSet.from_names(["add", "mul", "tanh"])


def _run(programs, parents, operations, first=0, max_depth=20, max_size=-1, rng=None):
    from skgp_ehsi.gp import _breeding_kernels

    offsets = np.concatenate([[0], np.cumsum([p.size for p in programs])])
    room = sum(programs[i].size for i in parents)
    out = (np.zeros(room, np.int32), np.zeros(room), np.zeros(len(operations) + 1, np.int64),
           np.zeros(len(operations), bool))
    stop = _breeding_kernels.crossovers(
        rng or np.random.default_rng(0), np.concatenate([p.codes for p in programs]),
        np.concatenate([p.constants for p in programs]), offsets, FS.arities.astype(np.int64),
        np.asarray(parents, np.int64), np.asarray(operations, np.int64), first, max_depth,
        max_size, MAX_RETRIES, P_FUNCTION_NODE, *out)
    return stop, out


def test_a_stretch_stops_at_the_first_mutation_and_copies_write_nothing():
    programs = [parse("x0 + tanh(x1)", function_set=FS), parse("x1 * 0.5", function_set=FS)]
    stop, (_, _, offsets, changed) = _run(programs, [0, 1, 1, 0, 0, 1], [4, 0, 1])
    assert stop == 2  # child 2 is a subtree mutation: the caller's
    assert not changed[0] and offsets[1] == 0  # a copy
    assert changed[1] and offsets[2] > 0


def test_a_child_is_the_one_variation_crossover_makes():
    first = parse("x0 + tanh(x1 * x2)", function_set=FS)
    second = parse("tanh(x2) * (x0 + 1.5)", function_set=FS)
    for seed in range(20):
        expected = crossover(np.random.default_rng(seed), first, second, 20)
        _, (codes, constants, offsets, changed) = _run(
            [first, second], [0, 1], [0], rng=np.random.default_rng(seed))
        assert changed[0]
        np.testing.assert_array_equal(codes[:offsets[1]], expected.codes)
        np.testing.assert_array_equal(constants[:offsets[1]], expected.constants)


def test_every_try_refused_leaves_the_child_unchanged():
    deep = parse("tanh(tanh(tanh(x0)))", function_set=FS)
    stop, (_, _, offsets, changed) = _run([deep], [0, 0], [0], max_size=0)
    assert stop == 1 and not changed[0] and offsets[1] == 0
