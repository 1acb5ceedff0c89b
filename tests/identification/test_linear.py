"""The operating-point methods of GPSystemIdentifier: named errors, one step of the equation
and the python-control system, each against the estimator's own free run."""

import numpy as np
import pytest

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi.dynamics.steps import find_steps

LINEAR = dict(population_size=30, generations=3, speed=None, function_set=("add", "mul"),
              random_state=0)


def test_bad_operating_points_are_named(first_order_plant):
    u, y = first_order_plant(0, 20)
    model = GPSystemIdentifier(output_lags=0, input_lags=0, **LINEAR).fit(u, y)
    with pytest.raises(ValueError, match="u must be 1 finite input"):
        model.linearize([0.0, 1.0])
    with pytest.raises(ValueError, match="u must be 1 finite input"):
        model.linearize(np.nan)
    with pytest.raises(ValueError, match="search must be"):
        model.equilibria(0.0, search=(1.0, -1.0))
    with pytest.raises(ValueError, match="stable equilibria in"):
        model.linearize(0.0, search=(5.0, 6.0))  # no equilibrium there


@pytest.mark.parametrize("speed", [None, "derived"])
def test_the_state_update_steps_as_the_free_run(speed, first_order_plant, nonlinear_model,
                                                stepped_and_free_run):
    model = nonlinear_model(first_order_plant(2, 30, gain=2.0), speed, 2, 1, 4)
    start = model.linearize(0.1)
    command = np.r_[np.full(5, 0.1), np.linspace(0.1, 0.8, 60)]
    stepped, free_run = stepped_and_free_run(model, start, command)
    np.testing.assert_allclose(stepped, free_run, rtol=1e-12, atol=1e-14)
    with pytest.raises(ValueError, match="state must hold the model's"):
        model.state_update(start.state[:-1], 0.0)


def test_python_control_runs_the_whole_equation_as_the_free_run(first_order_plant):
    control = pytest.importorskip(
        "control", reason="python-control is the optional extra 'control' (in the test extra)")
    u, y = first_order_plant(3, 20, gain=2.0)
    model = GPSystemIdentifier(output_lags=1, input_lags=0, **dict(
        LINEAR, function_set=("add", "sub", "mul", "tanh"))).fit(u, y)
    system = model.to_control()
    start = model.linearize(0.0)
    command = np.r_[np.zeros(3), np.full(40, 0.5)]
    free_run = model.predict(command[:, None],
                             initial_output=np.full(model.max_lag_ + 1, start.output))
    # From the free run's last initial sample on: the same state, then the same inputs.
    tail = command[model.max_lag_:]
    response = control.input_output_response(system, np.arange(tail.size), U=tail,
                                             X0=start.state).outputs
    np.testing.assert_allclose(response, free_run[model.max_lag_:], rtol=1e-12, atol=1e-14)


def test_step_responses_are_free_runs_from_the_measured_state_before_each_step(
        first_order_plant, nonlinear_model):
    model = nonlinear_model(first_order_plant(4, 12, hold=15, gain=2.0), "derived", 1, 1, 3)
    u, y = first_order_plant(5, 8, hold=15, gain=2.0)
    responses = model.step_responses(u, y, min_hold=10)
    steps = find_steps(u[:, 0], min_hold=10)
    assert len(steps) >= 3 and sorted(responses["step"].unique()) == list(range(len(steps)))
    start = max(10, model.max_lag_ + 1)
    for number, step in enumerate(steps):
        window = responses[responses["step"] == number]
        assert window["sample"].tolist() == list(range(step.index - start,
                                                       step.index + step.hold))
        assert window["size"].iloc[0] == step.size
        part = slice(step.index - start, step.index + step.hold)
        expected = model.predict(u[part], initial_output=y[part][: model.max_lag_ + 1])
        np.testing.assert_array_equal(window["simulated"], expected)
        np.testing.assert_array_equal(window["measured"], y[part])
        assert window.loc[window["sample"] == step.index, "time"].item() == 0.0
    # A step one sample after the start, held one sample before it, leaves too little for the
    # model's two initial samples: it is left out.
    cut = steps[0].index - 1
    found = find_steps(u[cut:, 0], min_hold=1)
    assert found[0].index == 1
    kept = model.step_responses(u[cut:], y[cut:], min_hold=1)
    assert kept["step"].nunique() == len(found) - 1
    assert model.max_lag_ == 1 and kept["sample"].min() == found[1].index - 2
    with pytest.raises(ValueError, match="input must be an index below 1"):
        model.step_responses(u, y, input=1)
