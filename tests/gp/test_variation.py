import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from skgp_ehsi.gp.init import TerminalSpec, random_tree
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.program import Program
from skgp_ehsi.gp.variation import crossover, hoist_mutation, point_mutation, subtree_mutation

FS = FunctionSet.from_names(["add", "sub", "mul", "div", "neg", "tanh", "sin"])
TERMINALS = TerminalSpec(3, (-1.0, 1.0))


def _valid(program: Program, max_depth: int) -> bool:
    fresh = Program(program.codes, program.constants, FS)  # validates the encoding
    # Levels and arities spliced from the parents must be those of the tree itself.
    assert program.depth_list() == fresh.depth_list()
    assert program.arity_list() == fresh.arity_list()
    return program.depth <= max_depth


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), max_depth=st.integers(3, 9))
def test_operators_keep_programs_valid_and_within_max_depth(seed, max_depth):
    rng = np.random.default_rng(seed)
    a = random_tree(rng, int(rng.integers(1, max_depth + 1)), "grow", FS, TERMINALS)
    b = random_tree(rng, int(rng.integers(1, max_depth + 1)), "full", FS, TERMINALS)
    a.depth_list(), a.arity_list()  # cached, as for a parent already cut, so children splice
    before = (a.key(), b.key())
    children = [
        crossover(rng, a, b, max_depth),
        subtree_mutation(rng, a, FS, TERMINALS, max_depth),
        point_mutation(rng, a, TERMINALS, 0.3),
        hoist_mutation(rng, a),
    ]
    for child in children:
        assert _valid(child, max_depth)
    assert (a.key(), b.key()) == before  # parents untouched


@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), max_size=st.integers(1, 40))
def test_growing_operators_respect_max_size_or_return_the_parent(seed, max_size):
    rng = np.random.default_rng(seed)
    a = random_tree(rng, int(rng.integers(1, 6)), "grow", FS, TERMINALS)
    b = random_tree(rng, int(rng.integers(1, 7)), "full", FS, TERMINALS)
    for child in (
        crossover(rng, a, b, 20, max_size=max_size),
        subtree_mutation(rng, a, FS, TERMINALS, 20, max_size=max_size),
    ):
        Program(child.codes, child.constants, FS)
        assert child.size <= max_size or child is a


def test_max_size_changes_what_crossover_may_build():
    parent = parse("x0 + x1", function_set=FS)
    donor = parse("tanh(x0 * x1 + x2) - x1 * x2", function_set=FS)
    unlimited = [crossover(np.random.default_rng(k), parent, donor, 20) for k in range(30)]
    assert max(child.size for child in unlimited) > 5
    limited = [crossover(np.random.default_rng(k), parent, donor, 20, max_size=5)
               for k in range(30)]
    assert all(child.size <= 5 for child in limited)


def test_crossover_refuses_too_deep_offspring_and_falls_back_to_the_parent():
    rng = np.random.default_rng(0)
    parent = parse("x0 + x1", function_set=FS)
    deep = random_tree(rng, 8, "full", FS, TERMINALS)
    for _ in range(20):
        child = crossover(rng, parent, deep, max_depth=2)
        assert child.depth <= 2


def test_a_parent_deeper_than_the_limit_only_gives_children_within_it():
    # A warm start with a lowered max_depth breeds from parents beyond the new limit: a cut
    # must then remove the too-deep branch, or the parent comes back unchanged.
    parent = parse("x0 + tanh(tanh(tanh(tanh(x1))))", function_set=FS)
    donor = parse("x2", function_set=FS)
    children = [crossover(np.random.default_rng(k), parent, donor, max_depth=4)
                for k in range(40)]
    assert all(child is parent or child.depth <= 4 for child in children)
    assert any(child is not parent for child in children)


def test_point_mutation_keeps_shape():
    rng = np.random.default_rng(3)
    program = random_tree(rng, 5, "full", FS, TERMINALS)
    child = point_mutation(rng, program, TERMINALS, p_replace=1.0)
    np.testing.assert_array_equal(child.arities(), program.arities())
    assert child != program


def test_hoist_never_grows():
    rng = np.random.default_rng(4)
    for _ in range(50):
        program = random_tree(rng, 6, "grow", FS, TERMINALS)
        assert hoist_mutation(rng, program).size <= program.size
