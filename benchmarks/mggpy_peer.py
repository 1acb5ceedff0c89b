"""mggpy, the multi-gene GP for system identification on PyPI, as a peer of ``measured.py``.

mggpy 0.1.0 (``pip install mggpy``; it imports IPython without declaring it, so ``ipython`` too)
evolves NARX models that are linear in evolved terms, weighted by least squares, scored by
multiple shooting. It is run as its README suggests "for more serious modelling tasks"
(``nTerms=10``, ``maxHeight=3``), with the population (500) and generations (50) of the other
peers and its defaults otherwise (``nDelays=15`` backshift operators, multiple shooting with
``k=5``, RMSE, the ``mul`` operator, tournament selection, 10 % elites).

Two adaptations, so that it sees what every other method sees:

- Its model is ``y[k] = f(y[k-1], ..., u[k], u[k-1], ...)``. It is given the input delayed by
  one sample, so its ``u[k]`` is the ``u[k-1]`` of the others (no method sees the input of the
  sample it predicts).
- Its own free-run predictor replaces a NaN by 0, which would hide a divergence. The free run
  here evaluates its fitted terms (``model.funcs``, ``model.theta``) step by step in the same
  way, and a diverged run scores ``inf`` like any other method's.

Its ``validation`` argument only prints an error after the search; it is given the estimation
data, so that nothing of the validation part is seen. Seeds go to ``random`` and
``numpy.random`` (mggpy uses DEAP, which draws from ``random``).
"""

from __future__ import annotations

import contextlib
import io
import random
import tempfile
import time
from pathlib import Path

import numpy as np

N_TERMS, MAX_HEIGHT = 10, 3


def available() -> bool:
    try:
        import mggp  # noqa: F401
    except ImportError:  # not installed, or installed without IPython
        return False
    return True


def _free_run(model, u: np.ndarray, y_initial: np.ndarray, bound: float) -> np.ndarray:
    """``y`` over ``u`` from the last ``model.lagMax`` measured outputs ``y_initial``."""
    lag = model.lagMax
    y = np.empty(len(u))
    y[:lag] = y_initial[-lag:]
    theta = np.reshape(np.asarray(model.theta, dtype=float), -1)
    with np.errstate(all="ignore"):
        for k in range(lag, len(u)):
            # As its single-output free run: y[k-lag..k-1] and u[k-lag..k], the last one used.
            windows = (y[k - lag:k, None], u[k - lag:k + 1, None])
            regressors = [1.0] + [float(np.reshape(term(*windows), -1)[-1]) for term in model.funcs]
            value = float(np.dot(regressors, theta))
            if not (np.isfinite(value) and abs(value) < bound):
                y[k:] = np.nan
                break
            y[k] = value
    return y


def fit_and_simulate(parts: dict, seed: int, *, population: int, generations: int,
                     bound: float) -> dict:
    """Fit on the estimation part; free run over the validation part from its end."""
    from mggp import MGGP

    u_all = np.concatenate([parts["u_est"], parts["u_val"]])
    delayed = np.concatenate([[u_all[0]], u_all[:-1]])
    n_est = len(parts["u_est"])
    u_est, y_est = delayed[:n_est, None], parts["y_est"][:, None]
    random.seed(seed)
    np.random.seed(seed)  # noqa: NPY002 (mggpy draws from the legacy global state)
    quiet = io.StringIO()
    with (tempfile.TemporaryDirectory() as folder, contextlib.redirect_stdout(quiet),
          contextlib.redirect_stderr(quiet)):
        started = time.process_time()
        search = MGGP(inputs=u_est, outputs=y_est, validation=(u_est, y_est),
                      generations=generations, populationSize=population, nTerms=N_TERMS,
                      maxHeight=MAX_HEIGHT, filename=str(Path(folder) / "model.pkl"))
        search.run()
        seconds = time.process_time() - started
        model = search.load_model()
        equation = " ".join(search.simplify_model(model).split())
    lag = model.lagMax
    u_run = delayed[n_est - lag:]  # the last lag estimation inputs, then the validation's
    simulated = _free_run(model, u_run, parts["y_est"], bound)[lag:]
    return {"simulated": simulated, "seconds": seconds,
            "model": f"lag {lag}: {equation}"}
