"""Output-error refinement: constants fitted by the free-run error, never made worse."""

import numpy as np

from skgp_ehsi.gp.output_error import refine_by_simulation, simulation_sse
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.simulation import SimulationLayout, Trajectory, make_simulation_data

FS = FunctionSet.from_names(["add", "sub", "mul", "tanh"])


def _free_run(n=300, seed=0):
    """Free run of y[k+1] = 0.9 y[k] + 0.1 tanh(2 u[k]) on a staircase input."""
    rng = np.random.default_rng(seed)
    u = np.repeat(rng.uniform(-1, 1, n // 15 + 1), 15)[:n]
    y = np.zeros(n)
    for k in range(n - 1):
        y[k + 1] = 0.9 * y[k] + 0.1 * np.tanh(2 * u[k])
    layout = SimulationLayout(n_inputs=1, increment=False)
    record = Trajectory(y, np.zeros((0, n)), u[None, :])
    return make_simulation_data([record], layout, None)


def test_refinement_recovers_the_constants_of_the_plant():
    data = _free_run()
    start = parse("0.8 * x0 + 0.15 * tanh(1.5 * x1)", ["x0", "x1"], FS)
    refined, sse = refine_by_simulation(start, data, n_iter=30)
    constants = np.sort(refined.constants[refined.codes == -1])
    np.testing.assert_allclose(constants, [0.1, 0.9, 2.0], rtol=1e-5)
    assert sse < 1e-12 < simulation_sse(start, data)


def test_refinement_never_returns_a_worse_model():
    data = _free_run(seed=1)
    for text in ("0.5 * x0 + x1 * x1", "0.99 * x0 + 0.01 * x1", "x0 - 0.3 * tanh(x0 * x1)"):
        start = parse(text, ["x0", "x1"], FS)
        refined, sse = refine_by_simulation(start, data, n_iter=5)
        assert sse <= simulation_sse(start, data)
        assert sse == simulation_sse(refined, data)


def test_a_diverging_start_comes_back_unchanged():
    data = _free_run()
    start = parse("2 * x0 + x1", ["x0", "x1"], FS)  # a pole outside the unit circle
    refined, sse = refine_by_simulation(start, data)
    assert refined == start and sse == np.inf
