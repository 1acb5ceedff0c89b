"""Simulated plants of known structure, one protocol for every method, as for measured records.

The six measured records say how the defaults do on the data we have; the package will also
meet records we do not have. These plants are classic shapes of nonlinear dynamics, written
from their equations here (no data file), with measurement noise, an estimation record and a
validation record of different random inputs:

- ``cascaded_tanks``: two tanks in series, each emptied through an orifice (flow ``k sqrt(h)``,
  Torricelli), the pump's command in, the lower level out (the structure of Schoukens & Noël's
  cascaded-tanks benchmark, without its overflow); sampled every 4 s, random steps.
- ``duffing``: a lightly damped oscillator with a cubic spring, ``y'' + 0.6 y' + 36 y + 40 y^3 =
  u`` (the structure of the Silverbox benchmark); 20 Hz, band-limited random force.
- ``wiener_hammerstein``: a first-order filter, a saturation ``tanh(2 v)``, then a second-order
  filter with poles ``0.75 +- 0.37j`` (the block structure of the Wiener-Hammerstein benchmark).
- ``deadzone_valve``: a valve with a dead zone of +-0.2 and saturation at +-1 driving a
  first-order lag, ``x' = -0.5 x + 2 dz(sat(u))`` (actuators as in the bundled arm); 20 Hz,
  random steps.

Each record holds 1,024 estimation and 1,024 validation samples; the noise is white, with a
standard deviation of 2 % of the noise-free estimation output's spread. The plants, their
parameters, the noise and the input seeds were fixed before any method was run on them.

Methods and figures as in :mod:`benchmarks.measured` (its ``arx``, ``skgp`` and report
helpers): ARX with ``na, nb`` in 1..10 chosen by the 2-fold blocked free-run check inside the
estimation part; FROLS (degree 2) with ``ylag, xlag`` in 1..4 and 4, 8 or 12 terms chosen by
the same check; skgp_ehsi at the settings named by ``--settings``, over ``--seeds``. The RMS is
against the noisy validation output. Usage::

    python -m benchmarks.simulated                      # every plant, seeds 0-4, defaults
    python -m benchmarks.simulated --plants duffing --seeds 0 --settings default

It writes ``benchmarks/results/simulated.md`` and ``.json``.
"""

from __future__ import annotations

import os

for _name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import argparse  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from benchmarks import measured  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
N_SAMPLES = 1024
NOISE_FRACTION = 0.02
FROLS_GRID = {"lags": range(1, 5), "terms": (4, 8, 12)}


# -- inputs ------------------------------------------------------------------------------------

def random_steps(rng: np.random.Generator, n: int, low: float, high: float,
                 hold: tuple[int, int]) -> np.ndarray:
    """Levels drawn uniformly in ``[low, high]``, each held ``hold`` samples (uniform)."""
    values = []
    while len(values) < n:
        values += [rng.uniform(low, high)] * int(rng.integers(hold[0], hold[1] + 1))
    return np.array(values[:n])


def band_limited_noise(rng: np.random.Generator, n: int, scale: float,
                       pole: float) -> np.ndarray:
    """Gaussian noise through a first-order low-pass ``v[k+1] = pole v[k] + (1 - pole) e[k]``,
    scaled to the standard deviation ``scale``."""
    from scipy.signal import lfilter

    filtered = lfilter([1.0 - pole], [1.0, -pole], rng.standard_normal(n + 200))[200:]
    return scale * filtered / filtered.std()


# -- plants ------------------------------------------------------------------------------------

def integrate(derivative: Callable[[np.ndarray, float], np.ndarray], state: np.ndarray,
              u: np.ndarray, dt: float, substeps: int = 20) -> np.ndarray:
    """States at the samples, the input held over each period, by Runge-Kutta substeps."""
    states = np.empty((u.size, state.size))
    h = dt / substeps
    for k, value in enumerate(u):
        states[k] = state
        for _ in range(substeps):
            k1 = derivative(state, value)
            k2 = derivative(state + 0.5 * h * k1, value)
            k3 = derivative(state + 0.5 * h * k2, value)
            k4 = derivative(state + h * k3, value)
            state = state + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return states


def cascaded_tanks(u: np.ndarray) -> np.ndarray:
    def derivative(h, pump):
        upper, lower = np.maximum(h, 0.0)
        return np.array([-0.1 * np.sqrt(upper) + 0.06 * pump,
                         0.1 * np.sqrt(upper) - 0.08 * np.sqrt(lower)])

    return integrate(derivative, np.array([9.0, 14.0]), u, 4.0)[:, 1]


def duffing(u: np.ndarray) -> np.ndarray:
    def derivative(x, force):
        return np.array([x[1], force - 0.6 * x[1] - 36.0 * x[0] - 40.0 * x[0] ** 3])

    return integrate(derivative, np.zeros(2), u, 0.05)[:, 0]


def wiener_hammerstein(u: np.ndarray) -> np.ndarray:
    v, w, y = np.zeros(u.size), np.zeros(u.size), np.zeros(u.size)
    for k in range(u.size - 1):
        v[k + 1] = 0.8 * v[k] + 0.2 * u[k]
        w[k] = np.tanh(2.0 * v[k])
        y[k + 1] = 1.5 * y[k] - 0.7 * y[k - 1] + 0.1 * w[k] + 0.1 * w[k - 1]
    return y


