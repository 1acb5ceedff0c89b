"""Shared fixtures: small deterministic data sets."""

import numpy as np
import pytest


def pytest_collection_modifyitems(config, items):
    """Skip the tests marked ``needs_numba`` where numba (the optional 'fast' extra, which the
    test extra installs) is missing, so that the numpy engine's tests still run there."""
    from skgp_ehsi.gp.compiled import is_available

    if is_available():
        return
    skip = pytest.mark.skip(reason="numba (the optional 'fast' extra) is not installed")
    for item in items:
        if item.get_closest_marker("needs_numba"):
            item.add_marker(skip)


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


@pytest.fixture
def nonlinear_model():
    """A maker of an evolved nonlinear :class:`~skgp_ehsi.GPSystemIdentifier` of a plant's
    ``(u, y)``, with the speed filter (or none) and lags in its state."""
    return _nonlinear_model


def _nonlinear_model(plant, speed, output_lags: int, input_lags: int, generations: int):
    from skgp_ehsi import GPSystemIdentifier

    u, y = plant
    return GPSystemIdentifier(speed=speed, speed_time_constant=0.5, sampling_period=0.1,
                              output_lags=output_lags, input_lags=input_lags,
                              population_size=60, generations=generations,
                              function_set=("add", "sub", "mul", "tanh"),
                              random_state=0).fit(u, y)


@pytest.fixture
def stepped_and_free_run():
    """``stepped_and_free_run(model, start, command)``: a fitted identifier's outputs stepped
    by ``state_update`` from the linearisation ``start`` under ``command``, and its own free
    run from the same rest, sample for sample."""
    return _stepped_and_free_run


def _stepped_and_free_run(model, start, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    free_run = model.predict(command[:, None],
                             initial_output=np.full(model.max_lag_ + 1, start.output))
    state, stepped = start.state, []
    for value in command[model.max_lag_:-1]:
        state = model.state_update(state, value)
        stepped.append(state[0])
    return np.array(stepped), free_run[model.max_lag_ + 1:]


@pytest.fixture
def held_out_score_of():
    """``held_out_score_of(rms, standard_error)``: a HeldOutScore whose two equal blocks give
    exactly that standard error."""
    from skgp_ehsi.gp.holdout import HeldOutScore

    def make(rms: float, standard_error: float) -> HeldOutScore:
        # Two blocks m +- d: the std (ddof=1) is d * sqrt(2), the standard error d.
        mse = rms**2
        return HeldOutScore(rms, np.array([mse - standard_error, mse + standard_error]))

    return make


@pytest.fixture
def constant_fit_engines(monkeypatch):
    """The set of tapes ("numpy", "compiled") that constant fits run on during the test."""
    import skgp_ehsi.gp.parallel as parallel

    engines = set()
    fit = parallel.optimize_constants

    def recording(*args):
        engines.add(args[-1])
        return fit(*args)

    monkeypatch.setattr(parallel, "optimize_constants", recording)
    return engines
