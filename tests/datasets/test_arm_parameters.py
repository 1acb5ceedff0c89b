"""ArmParameters: the arm's values, their checks, and the geometry derived from them."""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

from skgp_ehsi.datasets import ArmParameters

P = ArmParameters()


def test_parameters_derived_quantities():
    assert P.piston_area == pytest.approx(np.pi / 4 * (0.02**2 - 0.01**2))
    assert P.inertia == pytest.approx((4.0 / 3 + 10.0) * 0.25)
    angles = np.linspace(P.angle_min, P.angle_max, 50)
    # The lever varies with the angle: the cylinder geometry is not a constant gain.
    lever = P.moment_arm(angles)
    assert np.all(lever > 0) and lever.max() / lever.min() > 1.3
    # Moment arm is d(length)/d(angle).
    h = 1e-6
    numeric = (P.cylinder_length(angles + h) - P.cylinder_length(angles - h)) / (2 * h)
    np.testing.assert_allclose(lever, numeric, rtol=1e-6)
    xp = P.piston_position(np.array([P.angle_min, P.angle_max]))
    np.testing.assert_allclose(xp, [P.stroke_margin, P.stroke - P.stroke_margin])


@pytest.mark.parametrize(
    "change",
    [{"bulk_modulus": -1.0}, {"dead_volume": 0.0}, {"rod_diameter": 0.03},
     {"angle_min": 0.8}, {"adc_bits": 0}, {"adc_bits": 12.5}, {"coulomb_friction": 500.0},
     {"motor_time_constant": float("nan")}, {"charge_pressure": 2e7},
     {"base_pivot_y": 0.3}],
)
def test_parameters_rejects_nonsense(change):
    with pytest.raises(ValueError):
        ArmParameters(**change)


def test_parameters_are_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.payload_mass = 1.0


@pytest.mark.parametrize(("change", "message"), [
    ({"bulk_modulus": -1.0}, "ArmParameters.bulk_modulus must be finite and > 0, got -1.0"),
    ({"dead_volume": math.inf}, "ArmParameters.dead_volume must be finite and > 0, got inf"),
    ({"gravity": -9.81}, "ArmParameters.gravity must be finite and >= 0, got -9.81"),
    ({"sensor_noise_std": math.nan}, "ArmParameters.sensor_noise_std must be finite and >= 0"),
])
def test_a_bad_value_is_named_with_its_bound(change, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        ArmParameters(**change)


@pytest.mark.parametrize(("change", "rule"), [
    ({"rod_diameter": 0.02}, "rod_diameter < piston_diameter"),
    ({"coulomb_friction": 121.0}, "coulomb_friction <= static_friction"),
    ({"angle_max": 1.6}, "-pi/2 < angle_min < angle_max < pi/2"),
    ({"angle_min": 0.75}, "-pi/2 < angle_min < angle_max < pi/2"),
    ({"sensor_min": 1.0}, "sensor_min < sensor_max"),
    ({"adc_bits": True}, "adc_bits an int in [1, 32] or None"),
    ({"adc_bits": 33}, "adc_bits an int in [1, 32] or None"),
    ({"charge_pressure": 1e7}, "charge_pressure < relief_pressure"),
])
def test_a_broken_rule_between_values_is_named(change, rule):
    with pytest.raises(ValueError, match=re.escape(f"ArmParameters needs {rule}.")):
        ArmParameters(**change)


def test_a_mounting_without_leverage_is_refused():
    with pytest.raises(ValueError, match="non-positive moment arm inside the joint range"):
        ArmParameters(base_pivot_y=0.3)


def test_the_values_that_may_be_zero_are_accepted_at_zero():
    bare = ArmParameters(internal_leakage=0.0, external_leakage=0.0, arm_mass=0.0,
                         payload_mass=0.0, gravity=0.0, stop_damping=0.0, static_friction=0.0,
                         coulomb_friction=0.0, viscous_friction=0.0, sensor_noise_std=0.0,
                         speed_time_constant=0.0, stroke_margin=0.0, adc_bits=None)
    assert bare.gravity_moment == 0.0 and bare.inertia == 0.0
    assert bare.piston_position(bare.angle_min) == 0.0
    assert bare.stroke == pytest.approx(bare.piston_position(bare.angle_max))


def test_replace_keeps_the_derived_quantities_consistent():
    light = dataclasses.replace(P, payload_mass=0.0, command_limit=5.0, lever_radius=0.1)
    assert light.gravity_moment == pytest.approx(9.81 * 2.0 * 0.5)
    assert light.gravity_moment < P.gravity_moment
    assert light.motor_gain == pytest.approx(2 * P.motor_gain)
    assert light.cylinder_length(0.0) == pytest.approx(math.hypot(0.1, 0.3))
    assert light.stroke > P.stroke  # a longer lever moves the rod further


def test_the_geometry_takes_scalars_and_arrays_alike():
    angles = np.array([-0.5, 0.0, 0.5])
    for method in (P.cylinder_length, P.moment_arm, P.piston_position):
        values = method(angles)
        assert values.shape == angles.shape
        assert [float(method(a)) for a in angles] == pytest.approx(values.tolist(), rel=1e-15)
    # At zero angle the lever is the joint's distance from the line through pivot and rod eye.
    assert P.moment_arm(0.0) == pytest.approx(0.08 * 0.30 / math.hypot(0.08, 0.30))
