import numpy as np
from threadpoolctl import threadpool_info

from skgp_ehsi import GPRegressor, make_fitness


def test_fits_run_with_one_blas_thread_and_restore_the_callers():
    seen = []

    def sse_noting_threads(y, y_pred, w):
        seen.append(max((lib["num_threads"] for lib in threadpool_info()
                         if lib["user_api"] == "blas"), default=1))
        return np.sum(w * (y - y_pred) ** 2)

    before = [lib["num_threads"] for lib in threadpool_info()]
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (50, 2))
    metric = make_fitness(sse_noting_threads, greater_is_better=False)
    seen.clear()  # make_fitness tries the metric once
    GPRegressor(population_size=10, generations=1, metric=metric, random_state=0,
                n_jobs=1).fit(X, X[:, 0] * X[:, 1])
    # The first call is the estimator's check that the metric is finite on y, before the runs.
    assert len(seen) > 10 and set(seen[1:]) == {1}
    assert [lib["num_threads"] for lib in threadpool_info()] == before


def test_a_fitted_model_keeps_no_constant_fit_cache():
    # The cache travels with a run between parallel rounds; a kept model must not carry it.
    rng = np.random.default_rng(1)
    X = rng.uniform(-1, 1, (80, 2))
    model = GPRegressor(population_size=30, generations=4, n_runs=2, n_jobs=2,
                        random_state=0).fit(X, np.sin(X[:, 0]) * 0.7 + X[:, 1])
    assert model._run_states and all(not s.constant_fits for s in model._run_states)
