"""The compiled constant fit's loops, called directly: the tape's structure, forward and
reverse passes, the Levenberg-Marquardt loop and its linear algebra (numba comes with the test
extra; where it is missing, the ``needs_numba`` mark skips these)."""

import numpy as np
import pytest

from skgp_ehsi.gp.evaluate import evaluate, evaluate_with_jacobian
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import EXP_CLIP, PROTECTION_THRESHOLD
from skgp_ehsi.gp.program import CONSTANT

pytestmark = pytest.mark.needs_numba

NAMES = ["x0", "x1"]
EDGES = np.array([0.0, -0.0, 0.5 * PROTECTION_THRESHOLD, PROTECTION_THRESHOLD, 0.5, 2.0,
                  -3.0, 60.0, 1e200, -1e200, np.inf, np.nan])
ALGEBRAIC = ["x0 / (x1 - 0.5)", "inv(x1 * 2.0)", "square(x0 * 1e200) - 0.25", "sqrt(x0 * 3.0)",
             "sat(x0 * 0.5) + deadzone(x1 + 1.0)", "abs(neg(x0)) * x1 * 1.5"]
TRANSCENDENTAL = ["exp(x0 * 2.0) + log(x1 - 0.5)", "tanh(x0 * 1.5) * sin(x1)", "cos(x0 + 0.1)"]


@pytest.fixture(scope="module")
def tk():
    from skgp_ehsi.gp import _tape_kernels

    return _tape_kernels


@pytest.fixture(scope="module")
def rows():
    x0, x1 = np.meshgrid(EDGES, EDGES)
    return np.ascontiguousarray(np.vstack([x0.ravel(), x1.ravel()]))


class Tape:
    """The arrays a program's tape works on, as the compiled tape builds them."""

    def __init__(self, tk, program, rows):
        from skgp_ehsi.gp._kernels import OPCODE_NAMES

        names = [p.name for p in program.function_set.primitives]
        self.tk, self.program, self.rows = tk, program, rows
        self.ops = np.array([OPCODE_NAMES.index(names[c]) if c >= 0 else c
                             for c in program.codes.tolist()], dtype=np.int64)
        n = program.size
        self.children = np.empty((n, 2), dtype=np.int64)
        self.depends = np.empty(n, dtype=np.bool_)
        tk.tape_structure(self.ops, self.children, self.depends)
        self.positions = np.flatnonzero(self.ops == CONSTANT)
        self.constant_rows = np.full(n, -1, dtype=np.int64)
        self.constant_rows[self.positions] = np.arange(self.positions.size)
        self.constants = program.constants.astype(np.float64)
        self.values = np.empty((n, rows.shape[1]))
        self.adjoint = np.empty((n, rows.shape[1]))
        self.forward(every_node=True)

    def forward(self, constants=None, every_node=False):
        if constants is not None:
            self.constants[self.positions] = constants
        self.tk.tape_forward(self.ops, self.constants, self.children, self.depends, every_node,
                             self.rows, self.values)
        return self.values[0]

    def jacobian(self):
        out = np.empty((self.positions.size, self.rows.shape[1]))
        self.tk.tape_jacobian(self.ops, self.children, self.depends, self.constant_rows,
                              self.values, self.adjoint, out, 0)
        return out

    def fit(self, y, start, scaling, max_nfev=50):
        return self.tk.levenberg_marquardt(
            self.ops, self.constants, self.children, self.depends, self.constant_rows,
            self.positions, self.rows, y, np.ones_like(y), np.asarray(start, dtype=np.float64),
            2 if scaling else 0, max_nfev, 1e-3, 1e-12, self.values, self.adjoint)


def test_the_structure_links_each_node_to_its_arguments(tk, rows):
    tape = Tape(tk, parse("x0 * 2.5 + sin(x1)", NAMES), rows)
    np.testing.assert_array_equal(tape.children,
                                  [[1, 4], [2, 3], [-1, -1], [-1, -1], [5, -1], [-1, -1]])
    np.testing.assert_array_equal(tape.depends, [True, True, False, True, False, False])


@pytest.mark.parametrize("text", ALGEBRAIC)
def test_a_full_pass_holds_every_subtrees_numpy_value(tk, rows, text):
    program = parse(text, NAMES)
    tape = Tape(tk, program, rows)
    for i in range(program.size):
        reference = np.broadcast_to(evaluate(program.subtree(i), rows), (rows.shape[1],))
        assert np.array_equal(tape.values[i], reference, equal_nan=True), program.subtree(i)


@pytest.mark.parametrize("text", ALGEBRAIC + TRANSCENDENTAL)
def test_the_output_is_the_compiled_evaluators_bit_for_bit(tk, rows, text):
    from skgp_ehsi.gp.compiled import CompiledEvaluator

    program = parse(text, NAMES)
    output = Tape(tk, program, rows).values[0]
    assert np.array_equal(output, CompiledEvaluator(rows).output(program), equal_nan=True)


@pytest.mark.parametrize("text", ALGEBRAIC + TRANSCENDENTAL)
def test_a_pass_with_new_constants_is_a_full_pass_with_them(tk, rows, text):
    program = parse(text, NAMES)
    tape = Tape(tk, program, rows)
    moved = program.constants[program.codes == CONSTANT] * 1.25 - 0.125
    output = tape.forward(moved).copy()
    fresh = Tape(tk, program.with_constants(moved), rows)
    assert np.array_equal(output, fresh.values[0], equal_nan=True)