def deadzone_valve(u: np.ndarray) -> np.ndarray:
    def derivative(x, command):
        opening = np.clip(command, -1.0, 1.0)
        flow = np.sign(opening) * max(abs(opening) - 0.2, 0.0)
        return np.array([-0.5 * x[0] + 2.0 * flow])

    return integrate(derivative, np.zeros(1), u, 0.05)[:, 0]


# name: (plant, input generator, seed of the estimation input; the validation input's is +1)
PLANTS = {
    "cascaded_tanks": (cascaded_tanks, lambda rng, n: random_steps(rng, n, 0.0, 10.0, (10, 50)), 1),
    "duffing": (duffing, lambda rng, n: band_limited_noise(rng, n, 15.0, 0.7), 3),
    "wiener_hammerstein": (wiener_hammerstein,
                           lambda rng, n: band_limited_noise(rng, n, 1.0, 0.5), 5),
    "deadzone_valve": (deadzone_valve,
                       lambda rng, n: random_steps(rng, n, -1.5, 1.5, (10, 60)), 7),
}


def record(name: str) -> dict[str, np.ndarray]:
    """``u_est, y_est, u_val, y_val`` of plant ``name``, noise included (deterministic)."""
    plant, excitation, seed = PLANTS[name]
    parts, spread = {}, None
    for offset, key in ((0, "est"), (1, "val")):
        rng = np.random.default_rng(seed + offset)
        u = excitation(rng, N_SAMPLES)
        y = plant(u)
        spread = np.ptp(y) if spread is None else spread  # the estimation record's
        noise = np.random.default_rng(100 + seed + offset).standard_normal(N_SAMPLES)
        parts[f"u_{key}"], parts[f"y_{key}"] = u, y + NOISE_FRACTION * spread * noise
    return parts


# -- FROLS with orders from the blocked check ------------------------------------------------

def _frols_model(ylag: int, xlag: int, n_terms: int):
    from sysidentpy.basis_function import Polynomial
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares

    return FROLS(order_selection=False, n_terms=n_terms, ylag=ylag, xlag=xlag,
                 estimator=LeastSquares(), basis_function=Polynomial(degree=2))


def _frols_run(model, u_fit, y_fit, u_run, y_head):
    """Fit on ``(u_fit, y_fit)``, then the free run over ``u_run`` from ``y_head``."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        model.fit(X=u_fit[:, None], y=y_fit[:, None])
        return model.predict(X=u_run[:, None], y=y_head[:, None])[:, 0]


def frols(parts: dict) -> dict | None:
    try:
        _frols_model(1, 1, 1)
    except ImportError:
        return None
    u, y = parts["u_est"], parts["y_est"]
    y_range = (y.min(), y.max())
    half = len(y) // 2
    best, started = (np.inf, None), time.process_time()
    for ylag in FROLS_GRID["lags"]:
        for xlag in FROLS_GRID["lags"]:
            for n_terms in FROLS_GRID["terms"]:
                lag = max(ylag, xlag)
                errors = []
                for fit, test in ((slice(0, half), slice(half, None)),
                                  (slice(half, None), slice(0, half))):
                    simulated = _frols_run(_frols_model(ylag, xlag, n_terms), u[fit], y[fit],
                                           u[test], y[test][:lag])
                    errors.append(measured.rms(y[test][lag:], simulated[lag:], y_range))
                if np.mean(errors) < best[0]:
                    best = (float(np.mean(errors)), (ylag, xlag, n_terms))
    seconds = time.process_time() - started
    ylag, xlag, n_terms = best[1]
    lag = max(ylag, xlag)
    u_run = np.concatenate([u[-lag:], parts["u_val"]])
    simulated = _frols_run(_frols_model(ylag, xlag, n_terms), u, y, u_run, y[-lag:])[lag:]
    return {"method": "FROLS", "seed": "-", "rms": measured.rms(parts["y_val"], simulated,
                                                                 y_range),
            "seconds": seconds,
            "model": f"degree 2, y lags {ylag}, u lags {xlag}, {n_terms} terms"}


# -- the run -----------------------------------------------------------------------------------

def main(argv=None) -> pd.DataFrame:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plants", default=",".join(PLANTS))
    parser.add_argument("--seeds", default="0,1,2,3,4")
    parser.add_argument("--settings", default="default")
    parser.add_argument("--n-jobs", type=int, default=2, help="fits run side by side")
    parser.add_argument("--output", default=str(RESULTS / "simulated.md"))
    args = parser.parse_args(argv)
    from joblib import delayed

    plants = args.plants.split(",")
    seeds = [int(s) for s in args.seeds.split(",")]
    settings = [name for name in args.settings.split(",") if name]
    rows = []
    for name in plants:
        parts = record(name)
        rows.append({"record": name, **measured.arx(name, parts)})
        result = frols(parts)
        if result is not None:
            rows.append({"record": name, **result})
    jobs = [(name, delayed(measured.skgp)(record(name), setting, seed))
            for name in plants for setting in settings for seed in seeds]
    return measured.write_report(measured.run_fits(rows, jobs, plants, args.n_jobs), argv,
                                 args.output,
                                 "Simulated plants: free-run RMS on the validation record",
                                 "simulated")


if __name__ == "__main__":
    main()
