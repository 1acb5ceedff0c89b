"""Shared fixtures: small deterministic data sets."""

import numpy as np
import pytest


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def function_set():
    from skgp_ehsi.gp.primitives import FunctionSet

    return FunctionSet.from_names(["add", "sub", "mul", "div", "neg", "tanh", "sin"])


@pytest.fixture
def first_order_plant():
    """A maker of ``(u, y)``: ``y[k+1] = 0.9 y[k] + 0.1 tanh(gain u[k])`` under a random
    staircase command (``n_steps`` levels of ``hold`` samples), the identifier docstring's
    example plant for ``gain=1``; ``u`` has shape (n, 1)."""
    return _first_order_plant


def _first_order_plant(seed: int, n_steps: int, hold: int = 10, gain: float = 1.0):
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, n_steps), hold)[:, None]
    y = np.zeros(u.shape[0])
    for k in range(u.shape[0] - 1):
        y[k + 1] = 0.9 * y[k] + 0.1 * np.tanh(gain * u[k, 0])
    return u, y
