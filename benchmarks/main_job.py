"""The main job's wall time, one source tree against another on the same machine.

Issue 15 asks for the main job (README's first command, ``skgp-ehsi`` on the bundled records)
to run at least 5 times as fast as before the compiled engine. Each tree (a folder holding a
``skgp_ehsi`` package: this checkout, or ``git archive <commit> | tar -x -C <folder>`` of an
older one) runs the command line as a user does, in a fresh process (imports, worker start
and the figures included), with ``PYTHONPATH`` set to the tree; seeds alternate between the
trees so that a change in the machine's load falls on both. Usage::

    python -m benchmarks.main_job --trees /work/snap_077fa70,. --seeds 0,1,2

It writes ``benchmarks/results/main_job.md``: the wall time of every run, each tree's median,
and the ratio of the first tree's median to each other's.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

from benchmarks.measured import package_versions
from benchmarks.report import md_table

OUTPUT = Path(__file__).resolve().parent / "results" / "main_job.md"


def run_once(tree: Path, seed: int, extra: list[str]) -> float:
    """Wall seconds of ``python -m skgp_ehsi --seed seed --quiet`` from ``tree``."""
    with tempfile.TemporaryDirectory() as folder:
        command = [sys.executable, "-m", "skgp_ehsi", "--output", str(Path(folder) / "out"),
                   "--quiet", "--seed", str(seed), *extra]
        environment = dict(os.environ, PYTHONPATH=str(tree))
        started = time.perf_counter()
        subprocess.run(command, cwd=tree, env=environment, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        return time.perf_counter() - started


def measure(trees: list[Path], seeds: list[int], extra: list[str]) -> list[dict]:
    """One row per tree and seed, the trees alternating within each seed."""
    return [{"tree": str(tree), "seed": seed, "wall_s": run_once(tree, seed, extra)}
            for seed in seeds for tree in trees]


def report(rows: list[dict], trees: list[Path], command: str) -> str:
    frame = pd.DataFrame(rows)
    medians = frame.groupby("tree", sort=False)["wall_s"].median()
    summary = pd.DataFrame({"median wall s": medians.round(1),
                            "first tree's median / this one's":
                                (medians.iloc[0] / medians).round(2)})
    lines = [
        "# The main job's wall time",
        "",
        f"Written by `{command}` on {datetime.date.today()} ({platform.machine()}, "
        f"{os.cpu_count()} cores; Python {platform.python_version()}, {package_versions()}). "
        "Each run is a fresh `python -m skgp_ehsi --quiet --seed S` process from the tree, "
        "figures included.",
        "",
        md_table(frame.rename(columns={"wall_s": "wall s"}), "{:.1f}"),
        "",
        md_table(summary, "{:g}"),
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trees", default=".", help="comma-separated source trees")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--args", default="", help="more skgp-ehsi options, quoted")
    parser.add_argument("--output", default=str(OUTPUT))
    args = parser.parse_args(argv)
    trees = [Path(tree).resolve() for tree in args.trees.split(",")]
    for tree in trees:
        if not (tree / "skgp_ehsi" / "__init__.py").is_file():
            parser.error(f"{tree} holds no skgp_ehsi package.")
    seeds = [int(seed) for seed in args.seeds.split(",")]
    rows = measure(trees, seeds, shlex.split(args.args))
    command = "python -m benchmarks.main_job " + " ".join(
        shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:]))
    text = report(rows, trees, command.strip())
    Path(args.output).write_text(text)
    print(text)
    return rows


if __name__ == "__main__":
    main()
