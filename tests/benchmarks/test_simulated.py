"""The simulated-plants benchmark: its plants behave as their equations say, its records are
deterministic, and an unknown record name gets ARX orders from the blocked check."""

import numpy as np
import pytest

from benchmarks import measured, simulated


def test_the_records_are_finite_of_the_stated_size_and_deterministic():
    for name in simulated.PLANTS:
        parts = simulated.record(name)
        assert set(parts) == {"u_est", "y_est", "u_val", "y_val"}
        for values in parts.values():
            assert values.shape == (simulated.N_SAMPLES,) and np.all(np.isfinite(values))
        # Different inputs for estimation and validation.
        assert not np.allclose(parts["u_est"], parts["u_val"])
    again = simulated.record("wiener_hammerstein"), simulated.record("wiener_hammerstein")
    for key in again[0]:
        np.testing.assert_array_equal(again[0][key], again[1][key])


def test_the_cascaded_tanks_settle_where_the_orifice_flows_balance_the_pump():
    # At rest 0.06 u = 0.1 sqrt(upper) = 0.08 sqrt(lower): u = 5 gives sqrt(lower) = 3.75.
    level = simulated.cascaded_tanks(np.full(400, 5.0))
    assert level[-1] == pytest.approx(3.75**2, rel=1e-3)


def test_the_valve_passes_nothing_inside_its_dead_zone_and_saturates_outside():
    inside = simulated.deadzone_valve(np.full(200, 0.15))
    np.testing.assert_array_equal(inside, 0.0)
    # x' = -0.5 x + 2 (1 - 0.2): at rest 3.2, whatever the command beyond the saturation.
    beyond = simulated.deadzone_valve(np.full(500, 5.0))  # 12.5 time constants
    assert beyond[-1] == pytest.approx(3.2, rel=1e-5)


def test_the_duffing_spring_stiffens():
    # The static deflection under force F solves 36 y + 40 y^3 = F: below the linear F / 36.
    force = 20.0
    deflection = simulated.duffing(np.full(1000, force))[-1]  # 50 s, e^-15 of the transient
    assert 36 * deflection + 40 * deflection**3 == pytest.approx(force, rel=1e-4)
    assert deflection < force / 36


def test_the_wiener_hammerstein_chain_has_the_static_gain_of_its_blocks():
    # Static gain: 1 (first filter) -> tanh(2 v) -> 0.2 / (1 - 1.5 + 0.7) = 1.
    output = simulated.wiener_hammerstein(np.full(400, 0.3))
    assert output[-1] == pytest.approx(np.tanh(0.6), rel=1e-6)


def test_arx_of_an_unlisted_record_takes_its_orders_from_the_blocked_check():
    # The chain's output lags 3 (two filters) and its input 2 or more; the noise is 2 %.
    parts = simulated.record("wiener_hammerstein")
    result = measured.arx("not_a_listed_record", parts)
    na, nb = (int(part.split("=")[1]) for part in result["model"].split(", "))
    assert na >= 2 and nb >= 2 and result["rms"] < 0.5 * parts["y_val"].std()
