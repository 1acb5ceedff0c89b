"""The compiled engine against the numpy reference: same outputs within 1e-12, same faults.

numba comes with the test extra; where it is missing (the ``fast`` extra not installed) the
engine must say so by name, and ``engine="auto"`` must fall back to numpy: both are tested
either way.
"""

import ctypes
import ctypes.util
import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from skgp_ehsi import GPRegressor, make_function
from skgp_ehsi.gp import compiled
from skgp_ehsi.gp.evaluate import Evaluator, Tape, feature_rows
from skgp_ehsi.gp.fitness import BUILTIN_METRICS
from skgp_ehsi.gp.init import TerminalSpec, random_tree
from skgp_ehsi.gp.parallel import FitData, ScoreSettings, score_batch
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import BUILTIN_PRIMITIVES, FunctionSet
from skgp_ehsi.gp.program import CONSTANT, Program

ALL = FunctionSet(tuple(BUILTIN_PRIMITIVES.values()))
NAMES = ["x0", "x1", "x2"]


def _inputs(n=700, seed=0):
    """Inputs that reach the protected edges: exact zeros, values below the threshold, large
    values that overflow exp and square, and ordinary ones."""
    rng = np.random.default_rng(seed)
    X = rng.uniform(-3, 3, (n, 3))
    X[::7, 0] = 0.0
    X[1::11, 1] = 1e-8 * rng.standard_normal(X[1::11, 1].shape)
    X[2::13, 2] = rng.choice([-1e200, 1e200, 400.0, -400.0], X[2::13, 2].shape)
    return X


TRANSCENDENTAL = ("tanh", "exp", "log", "sin", "cos", "sqrt")


class _CLibraryNumpy:
    """numpy, but with the C library's exp, log, sin and cos: the functions the compiled engine
    calls. numpy builds may use kernels of their own that differ by some ulp (numpy 1.24 on
    an AVX-512 CPU: exp(50) and log(e) one ulp off), so the numpy engine's outputs are
    compared with the compiled ones on the functions both engines document."""

    def __init__(self):
        library = ctypes.CDLL(ctypes.util.find_library("m"))
        for name in ("exp", "log", "sin", "cos"):
            function = getattr(library, name)
            function.restype, function.argtypes = ctypes.c_double, [ctypes.c_double]
            setattr(self, name, self._elementwise(np.frompyfunc(function, 1, 1)))

    @staticmethod
    def _elementwise(ufunc):
        def apply(x, out=None, **_):
            result = np.asarray(ufunc(np.asarray(x, dtype=np.float64)), dtype=np.float64)
            if out is None:
                return result if result.ndim else float(result)
            out[...] = result
            return out
        return apply

    def __getattr__(self, name):
        return getattr(np, name)


@pytest.fixture
def c_library_reference(monkeypatch):
    """The numpy engine (evaluator, tape and primitives) on the C library's functions."""
    replacement = _CLibraryNumpy()
    # From sys.modules: skgp_ehsi.gp exports a function named evaluate.
    for module in ("skgp_ehsi.gp.evaluate", "skgp_ehsi.gp.primitives"):
        monkeypatch.setattr(sys.modules[module], "np", replacement)
    # sin and cos are numpy's ufuncs themselves, which the evaluator runs as its kernels.
    ufuncs = {np.sin: replacement.sin, np.cos: replacement.cos}
    table = Evaluator._table

    def c_library_table(self, function_set):
        return [(arity, ufuncs.get(kernel, kernel), ufuncs.get(function, function))
                for arity, kernel, function in table(self, function_set)]

    monkeypatch.setattr(Evaluator, "_table", c_library_table)


def _nudged(program, rng):
    """``program`` with each transcendental node's result scaled by its own 1 +- 4 ulp."""
    def nudge(function, factor):
        return lambda *args: function(*args) * factor

    primitives = list(program.function_set.primitives)
    codes = program.codes.copy()
    for i, code in enumerate(program.codes.tolist()):
        if code >= 0 and primitives[code].name in TRANSCENDENTAL:
            factor = 1 + rng.choice([-8.9e-16, 8.9e-16])
            primitives.append(dataclasses.replace(
                primitives[code], name=f"{primitives[code].name}_{i}",
                function=nudge(primitives[code].function, factor)))
            codes[i] = len(primitives) - 1
    return Program(codes, program.constants, FunctionSet(tuple(primitives)))


