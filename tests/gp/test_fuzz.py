"""Property and fuzz tests: the parser on garbage, text round trips, and the interpreter against
a straightforward reference evaluator.

Every test is derandomised, so a run is repeatable; hypothesis still explores a different
corner per test and example.
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from skgp_ehsi.gp.evaluate import evaluate
from skgp_ehsi.gp.init import TerminalSpec, random_tree
from skgp_ehsi.gp.parse import ExpressionSyntaxError, parse
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, FunctionSet
from skgp_ehsi.gp.program import CONSTANT

ALL = FunctionSet(tuple(BUILTIN_PRIMITIVES.values()))
REPEATABLE = dict(derandomize=True, deadline=None, database=None,
                  suppress_health_check=[HealthCheck.too_slow])

# -- the parser on hostile text ---------------------------------------------------------------
TOKENS = [
    "x0", "x1", "x12", "x999999", "x1000000", "foo", "_", "tanh", "sqrt", "div", "add", "neg",
    "0", "1.5", ".5", "5.", "1e5", "1e-300", "1e999", "1e+", "e5", "(", ")", ",", "+", "-", "*",
    "/", " ", "\t", "\n", "\u00a0", "$", "**", "\x00", "\u0663", "é",
]


def _parse_or_syntax_error(text, **kwargs):
    """Parse ``text``; the only error allowed is ExpressionSyntaxError."""
    try:
        return parse(text, **kwargs)
    except ExpressionSyntaxError as exc:
        assert str(exc)  # a message, always
        return None


@settings(max_examples=300, **REPEATABLE)
@given(st.text(max_size=60))
def test_any_unicode_text_parses_or_raises_a_syntax_error(text):
    program = _parse_or_syntax_error(text)
    if program is not None:
        assert parse(str(program)) == program


@settings(max_examples=400, **REPEATABLE)
@given(st.lists(st.sampled_from(TOKENS), max_size=40))
def test_token_soup_parses_or_raises_a_syntax_error(tokens):
    program = _parse_or_syntax_error("".join(tokens))
    if program is not None:
        assert parse(str(program)) == program


@settings(max_examples=100, **REPEATABLE)
@given(st.lists(st.sampled_from(TOKENS), max_size=20),
       st.lists(st.text(alphabet="abcxyz_0123456789 []", min_size=1, max_size=6), max_size=4))
def test_token_soup_with_feature_names(tokens, names):
    program = _parse_or_syntax_error("".join(tokens), feature_names=names)
    if program is not None:
        assert program.features_used() <= set(range(len(names)))


@pytest.mark.parametrize(
    "text",
    ["(" * 3000 + "x0" + ")" * 3000, "-" * 3000 + "x0", "tanh(" * 2000 + "x0" + ")" * 2000,
     "x0" + " + x0" * 5000],
)
def test_pathologically_long_or_deep_text(text):
    program = _parse_or_syntax_error(text)
    if program is not None:  # a long flat sum is fine; deep nesting is refused cleanly
        assert program.size == 10_001


# -- round trips ------------------------------------------------------------------------------
@settings(max_examples=200, **REPEATABLE)
@given(seed=st.integers(0, 2**32 - 1), depth=st.integers(1, 8),
       method=st.sampled_from(["grow", "full"]),
       scale=st.sampled_from([1e-12, 1e-3, 1.0, 1e6, 1e300]))
def test_random_programs_round_trip_exactly(seed, depth, method, scale):
    rng = np.random.default_rng(seed)
    program = random_tree(rng, depth, method, ALL, TerminalSpec(4, (-scale, scale)))
    again = parse(program.to_infix(), function_set=ALL)
    assert again == program  # codes, and constants bit for bit
    assert again.to_infix() == program.to_infix()


@settings(max_examples=100, **REPEATABLE)
@given(seed=st.integers(0, 2**32 - 1),
       names=st.lists(st.from_regex(r"[A-Za-z_][A-Za-z0-9_]{0,8}", fullmatch=True),
                      min_size=3, max_size=3, unique=True))
def test_round_trip_with_feature_names(seed, names):
    # Feature names may even shadow function names ("tanh"): a call needs "(", a name does not.
    program = random_tree(np.random.default_rng(seed), 5, "grow", ALL, TerminalSpec(3, (-2, 2)))
    assert parse(program.to_infix(names), names, ALL) == program


@settings(max_examples=200, **REPEATABLE)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_every_finite_constant_round_trips(value):
    program = parse(f"x0 * {value!r} - {value!r}")
    constants = program.constants[program.codes == CONSTANT]
    assert constants.tobytes() == np.array([value, value]).tobytes()


# -- the interpreter against a reference ------------------------------------------------------
def _protected_div(a, b):
    return 1.0 if not abs(b) >= 1e-6 else a / b


def _sine(function):
    def guarded(a):
        return function(a) if math.isfinite(a) else math.nan

    return guarded


# The documented rules of skgp_ehsi.gp.primitives, written out per sample with ``math``.
REFERENCE = {
    "add": lambda a, b: a + b,
    "sub": lambda a, b: a - b,
    "mul": lambda a, b: a * b,
    "div": _protected_div,
    "inv": lambda a: _protected_div(1.0, a),
    "neg": lambda a: -a,
    "square": lambda a: a * a,
    "sqrt": lambda a: math.sqrt(abs(a)),
    "log": lambda a: math.log(abs(a)) if abs(a) >= 1e-6 else 0.0,
    "exp": lambda a: math.exp(min(a, 50.0)) if not math.isnan(a) else math.nan,
    "sin": _sine(math.sin),
    "cos": _sine(math.cos),
    "tanh": math.tanh,
    "abs": abs,
    "sat": lambda a: a if math.isnan(a) else min(max(a, -1.0), 1.0),
    "deadzone": lambda a: a if math.isnan(a) else a - min(max(a, -1.0), 1.0),
}


def _reference(program, sample):
    """Recursive, per-sample evaluation from the prefix codes: a different algorithm."""
    codes, constants, fs = program.codes, program.constants, program.function_set

    def node(i):
        code = int(codes[i])
        if code == CONSTANT:
            return float(constants[i]), i + 1
        if code <= -2:
            return float(sample[-code - 2]), i + 1
        primitive = fs[code]
        args, j = [], i + 1
        for _ in range(primitive.arity):
            value, j = node(j)
            args.append(value)
        return REFERENCE[primitive.name](*args), j

    return node(0)[0]


@settings(max_examples=300, **REPEATABLE)
@given(seed=st.integers(0, 2**32 - 1), depth=st.integers(1, 6))
def test_interpreter_matches_the_reference_evaluator(seed, depth):
    rng = np.random.default_rng(seed)
    program = random_tree(rng, depth, "grow", ALL, TerminalSpec(3, (-3.0, 3.0)))
    X = rng.uniform(-3, 3, (8, 3))
    X[0] = 0.0  # the protected thresholds, every time
    out = evaluate(program, np.ascontiguousarray(X.T))
    with np.errstate(all="ignore"):
        expected = np.array([_reference(program, sample) for sample in X])
    # Non-finite exactly where the reference is; elsewhere equal up to the last bits that
    # numpy's vectorised sin/exp/log may round differently from the C library's.
    np.testing.assert_array_equal(np.isfinite(out), np.isfinite(expected))
    finite = np.isfinite(expected)
    np.testing.assert_allclose(out[finite], expected[finite], rtol=1e-9, atol=1e-9)
