"""The compiled engine's loops, called directly: the numpy engine's outputs, protected rules,
stepping and interval bounds (numba comes with the test extra; where it is missing, the
``needs_numba`` mark skips these)."""

import math

import numpy as np
import pytest

from skgp_ehsi.gp.evaluate import evaluate, feature_rows
from skgp_ehsi.gp.intervals import output_bounds
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, EXP_CLIP, PROTECTION_THRESHOLD

pytestmark = pytest.mark.needs_numba

NAMES = ["x0", "x1"]
EDGES = np.array([0.0, -0.0, 0.5 * PROTECTION_THRESHOLD, -0.5 * PROTECTION_THRESHOLD,
                  PROTECTION_THRESHOLD, -PROTECTION_THRESHOLD, 2.0, -3.0, 49.0, 51.0, 1e200,
                  -1e200, np.inf, -np.inf, np.nan])
# Algebraic programs: the same IEEE operations in the same order as numpy's, the same bits.
ALGEBRAIC = ["x0 / x1", "inv(x1)", "x0 / (x1 - x1)", "square(x0 * 1e200)", "sqrt(x0) - x1",
             "sat(x0) + deadzone(x1)", "abs(neg(x0)) * x1", "(x0 + 1.5) / (x1 * 1e-7)"]
# With the C library's exp, log, sin and cos and the vectorised tanh: within 1e-12.
TRANSCENDENTAL = ["exp(x0 * 100)", "log(x1)", "log(x0 / x1)", "tanh(x0) * sin(x1)",
                  "cos(x0 * x1) + exp(neg(x1))"]


@pytest.fixture(scope="module")
def kernels():
    from skgp_ehsi.gp import _kernels

    return _kernels


def opcodes(kernels, program):
    """The program's codes with each primitive's code replaced by its opcode."""
    names = [p.name for p in program.function_set.primitives]
    return np.array([kernels.OPCODE_NAMES.index(names[c]) if c >= 0 else c
                     for c in program.codes.tolist()], dtype=np.int64)


def evaluate_block(kernels, programs, rows):
    ops = np.concatenate([opcodes(kernels, p) for p in programs])
    constants = np.concatenate([p.constants for p in programs])
    starts = np.cumsum([0] + [p.size for p in programs]).astype(np.int64)
    out = np.empty((len(programs), rows.shape[1]))
    stack = np.empty((kernels.stack_rows(max(p.size for p in programs), rows.shape[0]),
                      kernels.LANES))
    kernels.evaluate_block(ops, constants, starts, np.ascontiguousarray(rows), out, stack)
    return out


def edge_rows(kernels):
    """Every pair of edge values, on more samples than two blocks of LANES."""
    x0, x1 = np.meshgrid(EDGES, EDGES)
    n = 2 * kernels.LANES + 7
    return np.vstack([np.resize(x0.ravel(), n), np.resize(x1.ravel()[::-1], n)])


def test_every_opcode_is_a_built_in_primitive(kernels):
    assert sorted(kernels.OPCODE_NAMES) == sorted(BUILTIN_PRIMITIVES)
    assert len(set(kernels.OPCODE_NAMES)) == len(kernels.OPCODE_NAMES)


def test_a_block_of_algebraic_programs_is_the_numpy_engine_bit_for_bit(kernels):
    rows = edge_rows(kernels)
    programs = [parse(text, NAMES) for text in ALGEBRAIC]
    values = evaluate_block(kernels, programs, rows)
    for text, program, value in zip(ALGEBRAIC, programs, values, strict=True):
        reference = evaluate(program, rows)
        assert np.array_equal(value, reference, equal_nan=True), text
        numbers = ~np.isnan(reference)
        assert np.array_equal(np.signbit(value[numbers]), np.signbit(reference[numbers])), text


def test_transcendental_programs_agree_with_the_numpy_engine(kernels):
    rows = edge_rows(kernels)
    programs = [parse(text, NAMES) for text in TRANSCENDENTAL]
    for text, program, value in zip(TRANSCENDENTAL, programs,
                                    evaluate_block(kernels, programs, rows), strict=True):
        np.testing.assert_allclose(value, evaluate(program, rows), rtol=1e-12, atol=0,
                                   err_msg=text)


def test_protected_operations_give_their_documented_values(kernels):
    rows = np.array([[3.0, 3.0, 3.0, 3.0, 60.0, 3.0], [0.0, 1e-7, np.nan, 1e-6, 1.0, -1e-6]])
    texts = ["x0 / x1", "inv(x1)", "log(x1)", "exp(x0)"]
    values = evaluate_block(kernels, [parse(text, NAMES) for text in texts], rows)
    np.testing.assert_array_equal(values[0], [1.0, 1.0, 1.0, 3e6, 60.0, -3e6])
    np.testing.assert_array_equal(values[1], [1.0, 1.0, 1.0, 1e6, 1.0, -1e6])
    np.testing.assert_array_equal(values[2][:3], [0.0, 0.0, 0.0])
    assert values[3][4] == math.exp(EXP_CLIP)  # clipped, not e^60 (the C library's exp)
    assert np.all(np.isfinite(values[:2]))


