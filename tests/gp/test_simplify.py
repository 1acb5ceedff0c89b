import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skgp_ehsi.gp.evaluate import evaluate, feature_rows
from skgp_ehsi.gp.init import TerminalSpec, random_tree
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, FunctionSet, make_function
from skgp_ehsi.gp.simplify import affine_parts, merge_constants, simplify

ALL = FunctionSet(tuple(BUILTIN_PRIMITIVES.values()))
# Few inputs and constants drawn from a handful of values, so that constant subtrees, repeated
# subtrees and the identity constants 0 and 1 are common.
TERMINALS = TerminalSpec(2, (-1.0, 1.0))


def _with_special_constants(rng, program):
    constants = program.constants.copy()
    is_constant = program.codes == -1
    constants[is_constant] = rng.choice([0.0, 1.0, -0.0, 0.5, -2.0, 1e15],
                                        size=int(is_constant.sum()))
    return type(program)(program.codes, constants, program.function_set)


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_simplified_programs_give_the_same_outputs_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    program = _with_special_constants(rng, random_tree(rng, int(rng.integers(1, 7)), "grow",
                                                        ALL, TERMINALS))
    simplified = simplify(program)
    assert simplified.size <= program.size
    rows = feature_rows(rng.uniform(-3, 3, (200, 2)))
    with np.errstate(all="ignore"):
        before, after = evaluate(program, rows), evaluate(simplified, rows)
    finite = np.isfinite(before)
    np.testing.assert_array_equal(after[finite], before[finite])
    assert simplify(simplified).size == simplified.size  # nothing left to do


def test_what_the_review_found_in_reported_models_goes():
    names = ["cmd", "vel"]
    cases = {
        "cmd - (cmd - cmd)": "cmd",
        "tanh(1.35674e+15) * vel": "vel",
        "vel * (0.537804 - 0.357426)": "vel * 0.180378",
        "vel / (vel / vel - -0.5 - -0.5)": "vel / 2",
        # Reassociating (a - c) - c would round differently: left as it is.
        "(vel - -0.5) - -0.5": "vel - -0.5 - -0.5",
    }
    for text, expected in cases.items():
        assert simplify(parse(text, names)).to_infix(names, precision=6) == expected


def test_small_terms_and_custom_functions_are_left_alone():
    text = "7e-18 * x0 + x1"
    assert str(simplify(parse(text))) == text
    program = parse("x0 + 0.0")
    assert simplify(program) is not program and str(simplify(program)) == "x0"
    unchanged = parse("x0 * x1")
    assert simplify(unchanged) is unchanged


def test_a_program_back_from_a_worker_is_simplified_alike():
    import pickle

    program = parse("x0 - x0 / x0 + x1 * 1.0")
    copy = pickle.loads(pickle.dumps(program))  # its function set is an unpickled copy
    assert copy.function_set[0] is not program.function_set[0]
    assert str(simplify(copy)) == str(simplify(program)) == "x0 - 1.0 + x1"



# -- merge_constants ----------------------------------------------------------------------------
EXACT = FunctionSet.from_names(["add", "sub", "mul"])


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_merged_constants_give_the_same_outputs_where_arithmetic_is_exact(seed):
    # Powers of two times small integers: every sum and product is exact in binary, so
    # reassociating the constants changes no bit, and any difference is a wrong rewrite.
    rng = np.random.default_rng(seed)
    program = random_tree(rng, int(rng.integers(2, 7)), "grow", EXACT, TERMINALS)
    constants = program.constants.copy()
    is_constant = program.codes == -1
    constants[is_constant] = rng.choice([0.5, -2.0, 4.0, 0.25, 3.0, -1.0],
                                        size=int(is_constant.sum()))
    program = type(program)(program.codes, constants, EXACT)
    merged = merge_constants(program)
    assert merged.size <= program.size
    rows = feature_rows(rng.integers(-3, 4, (50, 2)).astype(float))
    np.testing.assert_array_equal(evaluate(merged, rows), evaluate(program, rows))
    assert merge_constants(merged) is merged  # nothing left to merge


def test_merge_constants_folds_factor_and_offset_chains():
    cases = {
        "x0 * 2.0 * (0.5 * tanh(x1))": "x0 * tanh(x1)",
        "-2.0 * 3.0 * (x0 * -1.0)": "6.0 * x0",
        "x0 / 4.0": "0.25 * x0",
        "tanh(8.0 * (x0 / 2.0))": "tanh(4.0 * x0)",
        "x0 - 0.5 - -0.25 + 2.0": "x0 + 1.75",
        "0.5 + (x1 + 0.25)": "x1 + 0.75",
        "x0 * -1.0 + 4.5 * x0": "3.5 * x0",
        "tanh(x1) - tanh(x1) * 0.25": "0.75 * tanh(x1)",
        # Like terms and constants anywhere in one sum chain, not only between siblings.
        "-9.5 * (x0 * x1) + tanh(x1) + x0 * x1": "-8.5 * (x0 * x1) + tanh(x1)",
        "x0 + 1.0 + x1 - 2.0 * x0 + 0.5": "1.5 - x0 + x1",
        "3.0 - x0 - 1.0": "2.0 - x0",
        "x0 + 1.0 - 1.0": "x0",
        "tanh(x0 + x1 + x0)": "tanh(2.0 * x0 + x1)",
    }
    for text, expected in cases.items():
        assert str(merge_constants(parse(text))) == expected, text


