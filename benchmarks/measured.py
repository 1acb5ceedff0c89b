"""Measured records, one protocol for every method: fit on estimation, free run on validation.

The six records of ``../shared/data`` (see its README): each method is fitted on the estimation
part only, then simulated in free run over the validation part, started from the last measured
outputs of the estimation part (as many as the model's largest lag, plus one), fed its own
outputs and the measured input. The figure is the RMS error over the validation samples, in the
units of ``y``. Orders and settings are chosen on the estimation part alone.

Methods:

- **ARX** ``y[k] = c + sum a_i y[k-i] + sum b_j u[k-j]`` (``i = 1..na``, ``j = 1..nb``) by least
  squares, at the orders the data README reports (which reproduces its figures); for the ball
  and beam, which it reports as diverging, ``na, nb`` in 1..10 chosen here by a 2-fold blocked
  free-run check inside the estimation part (fit on one half, free run on the other, both ways).
- **FROLS** polynomial NARX (sysidentpy), at the orders the data README reports for it (chosen
  there by the same check); skipped when sysidentpy is missing.
- **gplearn NARX**, **pyoperon NARX**: each tool's ``SymbolicRegressor`` fitted by the
  one-step error on the ARX regressors (the output and input lags above), with skgp_ehsi's
  default population (500), generations (50) and functions (add, sub, mul, div, tanh), on one
  core (``benchmarks.tools``), over ``--seeds``; then run free like the others.
- **mggpy NARX**: mggpy 0.1.0, a multi-gene GP for system identification, with the same
  population and generations and its own lags and multiple-shooting search
  (:mod:`benchmarks.mggpy_peer` says how it is run). ``--peers`` names the peers; one that is
  not installed is skipped.
- **skgp_ehsi** :class:`~skgp_ehsi.GPSystemIdentifier` at the settings named by ``--settings``
  (the keys of ``SETTINGS``), over ``--seeds``.

A simulation that turns non-finite or leaves 100 times the estimation output range counts as
diverged (its RMS is ``inf``). Usage::

    python -m benchmarks.measured                       # every record, seeds 0-4
    python -m benchmarks.measured --records dryer --seeds 0,1 --settings default
    python -m benchmarks.measured --settings "" --output benchmarks/results/measured_peers.md

It writes ``benchmarks/results/measured.md`` and ``.json``.
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shlex  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from benchmarks import mggpy_peer  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
RESULTS = Path(__file__).resolve().parent / "results"
RECORDS = ("hydraulic_actuator", "ball_beam", "dryer", "flutter", "gas_furnace",
           "coupled_drives")
# The orders the data README reports for FROLS (degree, y lags, u lags, terms), chosen there
# by a 2-fold blocked free-run check inside the estimation part.
FROLS_ORDERS = {
    "hydraulic_actuator": (3, 5, 3, 12),
    "ball_beam": (2, 2, 2, 8),  # the README: diverges whatever the orders; these are ours
    "dryer": (2, 2, 5, 12),
    "flutter": (2, 1, 5, 8),
    "gas_furnace": (3, 2, 2, 5),
    "coupled_drives": (3, 1, 5, 5),
}
ARX_ORDERS = {"hydraulic_actuator": (3, 3), "ball_beam": None, "dryer": (8, 10),
              "flutter": (1, 4), "gas_furnace": (2, 3), "coupled_drives": (6, 1)}
DIVERGED_RANGES = 100.0
# The one-step NARX peers: the skgp_ehsi defaults' population, generations and functions; the
# regressors are the ARX ones (x0..x{na-1} the output lags, then the input lags).
PEER_TOOLS = ("gplearn", "pyoperon", "mggpy")
PEER_POPULATION, PEER_GENERATIONS = 500, 50
PEER_FUNCTIONS = ("add", "sub", "mul", "div", "tanh")
# "default": the estimator's defaults (models linear in evolved terms, "auto" lags, free-run
# refinement, the compiled engine where numba is installed). "single_tree": the defaults of
# earlier versions (one tree, no lags, no refinement), on the compiled engine. The others: the
# defaults with one parameter set (so that a row's label stays true when a default changes).
SETTINGS = {
    "default": {},
    "speed_auto": {"speed": "auto"},
    "lowest_error": {"selection_rule": "lowest_error"},
    "one_standard_error": {"selection_rule": "one_standard_error"},
    # Inner constants left to evolution and the free-run refinement (the term weights are
    # still least squares): the one-step Levenberg-Marquardt fits are a quarter of a fit's time.
    "no_constant_fit": {"const_optimization_share": 0.0},
    "half_constant_fit": {"const_optimization_share": 0.05},
    # The input lags the README's FROLS orders use on the flutter and coupled-drives records
    # (the output lags stay "auto").
    "input_lags_5": {"input_lags": 5},
    # Input lags that act only in products: where a check with degree-2 products asks for
    # more than the linear check, both structures are evolved and blocked CV keeps one.
    "product_check": {"product_check": True},
    # Candidates ranked by a 2-fold blocked cross-validation of their free run.
    "blocked_cv": {"ranking": "blocked_cv"},
    # Four independent runs of a quarter of the population (the evaluations of the defaults'
    # one run), their Pareto fronts merged before refinement and ranking: the paper's "several
    # runs, the best kept".
    "four_runs": {"n_runs": 4, "population_size": 125},
    # The default function set and the physical primitives (docs/system_identification.md).
    "physical": {"function_set": ("add", "sub", "mul", "div", "tanh", "sqrt", "abs", "sat",
                                  "deadzone")},
    # Continuous-time models: f is the derivative of the highest state, integrated by
    # Runge-Kutta (docs/system_identification.md); the records have no time column, so time
    # counts samples.
    "continuous": {"target": "derivative"},
    # The numpy engine (the reference), to time the compiled one against it side by side.
    "numpy_engine": {"engine": "numpy"},
    "single_tree": {"engine": "compiled", "output_lags": 0, "input_lags": 0, "max_terms": 1,
                    "refine_by_free_run": False},
}


def load(name: str) -> dict[str, np.ndarray]:
    """``u_est, y_est, u_val, y_val`` of one record, as float arrays."""
    frame = pd.read_csv(DATA / name / f"{name}.csv")
    if name == "hydraulic_actuator":
        frame = frame.rename(columns={"u_valve_opening": "u", "p_oil_pressure": "y"})
    parts = {}
    for split, key in (("estimation", "est"), ("validation", "val")):
        part = frame[frame["split"] == split]
        parts[f"u_{key}"] = part["u"].to_numpy(float)
        parts[f"y_{key}"] = part["y"].to_numpy(float)
    return parts


def rms(measured: np.ndarray, simulated: np.ndarray, y_range: tuple[float, float]) -> float:
    low, high = y_range
    span = high - low
    if (not np.all(np.isfinite(simulated)) or np.max(simulated) > high + DIVERGED_RANGES * span
            or np.min(simulated) < low - DIVERGED_RANGES * span):
        return np.inf
    return float(np.sqrt(np.mean((simulated - measured) ** 2)))


# -- ARX ---------------------------------------------------------------------------------------

def _arx_matrix(u, y, na, nb):
    lag = max(na, nb)
    columns = [np.ones(len(y) - lag)]
    columns += [y[lag - i:len(y) - i] for i in range(1, na + 1)]
    columns += [u[lag - j:len(u) - j] for j in range(1, nb + 1)]
    return np.column_stack(columns), y[lag:]


def arx_fit(u, y, na, nb):
    matrix, target = _arx_matrix(u, y, na, nb)
    return np.linalg.lstsq(matrix, target, rcond=None)[0]


def narx_simulate(step, na, nb, u, y_initial, bound):
    """Free run over ``u`` from the measured ``y_initial`` (its last ``max(na, nb)`` values):
    ``step(regressors)`` maps ``y[k-1], .., y[k-na], u[k-1], .., u[k-nb]`` to ``y[k]``."""
    lag = max(na, nb)
    y = np.empty(len(u))
    y[:lag] = y_initial[-lag:]
    for k in range(lag, len(u)):
        value = step(np.concatenate([y[k - na:k][::-1], u[k - nb:k][::-1]]))
        y[k] = value if abs(value) < bound else np.nan
        if not np.isfinite(y[k]):
            y[k:] = np.nan
            break
    return y


def arx_simulate(theta, na, nb, u, y_initial, bound):
    """Free run of the ARX parameters ``theta`` (constant first), as :func:`narx_simulate`."""
    return narx_simulate(lambda row: theta[0] + theta[1:] @ row, na, nb, u, y_initial, bound)


def _blocked_check(u, y, simulate_after_fit, lag):
    """Mean free-run RMS over the two halves, each simulated by a model fitted on the other."""
    half = len(y) // 2
    folds = ((slice(0, half), slice(half, None)), (slice(half, None), slice(0, half)))
    y_range = (y.min(), y.max())
    errors = []
    for fit_part, test_part in folds:
        simulated = simulate_after_fit(u[fit_part], y[fit_part], u[test_part], y[test_part])
        errors.append(rms(y[test_part][lag:], simulated[lag:], y_range))
    return float(np.mean(errors))


def _arx_orders(u, y, bound):
    best = (np.inf, 1, 1)
    for na in range(1, 11):
        for nb in range(1, 11):
            def run(u_fit, y_fit, u_test, y_test, na=na, nb=nb):
                theta = arx_fit(u_fit, y_fit, na, nb)
                return arx_simulate(theta, na, nb, u_test, y_test, bound)
            with np.errstate(all="ignore"):
                error = _blocked_check(u, y, run, max(na, nb))
            if error < best[0]:
                best = (error, na, nb)
    return best[1:]


def _free_run_from_estimation_end(step, na, nb, parts, bound):
    lag = max(na, nb)
    u, y = parts["u_est"], parts["y_est"]
    u_run = np.concatenate([u[-lag:], parts["u_val"]])
    with np.errstate(all="ignore"):
        simulated = narx_simulate(step, na, nb, u_run, y[-lag:], bound)[lag:]
    return rms(parts["y_val"], simulated, (y.min(), y.max()))


def _orders(name, parts):
    """The ARX orders of ``name`` and the divergence bound of its free runs."""
    u, y = parts["u_est"], parts["y_est"]
    bound = 1e6 * max(1.0, np.max(np.abs(y)))
    return (*(ARX_ORDERS.get(name) or _arx_orders(u, y, bound)), bound)


def arx(name, parts):
    na, nb, bound = _orders(name, parts)
    started = time.process_time()
    theta = arx_fit(parts["u_est"], parts["y_est"], na, nb)
    seconds = time.process_time() - started
    return {"method": "ARX", "seed": "-",
            "rms": _free_run_from_estimation_end(lambda row: theta[0] + theta[1:] @ row,
                                                 na, nb, parts, bound),
            "seconds": seconds, "model": f"na={na}, nb={nb}"}


# -- one-step symbolic-regression NARX (gplearn, pyoperon) ---------------------------------------

def narx_peer(name, parts, tool, seed):
    """``tool`` (gplearn or pyoperon, through ``benchmarks.tools``) fitted by one-step error on
    the ARX regressors of ``name``, then run free like every other method; or mggpy
    (:mod:`benchmarks.mggpy_peer`)."""
    from .tools import fit

    na, nb, bound = _orders(name, parts)
    if tool == "mggpy":  # its own lags and multiple-shooting search (benchmarks.mggpy_peer)
        result = mggpy_peer.fit_and_simulate(parts, seed, population=PEER_POPULATION,
                                             generations=PEER_GENERATIONS, bound=bound)
        y = parts["y_est"]
        return {"method": "mggpy NARX", "seed": seed,
                "rms": rms(parts["y_val"], result["simulated"], (y.min(), y.max())),
                "seconds": result["seconds"], "model": result["model"]}
    matrix, target = _arx_matrix(parts["u_est"], parts["y_est"], na, nb)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # Copies: pyoperon 0.6.2's least squares rejects a view into y (a TypeError).
        fitted = fit(tool, matrix[:, 1:].copy(), target.copy(), population=PEER_POPULATION,
                     generations=PEER_GENERATIONS, functions=PEER_FUNCTIONS, seed=seed)

        def step(row):
            return float(fitted.predict(row[None, :])[0])

        error = _free_run_from_estimation_end(step, na, nb, parts, bound)
    return {"method": f"{tool} NARX", "seed": seed, "rms": error,
            "seconds": fitted.cpu_seconds,
            "model": f"na={na}, nb={nb}: {fitted.expression}"}


# -- FROLS -------------------------------------------------------------------------------------

def frols(name, parts):
    try:
        from sysidentpy.basis_function import Polynomial
        from sysidentpy.model_structure_selection import FROLS
        from sysidentpy.parameter_estimation import LeastSquares
    except ImportError:
        return None
    degree, ylag, xlag, n_terms = FROLS_ORDERS[name]
    model = FROLS(order_selection=False, n_terms=n_terms, ylag=ylag, xlag=xlag,
                  estimator=LeastSquares(), basis_function=Polynomial(degree=degree))
    u, y = parts["u_est"][:, None], parts["y_est"][:, None]
    started = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.fit(X=u, y=y)
    seconds = time.process_time() - started
    lag = model.max_lag
    u_run = np.concatenate([u[-lag:], parts["u_val"][:, None]])
    y_run = np.concatenate([y[-lag:], np.zeros((len(parts["y_val"]), 1))])
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        simulated = model.predict(X=u_run, y=y_run[:lag])[lag:, 0]
    y_range = (parts["y_est"].min(), parts["y_est"].max())
    return {"method": "FROLS", "seed": "-", "rms": rms(parts["y_val"], simulated, y_range),
            "seconds": seconds,
            "model": f"degree {degree}, y lags {ylag}, u lags {xlag}, {n_terms} terms"}


# -- skgp_ehsi ---------------------------------------------------------------------------------

def skgp(parts, settings_name, seed, settings=None):
    from skgp_ehsi import GPSystemIdentifier

    settings = SETTINGS[settings_name] if settings is None else settings
    model = GPSystemIdentifier(random_state=seed, **settings)
    u, y = parts["u_est"][:, None], parts["y_est"]
    started = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model.fit(u, y)
    seconds = time.process_time() - started
    start = model.max_lag_ + 1
    u_run = np.concatenate([u[-start:], parts["u_val"][:, None]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        simulated = model.predict(u_run, initial_output=y[-start:])[start:]
    return {"method": f"skgp_ehsi {settings_name}", "seed": seed,
            "rms": rms(parts["y_val"], simulated, (y.min(), y.max())), "seconds": seconds,
            "model": model.expression_}


# -- report ------------------------------------------------------------------------------------

def package_versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    found = []
    for name in ("numpy", "scikit-learn", "numba", "sysidentpy", "gplearn", "pyoperon", "mggpy"):
        try:
            found.append(f"{name} {version(name)}")
        except PackageNotFoundError:
            found.append(f"{name} not installed")
    return ", ".join(found)


def summary(frame: pd.DataFrame) -> pd.DataFrame:
    rows = []
    for (record, method), group in frame.groupby(["record", "method"], sort=False):
        values = group["rms"].to_numpy(float)
        rows.append({
            "record": record, "method": method, "runs": len(values),
            "median": float(np.median(values)), "min": float(values.min()),
            "max": float(values.max()), "diverged": int(np.sum(~np.isfinite(values))),
            "seconds": float(group["seconds"].median()),
        })
    return pd.DataFrame(rows)


def markdown(frame: pd.DataFrame, table: pd.DataFrame, command: str,
             title: str = "Measured records: free-run RMS on the validation part",
             module: str = "measured") -> str:
    lines = [
        f"# {title}",
        "",
        f"Written by `{command}` on {datetime.date.today()} "
        f"(Python {platform.python_version()}, {platform.machine()}; {package_versions()}).",
        "",
        f"Protocol: the module docstring of `benchmarks/{module}.py`. RMS in the units of `y`; "
        "median and range over the seeds; `diverged` counts runs whose free run left 100 "
        "estimation ranges or turned non-finite; seconds are the median CPU time of one fit.",
        "",
        "| record | method | runs | median RMS | min | max | diverged | fit seconds |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in table.itertuples():
        lines.append(f"| {row.record} | {row.method} | {row.runs} | {row.median:.4g} | "
                     f"{row.min:.4g} | {row.max:.4g} | {row.diverged} | {row.seconds:.2f} |")
    lines += ["", "## Models", ""]
    for row in frame.itertuples():
        model = str(row.model)
        model = model if len(model) < 400 else model[:400] + " ..."
        lines.append(f"- {row.record}, {row.method}, seed {row.seed}: `{model}`")
    return "\n".join(lines) + "\n"


def main(argv=None) -> pd.DataFrame:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--records", default=",".join(RECORDS))
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--settings", default="default,single_tree")
    parser.add_argument("--peers", default=",".join(PEER_TOOLS),
                        help="one-step NARX peers, run where installed ('' for none)")
    parser.add_argument("--n-jobs", type=int, default=2, help="fits run side by side")
    parser.add_argument("--output", default=str(RESULTS / "measured.md"))
    args = parser.parse_args(argv)
    if not DATA.is_dir():
        raise SystemExit(f"the measured records are not here: {DATA} is missing.")
    from joblib import delayed

    from .tools import available

    records = args.records.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    settings = [name for name in args.settings.split(",") if name]
    peers = [tool for tool in args.peers.split(",") if tool
             and (mggpy_peer.available() if tool == "mggpy" else available().get(tool))]
    rows = []
    for name in records:
        parts = load(name)
        rows.append({"record": name, **arx(name, parts)})
        result = frols(name, parts)
        if result is not None:
            rows.append({"record": name, **result})
    jobs = [(name, delayed(skgp)(load(name), setting, seed))
            for name in records for setting in settings for seed in seeds]
    jobs += [(name, delayed(narx_peer)(name, load(name), tool, seed))
             for name in records for tool in peers for seed in seeds]
    return write_report(run_fits(rows, jobs, records, args.n_jobs), argv, args.output)


def run_fits(rows: list[dict], jobs: list, records: list[str], n_jobs: int) -> pd.DataFrame:
    """The rows already measured and those of the ``(record, delayed fit)`` jobs, run
    ``n_jobs`` side by side, as one frame in the order of ``records``."""
    from joblib import Parallel

    fitted = Parallel(n_jobs=n_jobs)(job for _, job in jobs)
    rows = rows + [{"record": name, **row} for (name, _), row in zip(jobs, fitted, strict=True)]
    frame = pd.DataFrame(rows)
    frame["order"] = frame["record"].map(records.index)
    return frame.sort_values("order", kind="stable").drop(columns="order")


def write_report(frame: pd.DataFrame, argv, output: str,
                 title: str = "Measured records: free-run RMS on the validation part",
                 module: str = "measured") -> pd.DataFrame:
    """Write the table and every fit's equation to ``output`` (markdown) and its ``.json``
    twin, with the command that ran (``argv``, or from the shell ``sys.argv``)."""
    table = summary(frame)
    command = f"python -m benchmarks.{module} " + shlex.join(sys.argv[1:] if argv is None
                                                            else argv)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(markdown(frame, table, command.strip(), title, module))
    output.with_suffix(".json").write_text(json.dumps(
        frame.replace([np.inf], None).to_dict(orient="records"), indent=1))
    print(table.to_string(index=False))
    return frame


if __name__ == "__main__":
    main()
