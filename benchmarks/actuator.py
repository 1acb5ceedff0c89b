"""(b) Accuracy on the bundled actuator data: one-step and free-run RMS on both validation records.

Every tool is fitted on the ``train`` record's one-step problem (``x1`` position, ``x2`` speed,
``x3`` command -> next position) at the benchmark's population and generations. One-step RMS is
``rms(y - model(X))`` on each validation record; free-run RMS simulates the model on the
record's command with :func:`skgp_ehsi.dynamics.simulate_record` (initial state from the first
measured sample, speed derived from the simulated position with the record's filter) and
compares with the measured position. A diverged simulation is reported as such (RMS over the
samples before divergence, and the ``diverged`` flag). Persistence (``y = x1``) is the baseline.
"""

from __future__ import annotations

import warnings

import numpy as np

from . import tools

FUNCTIONS = ("add", "sub", "mul", "div", "tanh")
RECORDS = ("validation_1", "validation_2")


class _Predictor:
    """A bare ``predict`` over plain arrays, for the simulator."""

    def __init__(self, predict):
        self._predict = predict

    def predict(self, X):
        with np.errstate(all="ignore"):
            return np.asarray(self._predict(np.asarray(X, dtype=float)), dtype=float)

    def __sklearn_is_fitted__(self):
        return True


def _persistence(X):
    return X[:, 0]


def _evaluate(label, predict, seed, cpu) -> list[dict]:
    from skgp_ehsi.datasets import load_actuator
    from skgp_ehsi.dynamics import rms_error, simulate_record

    rows = []
    for name in RECORDS:
        data = load_actuator(name, as_frame=False)
        with np.errstate(all="ignore"):
            one_step = rms_error(data.target, predict(data.data))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            result = simulate_record(_Predictor(predict), data.record,
                                     speed_time_constant=data.speed_time_constant)
        measured = np.asarray(result.measured)[: len(result.position)]
        free_run = rms_error(measured, result.position)
        rows.append({"tool": label, "seed": seed, "record": name, "one_step_rms": one_step,
                     "free_run_rms": free_run, "diverged": bool(result.diverged),
                     "cpu_s": cpu})
    return rows


def run(settings: dict) -> list[dict]:
    from skgp_ehsi.datasets import load_actuator

    train = load_actuator("train", as_frame=False)
    rows = _evaluate("persistence", _persistence, -1, 0.0)
    for seed in settings["seeds"]:
        for tool in tools.TOOLS:
            if not settings["available"][tool]:
                continue
            fitted = tools.fit(tool, train.data, train.target,
                               population=settings["population"],
                               generations=settings["generations"], functions=FUNCTIONS,
                               seed=seed)
            rows += _evaluate(tool, fitted.predict, seed, fitted.cpu_seconds)
        settings["log"](f"actuator seed {seed} done")
    return rows
