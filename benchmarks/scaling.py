"""(c) Scaling with the number of samples and the population: time and peak memory.

Each point runs in a fresh subprocess (``python -m benchmarks.scaling TOOL N POP GENS SEED``)
so that its peak memory is its own: the child reports CPU and wall time of the fit, its peak
resident set size (``ru_maxrss``, which includes the interpreter and the imported libraries;
the ``baseline_rss_mib`` column is the same process just before the fit) and the peak of
numpy/Python allocations during the fit (``tracemalloc``, blind to C++ allocations, so only
meaningful for skgp_ehsi and gplearn). Data: the throughput problem with ``N`` samples.
skgp_ehsi runs on its ``ENGINE`` (``python -m benchmarks.scaling skgp_ehsi N POP GENS SEED
compiled``; default its default engine; ``benchmarks.run --engine`` sets it for the family).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

FUNCTIONS = ("add", "sub", "mul", "div", "tanh")


def _child(tool: str, n_samples: int, population: int, generations: int, seed: int,
           engine: str | None = None) -> dict:
    import resource
    import tracemalloc

    import numpy as np

    from . import throughput, tools

    X, y = throughput.data(n_samples, seed)
    options = {"engine": engine} if engine and tool == "skgp_ehsi" else {}
    baseline = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    tracemalloc.start()
    with np.errstate(all="ignore"):
        fitted = tools.fit(tool, X, y, population=population, generations=generations,
                           functions=FUNCTIONS, seed=seed, options=options)
    _, traced = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return {"tool": tool, "engine": options.get("engine", "-"), "n_samples": n_samples,
            "population": population,
            "generations": generations, "cpu_s": fitted.cpu_seconds,
            "wall_s": fitted.wall_seconds, "peak_rss_mib": peak, "baseline_rss_mib": baseline,
            "traced_peak_mib": traced / 2**20}


def measure(tool, n_samples, population, generations, seed, timeout=1800,
            engine=None) -> dict:
    """One point, in a subprocess with one BLAS/OpenMP thread."""
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    done = subprocess.run(
        [sys.executable, "-m", "benchmarks.scaling", tool, str(n_samples), str(population),
         str(generations), str(seed), *([engine] if engine else [])],
        capture_output=True, text=True, env=env, cwd=root, timeout=timeout, check=True,
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def run(settings: dict) -> list[dict]:
    rows = []
    seed = settings["seeds"][0]
    for tool in settings["scaling_tools"]:
        if not settings["available"][tool]:
            continue
        for n in settings["scaling_samples"]:
            if tool == "gplearn" and n > settings["gplearn_max_samples"]:
                continue
            rows.append({"sweep": "n_samples", **measure(
                tool, n, settings["scaling_population"], settings["scaling_generations"], seed,
                engine=settings.get("engine"))})
            settings["log"](f"scaling {tool} n={n}: {rows[-1]['cpu_s']:.1f} s, "
                            f"{rows[-1]['peak_rss_mib']:.0f} MiB")
        for population in settings["scaling_populations"]:
            rows.append({"sweep": "population", **measure(
                tool, settings["scaling_population_samples"], population,
                settings["scaling_generations"], seed, engine=settings.get("engine"))})
    return rows


if __name__ == "__main__":
    tool, n, population, generations, seed = sys.argv[1:6]
    engine = sys.argv[6] if len(sys.argv) > 6 else None
    print(json.dumps(_child(tool, int(n), int(population), int(generations), int(seed),
                            engine)))
