"""The basis evaluator of term models: what it remembers is what evaluating gives."""

import numpy as np
import pytest

from skgp_ehsi.gp.evaluate import evaluate, feature_rows
from skgp_ehsi.gp.parallel import BasisOutputs, basis_evaluator
from skgp_ehsi.gp.parse import parse
from skgp_ehsi.gp.primitives import FunctionSet
from skgp_ehsi.gp.program import Program

FS = FunctionSet.from_names(["add", "sub", "mul", "div", "tanh"])
NAMES = ["x0", "x1", "x2"]
ENGINES = ["numpy", pytest.param("compiled", marks=pytest.mark.needs_numba)]


def _rows(n=200, seed=0):
    return feature_rows(np.random.default_rng(seed).uniform(-2, 2, (n, 3)))


def _programs(texts, function_set=FS):
    return [parse(text, NAMES, function_set) for text in texts]


@pytest.mark.parametrize("engine", ENGINES)
def test_a_remembered_basis_gives_the_bits_of_a_fresh_evaluation(engine):
    rows = _rows()
    texts = ["tanh(x0 * 1.7)", "x1 / x2", "x0 * x1 - x2"]
    remembering = BasisOutputs(rows, engine)
    first = remembering(_programs(texts))
    # Repeats, in another order and beside a new basis, come from memory.
    again = remembering(_programs([texts[2], "x2 * x2", texts[0], texts[2]]))
    fresh = BasisOutputs(rows, engine)(_programs([texts[2], "x2 * x2", texts[0], texts[2]]))
    np.testing.assert_array_equal(again, fresh)
    np.testing.assert_array_equal(again[[0, 2, 3]], first[[2, 0, 2]])
    for text, output in zip(texts, first, strict=True):
        np.testing.assert_allclose(output, evaluate(_programs([text])[0], rows), rtol=1e-12)
    # The caller owns the block it gets: writing into it leaves the memory intact.
    again[:] = 0.0
    np.testing.assert_array_equal(remembering(_programs(texts)), first)


def test_the_memory_is_emptied_when_full_and_stays_right():
    rows = _rows(n=64)
    evaluator = BasisOutputs(rows, "numpy")
    evaluator._limit = 3
    texts = [f"x0 * {k}.5" for k in range(7)]
    outputs = np.vstack([evaluator(_programs([text])) for text in texts + texts[::-1]])
    assert len(evaluator._known) <= 3
    expected = np.vstack([evaluate(p, rows) for p in _programs(texts + texts[::-1])])
    np.testing.assert_array_equal(outputs, expected)


def test_another_function_set_is_not_served_from_the_memory():
    # The same codes mean other primitives in another library.
    rows = _rows()
    evaluator = BasisOutputs(rows, "numpy")
    other = FunctionSet.from_names(["sub", "add", "mul", "div", "tanh"])
    ours = evaluator(_programs(["x0 + x1"]))
    theirs = evaluator([Program(_programs(["x0 + x1"])[0].codes, np.zeros(3), other)])
    np.testing.assert_array_equal(ours[0], rows[0] + rows[1])
    np.testing.assert_array_equal(theirs[0], rows[0] - rows[1])


def test_one_evaluator_per_data_array_and_thread():
    # Its work buffers are not shared safely: two threads scoring one data array (a dask
    # worker with two threads) each get their own.
    from concurrent.futures import ThreadPoolExecutor

    rows = _rows()
    assert basis_evaluator(rows, "numpy") is basis_evaluator(rows, "numpy")
    assert basis_evaluator(rows.copy(), "numpy") is not basis_evaluator(rows, "numpy")
    with ThreadPoolExecutor(max_workers=1) as pool:
        other = pool.submit(basis_evaluator, rows, "numpy").result()
    assert other is not basis_evaluator(rows, "numpy")


def test_threads_scoring_one_data_array_get_the_serial_outputs():
    from concurrent.futures import ThreadPoolExecutor

    rows = _rows(n=2000)
    texts = [f"tanh(x0 * {k}.25) + x1 / x2" for k in range(40)]
    expected = BasisOutputs(rows, "numpy")(_programs(texts))
    with ThreadPoolExecutor(max_workers=4) as pool:
        results = list(pool.map(lambda _: basis_evaluator(rows, "numpy")(_programs(texts)),
                                range(8)))
    for result in results:
        np.testing.assert_array_equal(result, expected)


@pytest.mark.needs_numba
def test_the_compiled_basis_evaluator_is_built_and_kept():
    # A BasisOutputs builds its compiled evaluator through the same per-thread store: building
    # one must not wait on the store's own lock (run in a thread, so a hang fails the test).
    import threading

    rows = _rows()
    found = []
    worker = threading.Thread(daemon=True, target=lambda: found.extend(
        [basis_evaluator(rows, "compiled"), basis_evaluator(rows, "compiled")]))
    worker.start()
    worker.join(timeout=60)
    assert not worker.is_alive(), "building the compiled basis evaluator hung"
    assert found[0] is found[1]
    np.testing.assert_allclose(found[0](_programs(["x0 * x1"]))[0], rows[0] * rows[1])
