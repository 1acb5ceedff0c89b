"""Run the benchmarks and write ``results.md``, CSVs and PNG plots.

Usage::

    python -m benchmarks.run                 # the full run (about 20 minutes on 2 cores)
    python -m benchmarks.run --quick         # smoke run, seconds
    python -m benchmarks.run --families throughput,scaling --seeds 0,1,2

See benchmarks/README.md for what each family measures and every option.
"""

from __future__ import annotations

import os

# One core per fit: set before numpy loads (a no-op when the caller already imported it).
for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import pandas as pd  # noqa: E402

from . import accuracy, actuator, parallel, report, scaling, throughput, tools  # noqa: E402

FAMILIES = {"throughput": throughput, "accuracy": accuracy, "actuator": actuator,
            "scaling": scaling, "parallel": parallel}

FULL = {
    "population": 500, "generations": 30, "seeds": [0, 1], "throughput_seeds": 2,
    "throughput_samples": 2000, "noise_levels": [0.0, 0.1], "problems": [],
    "time_budget": 1.0, "time_budget_seeds": 1, "recovery_seconds": 10.0,
    "scaling_tools": list(tools.TOOLS), "scaling_samples": [1000, 10_000, 100_000, 1_000_000],
    "scaling_population": 100, "scaling_generations": 5, "gplearn_max_samples": 100_000,
    "scaling_populations": [100, 500, 2000], "scaling_population_samples": 2000,
    "parallel_problems": [(2000, 30), (100_000, 10)], "parallel_repeats": 2,
}

QUICK = {
    **FULL, "population": 40, "generations": 4, "seeds": [0], "throughput_seeds": 1,
    "throughput_samples": 300, "noise_levels": [0.1],
    "problems": ["nguyen1", "feynman_I_12_1@0.1"], "time_budget": 0.2, "recovery_seconds": 2.0,
    "scaling_samples": [1000], "scaling_population": 30, "scaling_generations": 2,
    "scaling_populations": [], "scaling_population_samples": 300,
    "parallel_problems": [(300, 2)], "parallel_repeats": 1,
}


def machine() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return {"cpu": cpu, "cores": os.cpu_count(), "load_average_at_start": load,
            "python": platform.python_version(), "platform": platform.platform(),
            "started": datetime.datetime.now().isoformat(timespec="seconds")}


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.run", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="tiny smoke settings")
    parser.add_argument("--families", default=",".join(FAMILIES),
                        help="comma-separated subset of " + ", ".join(FAMILIES))
    parser.add_argument("--tools", default=",".join(tools.TOOLS),
                        help="comma-separated subset of " + ", ".join(tools.TOOLS))
    parser.add_argument("--seeds", help="comma-separated seeds (default 0,1; quick 0)")
    parser.add_argument("--engine", choices=("numpy", "compiled", "auto"),
                        help="skgp_ehsi's engine in every family (default: GPRegressor's)")
    parser.add_argument("--population", type=int)
    parser.add_argument("--generations", type=int)
    parser.add_argument("--problems", help="problem names or families (nguyen, keijzer, "
                        "feynman), comma-separated")
    parser.add_argument("--noise", help="Feynman noise levels, comma-separated (default 0,0.1)")
    parser.add_argument("--time-budget", type=float, help="CPU seconds per equal-time fit; 0 "
                        "skips the equal-time comparison")
    parser.add_argument("--scaling-samples", help="comma-separated n_samples for (c)")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results"))
    parser.add_argument("--report-only", action="store_true", help="measure nothing: rebuild "
                        "results.md and the plots from the CSVs in --out")
    parser.add_argument("--fresh", action="store_true", help="report only the families run "
                        "now, not CSVs left in --out by earlier runs")
    parser.add_argument("--recovery-seconds", type=float, help="sympy time per recovery "
                        "check (default 10)")
    parser.add_argument("--note", help="a sentence for the report (how this run was made)")
    parser.add_argument("--quiet", action="store_true")
    return parser.parse_args(argv)


