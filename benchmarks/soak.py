"""Soak test: one long run, memory sampled over the generations, to show that it stays flat.

A small population evolves for thousands of generations while the process's resident memory
(RSS) and the Python heap traced by ``tracemalloc`` are sampled every ``--every`` generations.
The one structure that grows by design is the run's history (one row per generation, the
``history_`` table); its size is measured apart and subtracted, so what is left is what could
leak: programs, populations, caches, the Pareto archive, numpy buffers.

Run from the repository root::

    python benchmarks/soak.py                       # 5000 generations (~7 min on 2 cores)
    python benchmarks/soak.py --generations 500     # a quick look

The fit runs in the engine directly (``evolve`` with a callback) because the estimator has no
per-generation hook; it is the same loop ``GPRegressor.fit`` runs.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

from skgp_ehsi import GPRegressor, __version__
from skgp_ehsi._common.params import build_config
from skgp_ehsi.gp.evaluate import feature_rows
from skgp_ehsi.gp.evolution import evolve
from skgp_ehsi.gp.parallel import FitData

MB = 1024.0 * 1024.0


def rss_bytes() -> int:
    """Resident set size of this process (psutil if installed, else /proc)."""
    try:
        import psutil
    except ImportError:
        with open("/proc/self/statm") as stream:
            return int(stream.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    return psutil.Process().memory_info().rss


def history_bytes(history: list[dict]) -> int:
    """Memory of the history rows: the dicts, their float and int values (keys are shared)."""
    if not history:
        return 0
    row = history[-1]
    per_row = sys.getsizeof(row) + sum(sys.getsizeof(v) for v in row.values())
    return per_row * len(history) + sys.getsizeof(history)


def slope_per_1000(generations: np.ndarray, values: np.ndarray) -> float:
    """Least-squares growth of ``values`` per 1000 generations."""
    if generations.size < 2:
        return float("nan")
    return float(np.polyfit(generations, values, 1)[0] * 1000.0)


def run(generations, population, every, n_samples, seed, trace=True, max_seconds=None,
        parsimony=0.0):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-2, 2, (n_samples, 3))
    y = X[:, 0] * X[:, 1] + np.tanh(X[:, 2]) + 0.01 * rng.standard_normal(n_samples)
    estimator = GPRegressor(population_size=population, generations=generations,
                            parsimony_coefficient=parsimony)
    config = build_config(estimator.get_params(), X.shape[1])
    data = FitData(feature_rows(X), np.ascontiguousarray(y), np.ones(n_samples))
    samples = []
    started = time.perf_counter()

    def sample(state):
        generation = state.n_generations
        seconds = time.perf_counter() - started
        if max_seconds is not None and seconds > max_seconds:
            raise KeyboardInterrupt  # the time budget: evolve keeps the run, as on Ctrl-C
        if generation % every and generation != generations:
            return
        current, peak = tracemalloc.get_traced_memory() if trace else (0, 0)
        samples.append(
            {
                "generation": generation,
                "rss": rss_bytes(),
                "traced": current,
                "traced_peak": peak,
                "history": history_bytes(state.history),
                "mean_size": float(np.mean([p.size for p in state.programs])),
                "pareto": len(state.pareto.best_by_size),
                "best_error": state.best_loss,
                "seconds": seconds,
            }
        )
        print(f"generation {generation}: RSS {samples[-1]['rss'] / MB:.1f} MB, traced "
              f"{current / MB:.2f} MB, {seconds:.0f} s", file=sys.stderr, flush=True)

    if trace:
        tracemalloc.start()
    state = evolve(config, data, np.random.default_rng(seed), callback=sample)
    if trace:
        tracemalloc.stop()
    return state, samples


def report(samples, args, elapsed: float) -> str:
    gens = np.array([s["generation"] for s in samples], dtype=float)
    rss = np.array([s["rss"] for s in samples], dtype=float)
    traced = np.array([s["traced"] for s in samples], dtype=float)
    hist = np.array([s["history"] for s in samples], dtype=float)
    # Judge the second half only: in the first the search is still finding its structure, the
    # programs grow from a few nodes to their working size and the caches fill.
    settled = gens >= gens[-1] / 2
    lines = [
        "# Soak: memory over a long fit",
        "",
        f"`python benchmarks/soak.py --generations {args.generations} --population "
        f"{args.population} --every {args.every} --samples {args.samples} --parsimony "
        f"{args.parsimony:g}`, "
        f"skgp_ehsi {__version__}, Python {platform.python_version()}, numpy {np.__version__}, "
        f"{os.cpu_count()} CPU(s); {elapsed:.0f} s wall time"
        f"{' with tracemalloc on' if args.trace else ''}; {int(gens[-1])} generations reached.",
        "",
        "One run (`evolve`, the loop of `GPRegressor.fit`), default settings otherwise "
        "(linear scaling, constant fitting of the best 10 %, roulette, elitism 0.2). Without "
        "parsimony the programs bloat towards the depth limit, which slows the run and grows "
        "memory legitimately; with it the sizes settle, so growth that remains would be a "
        "leak. RSS is the "
        "process's resident memory; traced is the Python heap seen by tracemalloc; history is "
        "the per-generation table, which grows by design and is subtracted in the last column.",
        "",
        "| generation | RSS (MB) | traced (MB) | history (MB) | traced - history (MB) "
        "| mean program size | Pareto sizes | best error | seconds |",
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for s in samples:
        lines.append(
            f"| {s['generation']} | {s['rss'] / MB:.1f} | {s['traced'] / MB:.2f} | "
            f"{s['history'] / MB:.2f} | {(s['traced'] - s['history']) / MB:.2f} | "
            f"{s['mean_size']:.1f} | {s['pareto']} | {s['best_error']:.4g} | "
            f"{s['seconds']:.0f} |"
        )
    lines += [
        "",
        "## Summary",
        "",
        f"- RSS: {rss[0] / MB:.1f} MB at generation {int(gens[0])}, "
        f"{rss[-1] / MB:.1f} MB at generation {int(gens[-1])}; over the second half "
        f"(from generation {int(gens[settled][0])}) "
        f"{slope_per_1000(gens[settled], rss[settled]) / MB:+.2f} MB per 1000 generations.",
        f"- Traced Python heap over the second half: "
        f"{slope_per_1000(gens[settled], traced[settled]) / MB:+.3f}"
        f" MB per 1000 generations, of which the history table "
        f"{slope_per_1000(gens[settled], hist[settled]) / MB:+.3f} MB; the rest "
        f"{slope_per_1000(gens[settled], (traced - hist)[settled]) / MB:+.3f} MB per 1000 "
        "generations.",
        f"- Traced peak: {max(s['traced_peak'] for s in samples) / MB:.2f} MB.",
    ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--generations", type=int, default=5000)
    parser.add_argument("--population", type=int, default=50)
    parser.add_argument("--every", type=int, default=250)
    parser.add_argument("--samples", type=int, default=200, help="training samples")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--parsimony", type=float, default=0.0005,
                        help="parsimony_coefficient; > 0 holds program sizes steady, so that "
                        "growth left is not bloat")
    parser.add_argument("--no-tracemalloc", dest="trace", action="store_false",
                        help="RSS only; tracemalloc slows the fit about twofold")
    parser.add_argument("--max-seconds", type=float, default=None,
                        help="stop early after this long (the report says where)")
    parser.add_argument("--output", type=Path,
                        default=Path(__file__).parent / "results" / "soak.md")
    args = parser.parse_args(argv)
    started = time.perf_counter()
    _, samples = run(args.generations, args.population, args.every, args.samples, args.seed,
                     args.trace, args.max_seconds, args.parsimony)
    text = report(samples, args, time.perf_counter() - started)
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
