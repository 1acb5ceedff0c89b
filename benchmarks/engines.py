"""The numpy and the compiled engine side by side: scoring throughput and whole fits.

Two measurements, both on one core (BLAS at one thread, ``n_jobs=1``), CPU seconds:

- scoring: :func:`skgp_ehsi.gp.parallel.score_batch` on the same population of 500 random
  programs (ramped half-and-half, depths 3-6) on 2,000 samples, for an add/sub/mul library and
  for add/sub/mul/div/tanh; the fastest of 5 calls after a warm-up, in node-samples per second;
- identifier: ``GPSystemIdentifier`` on the bundled actuator at a small budget
  (``IDENTIFIER``), seeds 0-2, with each engine (the compiled one runs the whole simulation
  loop compiled);
- fits: ``GPRegressor`` at the throughput family's settings (population 500, 30 generations,
  2,000 samples, add/sub/mul/div/tanh, ``const_optimization_share=0``) on two targets over
  ``random_state`` 0-4 with each engine: CPU seconds and test R² per seed (the engines evolve
  different models from the same seed, since their ``tanh`` differs in the last bit), and
  again with ``GPRegressor``'s defaults (constant fitting on); and, in the same run, pyoperon
  (its defaults: no local search) and gplearn at the same population, generations and
  library, with the ratios of the median CPU times.

Usage::

    python -m benchmarks.engines      # writes benchmarks/results/engines.md
    python -m benchmarks.engines --latency-only   # writes engines_latency.md, in minutes

The first compiled call builds numba's cache (once per install); a tiny fit of each estimator
in a fresh interpreter, with the cache empty and then filled, and on the numpy engine, is
measured apart as the first-fit latency.
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from sklearn.metrics import r2_score  # noqa: E402

from benchmarks.report import md_table  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
TARGETS = {
    "x0*x1 + tanh(x2) + x2^2/2": lambda x: x[:, 0] * x[:, 1] + np.tanh(x[:, 2])
    + x[:, 2] ** 2 / 2,
    "x0*x1 + tanh(x2) - 0.5*x0/(1 + x2^2)": lambda x: x[:, 0] * x[:, 1] + np.tanh(x[:, 2])
    - 0.5 * x[:, 0] / (1 + x[:, 2] ** 2),
}
ENGINES = ("numpy", "compiled")
FUNCTIONS = ("add", "sub", "mul", "div", "tanh")


def _data(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-3, 3, (n, 3))


def scoring(repeats: int = 5) -> list[dict]:
    from skgp_ehsi.gp.evaluate import feature_rows
    from skgp_ehsi.gp.fitness import BUILTIN_METRICS
    from skgp_ehsi.gp.init import TerminalSpec, initial_population
    from skgp_ehsi.gp.parallel import FitData, ScoreSettings, score_batch
    from skgp_ehsi.gp.primitives import FunctionSet

    X = _data(2000, 0)
    y = TARGETS["x0*x1 + tanh(x2) + x2^2/2"](X)
    data = FitData(feature_rows(X), y, np.ones_like(y))
    rows = []
    for library in (("add", "sub", "mul"), ("add", "sub", "mul", "div", "tanh")):
        functions = FunctionSet.from_names(library)
        population = initial_population(np.random.default_rng(1), 500, (3, 6), functions,
                                        TerminalSpec(3, (-1.0, 1.0)), max_depth=20)
        node_samples = sum(p.size for p in population) * len(y)
        for engine in ENGINES:
            settings = ScoreSettings(BUILTIN_METRICS["sse"], True, 10, engine)
            score_batch(population[:10], data, settings, False)  # warm-up
            best = np.inf
            for _ in range(repeats):
                started = time.process_time()
                score_batch(population, data, settings, False)
                best = min(best, time.process_time() - started)
            rows.append({"library": "/".join(library), "engine": engine,
                         "cpu_ms": 1e3 * best, "node_samples_per_s": node_samples / best})
    return rows


#: The peers at the same settings, through benchmarks.tools: pyoperon with its defaults (no local
#: search), gplearn with its own.
PEERS = ("pyoperon", "gplearn")


#: GPRegressor's two settings: the throughput family's (no local search, as pyoperon's
#: defaults) and its defaults (constant fitting of the best 10 % of each generation).
SETTINGS = {"no constant fitting": {"const_optimization_share": 0.0}, "defaults": {}}


def fits(seeds=range(5)) -> list[dict]:
    from skgp_ehsi import GPRegressor

    from . import tools

    available = tools.available()
    X, X_test = _data(2000, 0), _data(2000, 1)
    for engine in ENGINES:  # numba compiles (or loads) every kernel a fit uses, untimed
        GPRegressor(population_size=20, generations=2, engine=engine,
                    const_optimization_share=0.5).fit(X[:100], X[:100, 0] * X[:100, 1])
    rows = []
    for name, target in TARGETS.items():
        y, y_test = target(X), target(X_test)
        for settings, options in SETTINGS.items():
            for engine in ENGINES:
                for seed in seeds:
                    model = GPRegressor(population_size=500, generations=30, n_jobs=1,
                                        function_set=FUNCTIONS, random_state=seed,
                                        engine=engine, **options)
                    started = time.process_time()
                    model.fit(X, y)
                    rows.append({"target": name, "settings": settings, "engine": engine,
                                 "seed": seed, "cpu_s": time.process_time() - started,
                                 "test_r2": model.score(X_test, y_test),
                                 "size": model.program_.size})
        for peer in (p for p in PEERS if available[p]):
            for seed in seeds:
                fitted = tools.fit(peer, X, y, population=500, generations=30,
                                   functions=FUNCTIONS, seed=seed)
                rows.append({"target": name, "settings": "defaults", "engine": peer,
                             "seed": seed, "cpu_s": fitted.cpu_seconds,
                             "test_r2": float(r2_score(y_test, fitted.predict(X_test))),
                             "size": fitted.size})
    return rows


def ratios(fit_rows: pd.DataFrame) -> pd.DataFrame:
    """Each engine's median fit CPU time over each peer's (at its defaults), per target and
    settings (same seeds, one run), and the medians of test R²."""
    medians = fit_rows.groupby(["target", "settings", "engine"])[["cpu_s", "test_r2"]].median()
    table = []
    for (target, settings, engine), row in medians.iterrows():
        if engine not in ENGINES:
            continue
        entry = {"target": target, "settings": settings, "engine": engine,
                 "test_r2": round(row["test_r2"], 5)}
        for peer in PEERS:
            if (target, "defaults", peer) in medians.index:
                peer_row = medians.loc[(target, "defaults", peer)]
                entry[f"cpu / {peer}"] = round(row["cpu_s"] / peer_row["cpu_s"], 3)
                entry[f"{peer} test_r2"] = round(peer_row["test_r2"], 5)
        table.append(entry)
    return pd.DataFrame(table)


#: GPSystemIdentifier on the bundled actuator: a small budget, multiple shooting over 10-step
#: segments after 5 one-step generations, the other parameters at their defaults (term models,
#: "auto" lags, refinement by free run).
IDENTIFIER = dict(speed="derived", speed_time_constant=0.02, function_set=("add", "sub", "mul",
                  "tanh"), init_depth=(2, 4), population_size=150, generations=25, horizon=10,
                  switch_generation=5, n_jobs=1)


def identifier_fits(seeds=range(3)) -> list[dict]:
    from skgp_ehsi import GPSystemIdentifier
    from skgp_ehsi.datasets import load_actuator_records

    records = load_actuator_records()
    # Warm-up: the compiled simulation loop is built (or read from numba's cache) once.
    GPSystemIdentifier(engine="compiled", **(IDENTIFIER | {"population_size": 10,
                       "generations": 2, "switch_generation": 1})).fit(records["train"][:200])
    rows = []
    for engine in ENGINES:
        for seed in seeds:
            model = GPSystemIdentifier(engine=engine, random_state=seed, **IDENTIFIER)
            started = time.process_time()
            model.fit(records["train"])
            rows.append({"engine": engine, "seed": seed,
                         "cpu_s": time.process_time() - started,
                         "validation_1_r2": model.score(records["validation_1"])})
    return rows


_TINY_FITS = {
    "GPRegressor": (
        "from skgp_ehsi import GPRegressor; X = np.random.default_rng(0).normal(size=(50, 2)); "
        "GPRegressor(population_size=20, generations=2, engine=ENGINE).fit(X, X[:, 0])"),
    "GPSystemIdentifier": (
        "from skgp_ehsi import GPSystemIdentifier; rng = np.random.default_rng(0); "
        "u = rng.uniform(-1, 1, 200); y = np.convolve(u, [0.0, 0.5, 0.3])[:200]; "
        "GPSystemIdentifier(population_size=20, generations=2, engine=ENGINE).fit(u[:, None], y)"),
}


def first_fit_latency() -> list[dict]:
    """Wall seconds of a tiny fit in a fresh interpreter, import included: on the numpy engine,
    and on the compiled one with numba's cache empty (it compiles every kernel and writes the
    cache) and then filled (it loads the kernels), per estimator."""
    import subprocess
    import sys
    import tempfile

    rows = []
    with tempfile.TemporaryDirectory() as cache:
        for estimator, fit in _TINY_FITS.items():
            for engine, state in (("numpy", "-"), ("compiled", "empty"), ("compiled", "filled")):
                code = ("import time; t = time.perf_counter(); import numpy as np; "
                        + fit.replace("ENGINE", repr(engine))
                        + "; print(time.perf_counter() - t)")
                # One cache folder per estimator, so that "empty" means empty.
                env = {**os.environ, "NUMBA_CACHE_DIR": os.path.join(cache, estimator)}
                out = subprocess.run([sys.executable, "-c", code], capture_output=True,
                                     text=True, check=True, env=env)
                rows.append({"estimator": estimator, "engine": engine, "numba cache": state,
                             "wall_s": round(float(out.stdout.strip().splitlines()[-1]), 2)})
    return rows


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--quick", action="store_true", help="one seed, one repeat")
    parser.add_argument("--latency-only", action="store_true",
                        help="only the first-fit latency, into engines_latency.md")
    args = parser.parse_args(argv)
    import numba
    import sklearn

    written = (f"on {datetime.date.today().isoformat()} ({platform.machine()}, "
               f"{os.cpu_count()} cores, Python {platform.python_version()}, numpy "
               f"{np.__version__}, numba {numba.__version__}, scikit-learn "
               f"{sklearn.__version__})")
    latency = [
        "## First-fit latency: a tiny fit in a fresh interpreter, import included", "",
        "Population 20, 2 generations; wall seconds. With numba's cache empty the first "
        "compiled fit compiles the kernels and writes the cache (once per install and "
        "version); later interpreters load them.", "",
        md_table(pd.DataFrame(first_fit_latency())), "",
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    if args.latency_only:
        lines = ["# First-fit latency of the engines", "",
                 f"Written by `python -m benchmarks.engines --latency-only` {written}.", "",
                 *latency]
        (args.out / "engines_latency.md").write_text("\n".join(lines))
        print("\n".join(lines))
        return
    score_rows = pd.DataFrame(scoring(1 if args.quick else 5))
    fit_rows = pd.DataFrame(fits(range(1) if args.quick else range(5)))
    identifier_rows = pd.DataFrame(identifier_fits(range(1) if args.quick else range(3)))
    summary = fit_rows.groupby(["target", "settings", "engine"]).agg(
        cpu_s_median=("cpu_s", "median"), cpu_s_min=("cpu_s", "min"),
        cpu_s_max=("cpu_s", "max"), test_r2_median=("test_r2", "median"),
        test_r2_min=("test_r2", "min")).reset_index()
    lines = [
        "# The numpy and the compiled engine", "",
        f"Written by `python -m benchmarks.engines` {written}; one core, CPU seconds.", "",
        *latency,
        "## Scoring 500 random programs on 2,000 samples (fastest of the repeats)", "",
        md_table(score_rows), "",
        "## Fits, seeds 0-4: median and range", "", md_table(summary), "",
        "## Fit CPU time against the peers (ratio of medians)", "",
        "Issue 15's targets: without constant fitting, compiled at most 0.5 of pyoperon's and "
        "1/20 (0.05) of gplearn's CPU time on every target; with the defaults, at most 2 times "
        "pyoperon's, at a higher test R².", "", md_table(ratios(fit_rows)), "",
        "## Fits, per seed", "", md_table(fit_rows), "",
        "## GPSystemIdentifier on the bundled actuator (IDENTIFIER: population 150, 25 "
        "generations, multiple shooting; the rest at the defaults), seeds 0-2",
        "", md_table(identifier_rows), "",
    ]
    (args.out / "engines.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
