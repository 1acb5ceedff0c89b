"""Initial programs: the depth bounds, the binary top levels, the all-inputs rule, the seeds."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skgp_ehsi.gp.init import TerminalSpec, initial_population, random_terminal, random_tree
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet

FS = FunctionSet.from_names(["add", "sub", "mul", "div", "neg", "tanh", "sin"])
TERMINALS = TerminalSpec(3, (-1.0, 1.0))


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), low=st.integers(3, 5), extra=st.integers(0, 3))
def test_generation_zero_contains_every_input_and_respects_depth(seed, low, extra):
    rng = np.random.default_rng(seed)
    population = initial_population(rng, 30, (low, low + extra), FS, TERMINALS, True)
    for program in population:
        assert program.features_used() == {0, 1, 2}
        assert low <= program.depth <= low + extra
        # The paper's rule: the first two levels are binary functions.
        assert FS.arities[program.codes[0]] == 2


def test_all_inputs_rule_with_more_inputs_than_leaves():
    rng = np.random.default_rng(0)
    terminals = TerminalSpec(30, (-1.0, 1.0))
    population = initial_population(rng, 5, (3, 4), FS, terminals, True, max_depth=20)
    for program in population:
        assert program.features_used() == set(range(30))


def test_seeds_come_first():
    rng = np.random.default_rng(0)
    seed = parse("x0 + tanh(x2)", function_set=FS)
    population = initial_population(rng, 10, (3, 4), FS, TERMINALS, True, seeds=[seed])
    assert population[0] == seed and len(population) == 10


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), depth=st.integers(1, 8))
def test_full_trees_reach_their_depth_and_grown_trees_stay_within_it(seed, depth):
    rng = np.random.default_rng(seed)
    assert random_tree(rng, depth, "full", FS, TERMINALS).depth == depth
    assert random_tree(rng, depth, "grow", FS, TERMINALS).depth <= depth


def test_the_top_levels_are_binary_once_the_tree_is_deeper_than_them():
    rng = np.random.default_rng(0)
    for _ in range(50):
        program = random_tree(rng, 5, "grow", FS, TERMINALS)
        depths, arities = program.node_depths(), program.arities()
        assert (arities[depths <= 2] == 2).all()  # levels 1 (the root) and 2
    shallow = [random_tree(rng, 2, "grow", FS, TERMINALS) for _ in range(50)]
    assert any(p.size == 1 for p in shallow)  # no binary rule at or below two levels


def test_a_terminal_is_an_input_or_a_constant_in_range():
    rng = np.random.default_rng(0)
    leaves = [random_terminal(rng, TerminalSpec(2, (-0.5, 2.0))) for _ in range(300)]
    codes = {code for code, _ in leaves}
    assert codes == {-1, -2, -3}  # a constant, x0 and x1
    assert all(-0.5 <= c <= 2.0 for code, c in leaves if code == -1)
    assert {code for code, _ in (random_terminal(rng, TerminalSpec(2, None))
                                 for _ in range(100))} == {-2, -3}


def test_the_same_generator_state_gives_the_same_population():
    first = initial_population(np.random.default_rng(7), 20, (3, 6), FS, TERMINALS)
    second = initial_population(np.random.default_rng(7), 20, (3, 6), FS, TERMINALS)
    assert first == second


def test_a_depth_below_one_is_refused():
    with pytest.raises(ValueError, match="depth must be >= 1"):
        random_tree(np.random.default_rng(0), 0, "grow", FS, TERMINALS)