def _agree(reference, value, program=None, rows=None):
    """Same faults; finite values within 1e-12 relative, or, where the program amplifies the
    last bits of a transcendental result (``log(tanh(x))`` with ``tanh(x)`` near 1), within
    ten times what changes of 4 ulp in those results (each node its own) do to the numpy
    engine's output."""
    finite = np.isfinite(reference)
    assert np.array_equal(finite, np.isfinite(value))
    assert np.array_equal(np.isnan(reference), np.isnan(value))
    assert np.array_equal(reference[~finite & ~np.isnan(reference)],
                          value[~finite & ~np.isnan(reference)])  # the same infinities
    difference = np.abs(value[finite] - reference[finite])
    close = difference <= 1e-12 * np.abs(reference[finite]) + 1e-300
    if close.all():
        return 0
    assert program is not None, (difference.max(), reference[finite][~close][:3])
    spread = np.zeros_like(difference)
    rng = np.random.default_rng(0)
    for _ in range(8):
        with np.errstate(all="ignore"):
            nudged = Evaluator(rows).output(_nudged(program, rng))
        spread = np.maximum(spread, np.abs(nudged[finite] - reference[finite]))
    assert np.all(close | (difference <= 10 * spread)), (
        program.to_infix(NAMES), difference[~close].max(), spread[~close].max())
    return 1


@pytest.mark.needs_numba
def test_the_kernels_share_the_opcodes_and_load_from_numbas_cache_in_a_new_process(tmp_path):
    from skgp_ehsi.gp import _kernels

    assert tuple(compiled._OPCODES) == _kernels.OPCODE_NAMES
    assert compiled._LANES == _kernels.LANES
    script = (
        "import numpy as np\n"
        "from skgp_ehsi.gp import compiled\n"
        "from skgp_ehsi.gp.parse import parse\n"
        "rows = np.linspace(-1, 1, 7)[None, :]\n"
        "compiled.CompiledEvaluator(rows).output(parse('tanh(x0) * x0', ['x0']))\n"
        "stats = compiled._kernels()[0].stats\n"
        "print(len(stats.cache_hits), len(stats.cache_misses))\n")
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    runs = [subprocess.run([sys.executable, "-c", script], env=environment, check=True,
                           capture_output=True, text=True).stdout.split() for _ in range(2)]
    # The first process compiles and saves; the second must load (a closure never does).
    assert runs == [["0", "1"], ["1", "0"]], runs


@pytest.mark.needs_numba
def test_tanh_is_within_two_ulp_of_numpys_everywhere():
    rng = np.random.default_rng(1)
    grid = np.concatenate([
        rng.uniform(-3, 3, 100_000), rng.uniform(-30, 30, 100_000),
        rng.uniform(-0.7, 0.7, 100_000), np.logspace(-320, 3, 20_000),
        -np.logspace(-320, 3, 20_000),
        [0.0, -0.0, np.inf, -np.inf, np.nan, 0.625, -0.625, np.nextafter(0.625, 0), 19.5,
         np.nextafter(19.5, 0), 5e-324, 1e308, -1e308],
    ])
    rows = grid[None, :]
    program = parse("tanh(x0)", ["x0"])
    value = compiled.CompiledEvaluator(rows).output(program)
    reference = np.tanh(grid)
    assert np.array_equal(np.isnan(value), np.isnan(reference))
    finite = ~np.isnan(reference)
    relative = np.abs(value[finite] - reference[finite]) / np.maximum(
        np.abs(reference[finite]), 1e-300)
    assert relative.max() <= 5e-16, relative.max()  # measured 4.0e-16 (1.8 ulp)
    assert np.array_equal(np.signbit(value[finite]), np.signbit(reference[finite]))


@pytest.mark.needs_numba
@pytest.mark.parametrize("seed", range(40))
def test_random_programs_agree_with_the_numpy_engine(seed, c_library_reference):
    rng = np.random.default_rng(seed)
    rows = feature_rows(_inputs(seed=seed))
    programs = [random_tree(rng, int(rng.integers(2, 8)), "grow", ALL,
                            TerminalSpec(3, (-3.0, 3.0))) for _ in range(25)]
    values = compiled.CompiledEvaluator(rows).outputs_into(
        programs, np.empty((len(programs), rows.shape[1])))
    evaluator = Evaluator(rows)
    amplified = 0
    for program, value in zip(programs, values, strict=True):
        with np.errstate(all="ignore"):
            reference = evaluator.output(program)
        amplified += _agree(reference, value, program, rows)
    # Measured over seeds 0-39 here: 4 of 1,000 programs amplify the last bits.
    assert amplified <= 3, amplified