def test_programs_in_one_block_do_not_disturb_each_other(kernels):
    rows = edge_rows(kernels)
    programs = [parse(text, NAMES) for text in (*ALGEBRAIC, *TRANSCENDENTAL)]
    together = evaluate_block(kernels, programs, rows)
    for program, value in zip(programs, together, strict=True):
        assert np.array_equal(value, evaluate_block(kernels, [program], rows)[0],
                              equal_nan=True)


def simulate(kernels, text, y0, horizon, *, n_derivatives=0, derivatives=None, inputs=None,
             lags=None, lower=-100.0, upper=100.0, increment=False, continuous=False, dt=1.0,
             alpha=0.0, stop=False, hold=False, active=None, intercept=0.0, slope=1.0):
    """simulate_segments on a layout of the output, its derivatives, inputs and lags."""
    y0 = np.asarray(y0, dtype=np.float64)
    n_segments = y0.size
    exogenous = np.zeros((horizon, 0, n_segments)) if inputs is None else np.asarray(
        inputs, dtype=np.float64)
    y_lags = np.zeros((0, n_segments)) if lags is None else np.asarray(lags, dtype=np.float64)
    derivatives0 = (np.zeros((n_derivatives, n_segments)) if derivatives is None
                    else np.asarray(derivatives, dtype=np.float64))
    n_inputs = exogenous.shape[1]
    input_slots = np.arange(1 + n_derivatives, 1 + n_derivatives + n_inputs, dtype=np.int64)
    lag_slot = 1 + n_derivatives + n_inputs
    n_features = lag_slot + y_lags.shape[0]
    program = parse(text, [f"x{i}" for i in range(n_features)])
    active = np.ones((horizon, n_segments), dtype=np.bool_) if active is None else active
    outputs = np.full((horizon, n_segments), np.nan)
    diverged_at = np.full(n_segments, -1, dtype=np.int64)
    stack = np.empty((kernels.stack_rows(program.size, n_features), kernels.LANES))
    finished = kernels.simulate_segments(
        opcodes(kernels, program), program.constants, program.size, intercept, slope, exogenous,
        y0, y_lags, derivatives0, active, lower, upper, input_slots, lag_slot, n_features,
        increment, continuous, dt, alpha, stop, hold, outputs, diverged_at, stack)
    return finished, outputs, diverged_at


def test_a_continuous_model_steps_by_runge_kutta(kernels):
    # dy/dt = -y from 1 over a period of 0.1: each step multiplies by the method's factor.
    h = 0.1
    factor = 1.0 - h + h**2 / 2 - h**3 / 6 + h**4 / 24
    finished, outputs, _ = simulate(kernels, "-1 * x0", [1.0], 3, continuous=True, dt=h)
    assert finished
    np.testing.assert_allclose(outputs[:, 0], factor ** np.arange(1, 4), rtol=1e-15)


def test_a_continuous_models_speed_is_its_integrated_state(kernels):
    # y'' = 2 from rest: the speed grows by 2 h a step and y by h^2 (exact for Runge-Kutta).
    h = 0.5
    _, outputs, _ = simulate(kernels, "2 + 0 * x0", [0.0], 3, n_derivatives=1,
                             continuous=True, dt=h)
    np.testing.assert_allclose(outputs[:, 0], (h * np.arange(1, 4)) ** 2, rtol=1e-15)


def test_a_segment_that_leaves_the_band_diverges_and_stops_there(kernels):
    finished, outputs, diverged_at = simulate(kernels, "2 * x0", [1.0, -1.0, 0.5], 6,
                                              lower=-10.0, upper=10.0)
    assert finished
    np.testing.assert_array_equal(outputs[:3, :2], [[2.0, -2.0], [4.0, -4.0], [8.0, -8.0]])
    assert np.isnan(outputs[3:, :2]).all()
    np.testing.assert_array_equal(outputs[:, 2], [1.0, 2.0, 4.0, 8.0, np.nan, np.nan])
    np.testing.assert_array_equal(diverged_at, [3, 3, 4])


def test_stop_on_divergence_returns_false(kernels):
    assert not simulate(kernels, "2 * x0", [1.0], 6, lower=-10.0, upper=10.0, stop=True)[0]
    assert simulate(kernels, "2 * x0", [1.0], 3, lower=-10.0, upper=10.0, stop=True)[0]


def test_hold_at_band_holds_the_nearest_edge_and_nan_at_the_lower(kernels):
    finished, outputs, diverged_at = simulate(kernels, "2 * x0", [1.0, -1.0], 5, lower=-10.0,
                                              upper=10.0, hold=True)
    assert finished and np.array_equal(diverged_at, [-1, -1])
    np.testing.assert_array_equal(outputs[:, 0], [2.0, 4.0, 8.0, 10.0, 10.0])
    np.testing.assert_array_equal(outputs[:, 1], [-2.0, -4.0, -8.0, -10.0, -10.0])
    _, held, _ = simulate(kernels, "x0 * 1e300 * 1e300 * 0", [1.0], 2, lower=-10.0,
                          upper=10.0, hold=True)
    np.testing.assert_array_equal(held[:, 0], [-10.0, -10.0])


