import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skgp_ehsi.gp.evaluate import evaluate
from skgp_ehsi.gp.init import TerminalSpec, random_tree
from skgp_ehsi.gp.intervals import is_bounded, output_bounds
from skgp_ehsi.gp.pareto import InputBox, ParetoArchive
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, FunctionSet, make_function

ALL = FunctionSet.from_names(sorted(BUILTIN_PRIMITIVES))
BOX = (np.array([-3.0, 0.5]), np.array([3.0, 2.0]))


@pytest.mark.parametrize(
    ("text", "bounded"),
    [
        ("x0 * x0 + x1", True),
        ("8 / (2 + x0 * x0 + x1 * x1)", True),
        ("x0 / x1", True),  # x1 stays in [0.5, 2]
        ("x1 / x0", False),
        ("sin(x0) / cos(x0)", False),
        ("log(x0)", False),
        ("log(x1)", True),
        ("inv(x0 - x0 + 1)", True),  # x0 - x0 is exactly 0
        ("x0 / x0", True),
        ("sqrt(x0) + exp(x1)", True),
        ("inv(tanh(x0))", False),
    ],
)
def test_poles_inside_the_box_are_found(text, bounded):
    assert is_bounded(parse(text, function_set=ALL), *BOX) is bounded


def test_a_custom_primitive_leaves_the_bounds_unknown_and_the_program_admitted():
    cube = make_function(np.negative, "flip", 1)
    program = parse("flip(x0) / x0", function_set=FunctionSet.from_names(["div", cube]))
    assert output_bounds(program, *BOX) is None
    assert is_bounded(program, *BOX)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_bounds_contain_every_output_on_the_box(seed):
    rng = np.random.default_rng(seed)
    program = random_tree(rng, int(rng.integers(1, 6)), "grow", ALL, TerminalSpec(2, (-2.0, 2.0)))
    bounds = output_bounds(program, *BOX)
    rows = rng.uniform(BOX[0][:, None], BOX[1][:, None], (2, 500))
    rows[:, :2] = np.array([BOX[0], BOX[1]]).T  # the corners too
    with np.errstate(all="ignore"):
        output = np.broadcast_to(evaluate(program, rows), (500,))
    finite = np.isfinite(output)
    # Rounding in the interval rules may shift a bound by an ulp or so.
    slack = 1e-9 * (1.0 + np.abs(output[finite]))
    assert np.all(output[finite] >= bounds[0] - slack)
    assert np.all(output[finite] <= bounds[1] + slack)


def test_the_archive_keeps_poles_out_of_the_front():
    box = InputBox(*BOX)
    archive = ParetoArchive(box)
    pole, tame = parse("x1 / x0"), parse("x0 * x1")
    archive.update([pole, tame], np.array([0.1, 0.5]), np.zeros(2), np.ones(2))
    assert [entry[0] for entry in archive.front()] == [tame]
    assert [entry[0] for entry in ParetoArchive().front()] == []


def test_with_poles_only_the_archive_falls_back_to_them_until_a_bounded_program_comes():
    archive = ParetoArchive(InputBox(*BOX))
    archive.update([parse("x1 / x0")], np.array([0.1]), np.zeros(1), np.ones(1))
    assert archive.front_has_poles
    assert [str(entry[0]) for entry in archive.front()] == ["x1 / x0"]
    archive.update([parse("x0 * x1")], np.array([0.5]), np.zeros(1), np.ones(1))
    assert not archive.front_has_poles
    assert [str(entry[0]) for entry in archive.front()] == ["x0 * x1"]
