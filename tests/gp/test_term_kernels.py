"""The compiled term finder against the Python reference, on the programs evolution makes."""

import numpy as np
import pytest

from skgp_ehsi.gp.init import TerminalSpec, random_tree
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.terms import term_bases, weighted_program

pytestmark = pytest.mark.needs_numba

NAMES = ["x0", "x1", "x2"]


def _random_programs(function_set, seed, n=150):
    rng = np.random.default_rng(seed)
    terminals = TerminalSpec(3, (-2.0, 2.0))
    programs = []
    for k in range(n):
        program = random_tree(rng, int(rng.integers(1, 8)), "full" if k % 3 == 0 else "grow",
                              function_set, terminals)
        programs.append(program)
        # Weighted sums of its subtrees, as weigh_terms writes them back (nested, with
        # constant factors on top of every term).
        starts = rng.choice(program.size, size=min(3, program.size), replace=False)
        bases = [(int(s), program.subtree_end(int(s))) for s in sorted(starts)]
        programs.append(weighted_program(program, bases, rng.normal(size=len(bases)),
                                         float(rng.normal())))
    return programs


# Term models need add and mul; the last library puts them at other codes.
@pytest.mark.parametrize("names", [["add", "sub", "mul", "div", "tanh"], ["add", "mul"],
                                   ["sub", "div", "square", "tanh", "mul", "add"]])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_compiled_terms_are_the_reference_terms(names, seed):
    function_set = FunctionSet.from_names(names)
    for program in _random_programs(function_set, seed):
        for max_terms in (1, 2, 3, 8, None):
            assert (term_bases(program, max_terms, compiled=True)
                    == term_bases(program, max_terms)), (program.to_infix(NAMES), max_terms)


@pytest.mark.parametrize(("text", "max_terms", "expected"), [
    ("x0 + 2 * x1 - tanh(x2)", 2, [(1, 6), (6, 8)]),
    ("x1 * 0.5 + x0 * x2", 4, [(2, 3), (4, 7)]),  # a weight slot on either side
    ("x0 + x0 + x1", 3, [(2, 3), (4, 5)]),  # a repeated basis is one term
    ("x0 + tanh(0.5) + 3", 3, [(2, 3)]),  # constant terms go to the intercept
    ("3", 2, []),
])
def test_the_compiled_terms_on_small_cases(text, max_terms, expected):
    program = parse(text, NAMES, FunctionSet.from_names(["add", "sub", "mul", "tanh"]))
    assert term_bases(program, max_terms, compiled=True) == expected
