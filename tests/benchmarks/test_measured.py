"""The measured-records benchmark: its ARX baseline and scoring, on records made here."""

import numpy as np
import pytest

from benchmarks import measured


def _arx_record(n=400, seed=0):
    """y[k] = 0.2 + 0.8 y[k-1] + 0.5 u[k-1] - 0.2 u[k-2], as estimation and validation parts."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, n // 8), 8)
    y = np.zeros(n)
    for k in range(2, n):
        y[k] = 0.2 + 0.8 * y[k - 1] + 0.5 * u[k - 1] - 0.2 * u[k - 2]
    half = n // 2
    return {"u_est": u[:half], "y_est": y[:half], "u_val": u[half:], "y_val": y[half:]}


def test_arx_recovers_a_linear_plant_and_simulates_it_from_the_estimation_end(monkeypatch):
    monkeypatch.setitem(measured.ARX_ORDERS, "made_here", (1, 2))
    result = measured.arx("made_here", _arx_record())
    assert result["rms"] < 1e-10 and result["model"] == "na=1, nb=2"


def test_arx_orders_by_the_blocked_check_cover_the_plant():
    parts = _arx_record()
    na, nb = measured._arx_orders(parts["u_est"], parts["y_est"], bound=1e6)
    theta = measured.arx_fit(parts["u_est"], parts["y_est"], na, nb)
    start = parts["y_val"][: max(na, nb)]  # the measured state the free run starts from
    simulated = measured.arx_simulate(theta, na, nb, parts["u_val"], start, 1e6)
    assert na >= 1 and nb >= 2
    np.testing.assert_allclose(simulated, parts["y_val"], atol=1e-8)


def test_a_run_leaving_the_range_counts_as_diverged():
    measured_y = np.array([0.0, 1.0, 0.5])
    assert measured.rms(measured_y, measured_y + 0.1, (0.0, 1.0)) == pytest.approx(0.1)
    assert measured.rms(measured_y, np.array([0.0, 1.0, 500.0]), (0.0, 1.0)) == np.inf
    assert measured.rms(measured_y, np.array([0.0, np.nan, 0.5]), (0.0, 1.0)) == np.inf


def test_a_narx_peer_is_fitted_on_the_arx_regressors_and_run_free(monkeypatch):
    """A stand-in tool that fits least squares on what it is given reproduces the plant."""
    from benchmarks import tools

    def least_squares_tool(tool, X, y, **settings):
        matrix = np.column_stack([np.ones(len(y)), X])
        theta = np.linalg.lstsq(matrix, y, rcond=None)[0]
        return tools.Fitted(tool, None, lambda rows: theta[0] + rows @ theta[1:], 0.0, 0.0,
                            0, 0, 0.0, X.shape[1] + 1, "linear")

    monkeypatch.setattr(tools, "fit", least_squares_tool)
    monkeypatch.setitem(measured.ARX_ORDERS, "made_here", (1, 2))
    result = measured.narx_peer("made_here", _arx_record(), "stand_in", seed=0)
    assert result["rms"] < 1e-10 and result["method"] == "stand_in NARX"
    assert result["model"] == "na=1, nb=2: linear"
