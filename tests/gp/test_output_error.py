"""Output-error refinement: constants fitted by the free-run error, never made worse."""

import numpy as np
import pytest

from skgp_ehsi.gp.output_error import refine_by_simulation, simulation_sse
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.simulation import SimulationLayout, Trajectory, make_simulation_data

FS = FunctionSet.from_names(["add", "sub", "mul", "tanh"])


@pytest.fixture
def free_run(first_order_plant):
    """The free run of the plant y[k+1] = 0.9 y[k] + 0.1 tanh(2 u[k])."""
    def make(seed=0):
        u, y = first_order_plant(seed, 20, hold=15, gain=2.0)
        record = Trajectory(y, np.zeros((0, y.size)), u.T)
        return make_simulation_data([record], SimulationLayout(n_inputs=1, increment=False),
                                    None)
    return make


def test_refinement_recovers_the_constants_of_the_plant(free_run):
    data = free_run()
    start = parse("0.8 * x0 + 0.15 * tanh(1.5 * x1)", ["x0", "x1"], FS)
    refined, sse = refine_by_simulation(start, data, n_iter=30)
    constants = np.sort(refined.constants[refined.codes == -1])
    np.testing.assert_allclose(constants, [0.1, 0.9, 2.0], rtol=1e-5)
    assert sse < 1e-12 < simulation_sse(start, data)


def test_refinement_never_returns_a_worse_model(free_run):
    data = free_run(seed=1)
    for text in ("0.5 * x0 + x1 * x1", "0.99 * x0 + 0.01 * x1", "x0 - 0.3 * tanh(x0 * x1)"):
        start = parse(text, ["x0", "x1"], FS)
        refined, sse = refine_by_simulation(start, data, n_iter=5)
        assert sse <= simulation_sse(start, data)
        assert sse == simulation_sse(refined, data)


def test_a_diverging_start_comes_back_unchanged(free_run):
    data = free_run()
    start = parse("2 * x0 + x1", ["x0", "x1"], FS)  # a pole outside the unit circle
    refined, sse = refine_by_simulation(start, data)
    assert refined == start and sse == np.inf


def _pole(program) -> float:
    """The coefficient of x0 in ``a * x0 + ...``: the pole of these first-order models."""
    return float(program.constants[program.codes == -1][0])


def test_an_admissible_test_holds_at_every_step_kept(free_run):
    data = free_run()
    start = parse("0.8 * x0 + 0.15 * tanh(1.5 * x1)", ["x0", "x1"], FS)
    free, _ = refine_by_simulation(start, data, n_iter=30)
    assert abs(_pole(free) - 0.9) < 1e-5  # unguarded, the pole goes past 0.85
    guarded, sse = refine_by_simulation(start, data, n_iter=30,
                                        admissible=lambda program: _pole(program) <= 0.85)
    assert 0.8 < _pole(guarded) <= 0.85
    assert sse == simulation_sse(guarded, data) < simulation_sse(start, data)


def test_a_start_that_fails_the_admissible_test_is_refined_without_it(free_run):
    data = free_run()
    start = parse("0.8 * x0 + 0.15 * tanh(1.5 * x1)", ["x0", "x1"], FS)
    unguarded = refine_by_simulation(start, data, n_iter=30)
    refused = refine_by_simulation(start, data, n_iter=30,
                                   admissible=lambda program: _pole(program) > 0.95)
    assert refused[0] == unguarded[0] and refused[1] == unguarded[1]
