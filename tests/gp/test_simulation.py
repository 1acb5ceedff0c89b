"""Simulation-error fitness: segments, derived states and divergence (gp.simulation), and
evolution scored by simulation, on one plant. The scorer itself is tested in
test_simulation_scoring.py, the one-step -> simulation switch in test_schedule.py."""

import functools

import numpy as np
import pandas as pd
import pytest
from _plants import ALPHA, DT, TAU, evolution_config, layout, plant, trajectory

from skgp_ehsi.dynamics import DynamicFeatures, speed_step
from skgp_ehsi.gp.evaluate import evaluate
from skgp_ehsi.gp.evolution import evolve
from skgp_ehsi.gp.fitness import BUILTIN_METRICS
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.simulation import (
    SimulationLayout,
    Trajectory,
    constants_as_features,
    make_simulation_data,
    one_step_data,
    simulate,
    step_segments,
)
from skgp_ehsi.gp.simulation_scoring import SimulationScorer, simulation_loss

MSE = BUILTIN_METRICS["mse"]
# position + dt * (0.6 speed + 1.5 command - 2 position): the plant of tests/dynamics.
TRUE_INCREMENT = "0.01 * (0.6 * x1 + 1.5 * x2 - 2 * x0)"


def names(n):
    return [f"x{i}" for i in range(n)]


def test_one_step_rows_match_dynamic_features():
    p, _, u = plant(120, 0)
    record = pd.DataFrame({"time": np.arange(120) * DT, "command": u, "position": p})
    features = DynamicFeatures(speed="derived", speed_time_constant=TAU, position_lags=2,
                               command_lags=3)
    X = features.fit_transform(record)
    data = one_step_data([trajectory(p, u)], layout(output_lags=2, input_lags=3))
    # From the first row whose lags are all measured: DynamicFeatures pads the rows before.
    np.testing.assert_array_equal(data.rows.T, X[3:-1])
    np.testing.assert_array_equal(data.y, np.diff(p)[3:])


def test_pairs_never_span_two_records():
    (p1, _, u1), (p2, _, u2) = plant(50, 1), plant(70, 2, start=0.4)
    data = one_step_data([trajectory(p1, u1), trajectory(p2, u2)], layout(increment=False))
    assert data.n_samples == 49 + 69
    np.testing.assert_array_equal(data.y, np.concatenate([p1[1:], p2[1:]]))


@pytest.mark.parametrize("horizon", [1, 7, 50, None])
def test_the_true_model_simulates_every_segment_exactly(horizon):
    records = [plant(200, 3), plant(150, 4, start=0.3)]
    trajectories = [trajectory(p, u) for p, _, u in records]
    data = make_simulation_data(trajectories, layout(), horizon)
    program = parse(TRUE_INCREMENT, names(3))
    outputs, diverged_at = simulate(program, 0.0, 1.0, data)
    assert np.all(diverged_at == -1)
    np.testing.assert_allclose(outputs[data.active], data.target[data.active], atol=1e-12)
    assert simulation_loss(program, 0.0, 1.0, data, MSE) < 1e-24
    # Segments start inside their own record and stop before its end.
    lengths = data.active.sum(axis=0)
    sizes = np.array([200, 150])[data.segment_record]
    assert np.all(data.segment_start + lengths <= sizes - 1)
    if horizon is None:
        assert data.n_segments == 2


def test_segments_restart_from_measured_states():
    p, _, u = plant(300, 5)
    data = make_simulation_data([trajectory(p, u)], layout(), 10)
    # A biased model drifts; with short segments the drift restarts every 10 steps.
    biased = parse(TRUE_INCREMENT + " + 0.001", names(3))
    short = simulation_loss(biased, 0.0, 1.0, data, MSE)
    free = simulation_loss(biased, 0.0, 1.0, make_simulation_data([trajectory(p, u)],
                                                                  layout(), None), MSE)
    assert 0 < short < free


