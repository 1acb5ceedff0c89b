import copy

import numpy as np
import pytest

from skgp_ehsi.gp.evolution import EvolutionConfig, RunState, _breed
from skgp_ehsi.gp.fitness import BUILTIN_METRICS
from skgp_ehsi.gp.init import TerminalSpec, initial_population, random_tree
from skgp_ehsi.gp.pareto import ParetoArchive
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.program import Program
from skgp_ehsi.gp.variation import crossover

pytestmark = pytest.mark.needs_numba

FS = FunctionSet.from_names(["add", "sub", "mul", "div", "neg", "tanh", "sin"])
TERMINALS = TerminalSpec(3, (-1.0, 1.0))


def _population(rng, size, depths=(1, 8)):
    return initial_population(rng, size, depths, FS, TERMINALS, require_all_features=False)


def _state(seed, size):
    rng = np.random.default_rng(seed)
    programs = _population(rng, size)
    losses = rng.uniform(0, 10, size)
    losses[rng.random(size) < 0.1] = np.inf  # invalid programs take part in breeding too
    return RunState(rng=rng, programs=programs, losses=losses, intercepts=rng.normal(size=size),
                    slopes=rng.normal(size=size), optimized=rng.random(size) < 0.5,
                    best_program=programs[0], best_loss=np.inf, best_intercept=0.0,
                    best_slope=1.0, pareto=ParetoArchive(None))


def _config(engine, **changes):
    settings = dict(function_set=FS, n_features=3, fitness=BUILTIN_METRICS["sse"],
                    population_size=120, engine=engine)
    settings.update(changes)
    return EvolutionConfig(**settings)


@pytest.mark.parametrize("changes", [
    {},
    {"max_depth": 6},  # parents deeper than the limit: the cut must remove the excess
    {"max_size": 15},
    {"p_crossover": 0.5, "p_subtree_mutation": 0.2, "p_hoist_mutation": 0.1,
     "p_point_mutation": 0.1},  # many mutations: short compiled stretches between them
    {"selection": "tournament", "elitism": 0.0},
])
@pytest.mark.parametrize("seed", range(4))
def test_compiled_breeding_makes_the_numpy_engines_children_to_the_bit(seed, changes):
    numpy_state = _state(seed, 120)
    compiled_state = copy.deepcopy(numpy_state)
    new_numpy = _breed(numpy_state, _config("numpy", **changes))
    new_compiled = _breed(compiled_state, _config("compiled", **changes))
    np.testing.assert_array_equal(new_numpy, new_compiled)
    assert [p.key() for p in numpy_state.programs] == [p.key() for p in compiled_state.programs]
    for name in ("losses", "intercepts", "slopes", "optimized"):
        np.testing.assert_array_equal(getattr(numpy_state, name), getattr(compiled_state, name))
    # Both drew the same numbers from the run's generator: the next generation starts alike.
    assert numpy_state.rng.random() == compiled_state.rng.random()
    # Some children are new and some carried: both branches were taken.
    assert 0 < new_numpy.size < 120 - round(_config("numpy", **changes).elitism * 120)


def test_children_are_valid_programs_within_the_limits():
    rng = np.random.default_rng(7)
    parents = [random_tree(rng, 8, "full", FS, TERMINALS) for _ in range(40)]
    state = _state(7, 120)
    state.programs[:40] = parents
    before = {id(p) for p in state.programs}
    new = _breed(state, _config("compiled", max_depth=7, max_size=60))
    assert new.size > 40
    for k in new:
        child = state.programs[k]
        assert id(child) not in before
        Program(child.codes, child.constants, FS)  # validates the encoding
        assert child.depth <= 7 and child.size <= 60


def test_a_refused_crossover_returns_the_parent_itself():
    rng = np.random.default_rng(3)
    deep = random_tree(rng, 6, "full", FS, TERMINALS)
    assert crossover(np.random.default_rng(0), deep, deep, max_depth=6, max_size=1) is deep
    state = _state(3, 20)
    state.programs = [deep] * 20
    new = _breed(state, _config("compiled", population_size=20, max_size=1, p_crossover=1.0,
                                p_subtree_mutation=0.0))
    assert new.size == 0 and all(p is deep for p in state.programs)


@pytest.mark.parametrize(("names", "const_range", "n_features", "depths", "all_features"), [
    (["add", "sub", "mul", "div", "neg", "tanh", "sin"], (-1.0, 1.0), 3, (3, 10), True),
    (["add", "mul", "tanh"], None, 5, (2, 6), True),  # no constants; repairs for 5 inputs
    (["tanh", "sin", "neg"], (-5.0, 2.0), 1, (1, 7), False),  # unary only: no binary top
    (["add", "sub"], (0.0, 1.0), 12, (3, 4), True),  # more inputs than leaves: deeper trees
])
@pytest.mark.parametrize("seed", range(3))
def test_compiled_initial_population_is_the_numpy_one(seed, names, const_range, n_features,
                                                      depths, all_features):
    function_set = FunctionSet.from_names(names)
    terminals = TerminalSpec(n_features, const_range)
    populations = []
    for compiled in (False, True):
        rng = np.random.default_rng(seed)
        populations.append((initial_population(rng, 60, depths, function_set, terminals,
                                               all_features, max_depth=20, compiled=compiled),
                            rng.random()))
    (numpy_programs, numpy_next), (compiled_programs, compiled_next) = populations
    assert [p.key() for p in numpy_programs] == [p.key() for p in compiled_programs]
    assert numpy_next == compiled_next


def test_a_compiled_random_tree_is_valid_and_within_its_depth():
    rng = np.random.default_rng(11)
    for depth in range(1, 12):
        for method in ("grow", "full"):
            tree = random_tree(rng, depth, method, FS, TERMINALS, compiled=True)
            Program(tree.codes, tree.constants, FS)  # validates the encoding
            assert tree.depth == depth if method == "full" else tree.depth <= depth