@pytest.mark.needs_numba
def test_every_primitive_at_its_edges(c_library_reference):
    edges = np.array([0.0, -0.0, 1e-7, -1e-7, 1e-6, -1e-6, 49.9, 50.0, 50.1, 710.0, -710.0,
                      1e300, -1e300, np.inf, -np.inf, np.nan, 3.0, -3.0])
    rows = np.vstack([edges, edges[::-1]])
    evaluator = Evaluator(rows)
    engine = compiled.CompiledEvaluator(rows)
    for primitive in BUILTIN_PRIMITIVES.values():
        text = f"{primitive.name}(x0, x1)" if primitive.arity == 2 else f"{primitive.name}(x0)"
        program = parse(text, ["x0", "x1"], ALL)
        with np.errstate(all="ignore"):
            reference = evaluator.output(program)
        _agree(reference, engine.output(program))


@pytest.mark.needs_numba
def test_scores_agree_and_custom_primitives_stay_with_numpy():
    X = _inputs(400)
    y = X[:, 0] * X[:, 1] + np.tanh(X[:, 2])
    data = FitData(feature_rows(X), y, np.ones_like(y))
    cube = make_function(lambda a: a * a * a, "cube", 1)
    mixed = FunctionSet((*ALL.primitives, cube))
    rng = np.random.default_rng(3)
    programs = [random_tree(rng, 5, "grow", ALL, TerminalSpec(3, (-3.0, 3.0)))
                for _ in range(60)]
    programs.append(parse("cube(x0) + x1", NAMES, mixed))
    assert not compiled.compilable(mixed)
    scores = {engine: score_batch(programs, data, ScoreSettings(BUILTIN_METRICS["sse"], True,
                                                                10, engine), False)
              for engine in ("numpy", "compiled")}
    for (_, loss_n, *_), (_, loss_c, *_) in zip(*scores.values(), strict=True):
        assert (np.isinf(loss_n) and np.isinf(loss_c)) or np.isclose(loss_c, loss_n,
                                                                     rtol=1e-9, atol=1e-12)
    assert scores["numpy"][-1][1:] == scores["compiled"][-1][1:]  # the numpy path, exactly


@pytest.mark.needs_numba
def test_the_opcode_tables_follow_each_function_set_and_refuse_a_custom_one():
    # Kept per function set object: two sets that order the same primitives differently must
    # each get their own table, and a custom primitive is refused by name, not miscompiled.
    X = _inputs(50)
    forward = FunctionSet.from_names(["add", "mul", "tanh"])
    backward = FunctionSet.from_names(["tanh", "mul", "add"])
    engine = compiled.CompiledEvaluator(feature_rows(X))
    for function_set in (forward, backward, forward):
        program = parse("tanh(x0) * x1 + x2", NAMES, function_set)
        np.testing.assert_allclose(engine.output(program),  # tanh within 2 ulp of numpy's
                                   np.tanh(X[:, 0]) * X[:, 1] + X[:, 2], rtol=1e-12)
    mixed = FunctionSet((*forward.primitives, make_function(lambda a: a * a * a, "cube", 1)))
    with pytest.raises(ValueError, match="built-in primitives only"):
        engine.output(parse("cube(x0)", NAMES, mixed))


@pytest.mark.needs_numba
def test_a_compiled_fit_is_reproducible_for_any_n_jobs(monkeypatch):
    from skgp_ehsi.gp import parallel

    monkeypatch.setattr(parallel, "MIN_PARALLEL_WORK", 0)  # make the workers score
    X = _inputs(500)
    y = X[:, 0] * X[:, 1] + np.tanh(X[:, 2])
    fits = [GPRegressor(population_size=60, generations=4, random_state=5, engine="compiled",
                        n_jobs=n_jobs).fit(X, y) for n_jobs in (1, 2)]
    assert fits[0].expression_ == fits[1].expression_
    assert fits[0].best_error_ == fits[1].best_error_


