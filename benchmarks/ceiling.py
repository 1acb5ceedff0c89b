"""Where the time of the no-constant-fit throughput fit goes, without a profiler's overhead.

    python -m benchmarks.ceiling

Times (CPU seconds, one core) the throughput problem's fit (population 500, 30 generations,
2,000 samples, constant fitting off): the whole fit, fastest and median of 5; then, in the
fastest of 3 fits with timers wrapped around them, its parts (scoring, breeding, recording with
the Pareto archive, the initial population); the programs really scored and their function
nodes; and the floor of the arithmetic, one bare 2,000-sample ``np.multiply`` per function
node. The issue's target of 1/20 of gplearn's time is compared with these parts in the closing
notes.
"""

from __future__ import annotations

import time

import numpy as np

from . import throughput

SETTINGS = {"population_size": 500, "generations": 30, "function_set": throughput.FUNCTIONS,
            "random_state": 0, "const_optimization_share": 0.0, "n_jobs": 1}


def _fit(X, y) -> float:
    from skgp_ehsi import GPRegressor

    started = time.process_time()
    GPRegressor(**SETTINGS).fit(X, y)
    return time.process_time() - started


def _timed(name, function, spent):
    def wrapper(*args, **kwargs):
        started = time.process_time()
        try:
            return function(*args, **kwargs)
        finally:
            spent[name] = spent.get(name, 0.0) + time.process_time() - started

    return wrapper


def main() -> None:
    import skgp_ehsi.gp.evolution as evolution
    import skgp_ehsi.gp.parallel as parallel

    X, y = throughput.data(2000)
    totals = sorted(_fit(X, y) for _ in range(5))
    print(f"fit CPU s: fastest {totals[0]:.3f}, median {totals[2]:.3f}")

    spent: dict[str, float] = {}
    scored: list = []
    originals = {name: getattr(evolution, name)
                 for name in ("_breed", "_record", "_initial_state")}
    score, score_batch = evolution._Generation.score, parallel.score_batch

    def spying_batch(programs, *args, **kwargs):
        scored.extend(programs)
        return score_batch(programs, *args, **kwargs)

    try:
        for name, function in originals.items():
            setattr(evolution, name, _timed(name.strip("_"), function, spent))
        evolution._Generation.score = _timed("score", score, spent)
        parallel.score_batch = spying_batch
        best = None
        for _ in range(3):
            spent.clear()
            scored.clear()
            total = _fit(X, y)
            if best is None or total < best[0]:
                best = (total, dict(spent), list(scored))
    finally:
        for name, function in originals.items():
            setattr(evolution, name, function)
        evolution._Generation.score, parallel.score_batch = score, score_batch
    total, parts, programs = best
    print(f"parts of the fastest of 3 timed fits ({total:.3f} s): "
          + ", ".join(f"{name} {seconds:.3f}" for name, seconds in parts.items()))
    nodes = np.array([np.count_nonzero(p.codes >= 0) for p in programs])
    print(f"programs scored {len(programs)}, function nodes {int(nodes.sum())} "
          f"({nodes.mean():.1f} per program)")
    rng = np.random.default_rng(0)
    a, b, out = rng.random(2000), rng.random(2000), np.empty(2000)
    started = time.process_time()
    for _ in range(int(nodes.sum())):
        np.multiply(a, b, out)
    print(f"floor: one bare 2,000-sample multiply per function node, "
          f"{time.process_time() - started:.3f} s")


if __name__ == "__main__":
    main()
