import numpy as np
import pytest

from skgp_ehsi.dynamics import filter_coefficient
from skgp_ehsi.experiment._refine import RefinementProblem, refine_program
from skgp_ehsi.gp.evaluate import evaluate
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet

NAMES = ["x1", "x2", "x3"]
FUNCTIONS = FunctionSet.from_names(("add", "sub", "mul", "tanh"))
DT = 0.01
ALPHA = filter_coefficient(DT, 0.02)
TRUE = "-0.0002 + -0.0001 * x1 + 0.005 * x2 + 0.0006 * x3 + -0.00005 * tanh(200 * x2)"
# The compiled engine is in the test extra, so both engines run in CI.
ENGINES = pytest.mark.parametrize(
    "engine", ["numpy", pytest.param("compiled", marks=pytest.mark.needs_numba)])


def simulate_plant(text, command):
    """Positions and filtered speeds of an increment model driven by ``command``."""
    program = parse(text, NAMES, FUNCTIONS)
    p, v = np.zeros(command.size), np.zeros(command.size)
    for k in range(command.size - 1):
        step = evaluate(program, np.array([[p[k]], [v[k]], [command[k]]]))[0]
        p[k + 1] = p[k] + step
        v[k + 1] = ALPHA * v[k] + (1 - ALPHA) * step / DT
    return p, v


@pytest.fixture(scope="module")
def record():
    rng = np.random.default_rng(0)
    command = np.repeat(rng.uniform(-4, 4, 40), 15)
    position, speed = simulate_plant(TRUE, command)
    return position, speed, command


@pytest.mark.parametrize("horizon", [599, 37])
def test_numpy_runs_every_parameter_vector_as_alone(record, horizon):
    position, speed, command = record
    problem = RefinementProblem(position, speed, command, DT, ALPHA, horizon, "numpy")
    program = parse(TRUE, NAMES, FUNCTIONS)
    theta = program.constants[program.codes == -1]
    thetas = np.array([theta, 1.3 * theta, 50 * theta])
    together = problem.simulate(program, thetas)
    for k, vector in enumerate(thetas):
        np.testing.assert_array_equal(together[k], problem.simulate(program, vector)[0])


@ENGINES
def test_free_run_horizon_reproduces_the_plant(record, engine):
    position, speed, command = record
    problem = RefinementProblem(position, speed, command, DT, ALPHA, position.size, engine)
    assert problem.starts.tolist() == [0]
    program = parse(TRUE, NAMES, FUNCTIONS)
    assert problem.rms(program) < 1e-12


@ENGINES
def test_refinement_recovers_perturbed_constants(record, engine):
    position, speed, command = record
    problem = RefinementProblem(position, speed, command, DT, ALPHA, position.size, engine)
    wrong = parse(TRUE.replace("0.005 * x2", "0.004 * x2").replace("0.0006", "0.0005"),
                  NAMES, FUNCTIONS)
    before = problem.rms(wrong)
    fitted = refine_program(wrong, problem, max_nfev=40)
    assert problem.rms(fitted) < 1e-3 * before
    assert fitted.size == wrong.size


@ENGINES
def test_diverging_constants_stay_finite_and_are_held_at_the_band(record, engine):
    position, speed, command = record
    problem = RefinementProblem(position, speed, command, DT, ALPHA, 100, engine)
    program = parse("0.5 * x1 + 0.001 * x3", NAMES, FUNCTIONS)
    simulated = problem.simulate(program, np.array([[0.5, 0.001], [5.0, 0.001]]))
    assert simulated.shape == (2, problem.starts.size, 100)
    assert np.all(np.isfinite(simulated))
    assert simulated.max() <= problem.band[1] and simulated.min() >= problem.band[0]


@ENGINES
def test_program_without_constants_is_returned_unchanged(record, engine):
    position, speed, command = record
    problem = RefinementProblem(position, speed, command, DT, ALPHA, 50, engine)
    program = parse("x2 * x3", NAMES, FUNCTIONS)
    assert refine_program(program, problem) is program


@pytest.mark.needs_numba
@pytest.mark.parametrize("horizon", [599, 100, 37])
def test_both_engines_simulate_the_same_trajectories(record, horizon):
    position, speed, command = record
    program = parse(TRUE, NAMES, FUNCTIONS)
    theta = program.constants[program.codes == -1]
    # The true constants, a perturbation, and constants far enough off to leave the band.
    thetas = np.array([theta, 1.3 * theta, 50 * theta])
    numpy_run, compiled_run = (
        RefinementProblem(position, speed, command, DT, ALPHA, horizon, engine).simulate(
            program, thetas)
        for engine in ("numpy", "compiled")
    )
    assert compiled_run.shape == numpy_run.shape == (3, 599 // horizon, horizon)
    scale = np.max(np.abs(numpy_run))
    assert np.max(np.abs(compiled_run - numpy_run)) <= 1e-12 * scale


def test_an_unknown_engine_is_named(record):
    position, speed, command = record
    with pytest.raises(ValueError, match="engine must be"):
        RefinementProblem(position, speed, command, DT, ALPHA, 50, "fast")


@pytest.mark.needs_numba
def test_the_compiled_engine_refuses_a_custom_primitive_and_auto_falls_back(record):
    from skgp_ehsi.gp.primitives import make_function

    position, speed, command = record
    halve = make_function(lambda a: 0.5 * a, "halve", 1)
    functions = FunctionSet((*FUNCTIONS.primitives, halve))
    program = parse("0.001 * halve(x3) + 0.5 * x2 * 0.01", NAMES, functions)
    theta = program.constants[program.codes == -1][None, :]
    with pytest.raises(ValueError, match="built-in primitives only"):
        RefinementProblem(position, speed, command, DT, ALPHA, 50, "compiled").simulate(
            program, theta)
    fallback = RefinementProblem(position, speed, command, DT, ALPHA, 50, "auto")
    reference = RefinementProblem(position, speed, command, DT, ALPHA, 50, "numpy")
    np.testing.assert_array_equal(fallback.simulate(program, theta),
                                  reference.simulate(program, theta))