def test_acceleration_is_derived_from_the_simulated_speed():
    # A plant that uses the filtered acceleration: the true model must still be exact.
    n = 200
    rng = np.random.default_rng(6)
    u = np.repeat(rng.uniform(-1, 1, n // 20 + 1), 20)[:n]
    p, v, a = np.zeros(n), np.zeros(n), np.zeros(n)
    for k in range(n - 1):
        p[k + 1] = p[k] + DT * (0.5 * v[k] - 0.01 * a[k] + u[k])
        v[k + 1] = speed_step(v[k], p[k], p[k + 1], DT, ALPHA)
        a[k + 1] = speed_step(a[k], v[k], v[k + 1], DT, ALPHA)
    data = make_simulation_data([trajectory(p, u, 2)], layout(n_derivatives=2), None)
    program = parse("0.01 * (0.5 * x1 - 0.01 * x2 + x3)", names(4))
    outputs, _ = simulate(program, 0.0, 1.0, data)
    np.testing.assert_allclose(outputs[data.active], data.target[data.active], atol=1e-12)


def test_diverging_candidates_get_the_worst_loss():
    p, _, u = plant(200, 7)
    data = make_simulation_data([trajectory(p, u)], layout(), 50)
    for text in ["x0 * 3", "x0 * 1e308 * 1e308", "x0 / (x0 - x0)", "0.5"]:
        program = parse(text, names(3))
        # No RuntimeWarning either: pytest turns them into errors.
        assert simulation_loss(program, 0.0, 1.0, data, MSE) == np.inf
        outputs, diverged_at = simulate(program, 0.0, 1.0, data, stop_on_divergence=False)
        hit = diverged_at >= 0
        assert hit.any() and np.isnan(outputs[-1, hit]).all()


ENGINES = pytest.mark.parametrize(
    "engine", ["numpy", pytest.param("compiled", marks=pytest.mark.needs_numba)])


@ENGINES
@pytest.mark.parametrize("text", ["x0 * 3", "x0 * 1e308 * 1e308", "x0 / (x0 - x0)", "-x0 * 3"])
def test_held_trajectories_stay_at_the_band_and_never_diverge(text, engine):
    p, _, u = plant(200, 7)
    data = make_simulation_data([trajectory(p, u)], layout(), 50)
    outputs, diverged_at = simulate(parse(text, names(3)), 0.0, 1.0, data,
                                    stop_on_divergence=False, hold_at_band=True, engine=engine)
    assert np.all(diverged_at == -1) and np.all(np.isfinite(outputs))
    assert outputs.min() >= data.lower and outputs.max() <= data.upper
    # Each of these leaves the band within the horizon, and is then held at one of its edges.
    assert np.isin(outputs[-1], [data.lower, data.upper]).any()


@ENGINES
def test_a_held_nan_goes_to_the_lower_edge(engine):
    p, _, u = plant(200, 7)
    data = make_simulation_data([trajectory(p, u)], layout(), 50)
    # inf - inf: NaN at every step whose output is not 0.
    program = parse("x0 * 1e308 * 1e308 - x0 * 1e308 * 1e308", names(3))
    outputs, diverged_at = simulate(program, 0.0, 1.0, data, stop_on_divergence=False,
                                    hold_at_band=True, engine=engine)
    moving = data.y0 != 0.0
    assert moving.any() and np.all(diverged_at == -1)
    np.testing.assert_array_equal(outputs[:, moving][data.active[:, moving]], data.lower)


@ENGINES
@pytest.mark.parametrize("hold", [False, True])
def test_a_derivative_state_that_overflows_ends_the_segment_inside_the_band(engine, hold):
    # A period of 1e-300 s turns a step of 1e10 into a speed of 1e310, which is inf, while
    # the output stays far inside a band of +-1e308: both loops end every segment there.
    p, _, u = plant(60, 7)
    tiny = layout(sampling_period=1e-300)
    data = make_simulation_data([trajectory(p, u)], tiny, 10, band=(-1e308, 1e308))
    program = parse("x0 + 1e10", names(3))
    outputs, diverged_at = simulate(program, 0.0, 1.0, data, stop_on_divergence=False,
                                    hold_at_band=hold, engine=engine)
    np.testing.assert_array_equal(diverged_at, np.zeros(data.n_segments))
    assert np.all(np.isnan(outputs))
    assert simulate(program, 0.0, 1.0, data, engine=engine) is None


def test_the_loop_steps_any_model_and_hands_it_only_the_segments_still_running():
    p, _, u = plant(200, 7)
    data = make_simulation_data([trajectory(p, u)], layout(), 40)
    seen = []

    def model(rows):
        seen.append(rows.shape[1])
        # Segment 2 alone jumps out of the band at step 3; the others hold still.
        change = np.zeros(rows.shape[1])
        if len(seen) == 4:
            change[2] = 1e6
        return change

    outputs, diverged_at = step_segments(model, data, stop_on_divergence=False)
    expected = np.full(data.n_segments, -1)
    expected[2] = 3
    np.testing.assert_array_equal(diverged_at, expected)
    assert seen[:4] == [data.n_segments] * 4 and set(seen[4:]) == {data.n_segments - 1}
    assert np.all(np.isnan(outputs[3:, 2])) and np.all(np.isfinite(outputs[:3, 2]))
    running = np.arange(data.n_segments) != 2
    np.testing.assert_array_equal(outputs[:, running][data.active[:, running]],
                                  np.broadcast_to(data.y0[running], outputs[:, running].shape)
                                  [data.active[:, running]])


def test_last_only_keeps_the_last_step_of_every_segment():
    p, _, u = plant(200, 7)
    data = make_simulation_data([trajectory(p, u)], layout(), None)
    data = make_simulation_data([trajectory(p, u)] * 3, layout(), 60)
    for text in [TRUE_INCREMENT, "x0 * 0.2 * x2 * x2", "x0 * 3"]:
        program = parse(text, names(3))
        full = simulate(program, 0.0, 1.0, data, stop_on_divergence=False)
        last = step_segments(lambda rows, program=program: evaluate(program, rows), data,
                             stop_on_divergence=False, last_only=True)
        np.testing.assert_array_equal(last[1], full[1])
        np.testing.assert_array_equal(last[0], full[0][-1:])


def test_parameter_rows_step_each_segment_with_its_own_constants():
    p, _, u = plant(200, 7)
    data = make_simulation_data([trajectory(p, u)], layout(), 40)
    program = parse("0.01 * (0.6 * x1 + 1.5 * x2 - 2 * x0) / (x0 - 0.3)", names(3))
    constants = program.constants[program.codes == -1]
    vectors = [constants, 1.7 * constants, -40.0 * constants]
    lifted = constants_as_features(program, data.layout.n_features)
    for vector in vectors:
        alone = simulate(program.with_constants(vector), 0.0, 1.0, data,
                         stop_on_divergence=False)
        rows = np.repeat(vector[:, None], data.n_segments, axis=1)
        batched = simulate(lifted, 0.0, 1.0, data, stop_on_divergence=False, parameters=rows)
        np.testing.assert_array_equal(batched[0], alone[0])
        np.testing.assert_array_equal(batched[1], alone[1])


def test_evolve_accepts_a_scorer_factory():
    p, _, u = plant(300, 9)
    trajectories = [trajectory(p, u)]
    data = one_step_data(trajectories, layout())
    factory = functools.partial(
        SimulationScorer, simulation=make_simulation_data(trajectories, layout(), 20)
    )
    state = evolve(evolution_config(3), data, np.random.default_rng(0), scorer_factory=factory)
    assert np.isfinite(state.best_loss)


@pytest.mark.parametrize("n_derivatives", [0, 1])
def test_a_model_that_returns_one_value_for_every_segment_steps_them_all(n_derivatives):
    # A callable may return a scalar (a constant model, or a numpy reduction): the loop
    # broadcasts it over the segments, with or without derivative states.
    held = SimulationLayout(n_inputs=1, n_derivatives=n_derivatives, sampling_period=0.1,
                            derivative_step=speed_step, increment=False)
    record = Trajectory(np.zeros(10), np.zeros((n_derivatives, 10)), np.zeros((1, 10)))
    data = make_simulation_data([record], held, 3, band=(-10.0, 10.0))
    outputs, diverged_at = step_segments(lambda rows: np.float64(0.5), data,
                                         stop_on_divergence=False)
    np.testing.assert_array_equal(outputs[np.isfinite(outputs)], 0.5)
    assert data.n_segments > 1 and np.all(diverged_at == -1)


def test_state_slots_are_the_output_its_derivatives_and_its_lags():
    layout = SimulationLayout(n_inputs=2, output_lags=2, input_lags=1, n_derivatives=1,
                              derivative_step=speed_step)
    # Rows: y, y_speed, u0, u1, y_lag1, y_lag2, u0_lag1, u1_lag1.
    assert layout.state_slots.tolist() == [0, 1, 4, 5]
    assert sorted([*layout.state_slots, *layout.input_slots]) == list(range(8))
    assert SimulationLayout(n_inputs=1).state_slots.tolist() == [0]
