"""Continuous-time models in the stepping loop (gp.simulation with a ``continuous`` layout):
the layout's rules, the one-step targets, the Runge-Kutta step against its closed form, and
the compiled twin against numpy."""

import numpy as np
import pytest
from _plants import DT, layout, plant, trajectory

from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.simulation import (
    SimulationLayout,
    Trajectory,
    make_simulation_data,
    one_step_data,
    simulate,
)

ENGINES = pytest.mark.parametrize(
    "engine", ["numpy", pytest.param("compiled", marks=pytest.mark.needs_numba)])


def continuous(n_derivatives=0, **kwargs):
    return layout(n_derivatives=n_derivatives, continuous=True, increment=False, **kwargs)


def record(n_derivatives, n=300, seed=3):
    p, _, u = plant(n, seed)
    if n_derivatives:
        return trajectory(p, u, n_derivatives=n_derivatives)
    return Trajectory(p, np.empty((0, n)), u[None, :])


def names(layout_):
    return [f"x{i}" for i in range(layout_.n_features)]


def rk4_factor(z):
    """What one classical Runge-Kutta step multiplies the state of x' = (z / h) x by."""
    return 1.0 + z + z**2 / 2.0 + z**3 / 6.0 + z**4 / 24.0


def test_a_continuous_layout_gives_a_derivative_not_an_increment():
    with pytest.raises(ValueError, match="pass increment=False with continuous=True"):
        SimulationLayout(n_inputs=1, continuous=True)
    # The speed is the model's own state: no derivative filter is needed.
    assert SimulationLayout(n_inputs=1, n_derivatives=1, continuous=True,
                            increment=False).value_at_rest


@pytest.mark.parametrize("n_derivatives", [0, 1, 2])
def test_the_one_step_target_is_the_forward_difference_of_the_highest_state(n_derivatives):
    t = record(n_derivatives)
    data = one_step_data([t], continuous(n_derivatives))
    highest = t.derivatives[n_derivatives - 1] if n_derivatives else t.y
    np.testing.assert_array_equal(data.y, np.diff(highest) / DT)
    np.testing.assert_array_equal(data.rows[0], t.y[:-1])


@ENGINES
def test_a_first_order_model_steps_by_the_runge_kutta_factor(engine):
    # dy/dt = -3 y + 2 u: one step with u held is y+ = R y + (R - 1) / (-3) * 2 u, where R is
    # the Runge-Kutta factor of z = -3 h (the forced part is exact for an affine model too).
    t = record(0)
    data = make_simulation_data([t], continuous(0), 25)
    outputs, diverged_at = simulate(parse("-3 * x0 + 2 * x1", names(continuous(0))), 0.0, 1.0,
                                    data, engine=engine)
    factor = rk4_factor(-3.0 * DT)
    y, u = data.y0.copy(), data.exogenous[:, 0, :]
    for j in range(data.horizon):
        y = factor * y + (factor - 1.0) / -3.0 * 2.0 * u[j]
        np.testing.assert_allclose(outputs[j][data.active[j]], y[data.active[j]], rtol=1e-13,
                                   atol=1e-15)
    assert np.all(diverged_at == -1)
    # And it is the exact solution to the method's order: exp(z) - R(z) = O(z^5).
    assert abs(np.exp(-3.0 * DT) - factor) < (3.0 * DT) ** 5


@ENGINES
def test_a_second_order_model_integrates_its_speed_as_a_state(engine):
    # y'' = -w^2 y: the state (y, y') steps by the matrix polynomial of the Runge-Kutta method.
    lay = continuous(1)
    t = record(1)
    data = make_simulation_data([t], lay, 30)
    omega2 = 400.0
    outputs, _ = simulate(parse(f"-{omega2} * x0", names(lay)), 0.0, 1.0, data, engine=engine)
    A = np.array([[0.0, 1.0], [-omega2, 0.0]]) * DT
    step = np.eye(2) + A + A @ A / 2 + A @ A @ A / 6 + A @ A @ A @ A / 24
    state = np.vstack([data.y0, data.derivatives0[0]])
    for j in range(data.horizon):
        state = step @ state
        on = data.active[j]
        np.testing.assert_allclose(outputs[j][on], state[0][on], rtol=1e-12, atol=1e-14)


@pytest.mark.needs_numba
@pytest.mark.parametrize("n_derivatives", [0, 1, 2])
@pytest.mark.parametrize("hold", [False, True])
@pytest.mark.parametrize("text", ["-2 * x0 + 1.5 * x{u}", "3 * tanh(x0) - x{u} / x0",
                                  "x0 * x0 * 1e5"])
def test_the_compiled_loop_integrates_as_numpy_does(n_derivatives, hold, text):
    lay = continuous(n_derivatives, output_lags=1, input_lags=2)
    data = make_simulation_data([record(n_derivatives)], lay, 40)
    program = parse(text.format(u=1 + n_derivatives), names(lay))
    expected = simulate(program, 0.1, 0.9, data, stop_on_divergence=False, hold_at_band=hold)
    compiled = simulate(program, 0.1, 0.9, data, stop_on_divergence=False, hold_at_band=hold,
                        engine="compiled")
    # Only tanh differs, in its last bits; where one run diverged the other did too.
    np.testing.assert_array_equal(compiled[1], expected[1])
    np.testing.assert_allclose(compiled[0], expected[0], rtol=1e-12, atol=1e-15)