def test_without_numba_the_engine_is_named_and_auto_falls_back(monkeypatch):
    monkeypatch.setattr(compiled, "is_available", lambda: False)
    X = _inputs(100)
    y = X[:, 0] + X[:, 1]
    with pytest.raises(ImportError, match=r'pip install "skgp_ehsi\[fast\]"'):
        GPRegressor(population_size=20, generations=2, engine="compiled").fit(X, y)
    auto = GPRegressor(population_size=20, generations=2, random_state=0, engine="auto")
    reference = GPRegressor(population_size=20, generations=2, random_state=0)
    assert auto.fit(X, y).expression_ == reference.fit(X, y).expression_


# -- the compiled stepping loop -------------------------------------------------------------------


def _simulation_problem(output_lags, input_lags, n_derivatives, increment, seed=0):
    from skgp_ehsi.dynamics import filter_coefficient, speed_step
    from skgp_ehsi.gp.simulation import SimulationLayout, Trajectory, make_simulation_data

    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, 40), 10)
    y = np.convolve(u, [0.0, 0.3, 0.2, 0.1])[: u.size] + 0.01 * rng.standard_normal(u.size)
    dt = 0.01
    derivatives = np.vstack([np.gradient(y, dt)] * n_derivatives) if n_derivatives else (
        np.empty((0, y.size)))
    layout = SimulationLayout(n_inputs=1, output_lags=output_lags, input_lags=input_lags,
                              n_derivatives=n_derivatives, sampling_period=dt,
                              alpha=filter_coefficient(dt, 0.02),
                              derivative_step=speed_step if n_derivatives else None,
                              increment=increment)
    trajectory = Trajectory(y, derivatives, u[None, :])
    return layout, make_simulation_data([trajectory], layout, 12)


@pytest.mark.needs_numba
@pytest.mark.parametrize(("output_lags", "input_lags", "n_derivatives", "increment"), [
    (0, 0, 1, True), (2, 1, 1, True), (1, 2, 0, False), (0, 0, 2, True)])
def test_the_compiled_simulation_steps_as_the_numpy_one(output_lags, input_lags,
                                                        n_derivatives, increment):
    from skgp_ehsi.gp.simulation import simulate

    layout, data = _simulation_problem(output_lags, input_lags, n_derivatives, increment)
    rng = np.random.default_rng(7)
    # Without tanh the two loops do the same IEEE operations in the same order: the same bits,
    # every step, every divergence. (With tanh, its last bit is amplified by the dynamics.)
    functions = FunctionSet.from_names(["add", "sub", "mul", "div"])
    compared = diverged = held = 0
    for _ in range(60):
        program = random_tree(rng, int(rng.integers(2, 5)), "grow", functions,
                              TerminalSpec(layout.n_features, (-1.0, 1.0)))
        for stop, hold in ((True, False), (False, False), (False, True)):
            scale = (0.01, 0.3) if increment else (0.0, 1.0)
            modes = {"stop_on_divergence": stop, "hold_at_band": hold}
            reference = simulate(program, *scale, data, **modes)
            value = simulate(program, *scale, data, **modes, engine="compiled")
            if hold:
                held += bool(np.isin(reference[0], [data.lower, data.upper]).any())
            if reference is None:
                assert value is None
                diverged += 1
                continue
            compared += 1
            np.testing.assert_array_equal(value[1], reference[1])  # the same divergences
            np.testing.assert_array_equal(value[0], reference[0])
    assert compared > 30 and diverged > 0 and held > 0, (compared, diverged, held)


def _same_bounds(program, lows, highs):
    from skgp_ehsi.gp.intervals import output_bounds

    reference = output_bounds(program, lows, highs)
    value = compiled.output_bounds(program, lows, highs)
    # Bit for bit, infinities and signed zeros included.
    assert np.array_equal(np.array(value), np.array(reference)), (str(program), value,
                                                                  reference)
    assert np.array_equal(np.signbit(value), np.signbit(reference)), str(program)
    return reference


@pytest.mark.needs_numba
@pytest.mark.parametrize("seed", range(20))
def test_compiled_interval_bounds_are_the_pythons_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    # Boxes of every kind: wide, narrow, through zero, inside the protected band, huge.
    centres = rng.choice([0.0, 1e-7, 2.0, -3.0, 1e150], size=3)
    widths = rng.choice([0.0, 1e-8, 0.5, 4.0, 1e200], size=3)
    lows, highs = centres - widths, centres + widths
    unbounded = 0
    for _ in range(50):
        program = random_tree(rng, int(rng.integers(1, 8)), "grow", ALL,
                              TerminalSpec(3, (-3.0, 3.0)))
        if rng.random() < 0.3:  # x * x, x - x, x / x of one subtree: the same-argument rules
            name = rng.choice(["mul", "sub", "div", "add"])
            program = parse(f"{name}({program}, {program})", ["x0", "x1", "x2"], ALL)
        low, high = _same_bounds(program, lows, highs)
        unbounded += not (np.isfinite(low) and np.isfinite(high))
    assert unbounded < 50  # the boxes do not leave every program unbounded


