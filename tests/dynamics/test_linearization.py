"""Linearisation of identified models: poles and gains of known plants, and the round trip of
the state space to the model's own free run."""

import warnings

import numpy as np
import pytest
from scipy import signal

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi.dynamics.linearization import equilibria, linearize, state_update
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.simulation import SimulationLayout

FS = FunctionSet.from_names(["add", "sub", "mul", "div", "tanh"])
LINEAR = dict(population_size=30, generations=3, speed=None, function_set=("add", "mul"),
              random_state=0)


def _second_order(seed=0, n=600):
    """``y[k+1] = 1.5 y[k] - 0.7 y[k-1] + 0.2 u[k] + 0.1 u[k-1]``: poles ``0.75 +- 0.37j``,
    static gain ``0.3 / 0.2 = 1.5``."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, n // 20), 20)
    y = np.zeros(n)
    for k in range(1, n - 1):
        y[k + 1] = 1.5 * y[k] - 0.7 * y[k - 1] + 0.2 * u[k] + 0.1 * u[k - 1]
    return u[:, None], y


def test_a_first_order_plant_gives_its_pole_and_gain(first_order_plant):
    # y[k+1] = 0.9 y[k] + 0.1 tanh(u[k]) around u = 0: pole 0.9, gain d(tanh)/du = 1.
    u, y = first_order_plant(0, 40)
    model = GPSystemIdentifier(output_lags=0, input_lags=0, **dict(
        LINEAR, function_set=("add", "mul", "tanh"), generations=15, population_size=100)
    ).fit(u, y)
    linear = model.linearize(0.0)
    assert linear.is_equilibrium and linear.is_stable
    assert linear.poles[0] == pytest.approx(0.9, rel=1e-6), model.expression_
    assert linear.static_gain[0] == pytest.approx(1.0, rel=1e-6), model.expression_
    assert linear.state_names == ["y"] and linear.input_names == ["u0"]
    # A first-order lag 0.1 / (z - 0.9) at dt = 1: |G| = 1/sqrt(2) where
    # |e^{jw} - 0.9| = 0.1 sqrt(2), i.e. cos(w) = (1 + 0.81 - 0.02) / 1.8.
    assert linear.bandwidth() == pytest.approx(np.arccos(1.79 / 1.8), rel=1e-5)


def test_the_lags_of_a_second_order_plant_give_its_poles_and_gain():
    u, y = _second_order()
    model = GPSystemIdentifier(output_lags=1, input_lags=1, **LINEAR).fit(u, y)
    linear = model.linearize(0.25)
    assert linear.state_names == ["y", "y_lag1", "u0_lag1"]
    expected = np.roots([1.0, -1.5, 0.7])
    nonzero = linear.poles[np.abs(linear.poles) > 1e-9]  # the input lag adds a pole at 0
    np.testing.assert_allclose(np.sort_complex(nonzero), np.sort_complex(expected), rtol=1e-6)
    assert linear.static_gain[0] == pytest.approx(1.5, rel=1e-6)
    assert linear.output == pytest.approx(0.25 * 1.5, rel=1e-6)  # the equilibrium
    table = linear.pole_table()
    # z = 0.75 +- 0.371j: s = ln|z| + i arg z = -0.1783 +- 0.4596j (dt = 1), so a time
    # constant of 5.607 samples and a damping of 0.362; the delay's pole at 0 has neither.
    s_pole = np.log(expected[0])
    np.testing.assert_allclose(table["time_constant"].iloc[:2], -1 / s_pole.real, rtol=1e-6)
    np.testing.assert_allclose(table["damping"].iloc[:2], -s_pole.real / abs(s_pole), rtol=1e-6)
    assert np.isnan(table["time_constant"].iloc[2])


@pytest.mark.parametrize("speed", [None, "derived"])
def test_the_state_space_steps_as_the_models_free_run_on_small_inputs(
        speed, first_order_plant, nonlinear_model):
    # A nonlinear model, with the speed filter and lags in the state: the linear response to
    # a small input step around an equilibrium matches the model's own free run to second
    # order in the step.
    model = nonlinear_model(first_order_plant(1, 30, gain=2.0), speed, 1, 2, 6)
    u0 = 0.2
    linear = model.linearize(u0)
    assert linear.is_equilibrium
    step = 1e-4
    n = 80
    command = np.full((n, 1), u0)
    command[5:] += step
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no divergence
        free_run = model.predict(command, initial_output=np.full(model.max_lag_ + 1,
                                                                 linear.output))
    _, response, _ = signal.dlsim(linear.to_dlti(), command[:, 0] - u0,
                                  x0=np.zeros(linear.A.shape[0]))
    deviation = free_run - linear.output
    scale = np.max(np.abs(response))
    assert scale > 0, model.expression_
    # Both take the input at row k into the output at row k + 1; the first max_lag_ + 1 rows
    # of the free run are its initial state.
    start = model.max_lag_ + 1
    np.testing.assert_allclose(deviation[start:], response[start:, 0], rtol=0,
                               atol=1e-3 * scale)


def test_python_control_gets_the_same_system_with_names():
    control = pytest.importorskip(
        "control", reason="python-control is the optional extra 'control' (in the test extra)")
    u, y = _second_order()
    linear = GPSystemIdentifier(output_lags=1, input_lags=1, **LINEAR).fit(u, y).linearize(0.0)
    system = linear.to_control()
    assert system.dt == linear.dt and system.state_labels == linear.state_names
    inputs = np.r_[np.zeros(3), np.ones(30)] * 1e-3
    response = control.forced_response(system, U=inputs).outputs
    _, expected, _ = signal.dlsim(linear.to_dlti(), inputs)
    np.testing.assert_allclose(response, expected[:, 0], rtol=1e-12, atol=1e-15)


def test_equilibria_of_a_bistable_model_are_all_found_and_the_choice_is_asked_for():
    # y[k+1] = y[k] + 0.1 (u + y - y^3): three equilibria at u = 0 (-1, 0, 1), two stable.
    layout = SimulationLayout(n_inputs=1)
    program = parse("0.1 * (x1 + x0 - x0 * x0 * x0)", ["x0", "x1"], FS)
    found = equilibria(program, layout, [0.0], (-3.0, 3.0))
    np.testing.assert_allclose(found, [-1.0, 0.0, 1.0], atol=1e-12)
    poles = [linearize(program, layout, [0.0], y, ["y", "u"]).poles[0] for y in found]
    np.testing.assert_allclose(poles, [0.8, 1.1, 0.8], rtol=1e-12)


def _continuous(n_derivatives=1, output_lags=0, input_lags=0, dt=0.02):
    return SimulationLayout(n_inputs=1, n_derivatives=n_derivatives, output_lags=output_lags,
                            input_lags=input_lags, sampling_period=dt, increment=False,
                            continuous=True)


def test_a_linear_continuous_time_model_gives_the_runge_kutta_polynomials():
    # y'' = -25 y - 4 y' + 10 u: the fourth-order step of x' = J x + G u is
    # A = I + M + M^2/2 + M^3/6 + M^4/24 and B = dt (I + M/2 + M^2/6 + M^3/24) G, M = dt J.
    dt = 0.02
    program = parse("-25 * x0 + -4 * x1 + 10 * x2", ["x0", "x1", "x2"], FS)
    linear = linearize(program, _continuous(dt=dt), [0.5], 0.2, ["y", "y_speed", "u0"])
    M = dt * np.array([[0.0, 1.0], [-25.0, -4.0]])
    powers = [np.linalg.matrix_power(M, k) for k in range(5)]
    np.testing.assert_allclose(linear.A, powers[0] + powers[1] + powers[2] / 2
                               + powers[3] / 6 + powers[4] / 24, rtol=0, atol=1e-15)
    np.testing.assert_allclose(
        linear.B, dt * (powers[0] + powers[1] / 2 + powers[2] / 6 + powers[3] / 24)
        @ np.array([[0.0], [10.0]]), rtol=1e-14, atol=1e-16)
    assert linear.is_equilibrium and linear.state_names == ["y", "y_speed"]
    # The polynomials commute with J, so the static gain is the ODE's own, 10 / 25.
    assert linear.static_gain[0] == pytest.approx(0.4, rel=1e-12)


@pytest.mark.parametrize("output", [0.4, 1.3])
def test_the_continuous_time_state_space_is_the_derivative_of_its_state_update(output):
    # A nonlinear model with lags, at rest at an output that is not an equilibrium either:
    # the Runge-Kutta step's Jacobian, chained stage by stage, against central differences of
    # the step itself.
    names = ["y", "y_speed", "u0", "y_lag1", "u0_lag1"]
    program = parse("-3 * tanh(x0) + -0.5 * x1 * x1 * x0 + 2 * x2 + 0.3 * x3 * x4 - x1",
                    ["x0", "x1", "x2", "x3", "x4"], FS)
    layout = _continuous(output_lags=1, input_lags=1, dt=0.05)
    linear = linearize(program, layout, [0.7], output, names)
    assert linear.state_names == ["y", "y_speed", "y_lag1", "u0_lag1"]
    assert not linear.is_equilibrium
    eps = 1e-6

    def moved(state_shift, input_shift):
        return state_update(program, layout, linear.state + state_shift, [0.7 + input_shift])

    columns = [(moved(eps * e, 0.0) - moved(-eps * e, 0.0)) / (2 * eps)
               for e in np.eye(linear.state.size)]
    # Measured: 4e-11 to 1.4e-10, the differences' own rounding.
    np.testing.assert_allclose(np.column_stack(columns), linear.A, rtol=0, atol=1e-8)
    np.testing.assert_allclose((moved(0.0, eps) - moved(0.0, -eps)) / (2 * eps),
                               linear.B[:, 0], rtol=0, atol=1e-8)
