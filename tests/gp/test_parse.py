import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from skgp_ehsi.gp.init import TerminalSpec, random_tree
from skgp_ehsi.gp.parse import ExpressionSyntaxError, parse
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, FunctionSet

ALL = FunctionSet(tuple(BUILTIN_PRIMITIVES.values()))


@pytest.mark.parametrize(
    "text",
    ["x0 - (x1 - x2)", "-0.5 * x0", "-(0.5)", "-(-0.5)", "-x0 * x1", "-(x0 * x1)",
     "x0 / -2e-07 + 1e+20", "(x0 + x1) * x2", "x0 - -0.5", "tanh(x0 * x1) / sqrt(x2)"],
)
def test_text_round_trips(text):
    program = parse(text)
    assert parse(str(program)) == program


def test_precedence_and_associativity():
    assert str(parse("x0 - x1 - x2")) == "x0 - x1 - x2"
    assert parse("x0 - x1 - x2").subtree(1) == parse("x0 - x1")
    assert parse("1 + 2 * x0").codes[0] == ALL.code("add")


def test_feature_names():
    program = parse("speed * 2 + tanh(command)", feature_names=["position", "speed", "command"])
    assert program.features_used() == {1, 2}
    assert program.to_infix(["position", "speed", "command"]) == "speed * 2.0 + tanh(command)"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty"),
        ("x0 +", "Expected a number"),
        ("x0 $ x1", "Unexpected character '\\$'"),
        ("tanh(x0, x1)", "takes 1 argument"),
        ("foo(x0)", "not in the function set"),
        ("(x0 + x1", "Expected '\\)'"),
        ("x0 x1", "Unexpected text"),
        ("speed", "Unknown feature 'speed'"),
    ],
)
def test_bad_text_gets_a_clear_error(text, message):
    with pytest.raises(ExpressionSyntaxError, match=message):
        parse(text)


def test_function_outside_the_set_is_named():
    small = FunctionSet.from_names(["add", "mul"])
    with pytest.raises(ExpressionSyntaxError, match="'sub' is not in the function set"):
        parse("x0 - x1", function_set=small)


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), depth=st.integers(1, 7))
def test_random_programs_round_trip(seed, depth):
    rng = np.random.default_rng(seed)
    program = random_tree(rng, depth, "grow", ALL, TerminalSpec(3, (-1e3, 1e3)))
    assert parse(str(program), function_set=ALL) == program


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="x0123456789.+-*/(), tanhsinqrtex", max_size=30))
def test_garbage_text_never_crashes_uncleanly(text):
    try:
        program = parse(text)
    except ExpressionSyntaxError:
        return
    assert parse(str(program)) == program


def test_only_ascii_digits_make_a_default_feature_name_or_a_number():
    with pytest.raises(ExpressionSyntaxError, match="Unknown feature 'x\u0663'"):
        parse("x\u0663")  # an Arabic-Indic three
    with pytest.raises(ExpressionSyntaxError):
        parse("\u0663.0 + x0")