def test_an_inactive_step_keeps_the_output(kernels):
    active = np.array([[True, False], [False, False], [True, True]])
    _, outputs, _ = simulate(kernels, "x0 + 1", [0.0, 5.0], 3, active=active)
    np.testing.assert_array_equal(outputs, [[1.0, 5.0], [1.0, 5.0], [2.0, 6.0]])


def test_inputs_lags_and_scaling_enter_as_the_layout_says(kernels):
    inputs = np.array([[[1.0]], [[2.0]], [[3.0]], [[4.0]]])
    _, summed, _ = simulate(kernels, "x1", [0.0], 4, inputs=inputs, increment=True)
    np.testing.assert_array_equal(summed[:, 0], [1.0, 3.0, 6.0, 10.0])
    # The second lag of a delayed copy: the output and its two lags rotate.
    _, rotated, _ = simulate(kernels, "x2", [1.0], 6, lags=[[2.0], [3.0]])
    np.testing.assert_array_equal(rotated[:, 0], [3.0, 2.0, 1.0, 3.0, 2.0, 1.0])
    _, scaled, _ = simulate(kernels, "x0", [1.0], 3, intercept=0.5, slope=2.0)
    np.testing.assert_array_equal(scaled[:, 0], [2.5, 5.5, 11.5])


def test_the_derivative_follows_the_speed_filter(kernels):
    dt, alpha, horizon = 0.01, 0.3, 20
    _, outputs, _ = simulate(kernels, "0.01 + 0.001 * x1", [0.0], horizon, n_derivatives=1,
                             derivatives=[[0.2]], increment=True, dt=dt, alpha=alpha)
    y, v, expected = 0.0, 0.2, []
    for _ in range(horizon):
        new = y + (0.01 + 0.001 * v)
        v = alpha * v + (1.0 - alpha) * ((new - y) / dt)
        y = new
        expected.append(y)
    np.testing.assert_array_equal(outputs[:, 0], expected)


@pytest.mark.parametrize(("text", "box", "expected"), [
    ("x0 / x0", ([-2.0, 0.0], [3.0, 0.0]), (1.0, 1.0)),
    ("x0 - x0", ([-2.0, 0.0], [3.0, 0.0]), (0.0, 0.0)),
    ("x0 * x0", ([-2.0, 0.0], [3.0, 0.0]), (0.0, 9.0)),
    ("x1 / x0", ([-2.0, 1.0], [3.0, 2.0]), (-np.inf, np.inf)),
    ("x1 / x0", ([1e-8, 1.0], [2e-8, 2.0]), (1.0, 1.0)),
    ("x1 / x0", ([0.5, 1.0], [2.0, 2.0]), (0.5, 4.0)),
    ("exp(x0)", ([0.0, 0.0], [100.0, 0.0]), (1.0, math.exp(EXP_CLIP))),
    ("log(x0)", ([-1e-8, 0.0], [5e-7, 0.0]), (-np.inf, np.inf)),
    ("log(x0)", ([1e-8, 0.0], [5e-7, 0.0]), (0.0, 0.0)),
    ("sat(x0) + sin(x1)", ([-5.0, -9.0], [0.5, 9.0]), (-2.0, 1.5)),
    ("x0 * 1e300 * 1e300", ([1.0, 0.0], [2.0, 0.0]), (np.inf, np.inf)),
    ("x0 * 1e300 * 1e300 - x1", ([-1.0, 0.0], [2.0, 0.0]), (-np.inf, np.inf)),
])
def test_interval_bounds_are_the_python_rules(kernels, text, box, expected):
    program = parse(text, NAMES)
    lows, highs = (np.array(side, dtype=np.float64) for side in box)
    bounds = kernels.interval_bounds(opcodes(kernels, program), program.constants, lows, highs)
    assert bounds == expected
    assert bounds == output_bounds(program, lows, highs)


def test_interval_bounds_contain_every_output_on_the_box(kernels):
    rng = np.random.default_rng(0)
    lows, highs = np.array([-2.0, 0.5]), np.array([3.0, 4.0])
    samples = feature_rows(rng.uniform(lows, highs, (2000, 2)))
    for text in [*ALGEBRAIC[:2], "x0 * x1 - tanh(x0)", "sqrt(x0) + exp(x1)", "x1 / (x0 + 3)"]:
        program = parse(text, NAMES)
        low, high = kernels.interval_bounds(opcodes(kernels, program), program.constants, lows,
                                            highs)
        values = evaluate(program, samples)
        assert low <= values.min() and values.max() <= high, text
