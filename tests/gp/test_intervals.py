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


# Box edges include values inside and around the protected band |x| < 1e-6.
_EDGES = [-3.0, -1.0, -1e-5, -5e-7, 0.0, 2e-7, 1e-6, 3e-6, 0.5, 2.0]


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_a_bounded_program_stays_within_its_bounds_everywhere_on_the_box(seed):
    rng = np.random.default_rng(seed)
    program = random_tree(rng, int(rng.integers(1, 6)), "grow", ALL, TerminalSpec(2, (-2.0, 2.0)))
    edges = np.sort(rng.choice(_EDGES, size=(2, 2)), axis=1)
    lows, highs = edges[:, 0], edges[:, 1]
    bounds = output_bounds(program, lows, highs)
    if not (np.isfinite(bounds[0]) and np.isfinite(bounds[1])):
        return
    rows = rng.uniform(lows[:, None], highs[:, None], (2, 2000))
    rows[:, :4] = np.array([[lows[0], lows[0], highs[0], highs[0]],
                            [lows[1], highs[1], lows[1], highs[1]]])  # the corners
    rows[:, 4:8] = np.clip(rng.choice([-5e-7, 0.0, 5e-7, 1e-6], (2, 4)), lows[:, None],
                           highs[:, None])  # and the protected band, where the box has it
    with np.errstate(all="ignore"):
        output = np.broadcast_to(evaluate(program, rows), (2000,))
    assert np.all(np.isfinite(output)), str(program)
    # Rounding in the interval rules may shift a bound by an ulp or so.
    slack = 1e-9 * (1.0 + np.abs(output))
    assert np.all(output >= bounds[0] - slack) and np.all(output <= bounds[1] + slack), (
        str(program), bounds, output.min(), output.max())


@pytest.mark.parametrize(
    ("text", "box", "expected"),
    [
        ("x0 / x1", ([2.0, 1e-7], [3.0, 1.0]), (1.0, 3e7)),  # 1 where x1 < 1e-6
        ("log(x0)", ([1e-8, 0.0], [5e-7, 1.0]), (0.0, 0.0)),  # all inside the band
        ("exp(x1 / x0)", ([-3.0, 0.5], [3.0, 2.0]), (-np.inf, np.inf)),  # exp of a pole
        ("sin(x1 / x0)", ([-3.0, 0.5], [3.0, 2.0]), (-np.inf, np.inf)),
    ],
)
def test_protected_bands_and_unbounded_arguments(text, box, expected):
    bounds = output_bounds(parse(text, function_set=ALL), np.array(box[0]), np.array(box[1]))
    np.testing.assert_allclose(bounds, expected)


def test_builtins_are_recognised_after_pickling():
    import pickle

    from skgp_ehsi.gp import intervals

    program = pickle.loads(pickle.dumps(parse("x1 / x0")))
    intervals._rules.cache_clear()  # as in a fresh worker process
    assert output_bounds(program, *BOX) == (-np.inf, np.inf)


def test_archive_pickles_without_its_cache_and_rechecks_under_a_new_box():
    import pickle

    archive = ParetoArchive(InputBox(*BOX))
    archive.update([parse("x1 / x0"), parse("x0 * x1")], np.array([0.1, 0.5]), np.zeros(2),
                   np.ones(2))
    assert archive._admitted
    copy = pickle.loads(pickle.dumps(archive))
    assert copy._admitted == {} and [e[0] for e in copy.front()] == [parse("x0 * x1")]
    # On a box where x0 stays positive, x1 / x0 has no pole: re-checked, it takes the slot.
    positive = archive.with_box(InputBox(np.array([0.5, 0.5]), np.array([3.0, 2.0])))
    assert [str(e[0]) for e in positive.front()] == ["x1 / x0"]
    assert [str(e[0]) for e in archive.with_box(None).front()] == ["x1 / x0"]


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
