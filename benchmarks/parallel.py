"""(d) Parallel scoring: wall time with ``n_jobs=1`` and ``n_jobs=2``, and the same model.

skgp_ehsi scores a generation in joblib batches when the work is large enough to pay for the
dispatch (``MIN_PARALLEL_WORK`` node-samples per call) and stays serial otherwise. This family
measures both sides of that rule on the throughput problem, with the library's defaults
(constant optimisation on): a small problem (2,000 samples), where the fit must not get slower
with two workers, and a large one (100,000 samples), where it should get faster. Each row also
says whether the two fits returned the same model (expression and training loss), which the
library promises for any ``n_jobs``.

Wall time is the measure here (two processes work at once), so this family needs both cores
free: the runner runs families one after the other, and this one must not run beside another
job. The worker processes are started by a small parallel fit before the timed ones (loky keeps
them between fits), so the figures are those of the batching, not of process start-up, which a
first fit in a session pays once (about 1.5 s here). Each fit runs ``parallel_repeats`` times,
alternating ``n_jobs``, and the fastest time of each is reported.
"""

from __future__ import annotations

import time

from . import throughput

FUNCTIONS = throughput.FUNCTIONS


def _fit(X, y, population, generations, seed, n_jobs):
    from skgp_ehsi import GPRegressor

    model = GPRegressor(population_size=population, generations=generations,
                        function_set=FUNCTIONS, random_state=seed, n_jobs=n_jobs)
    started = time.perf_counter()
    model.fit(X, y)
    return model, time.perf_counter() - started


def _warm_up(seed) -> None:
    """One small serial fit, and one small parallel fit that starts the worker processes."""
    from skgp_ehsi.gp import parallel

    X, y = throughput.data(200, seed)
    _fit(X, y, 20, 2, seed, 1)
    limit = parallel.MIN_PARALLEL_WORK
    parallel.MIN_PARALLEL_WORK = 0  # force the parallel path once
    try:
        _fit(X, y, 20, 1, seed, 2)
    finally:
        parallel.MIN_PARALLEL_WORK = limit


def run(settings: dict) -> list[dict]:
    rows = []
    if not settings["available"]["skgp_ehsi"]:
        return rows
    seed = settings["seeds"][0]
    _warm_up(seed)
    for n_samples, generations in settings["parallel_problems"]:
        X, y = throughput.data(n_samples, seed)
        # Alternated and repeated, the fastest of each kept: the first fit of a process is
        # slower (caches warm up) and this VM's speed drifts by tens of percent.
        times, models = {1: [], 2: []}, {}
        for n_jobs in (1, 2) * settings["parallel_repeats"]:
            models[n_jobs], seconds = _fit(X, y, settings["population"], generations, seed,
                                           n_jobs)
            times[n_jobs].append(seconds)
        serial, parallel = models[1], models[2]
        serial_s, parallel_s = min(times[1]), min(times[2])
        same = (serial.program_.to_infix() == parallel.program_.to_infix()
                and serial.best_error_ == parallel.best_error_)
        rows.append({"tool": "skgp_ehsi", "n_samples": n_samples,
                     "population": settings["population"], "generations": generations, "seed": seed,
                     "wall_s_n_jobs_1": serial_s, "wall_s_n_jobs_2": parallel_s,
                     "speedup": serial_s / parallel_s, "same_model": same})
        settings["log"](f"parallel n={n_samples}: {serial_s:.1f} s serial, "
                        f"{parallel_s:.1f} s with 2 jobs, same model: {same}")
    return rows