def settings_from(args) -> dict:
    settings = dict(QUICK if args.quick else FULL)
    settings["quick"] = args.quick
    if args.seeds:
        settings["seeds"] = [int(s) for s in args.seeds.split(",")]
    for key in ("population", "generations"):
        if getattr(args, key):
            settings[key] = getattr(args, key)
    if args.problems:
        settings["problems"] = args.problems.split(",")
    if args.noise:
        settings["noise_levels"] = [float(v) for v in args.noise.split(",")]
    if args.time_budget is not None:
        settings["time_budget"] = args.time_budget
    if args.recovery_seconds is not None:
        settings["recovery_seconds"] = args.recovery_seconds
    settings["engine"] = args.engine
    if args.scaling_samples:
        settings["scaling_samples"] = [int(float(v)) for v in args.scaling_samples.split(",")]
    wanted = set(args.tools.split(","))
    found = tools.available()
    settings["available"] = {t: found[t] and t in wanted for t in tools.TOOLS}
    settings["missing"] = [t for t in tools.TOOLS if t in wanted and not found[t]]
    settings["scaling_tools"] = [t for t in settings["scaling_tools"]
                                 if settings["available"][t]]
    return settings


def main(argv=None) -> dict[str, pd.DataFrame]:
    """Run the chosen families; return their tables (also written under ``--out``)."""
    args = parse_args(argv)
    settings = settings_from(args)
    started = time.perf_counter()

    def log(message):
        if not args.quiet:
            print(f"[{time.perf_counter() - started:7.1f} s] {message}", flush=True)

    settings["log"] = log
    # Set on every call, so that one run's engine does not leak into the next in-process.
    tools.SKGP_OPTIONS = {"engine": settings["engine"]} if settings["engine"] else {}
    info = machine()
    info["skgp_ehsi_engine"] = settings["engine"] or "GPRegressor's default"
    if settings["missing"]:
        log("not installed, skipped: " + ", ".join(settings["missing"])
            + ' (pip install -e ".[bench]")')
    os.makedirs(args.out, exist_ok=True)
    tables = {}
    for name in [] if args.report_only else args.families.split(","):
        tables[name] = pd.DataFrame(FAMILIES[name].run(settings))
        tables[name].to_csv(os.path.join(args.out, f"{name}.csv"), index=False)
    # Families not run now but measured earlier into the same folder join the report, so
    # that families can be run separately (or side by side) and reported together.
    info["families_run_now"] = "none (report only)" if args.report_only else args.families
    for name in FAMILIES:
        path = os.path.join(args.out, f"{name}.csv")
        if name not in tables and os.path.exists(path) and not args.fresh:
            tables[name] = pd.read_csv(path)
            info.setdefault("families_from_earlier_runs", []).append(name)
    empty = pd.DataFrame()
    figures = report.plots(args.out, *(tables.get(k, empty)
                                       for k in ("throughput", "accuracy", "actuator", "scaling")))
    info["load_average_at_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    info["total_seconds"] = round(time.perf_counter() - started, 1)
    write_markdown(args, settings, info, tables, figures)
    log(f"wrote {os.path.join(args.out, 'results.md')}")
    return tables


def write_markdown(args, settings, info, tables, figures) -> None:
    empty = pd.DataFrame()
    argv = list(sys.argv[1:])
    if "--note" in argv:  # the note is printed below, not repeated in the command
        del argv[argv.index("--note"): argv.index("--note") + 2]
    command = "python -m benchmarks.run " + " ".join(argv)
    lines = ["# Benchmark results", "",
             f"Command: `{command.strip()}`", ""]
    if args.note:
        lines += [f"Note: {args.note}", ""]
    lines += ["## Machine and versions", ""]
    lines += [f"- {k}: {v}" for k, v in info.items()]
    lines += [f"- {k}: {v}" for k, v in tools.versions().items()]
    lines += [f"- seeds: {settings['seeds']}; population {settings['population']}, "
              f"{settings['generations']} generations; equal-time budget "
              f"{settings['time_budget']} CPU s per fit (seeds "
              f"{settings['seeds'][: settings['time_budget_seeds']]})",
              "- times are CPU seconds of the fitting process (`time.process_time`), one "
              "BLAS/OpenMP thread; wall seconds are in the CSVs (the machine may be shared)."]
    if settings["missing"]:
        lines.append(f"- **not installed, not measured:** {', '.join(settings['missing'])}")
    lines += ["", "## Measured ratios against the targets", "",
              report.headline(tables.get("throughput", empty), tables.get("accuracy", empty),
                              tables.get("scaling", empty)), ""]
    t = tables.get("throughput", empty)
    if not t.empty:
        summary = t.groupby("variant")[["cpu_s", "wall_s", "programs_per_s",
                                        "node_evals_per_s", "train_r2", "size",
                                        "evaluations"]].median()
        lines += ["## (a) Throughput at identical settings", "",
                  f"Population {settings['population']}, {settings['generations']} "
                  f"generations, {settings['throughput_samples']} samples, 3 features, "
                  "add/sub/mul/div/tanh; medians over seeds.", "", report.md_table(summary), ""]
    a = tables.get("accuracy", empty)
    if not a.empty:
        lines += ["## (b) Ground-truth problems", ""]
        for budget, part in a.groupby("budget"):
            per_tool = part.groupby("tool").agg(
                mean_test_r2=("test_r2", lambda v: v.clip(lower=-1).mean()),
                median_test_r2=("test_r2", "median"), recovery_rate=("recovered", "mean"),
                median_size=("size", "median"), median_cpu_s=("cpu_s", "median"))
            r2 = part.groupby(["problem", "tool"])["test_r2"].median().unstack()
            rec = part.groupby(["problem", "tool"])["recovered"].mean().unstack()
            lines += [f"### Equal {budget} budget", "", report.md_table(per_tool), "",
                      "Median test R² per problem:", "", report.md_table(r2, "{:.6f}"), "",
                      "Exact-recovery rate per problem:", "", report.md_table(rec, "{:.2f}"),
                      ""]
    act = tables.get("actuator", empty)
    if not act.empty:
        summary = act.groupby(["tool", "record"])[["one_step_rms", "free_run_rms",
                                                   "diverged"]].agg(
            {"one_step_rms": "median", "free_run_rms": "median", "diverged": "sum"})
        lines += ["## (b) Actuator data (train -> validation_1, validation_2)", "",
                  "RMS in rad, medians over seeds; `diverged` counts diverged free runs. "
                  "Initial state of every free run: the first measured sample. Every tool "
                  "here fits the one-step problem with its regressor, which says nothing of "
                  "the free run; skgp_ehsi's identifier fitted to the simulation error, and "
                  "the main job (`skgp-ehsi`), are measured in `freerun.md` and in "
                  "docs/paper_experiment.rst.", "",
                  report.md_table(summary), ""]
    s = tables.get("scaling", empty)
    if not s.empty:
        lines += ["## (c) Scaling", "", report.md_table(s.drop(columns=["generations"])), ""]
    p = tables.get("parallel", empty)
    if not p.empty:
        lines += ["## (d) Parallel scoring (wall time, both cores)", "",
                  "The throughput problem with the library's defaults, fitted with `n_jobs=1` "
                  "and `n_jobs=2` (same seed); `same_model`: equal expression and training "
                  "loss.", "", report.md_table(p.set_index("n_samples")), ""]
    # Named, not embedded: the docs include this file from another folder, where a relative
    # image path would not resolve (and Sphinx warns); the PNGs sit beside this file.
    lines += ["## Plots", "", "In this folder: " + ", ".join(f"`{f}`" for f in figures) + ".",
              ""]
    with open(os.path.join(args.out, "results.md"), "w") as handle:
        handle.write("\n".join(lines))


if __name__ == "__main__":
    main()