@pytest.mark.parametrize("text", ALGEBRAIC + TRANSCENDENTAL)
def test_the_jacobian_agrees_with_the_numpy_tape(tk, rows, text):
    program = parse(text, NAMES)
    jacobian = Tape(tk, program, rows).jacobian()
    with np.errstate(all="ignore"):
        _, reference = evaluate_with_jacobian(program, rows)
    np.testing.assert_allclose(jacobian, reference.T, rtol=1e-12, atol=0)


def test_the_jacobian_is_zero_where_a_protection_or_the_exp_clip_holds(tk):
    x0 = np.array([1.0, 2.0, -3.0, 4.0, 5.0])
    x1 = np.array([0.0, 0.5, 0.5 + 0.5 * PROTECTION_THRESHOLD, 2.5, 200.0])
    rows = np.vstack([x0, x1])
    divided = Tape(tk, parse("x0 / (x1 - 0.5)", NAMES), rows).jacobian()[0]
    d = x1 - 0.5
    expected = np.divide(x0, d**2, out=np.zeros_like(d), where=np.abs(d) >= PROTECTION_THRESHOLD)
    np.testing.assert_allclose(divided, expected, rtol=1e-14, atol=0)
    assert np.array_equal(divided[1:3], [0.0, 0.0])
    scaled = Tape(tk, parse("2.0 * x0 + exp(0.5 * x1)", NAMES), rows).jacobian()
    np.testing.assert_array_equal(scaled[0], x0)
    inside = 0.5 * x1 < EXP_CLIP
    np.testing.assert_allclose(scaled[1], np.where(inside, x1 * np.exp(0.5 * x1), 0.0),
                               rtol=1e-14)
    assert scaled[1][-1] == 0.0


def fit_rows():
    rng = np.random.default_rng(0)
    return np.ascontiguousarray(rng.uniform(-2, 2, (2, 200)))


def test_the_fit_recovers_the_constants_of_noiseless_data(tk):
    rows = fit_rows()
    y = 1.5 * rows[0] + 0.3 * np.tanh(2.0 * rows[1])
    tape = Tape(tk, parse("1.0 * x0 + 0.1 * tanh(1.0 * x1)", NAMES), rows)
    theta = tape.fit(y, [1.0, 0.1, 1.0], scaling=False)
    np.testing.assert_allclose(theta, [1.5, 0.3, 2.0], rtol=1e-8)


def test_the_fit_with_linear_scaling_fits_intercept_and_slope_first(tk):
    rows = fit_rows()
    y = 0.2 + 1.5 * (rows[0] + np.tanh(2.0 * rows[1]))
    tape = Tape(tk, parse("x0 + tanh(1.0 * x1)", NAMES), rows)
    theta = tape.fit(y, [0.0, 1.0, 1.0], scaling=True)
    np.testing.assert_allclose(theta, [0.2, 1.5, 2.0], rtol=1e-8)


def test_a_start_of_non_finite_cost_is_returned_unchanged(tk):
    rows = np.array([[1.0, 1e200], [0.0, 0.0]])
    tape = Tape(tk, parse("square(2.0 * x0)", NAMES), rows)
    theta = tape.fit(np.zeros(2), [2.0], scaling=False)
    np.testing.assert_array_equal(theta, [2.0])


def test_the_fit_never_ends_worse_than_it_started(tk):
    rows = fit_rows()
    y = np.sin(3 * rows[0]) * rows[1]
    program = parse("sin(0.5 * x0) * exp(0.1 * x1)", NAMES)
    start = np.array([0.5, 0.1])
    theta = Tape(tk, program, rows).fit(y, start, scaling=False, max_nfev=5)

    def cost(constants):
        return np.sum((evaluate(program.with_constants(constants), rows) - y) ** 2)

    assert cost(theta) < cost(start)


def test_solve_is_numpys_solve_and_refuses_an_exactly_singular_system(tk):
    rng = np.random.default_rng(1)
    system = rng.normal(size=(4, 4)) + 4 * np.eye(4)
    rhs = rng.normal(size=4)
    out = np.empty(4)
    assert tk._solve(system.copy(), rhs.copy(), out)
    np.testing.assert_allclose(out, np.linalg.solve(system, rhs), rtol=1e-12)
    singular = system.copy()
    singular[:, 2] = 0.0
    assert not tk._solve(singular, rhs.copy(), out)


def test_dot_adds_four_interleaved_sums_in_a_fixed_order(tk):
    # (1e16 - 1e16) + (1 + 1) + (1 + 1) + (1 + 1) = 6, where a running sum loses each
    # 1 added to 1e16 and gives 3.
    a = np.array([1e16, 1.0, 1.0, 1.0, -1e16, 1.0, 1.0, 1.0])
    assert tk._dot(a, np.ones(8)) == 6.0
    assert sum(a.tolist()) == 3.0
    # The tail beyond a multiple of four joins the first sum, where its 1 is lost too.
    assert tk._dot(np.array([1e16, 1.0, 1.0, 1.0, 1.0]), np.ones(5)) == 1e16 + 2.0
    assert tk._dot(np.empty(0), np.empty(0)) == 0.0


def test_sign_is_numpys_with_both_zeros_positive(tk):
    values = [2.5, -3.0, 0.0, -0.0, np.inf, -np.inf]
    signs = [tk._sign(v) for v in values]
    assert signs == [1.0, -1.0, 0.0, 0.0, 1.0, -1.0]
    assert not np.signbit(signs[3])
    assert np.isnan(tk._sign(np.nan))
