import ctypes
import warnings

import numpy as np
import pytest
from _c_compiler import compile_c
from sklearn.exceptions import NotFittedError

from skgp_ehsi import GPSystemIdentifier


def _plant(n=300, seed=0):
    """A damped second-order plant with a saturating input: speed and lags matter."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, n // 10), 10)
    y, v = np.zeros(n), 0.0
    for k in range(1, n):
        v = 0.8 * v + 0.05 * np.tanh(2 * u[k - 1]) - 0.02 * y[k - 1]
        y[k] = y[k - 1] + v
    return u[:, None], y


def _fit(**settings):
    u, y = _plant()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return GPSystemIdentifier(population_size=40, generations=4, random_state=1, n_jobs=1,
                                  **settings).fit(u, y)


def _c_step(tmp_path, model, name="plant_step"):
    lib = compile_c(tmp_path, model.to_c_step(name))
    function = getattr(lib, name)
    function.restype = None
    function.argtypes = [ctypes.c_void_p] * 3

    def step(state, u):
        state = np.ascontiguousarray(state, dtype=np.float64)
        u = np.ascontiguousarray(np.atleast_1d(u), dtype=np.float64)
        following = np.empty_like(state)
        function(state.ctypes.data, u.ctypes.data, following.ctypes.data)
        return following

    return step


def _states(model, n, seed):
    n_states = model.linearize(0.1, y=0.0).A.shape[0]
    return np.random.default_rng(seed).normal(0, 0.5, (n, n_states))


# Without tanh, exp, log, sin or cos the C step must be state_update to the bit; with tanh
# (from libm), within a few ulp.
@pytest.mark.parametrize(("settings", "rtol"), [
    ({"function_set": ("add", "sub", "mul", "div"), "output_lags": 2, "input_lags": 2}, 0.0),
    ({"function_set": ("add", "sub", "mul", "tanh"), "acceleration": True}, 1e-13),
    ({"function_set": ("add", "sub", "mul", "div"), "target": "output", "output_lags": 1,
      "speed": None}, 0.0),
    ({"function_set": ("add", "sub", "mul", "div"), "target": "derivative"}, 0.0),
    ({"function_set": ("add", "sub", "mul", "tanh"), "target": "derivative",
      "input_lags": 1}, 1e-13),
])
def test_the_c_step_is_state_update(tmp_path, settings, rtol):
    model = _fit(**settings)
    step = _c_step(tmp_path, model)
    inputs = np.random.default_rng(5).uniform(-1, 1, 50)
    for state, u in zip(_states(model, 50, 4), inputs, strict=True):
        np.testing.assert_allclose(step(state, u), model.state_update(state, u), rtol=rtol,
                                   atol=0.0)
    # A free run of 200 steps from the same start stays on the same trajectory.
    python_state = c_state = _states(model, 1, 9)[0]
    for u in np.sin(np.arange(200) / 7.0):
        python_state, c_state = model.state_update(python_state, u), step(c_state, u)
    np.testing.assert_allclose(c_state, python_state, rtol=max(rtol, 0.0) * 1e3, atol=0.0)


def test_the_header_names_the_states_and_the_sizes(tmp_path):
    model = _fit(function_set=("add", "sub", "mul"), output_lags=1, input_lags=2)
    source = model.to_c_step("arm")
    names = model.linearize(0.1, y=0.0).state_names
    for i, name in enumerate(names):
        assert f"state[{i}]  {name}" in source
    assert f"#define ARM_N_STATES {len(names)}" in source
    assert "#define ARM_N_INPUTS 1" in source
    comment = " ".join(line.lstrip(" *").strip() for line in source.split("*/")[0].splitlines())
    assert f"f = {model.expressions_[0]}" in comment  # wrapped at 92 columns in the source


def test_bad_arguments_are_named():
    model = _fit(function_set=("add", "sub", "mul"))
    with pytest.raises(ValueError, match="C identifier"):
        model.to_c_step("2fast")
    with pytest.raises(ValueError, match="output must be in"):
        model.to_c_step(output=1)
    with pytest.raises(NotFittedError):
        GPSystemIdentifier().to_c_step()


@pytest.mark.parametrize("continuous", [False, True])
def test_a_constant_model_compiles_and_steps(tmp_path, continuous):
    from skgp_ehsi.dynamics.derivative import speed_step
    from skgp_ehsi.dynamics.linearization import state_update
    from skgp_ehsi.export._c_step import c_step_source
    from skgp_ehsi.gp.parse import parse
    from skgp_ehsi.gp.simulation import SimulationLayout

    layout = SimulationLayout(n_inputs=1, output_lags=1, n_derivatives=1, sampling_period=0.1,
                              alpha=0.3, derivative_step=None if continuous else speed_step,
                              increment=not continuous, continuous=continuous)
    program = parse("-5.71579e-05", ["y", "y_speed", "u0", "y_lag1"])
    lib = compile_c(tmp_path, c_step_source(program, layout, ["y", "y_speed", "u0", "y_lag1"],
                                            "-5.71579e-05", "still"))
    lib.still.restype, lib.still.argtypes = None, [ctypes.c_void_p] * 3
    state, u, following = np.array([0.2, -0.1, 0.05]), np.array([0.7]), np.empty(3)
    lib.still(state.ctypes.data, u.ctypes.data, following.ctypes.data)
    np.testing.assert_array_equal(following, state_update(program, layout, state, u))
