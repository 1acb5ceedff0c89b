"""The one-step constant fit of the numpy tape against the compiled one, in identifier fits.

``optimize_constants(..., engine="compiled")`` (:class:`skgp_ehsi.gp.compiled.CompiledTape`)
takes the numpy solver's Levenberg-Marquardt steps; only the last bits of ``tanh`` and the
order of its sums differ. Fits do not use it (``gp.parallel.refit_constants`` keeps the numpy
tape on both engines), because the simulation-error fits of the bundled actuator got worse with
it on seeds 0-19. This benchmark asks whether that was the constant fit or the draw of seeds:
``GPSystemIdentifier`` at ``tests/test_identifier.py``'s ``ACTUATOR`` settings (single trees,
the compiled engine, multiple shooting after five one-step generations, or one-step error
throughout) on the bundled training record, with each constant fit, seed by seed; the figure
is the free-run RMS on the training record in mrad, as that test computes it. The compiled
constant fit is switched on for this experiment only, by replacing ``refit_constants`` in the
worker that runs the fit.

Usage::

    python -m benchmarks.constant_fit --seeds 0-59   # writes benchmarks/results/constant_fit.md
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from benchmarks.report import md_table  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
#: tests/test_identifier.py's ACTUATOR settings (keep the two the same).
ACTUATOR = dict(speed="derived", speed_time_constant=0.02, function_set=("add", "sub", "mul",
                "tanh"), init_depth=(2, 4), population_size=150, generations=25, horizon=10,
                switch_generation=5, output_lags=0, input_lags=0, max_terms=1,
                refine_by_free_run=False, engine="auto")
CONSTANT_FITS = ("numpy", "compiled")
FITNESSES = ("multiple_shooting", "one_step")


def _refit_on_the_engine(program, data, settings, start):
    """``gp.parallel.refit_constants`` with the scorer's engine passed to the constant fit."""
    from skgp_ehsi.gp.constants import optimize_constants

    fitted = optimize_constants(program, data.rows, data.y, data.sample_weight, *start,
                                settings.linear_scaling, settings.max_nfev,
                                engine=settings.engine)
    return None if fitted is None else fitted[0]


def one_fit(constant_fit: str, fitness: str, seed: int) -> dict:
    import skgp_ehsi.gp.parallel as parallel
    from skgp_ehsi import GPSystemIdentifier
    from skgp_ehsi.datasets import load_actuator_records

    original = parallel.refit_constants
    if constant_fit == "compiled":
        parallel.refit_constants = _refit_on_the_engine
    try:
        train = load_actuator_records()["train"]
        started = time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            model = GPSystemIdentifier(fitness=fitness, random_state=seed, **ACTUATOR)
            model.fit(train)
            simulated = model.predict(train)
        seconds = time.process_time() - started
    finally:
        parallel.refit_constants = original
    error = simulated[1:] - train["position"].to_numpy()[1:]
    rms = float(np.sqrt(np.mean(error**2))) if np.all(np.isfinite(error)) else np.inf
    return {"constant_fit": constant_fit, "fitness": fitness, "seed": seed,
            "free_run_mrad": 1e3 * rms, "cpu_s": seconds}


def _seeds(text: str) -> list[int]:
    if "-" in text:
        low, high = (int(part) for part in text.split("-"))
        return list(range(low, high + 1))
    return [int(part) for part in text.split(",")]


def summary(frame: pd.DataFrame) -> pd.DataFrame:
    """Per constant fit and block of ten seeds: the two fitnesses' medians, their ratio and
    the seeds on which multiple shooting simulates better."""
    wide = frame.pivot_table(index=["constant_fit", "seed"], columns="fitness",
                             values="free_run_mrad").reset_index()
    wide["block"] = wide["seed"] // 10 * 10
    groups = [(fit, f"{part['seed'].min()}-{part['seed'].max()}", part)
              for (fit, _), part in wide.groupby(["constant_fit", "block"])]
    groups += [(fit, f"all {len(part)}", part) for fit, part in wide.groupby("constant_fit")]
    rows = []
    for constant_fit, seeds, part in groups:
        shooting, one_step = part["multiple_shooting"], part["one_step"]
        rows.append({"constant fit": constant_fit, "seeds": seeds,
                     "multiple shooting median": round(float(shooting.median()), 2),
                     "one step median": round(float(one_step.median()), 2),
                     "ratio": round(float(shooting.median() / one_step.median()), 2),
                     "seeds where shooting is better": f"{int((shooting < one_step).sum())} "
                                                        f"of {len(part)}"})
    return pd.DataFrame(rows)


def rank_test(frame: pd.DataFrame) -> pd.DataFrame:
    """Per fitness: the two constant fits' medians over all seeds and the two-sided
    Mann-Whitney U test of their free-run errors (is one distribution shifted?)."""
    from scipy.stats import mannwhitneyu

    rows = []
    for fitness, part in frame.groupby("fitness"):
        by_fit = {fit: part.loc[part["constant_fit"] == fit, "free_run_mrad"].to_numpy()
                  for fit in CONSTANT_FITS}
        rows.append({"fitness": fitness, "seeds": len(by_fit["numpy"]),
                     **{f"{fit} median": round(float(np.median(v)), 2)
                        for fit, v in by_fit.items()},
                     "Mann-Whitney p": round(float(mannwhitneyu(*by_fit.values()).pvalue), 3)})
    return pd.DataFrame(rows)


def main(argv=None) -> pd.DataFrame:
    from joblib import Parallel, delayed

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0-59", help="a range 'a-b' or a list 'a,b,c'")
    parser.add_argument("--n-jobs", type=int, default=2, help="fits run side by side")
    parser.add_argument("--output", default=str(RESULTS / "constant_fit.md"))
    args = parser.parse_args(argv)
    import numba
    import sklearn

    tasks = [(c, f, s) for c in CONSTANT_FITS for f in FITNESSES for s in _seeds(args.seeds)]
    rows = Parallel(n_jobs=args.n_jobs)(delayed(one_fit)(*task) for task in tasks)
    frame = pd.DataFrame(rows)
    command = "python -m benchmarks.constant_fit " + " ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
        if v != parser.get_default(k))
    lines = [
        "# The numpy and the compiled one-step constant fit in identifier fits", "",
        f"Written by `{command.strip()}` on {datetime.date.today().isoformat()} "
        f"({platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"numpy {np.__version__}, numba {numba.__version__}, scikit-learn "
        f"{sklearn.__version__}). Protocol: the module docstring of "
        "`benchmarks/constant_fit.py`; free-run RMS on the bundled training record in mrad.",
        "", "## By blocks of ten seeds", "", md_table(summary(frame)), "",
        "## Over all seeds: is one constant fit's error distribution shifted?", "",
        md_table(rank_test(frame)), "",
        "## Every fit", "", md_table(frame.round(3)), "",
    ]
    Path(args.output).write_text("\n".join(lines))
    return frame


if __name__ == "__main__":
    print(summary(main()).to_string(index=False))
