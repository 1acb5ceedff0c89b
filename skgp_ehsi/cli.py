"""``skgp-ehsi``: the paper's experiment on the bundled records or on your own CSV logs.

Run ``skgp-ehsi --help`` for the options. By default it identifies the bundled actuator with
several GP runs, reports the best two equations and a linear ARX baseline with one-step and
free-run RMS errors on the training and both validation records, and writes the results
(JSON, CSV, PNG) into ``--output``.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
import warnings
from collections.abc import Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd

from ._common.params import PAPER_SETTINGS
from ._extras import install_hint
from ._regressor import FitInterruptedWarning, GPRegressor
from .dynamics import DynamicFeatures
from .experiment import (
    MAIN_JOB_SETTINGS,
    ExperimentInterrupted,
    ExperimentResult,
    compare_table,
    run_experiment,
    stability_sentence,
)
from .experiment._output_folder import OutputFolder
from .experiment._outputs import result_file_names, write_results, write_search_results
from .experiment._user_records import ColumnMap, read_user_records, split_record

__all__ = ["build_parser", "main"]

DEFAULTS = {"population_size": 200, "generations": 30, "n_runs": 4}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="skgp-ehsi",
        description=(
            "Identify an electro-hydraulic actuator (or any command-in, position-out system) "
            "with genetic programming, as in Bamshad, Jegal & Yang (2015): fit the next "
            "position from the current position x1, speed x2 and command x3 on a training "
            "record, and report RMS errors one step ahead and in free run on it and on "
            "validation records, beside a linear ARX baseline."
        ),
        epilog=(
            "Without --train the bundled simulated actuator records are used (train, "
            "validation_1, validation_2). Results: results.json, metrics.csv, history.csv, "
            "runs.csv, pareto_front.csv, candidates.csv, free_run_<record>.csv and, when "
            "matplotlib is installed, PNG figures; README.md documents the JSON layout."
        ),
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    run = parser.add_argument_group("the run")
    run.add_argument("--output", type=Path, default=Path("skgp_ehsi_results"),
                     help="folder for the results (created if missing)")
    run.add_argument("--seed", type=int, default=0,
                     help="random seed: the same seed gives the same models")
    run.add_argument("--runs", type=int, default=DEFAULTS["n_runs"],
                     help="independent GP runs; the best models of all runs compete")
    run.add_argument("--population", type=int, default=DEFAULTS["population_size"],
                     help="programs per generation")
    run.add_argument("--generations", type=int, default=DEFAULTS["generations"],
                     help="generations per run, the initial one included")
    run.add_argument("--paper", action="store_true",
                     help="the paper's procedure: its exact GP settings (population 50, 300 "
                          "generations, init depth 3-10, no linear scaling or constant "
                          "fitting), without our prior-knowledge seeds and output-error "
                          "refit; --population and --generations are then ignored")
    run.add_argument("--n-jobs", type=int, default=-1,
                     help="parallel workers (-1: all cores); results do not depend on it")
    run.add_argument("--models", type=int, default=2, help="GP equations to report")
    run.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    run.add_argument("--quiet", action="store_true", help="no per-generation progress")

    data = parser.add_argument_group("your own data (CSV, one row per sample)")
    data.add_argument("--train", type=Path,
                      help="training record; alone, it is split 60/20/20 into training and "
                           "two validation parts")
    data.add_argument("--validation", type=Path, action="append", default=[],
                      help="validation record (repeat for several)")
    data.add_argument("--command-column", default="command", help="command column")
    data.add_argument("--position-column", default="position", help="position column")
    data.add_argument("--speed-column", default="speed",
                      help="speed column; if the files lack it, speed is derived from the "
                           "position with the filter of --speed-time-constant")
    data.add_argument("--time-column", default="time",
                      help="time stamps in seconds, evenly spaced; 'none' if there is none")
    data.add_argument("--sampling-period", type=float,
                      help="sampling period in seconds (needed with --time-column none)")
    data.add_argument("--units",
                      help="unit of the position (for example mm or rad), shown in tables and "
                           "figures; without it none is shown for your own files (the bundled "
                           "records are in rad)")
    data.add_argument("--speed-time-constant", type=float,
                      help="time constant [s] of the low-pass that produced (or derives) the "
                           "speed; the free-run simulation filters its own speed with it "
                           "(bundled data: 0.02)")
    return parser


def _load(args: argparse.Namespace) -> tuple[dict[str, pd.DataFrame], DynamicFeatures, dict]:
    if args.train is None:
        if args.validation:
            raise ValueError("--validation needs --train.")
        from .datasets import load_actuator, load_actuator_records

        tau = load_actuator().speed_time_constant
        return load_actuator_records(), DynamicFeatures(speed_time_constant=tau), {
            "source": "bundled simulated actuator records (skgp_ehsi.datasets)",
            "variable_names": ["x1", "x2", "x3"], "quantity": "position",
            "unit": args.units or "rad", "command_unit": "V",
        }
    time_column = None if args.time_column.lower() == "none" else args.time_column
    columns = ColumnMap(
        command=args.command_column,
        position=args.position_column,
        speed=args.speed_column,
        time=time_column,
        sampling_period=args.sampling_period,
        speed_time_constant=args.speed_time_constant,
    )
    paths = {"train": args.train}
    paths |= {f"validation_{k}": path for k, path in enumerate(args.validation, start=1)}
    records = read_user_records(paths, columns)
    if not args.validation:
        records = split_record(records["train"])
        for name, part in records.items():
            if np.ptp(part["position"].to_numpy()) == 0:
                raise ValueError(f"{args.train}: the {name} part of the 60/20/20 split has a "
                                 f"constant {args.position_column!r}; there is no response to "
                                 "identify or score there. Give --validation files instead.")
    features = DynamicFeatures(speed_time_constant=args.speed_time_constant)
    source = {"source": "csv", "files": {name: str(path) for name, path in paths.items()},
              # The equations use the files' own names (paper names only for the bundled data).
              "variable_names": [args.position_column, args.speed_column, args.command_column],
              "quantity": args.position_column, "unit": args.units, "command_unit": None}
    return records, features, source


def _estimator(args: argparse.Namespace) -> GPRegressor:
    for name in ("runs", "population", "generations", "models"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be at least 1, got {getattr(args, name)}.")
    common = {"n_runs": args.runs, "random_state": args.seed, "n_jobs": args.n_jobs,
              "verbose": 0 if args.quiet else 1}
    if args.paper:
        return GPRegressor(**PAPER_SETTINGS, **common)
    # No div in the main job's library, no size limit: see _candidates.MAIN_JOB_SETTINGS.
    return GPRegressor(population_size=args.population, generations=args.generations,
                       **MAIN_JOB_SETTINGS, **common)


def _print_summary(result: ExperimentResult, stream, quantity: str, unit: str | None) -> None:
    table = compare_table(result)
    with pd.option_context("display.width", 160, "display.float_format", "{:.4g}".format):
        units = f"[{unit}]" if unit else f"(in the units of {quantity})"
        print(f"\nRMS error of the {quantity} {units}, one step ahead and in free run:",
              file=stream)
        print(table.to_string(), file=stream)
    print(f"\nEquations (next {quantity}):", file=stream)
    for report in result.models:
        print(f"  {report.name}: y = {report.equation}", file=stream)
    print(f"\n{stability_sentence(result.stability)}", file=stream)


def _check_options(args: argparse.Namespace) -> None:
    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {args.seed}.")
    if args.n_jobs == 0:
        raise ValueError("--n-jobs must be a number of workers (1, 2, ...) or -1 for all "
                         "cores (-2 for all but one, ...), not 0.")
    if args.population < 2:
        raise ValueError(f"--population must be at least 2, got {args.population}.")
    for name in ("sampling_period", "speed_time_constant"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"--{name.replace('_', '-')} must be a positive number of "
                             f"seconds, got {value}.")
    if args.train is not None:
        names = {"--command-column": args.command_column,
                 "--position-column": args.position_column, "--speed-column": args.speed_column}
        if len(set(names.values())) < len(names):
            raise ValueError("the command, position and speed columns must differ, got "
                             + ", ".join(f"{k} {v!r}" for k, v in names.items()) + ".")
        if args.time_column in names.values():
            raise ValueError(f"--time-column {args.time_column!r} is also a signal column.")


@contextmanager
def _terminate_as_interrupt():
    """SIGTERM (``kill``, a job scheduler's stop) handled as Ctrl-C: the same clean stop."""
    if threading.current_thread() is not threading.main_thread():
        yield  # signal handlers can only be set from the main thread
        return

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the experiment; return the exit status (0 ok, 2 bad input, 130 interrupted)."""
    with _terminate_as_interrupt():
        try:
            return _main(argv)
        except KeyboardInterrupt:
            # A stage without its own handling (reading the files, printing the summary):
            # nothing had been written yet.
            print("skgp-ehsi: interrupted; nothing was written.", file=sys.stderr)
            return 130


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    out = sys.stdout
    started = time.perf_counter()
    folder = OutputFolder(args.output)
    try:
        _check_options(args)
        records, features, source = _load(args)
        estimator = _estimator(args)
        # Before the fit: a target the results cannot go into fails now, not after minutes.
        owned = result_file_names(records)
        folder.check(owned)
    except ValueError as error:
        parser.exit(2, f"skgp-ehsi: error: {error}\n")
    print(f"skgp-ehsi: {len(records)} records ({', '.join(records)}), training on "
          f"{next(iter(records))}; {estimator.n_runs} GP run(s) of {estimator.generations} "
          f"generations x {estimator.population_size} programs.", file=out, flush=True)
    run_info = {
        "tool": "skgp-ehsi",
        "command": ["skgp-ehsi", *(argv if argv is not None else sys.argv[1:])],
        "seed": args.seed,
        "data": source,
    }
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", FitInterruptedWarning)
        # --paper runs the paper's procedure: its GP, and none of our seeds, linear parts or
        # output-error refit.
        procedure = ({"prior_knowledge": False, "refine_max_nfev": 0, "linear_terms": False}
                     if args.paper else {})
        stage = ("choosing among {} candidate equations, as GP found them," if args.paper else
                 "refitting {} candidate equations to their free-run error and choosing")
        try:
            result = run_experiment(
                records, estimator, features=features, n_models=args.models,
                on_candidates=lambda n: print(
                    f"skgp-ehsi: {stage.format(n)} on the held-out end of the training "
                    "record... (Ctrl-C stops here and writes the search's own results)",
                    file=out, flush=True),
                variable_names=source["variable_names"],
                **procedure,
            )
        except ValueError as error:
            parser.exit(2, f"skgp-ehsi: error: {error}\n")
        except ExperimentInterrupted as interruption:
            return _write_interrupted_search(interruption, folder, run_info, started, owned)
        except KeyboardInterrupt:
            print("skgp-ehsi: interrupted before the first generation was complete; there is "
                  "nothing to write.", file=sys.stderr)
            return 130
    interrupted = any(issubclass(w.category, FitInterruptedWarning) for w in caught)
    if interrupted:
        print("skgp-ehsi: the search was interrupted; writing the results of the best models "
              "found so far.", file=out, flush=True)
    # The names as the equations write them (cleaned), beside the columns they come from.
    source["columns"] = source.pop("variable_names")
    source["variable_names"] = list(result.variable_names)
    _print_summary(result, out, source["quantity"], source["unit"])
    figures = not args.no_figures
    if figures:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            figures = False
            print("skgp-ehsi: matplotlib is not installed, so no figures; "
                  f"{install_hint('plot')} gets them.", file=out)
    run_info |= {"interrupted": interrupted,
                 "elapsed_seconds": round(time.perf_counter() - started, 3)}
    written, status = _publish(folder, lambda staged: write_results(
        result, staged, run_info, figures=figures, quantity=source["quantity"],
        unit=source["unit"], command_unit=source["command_unit"]), owned)
    if status:
        return status
    print(f"\nskgp-ehsi: wrote {len(written)} files to {args.output}/ in "
          f"{time.perf_counter() - started:.0f} s.", file=out)
    return 130 if interrupted else 0


def _publish(folder: OutputFolder, write, owned: list[str]) -> tuple[list, int]:
    """``write(staged)`` into a staging folder, then move it into place.

    Returns the paths written and 0, or no paths and the exit status (130 for Ctrl-C, 2 when a
    file could not be written); the target is then left as it was.
    """
    staged = folder.stage()
    try:
        written = write(staged)
        folder.publish(staged, owned)
    except KeyboardInterrupt:
        folder.discard(staged)
        print(f"skgp-ehsi: interrupted while writing the results; {folder.path} is as it was.",
              file=sys.stderr)
        return [], 130
    except OSError as error:
        folder.discard(staged)
        print(f"skgp-ehsi: error: could not write the results ({error}); {folder.path} is as "
              "it was.", file=sys.stderr)
        return [], 2
    except BaseException:
        folder.discard(staged)
        raise
    return [folder.path / path.name for path in written], 0


def _write_interrupted_search(interruption: ExperimentInterrupted, folder: OutputFolder,
                              run_info: dict, started: float, owned: list[str]) -> int:
    run_info |= {"interrupted": True, "interrupted_stage": interruption.stage,
                 "elapsed_seconds": round(time.perf_counter() - started, 3)}
    written, status = _publish(folder, lambda staged: write_search_results(
        interruption.estimator, staged, run_info), owned)
    if not status:
        print(f"skgp-ehsi: interrupted while {interruption.stage}; the GP search had finished, "
              f"so its runs, history and Pareto front are in {folder.path}/ "
              f"({', '.join(path.name for path in written)}); no model was chosen.",
              file=sys.stderr)
    return status or 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