def test_merge_constants_leaves_what_it_cannot_merge_exactly_alone():
    for text in ("x0 / 1e-09",  # the protected division's region would move
                 "2.0 * x0 + 3.0",  # one constant per chain already
                 "x0 / x1 * 3.0",
                 "x0 - x1 + tanh(x0)"):  # no like terms: x0 and tanh(x0) differ
        program = parse(text)
        assert merge_constants(program) is program, text
    without_mul = parse("x0 + 1.0 + 2.0", function_set=FunctionSet.from_names(["add", "tanh"]))
    assert merge_constants(without_mul) is without_mul


@pytest.mark.parametrize("names", [["add", "mul"], ["add", "mul", "div"], ["add", "sub", "mul"]])
@settings(max_examples=150, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_merging_never_makes_a_program_larger_whatever_its_functions(names, seed):
    # Without sub, a sign spread over a nested sum would cost two nodes per term.
    functions = FunctionSet.from_names(names)
    rng = np.random.default_rng(seed)
    program = random_tree(rng, int(rng.integers(2, 7)), "grow", functions, TERMINALS)
    constants = program.constants.copy()
    is_constant = program.codes == -1
    constants[is_constant] = rng.choice([-1.0, 2.0, 0.5, 3.0], size=int(is_constant.sum()))
    program = type(program)(program.codes, constants, functions)
    merged = merge_constants(program)
    assert merged.size <= program.size
    assert merge_constants(merged) is merged


def test_a_sign_is_not_spread_over_a_sum_where_it_cannot_be_subtracted():
    functions = FunctionSet.from_names(["add", "mul"])
    program = parse("-1.0 * (x0 + x1) + x2 + x2", function_set=functions)
    merged = merge_constants(program)
    assert merged.size <= program.size
    assert str(merged) == "-1.0 * (x0 + x1) + 2.0 * x2"


def test_custom_primitives_named_like_built_ins_are_not_rewritten_as_them():
    def absolute_difference(a, b):
        return np.abs(a - b)

    builtin = FunctionSet.from_names(["add", "mul"])
    functions = FunctionSet((*builtin.primitives, make_function(absolute_difference, "sub", 2)))
    program = parse("x0 + -1.0 * x1 + x0", function_set=functions)
    merged = merge_constants(program)
    assert "sub" not in merged.to_infix()  # the custom sub is not a subtraction
    rows = feature_rows(np.array([[1.0, 5.0], [-2.0, 3.0]]))
    np.testing.assert_allclose(evaluate(merged, rows), evaluate(program, rows))
    custom_add = FunctionSet((make_function(absolute_difference, "add", 2),
                              *FunctionSet.from_names(["mul"]).primitives))
    untouched = parse("add(add(x0, 1.0), 2.0)", function_set=custom_add)
    assert merge_constants(untouched) is untouched


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_affine_parts_put_the_program_back_together_up_to_rounding(seed):
    rng = np.random.default_rng(seed)
    program = _with_special_constants(rng, random_tree(rng, int(rng.integers(1, 7)), "grow",
                                                        ALL, TERMINALS))
    offset, gain, core = affine_parts(program)
    rows = feature_rows(rng.uniform(-3, 3, (200, 2)))
    with np.errstate(all="ignore"):
        before, after = evaluate(program, rows), offset + gain * evaluate(core, rows)
    finite = np.isfinite(before) & np.isfinite(after)
    # Rounding of the constants taken out, as large as they are (1e15 - x + ... cancels).
    scale = 1.0 + abs(offset) + abs(gain) * (1.0 + np.abs(after[finite] - offset).max(initial=0))
    np.testing.assert_allclose(after[finite], before[finite], rtol=1e-9, atol=1e-12 * scale)
    assert np.isfinite(before).sum() == finite.sum()
    assert core.size <= program.size


@pytest.mark.parametrize(("text", "parts"), [
    ("2.0 * (0.5 - x0 / x1)", (1.0, -2.0, "x0 / x1")),
    ("(x0 - 2.0) * 0.5 + 1.0", (0.0, 0.5, "x0")),
    ("-0.25 - x1", (-0.25, -1.0, "x1")),
    ("x0 * x1", (0.0, 1.0, "x0 * x1")),
    ("tanh(x0 + 1.0)", (0.0, 1.0, "tanh(x0 + 1.0)")),
])
def test_affine_parts_take_the_root_offsets_and_factors_out(text, parts):
    offset, gain, core = affine_parts(parse(text))
    assert (offset, gain, str(core)) == parts


def test_affine_parts_leave_custom_primitives_named_like_built_ins_alone():
    def absolute_difference(a, b):
        return np.abs(a - b)

    functions = FunctionSet((make_function(absolute_difference, "sub", 2),
                             *FunctionSet.from_names(["add", "mul"]).primitives))
    program = parse("sub(x0, 1.0)", function_set=functions)
    assert affine_parts(program) == (0.0, 1.0, program)
