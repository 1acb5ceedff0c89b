"""Physics and logging of the EHA arm simulator."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from skgp_ehsi.datasets import ArmParameters, ArmSimulator, fastest_rate
from skgp_ehsi.dynamics.derivative import derive_speed

P = ArmParameters()
LSB = (P.sensor_max - P.sensor_min) / 2**P.adc_bits


@pytest.fixture(scope="module")
def sim():
    return ArmSimulator(P, seed=0)


def test_simulator_arguments():
    with pytest.raises(TypeError):
        ArmSimulator(params={"payload_mass": 1.0})
    with pytest.raises(ValueError):
        ArmSimulator(sampling_period=0.0)
    with pytest.raises(ValueError):
        ArmSimulator(max_inner_step=-1.0)
    sim = ArmSimulator(sampling_period=0.02)
    assert sim.inner_step * sim.sub_steps == pytest.approx(0.02)
    assert sim.inner_step <= 2.0 / fastest_rate(P)


def test_simulate_rejects_bad_commands(sim):
    for bad in (np.zeros((3, 2)), np.array([]), np.array([0.0, np.nan])):
        with pytest.raises(ValueError):
            sim.simulate(bad)
    with pytest.raises(ValueError, match="stops"):
        sim.simulate(np.zeros(5), initial_angle=1.0)


def test_record_columns_and_logging(sim):
    command = np.linspace(-2.0, 3.0, 200)
    rec = sim.simulate(command)
    assert list(rec.columns) == ["time", "command", "position", "speed", "true_position",
                                 "true_speed", "pressure_a", "pressure_b", "motor_speed",
                                 "piston_position"]
    np.testing.assert_array_equal(rec["time"], np.arange(200) * 0.01)
    np.testing.assert_array_equal(rec["command"], command)
    # Position is an ADC reading: a whole number of LSBs above sensor_min.
    codes = (rec["position"] - P.sensor_min) / LSB
    np.testing.assert_array_equal(codes, np.round(codes))
    assert np.max(np.abs(rec["position"] - rec["true_position"])) < 6 * P.sensor_noise_std
    # Speed is derived from the measured position exactly as the free run derives it.
    expected = derive_speed(rec["position"].to_numpy(), 0.01, P.speed_time_constant)
    np.testing.assert_array_equal(rec["speed"], expected)
    np.testing.assert_allclose(rec["piston_position"], P.piston_position(rec["true_position"]))


def test_seed_determinism():
    command = np.full(100, 2.0)
    a = ArmSimulator(seed=3).simulate(command)
    b = ArmSimulator(seed=3).simulate(command)
    c = ArmSimulator(seed=4).simulate(command)
    assert a.equals(b)
    assert not np.array_equal(a["position"], c["position"])
    # The seed draws sensor noise only: the plant is deterministic.
    np.testing.assert_array_equal(a["true_position"], c["true_position"])
    sim = ArmSimulator(seed=5)
    assert sim.simulate(command).equals(sim.simulate(command))


def test_measure_quantises_and_clips():
    quiet = ArmSimulator(ArmParameters(sensor_noise_std=0.0))
    out = quiet.measure([P.sensor_min - 1.0, 0.1 * LSB, 0.6 * LSB, P.sensor_max + 1.0])
    np.testing.assert_array_equal(out, [P.sensor_min, 0.0, LSB, P.sensor_max - LSB])
    raw = ArmSimulator(ArmParameters(adc_bits=None, sensor_noise_std=1e-3), seed=0)
    noise = raw.measure(np.zeros(20000))
    assert noise.std() == pytest.approx(1e-3, rel=0.03)


def test_positive_command_lifts_the_arm(sim):
    up = sim.simulate(np.full(100, 3.0))
    down = sim.simulate(np.full(100, -3.0))
    assert up["true_position"].iloc[-1] > 0.1
    assert down["true_position"].iloc[-1] < -0.1
    # Lifting the payload takes more pressure in line A than lowering it.
    assert up["pressure_a"].iloc[-1] > down["pressure_a"].iloc[-1]


def test_equilibrium_holds_the_arm(sim):
    for angle in (-0.5, 0.0, 0.5):
        eq = sim.equilibrium(angle)
        assert 0.0 < eq.command < 1.0
        torque = (eq.pressure_a - eq.pressure_b) * P.piston_area * P.moment_arm(angle)
        assert torque == pytest.approx(P.gravity_moment * np.cos(angle), rel=1e-9)
        rec = sim.simulate(np.full(200, eq.command), initial_angle=angle)
        assert np.max(np.abs(rec["true_position"] - angle)) < 1e-6
        assert np.max(np.abs(rec["true_speed"])) < 1e-6
    with pytest.raises(ValueError):
        sim.equilibrium(P.angle_max + 0.1)


@pytest.mark.parametrize("command", [6.0, -6.0])
def test_constant_command_settles_on_the_end_stop(sim, command):
    rec = sim.simulate(np.full(400, command))
    stop = P.angle_max if command > 0 else P.angle_min
    final = rec["true_position"].to_numpy()[-100:]
    # The stop holds against the pump: a fraction of a degree of penetration, no more.
    assert np.all(np.abs(final - stop) < 0.005)
    assert np.max(np.abs(rec["true_speed"].to_numpy()[-100:])) < 1e-3
    assert abs(rec["speed"].iloc[-1]) < 0.02
    assert rec["true_position"].max() < P.angle_max + 0.01
    assert rec["true_position"].min() > P.angle_min - 0.01


def test_relief_valve_limits_pressure_against_a_stop(sim):
    rec = sim.simulate(np.full(300, 10.0))
    full_flow = P.max_motor_speed * P.pump_displacement
    limit = P.relief_pressure + full_flow / P.relief_conductance + 3 * P.valve_smoothing
    assert rec["pressure_a"].max() <= limit
    # ... and the valve really opened: the pump would otherwise build pressure without bound.
    assert rec["pressure_a"].iloc[-1] > P.relief_pressure
    # The relief flow returns through the make-up valve of the other line, whose pressure
    # drops below the charge pressure by about the same flow over the valve's gain, and no
    # further: the oil never reaches vapour pressure.
    floor = P.charge_pressure - full_flow / P.makeup_conductance - 3 * P.valve_smoothing
    assert floor > 0
    assert rec["pressure_b"].min() >= floor


def test_gravity_sags_the_arm_at_zero_command(sim):
    rec = sim.simulate(np.zeros(300), initial_angle=0.3)
    angle = rec["true_position"].to_numpy()
    assert angle[-1] < 0.3 - 0.05
    assert np.all(np.diff(angle[10:]) < 0)
    weightless = ArmSimulator(dataclasses.replace(P, gravity=0.0)).simulate(np.zeros(300),
                                                                          initial_angle=0.3)
    assert np.max(np.abs(weightless["true_position"] - 0.3)) < 1e-9


def test_friction_sticks_at_tiny_commands():
    weightless = dataclasses.replace(P, gravity=0.0)
    frictionless = dataclasses.replace(weightless, static_friction=0.0, coulomb_friction=0.0,
                                       viscous_friction=0.0)
    tiny = np.full(300, 0.02)
    stuck = ArmSimulator(weightless, seed=0).simulate(tiny)
    free = ArmSimulator(frictionless, seed=0).simulate(tiny)
    # Under 1 LSB of creep in 3 s, against 10x more without friction.
    assert abs(stuck["true_position"].iloc[-1]) < LSB
    assert free["true_position"].iloc[-1] > 10 * abs(stuck["true_position"].iloc[-1])
    # A larger command breaks the seals loose.
    moving = ArmSimulator(weightless, seed=0).simulate(np.full(300, 0.5))
    assert moving["true_position"].iloc[-1] > 0.05


def _jacobian(sim, state, command):
    scale = np.array([1e-7, 1e-7, 1.0, 1.0, 1e-5])
    jac = np.empty((5, 5))
    for i in range(5):
        step = np.zeros(5)
        step[i] = scale[i]
        jac[:, i] = (sim.state_derivative(state + step, command)
                     - sim.state_derivative(state - step, command)) / (2 * scale[i])
    return jac


def test_inner_step_is_inside_rk4_stability_region(sim):
    rng = np.random.default_rng(0)
    h = sim.inner_step
    worst = 0.0
    for _ in range(400):
        state = np.array([
            rng.uniform(P.angle_min - 0.005, P.angle_max + 0.005),
            rng.choice([0.0, rng.normal(0.0, 1e-4), rng.normal(0.0, 0.5)]),
            rng.choice([rng.uniform(0.0, 1.1e7), P.relief_pressure, P.charge_pressure]),
            rng.choice([rng.uniform(0.0, 1.1e7), P.relief_pressure, P.charge_pressure]),
            rng.uniform(-P.max_motor_speed, P.max_motor_speed),
        ])
        z = h * np.linalg.eigvals(_jacobian(sim, state, 0.0))
        growth = np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24)
        # Modes that decay must decay in the integrator too; the few slightly unstable ones
        # are physical (an unsupported payload falls) and grow no faster than they should.
        decaying = z.real < 0
        assert np.all(growth[decaying] <= 1.0), (state, z)
        assert np.all(growth[~decaying] <= np.exp(z[~decaying].real) + 1e-9), (state, z)
        worst = max(worst, float(np.max(np.abs(z))))
    # The estimate bounds the true fastest rate without being far too pessimistic.
    assert 0.5 * 2.0 < worst <= 2.0 * 1.01


def test_inner_step_is_converged():
    t = np.arange(1000) * 0.01
    command = 4.0 * np.sign(np.sin(2 * np.pi * 0.4 * t)) + 0.4
    coarse = ArmSimulator(seed=0).simulate(command)
    fine = ArmSimulator(seed=0, max_inner_step=ArmSimulator().inner_step / 3).simulate(command)
    # Integration error far below one ADC step.
    assert np.max(np.abs(coarse["true_position"] - fine["true_position"])) < LSB / 20
    assert np.max(np.abs(coarse["pressure_a"] - fine["pressure_a"])) < 0.01 * P.relief_pressure


def test_step_by_step_is_the_simulation(sim):
    command = np.r_[np.zeros(20), np.full(60, 2.0), np.full(40, -1.5)]
    record = sim.simulate(command, initial_angle=0.1)
    state = sim.equilibrium(0.1).state
    stepped = [state]
    for value in command[:-1]:
        state = sim.step(state, value)
        stepped.append(state)
    true = record[["true_position", "true_speed", "pressure_a", "pressure_b",
                   "motor_speed"]].to_numpy()
    np.testing.assert_array_equal(np.array(stepped), true)
    with pytest.raises(ValueError, match="5 elements"):
        sim.step(state[:4], 0.0)
    with pytest.raises(ValueError, match="command must be finite"):
        sim.step(state, np.nan)