@pytest.mark.needs_numba
def test_compiled_interval_bounds_at_the_edges_of_every_primitive():
    edges = [0.0, -0.0, 1e-7, -1e-7, 1e-6, -1e-6, 49.9, 50.0, 710.0, -710.0, 1e300, -1e300,
             5e-324, 3.0, -3.0]
    for primitive in BUILTIN_PRIMITIVES.values():
        text = f"{primitive.name}(x0, x1)" if primitive.arity == 2 else f"{primitive.name}(x0)"
        program = parse(text, ["x0", "x1"], ALL)
        for low in edges:
            for high in edges:
                if low <= high:
                    _same_bounds(program, np.array([low, -high]), np.array([high, -low]))


@pytest.mark.needs_numba
def test_the_compiled_input_box_admits_what_the_numpy_one_admits():
    from skgp_ehsi.gp.pareto import InputBox

    rows = np.array([[-1.0, 2.0], [0.5, 3.0]])
    boxes = {engine: InputBox.of_rows(rows, engine) for engine in ("numpy", "compiled")}
    cube = make_function(lambda a: a * a * a, "cube", 1)
    mixed = FunctionSet((*ALL.primitives, cube))
    texts = ["x1 / x0", "x0 / x1", "log(x0)", "log(x1) + tanh(x0 * 1e300 * 1e300)",
             "x0 / x0", "cube(x1 / x0)"]  # the last: a custom primitive, bounds unknown
    for text in texts:
        program = parse(text, ["x0", "x1"], mixed)
        admitted = {engine: box.admits(program) for engine, box in boxes.items()}
        assert admitted["numpy"] == admitted["compiled"], text
    assert [boxes["compiled"].admits(parse(t, ["x0", "x1"], mixed)) for t in texts] == [
        False, True, False, False, True, True]


ALGEBRAIC = FunctionSet(tuple(BUILTIN_PRIMITIVES[name] for name in (
    "add", "sub", "mul", "div", "inv", "neg", "square", "sqrt", "abs", "sat", "deadzone")))


def _tapes(program, rows, rng):
    """The numpy and the compiled tape, both moved to the same nudged constants."""
    constants = program.constants[program.codes == CONSTANT]
    constants = constants * (1 + 0.1 * rng.standard_normal(constants.size))
    with np.errstate(all="ignore"):
        numpy_tape, compiled_tape = Tape(program, Evaluator(rows)), compiled.CompiledTape(
            program, rows)
        reference = np.broadcast_to(numpy_tape.forward(constants), (rows.shape[1],))
        value = compiled_tape.forward(constants).copy()
        return (reference, value, numpy_tape.jacobian(), compiled_tape.jacobian(),
                program.with_constants(constants))


@pytest.mark.needs_numba
@pytest.mark.parametrize("seed", range(20))
def test_the_compiled_tape_is_the_numpy_one_bit_for_bit_without_transcendentals(seed):
    """IEEE arithmetic and the protected rules, at the edges of _inputs: the same bits."""
    rng = np.random.default_rng(seed)
    rows = feature_rows(_inputs(seed=seed))
    for _ in range(25):
        program = random_tree(rng, int(rng.integers(2, 8)), "grow", ALGEBRAIC,
                              TerminalSpec(3, (-3.0, 3.0)))
        reference, value, numpy_rows, compiled_rows, _ = _tapes(program, rows, rng)
        for expected, got in ((reference, value), (numpy_rows, compiled_rows)):
            assert np.array_equal(expected, got, equal_nan=True)
            numbers = ~np.isnan(expected)  # a NaN's sign bit carries no meaning
            assert np.array_equal(np.signbit(expected[numbers]), np.signbit(got[numbers]))


@pytest.mark.needs_numba
@pytest.mark.parametrize("seed", range(20))
@pytest.mark.parametrize("edges", [False, True])
def test_the_compiled_tape_evaluates_as_the_compiled_engine_and_differentiates_as_numpy(
        seed, edges, c_library_reference):
    """Every primitive: the outputs are the compiled evaluator's bits; the derivatives agree
    with the numpy tape's on which are finite and within 1e-9 relative, or 1e-12 of their row's
    largest where a saturated tanh (1 - tanh(x)^2 near 0) amplifies its last bits. Measured on
    seeds 0-39 here: no program outside these bounds."""
    rng = np.random.default_rng(seed)
    rows = feature_rows(_inputs(seed=seed) if edges else rng.uniform(-3, 3, (300, 3)))
    for _ in range(25):
        program = random_tree(rng, int(rng.integers(2, 8)), "grow", ALL,
                              TerminalSpec(3, (-3.0, 3.0)))
        _, value, numpy_rows, compiled_rows, moved = _tapes(program, rows, rng)
        evaluated = compiled.CompiledEvaluator(rows).output(moved)
        assert np.array_equal(value, evaluated, equal_nan=True)
        finite = np.isfinite(numpy_rows)
        assert np.array_equal(finite, np.isfinite(compiled_rows))
        scale = np.max(np.where(finite, np.abs(numpy_rows), 0.0), axis=1, keepdims=True)
        with np.errstate(invalid="ignore"):
            close = (np.abs(numpy_rows - compiled_rows)
                     <= 1e-9 * np.abs(numpy_rows) + 1e-12 * scale)
        assert close[finite].all(), program.to_infix(NAMES)


class _TapeView:
    """The compiled tape's passes behind the numpy tape's interface."""

    analytic = True

    def __init__(self, tape):
        self.forward, self.jacobian = tape.forward, tape.jacobian


def _sse(program, rows, y, weights, theta, scaling):
    a, b, constants = (*theta[:2], theta[2:]) if scaling else (0.0, 1.0, theta)
    output = compiled.CompiledTape(program, rows).forward(constants)
    return np.sum(weights * (a + b * output - y) ** 2)


@pytest.mark.needs_numba
def test_the_compiled_constant_fit_follows_the_numpy_solver():
    """The compiled Levenberg-Marquardt against the numpy one on the same (compiled) residual,
    over 20 seeds x 25 random programs x with and without scaling, from constants 30 % off,
    with random sample weights. Their sums run in another order, so a step can be taken by
    one and refused by the other on ill-conditioned programs: measured here, 718 of 724 fits
    give the same parameters within 1e-7; over all fits the ratio of the two final costs runs
    from 2.5e-10 to 1.76, three of them outside 1/1.5 to 1.5."""
    from skgp_ehsi.gp import constants, lsq

    same = total = 0
    ratios = []  # the compiled fit's cost over the numpy one's
    for seed in range(20):
        rng = np.random.default_rng(seed)
        rows = feature_rows(rng.uniform(-3, 3, (300, 3)))
        for _ in range(25):
            program = random_tree(rng, int(rng.integers(2, 8)), "grow", ALL,
                                  TerminalSpec(3, (-3.0, 3.0)))
            truth = compiled.CompiledEvaluator(rows).output(program)
            if program.n_constants == 0 or not np.all(np.isfinite(truth)):
                continue
            y = truth + 0.01 * rng.standard_normal(truth.size)
            weights = rng.uniform(0.5, 2.0, y.size)
            off = program.constants[program.codes == CONSTANT] * (
                1 + 0.3 * rng.standard_normal(program.n_constants))
            for scaling in (True, False):
                start = np.concatenate([[0.0, 1.0], off]) if scaling else off
                with np.errstate(all="ignore"):
                    reference = constants._fit_on_tape(
                        _TapeView(compiled.CompiledTape(program, rows)), y, np.sqrt(weights),
                        start, scaling, 20)
                    fitted = compiled.CompiledTape(program, rows).fit(
                        y, np.sqrt(weights), start, scaling, 20, lsq.INITIAL_DAMPING,
                        constants._RELATIVE_TOLERANCE)
                    costs = [_sse(program, rows, y, weights, theta, scaling)
                             for theta in (reference, fitted, start)]
                total += 1
                same += np.allclose(reference, fitted, rtol=1e-7, atol=1e-9, equal_nan=True)
                assert costs[1] <= costs[2] or not np.isfinite(costs[2])
                ratios.append(costs[1] / costs[0] if costs[0] > 0 else 1.0)
    assert total > 600 and same >= 0.97 * total, (same, total)
    assert np.mean(np.abs(np.log(ratios)) <= np.log(1.5)) >= 0.99
