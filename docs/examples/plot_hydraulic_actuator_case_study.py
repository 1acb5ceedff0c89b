"""
Case study: a measured hydraulic actuator
=========================================

The bundled records are simulated. This example uses a real one: the classic record of the
hydraulic actuator of a robot arm, used throughout the nonlinear identification literature
(Sjöberg et al., "Nonlinear black-box modeling in system identification: a unified overview",
Automatica 31(12), 1995). The input is the opening of the valve that feeds the actuator, the
output the oil pressure in it; 1024 samples, the first half for estimation, the second for
validation, and the task is the usual one: simulate the pressure from the valve opening alone
and score the RMS error on the validation half.

The record is not part of the package. The example looks for
``shared/data/hydraulic_actuator/hydraulic_actuator.csv`` in the working directory and each
folder above it (where the project's development checkout keeps it), or in the folder that the
environment variable ``SKGP_EHSI_DATA`` names. Without it, the example stops with a message
that says how to get the record: it is the DaISy data set "Data of a hydraulic actuator"
(De Moor et al., KU Leuven), whose two columns are the valve opening and the oil pressure; save
them as a CSV with the columns ``split`` (``estimation`` for the first 512 samples,
``validation`` for the rest), ``k``, ``u_valve_opening`` and ``p_oil_pressure``. The
documentation build leaves this page out when the record is missing.
"""

# %%
# The record
# ----------
# The file gives no sampling period and no units (the values are scaled), so time counts
# samples. The pipeline tools take the record's own column names.
import os
import warnings
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from sklearn.linear_model import LinearRegression
from sklearn.pipeline import make_pipeline

from skgp_ehsi import GPRegressor
from skgp_ehsi.dynamics import (
    DynamicFeatures,
    SimulationDivergedWarning,
    fit_percent,
    make_one_step_data,
    rms_error,
    simulate_record,
)

RECORD = "hydraulic_actuator/hydraulic_actuator.csv"


def find_record():
    """The record's path: in $SKGP_EHSI_DATA, or in shared/data above the working directory."""
    places = [Path(os.environ["SKGP_EHSI_DATA"])] if os.environ.get("SKGP_EHSI_DATA") else []
    places += [folder / "shared" / "data" for folder in [Path.cwd(), *Path.cwd().parents]]
    for place in places:
        if (place / RECORD).is_file():
            return place / RECORD
    raise SystemExit(
        f"This example needs the measured record {RECORD}, which is not part of the package "
        f"and was not found in $SKGP_EHSI_DATA or in shared/data above {Path.cwd()}. It is "
        "the DaISy data set 'Data of a hydraulic actuator' (De Moor et al., KU Leuven): save "
        "its valve opening and oil pressure as a CSV with the columns split (estimation for "
        "the first 512 samples, validation for the rest), k, u_valve_opening and "
        "p_oil_pressure, then set SKGP_EHSI_DATA to the folder that holds "
        "hydraulic_actuator/."
    )


data = pd.read_csv(find_record())
estimation = data[data["split"] == "estimation"].reset_index(drop=True)
validation = data[data["split"] == "validation"].reset_index(drop=True)
print(f"{len(estimation)} estimation and {len(validation)} validation samples")

fig, (ax_u, ax_p) = plt.subplots(2, 1, figsize=(8, 5), sharex=True, layout="constrained")
ax_u.plot(data["k"], data["u_valve_opening"])
ax_u.set_ylabel("valve opening")
ax_p.plot(data["k"], data["p_oil_pressure"])
ax_p.set_ylabel("oil pressure")
ax_p.set_xlabel("sample (left: estimation, right: validation)")
for ax in (ax_u, ax_p):
    ax.axvline(len(estimation), color="black", lw=1)
plt.show()

# %%
# Features: a NARX structure
# --------------------------
# There is no speed, so ``speed=None``; instead the model sees the current and two earlier
# pressures (``x1``, ``x1_lag1``, ``x1_lag2``) and the current and two earlier valve openings
# (``x3``, ``x3_lag1``, ``x3_lag2``), and predicts the next pressure. A free-run simulation
# starts from the first three measured samples of a record, the largest lag plus one.
features = DynamicFeatures(
    speed=None,
    position_lags=2,
    command_lags=2,
    time_column=None,
    command_column="u_valve_opening",
    position_column="p_oil_pressure",
).set_output(transform="pandas")
X, y = make_one_step_data(estimation, position_column="p_oil_pressure", time_column=None)
print(list(features.fit(X).get_feature_names_out()))


def free_run_rms(model, record):
    """RMS error of the simulated pressure, or inf if the simulation diverges."""
    with warnings.catch_warnings():
        # A diverging candidate is expected among GP models; it scores inf here.
        warnings.simplefilter("ignore", SimulationDivergedWarning)
        run = simulate_record(model, record)
    return np.inf if run.diverged else rms_error(run.measured, run.position)


# %%
# The linear baseline
# -------------------
# A linear ARX model on the same features, fitted by least squares.
arx = make_pipeline(features, LinearRegression()).fit(X, y)
print(f"ARX free-run RMS: estimation {free_run_rms(arx, estimation):.3f}, "
      f"validation {free_run_rms(arx, validation):.3f}")

# %%
# GP models from several seeds
# ----------------------------
# Free-run quality varies with the seed far more than the one-step error does, so the search
# runs from four seeds and every model is simulated. Division is left out of the function set,
# since on this scaled data it mostly produces huge constants. The model to report is chosen
# by its free-run error on the *estimation* half: the validation half never takes part in a
# choice, so its error stays an honest estimate.
candidates = []
for seed in range(4):
    gp = GPRegressor(
        population_size=150,
        generations=15,
        function_set=("add", "sub", "mul", "tanh"),
        random_state=seed,
    )
    model = make_pipeline(features, gp).fit(X, y)
    candidates.append(
        {
            "random_state": seed,
            "one-step RMS": rms_error(y, model.predict(X)),
            "free-run RMS, estimation": free_run_rms(model, estimation),
            "free-run RMS, validation": free_run_rms(model, validation),
            "nodes": gp.program_.size,
            "model": model,
        }
    )
table = pd.DataFrame(candidates)
print(table.drop(columns="model").round(4).to_string(index=False))
chosen = table.loc[table["free-run RMS, estimation"].idxmin()]
print(f"chosen: random_state={chosen['random_state']}")
print("equation of the next pressure:", chosen["model"][-1].expression_)

# %%
# Free run on the validation half
# -------------------------------
fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
ax.plot(validation["k"], validation["p_oil_pressure"], color="black", lw=2, label="measured")
for label, model in (("linear ARX", arx), ("GP", chosen["model"])):
    run = simulate_record(model, validation)
    fit = fit_percent(run.measured, run.position)
    ax.plot(validation["k"].iloc[: run.position.size], run.position,
            label=f"{label} (fit {fit:.1f} %)")
ax.set_xlabel("sample")
ax.set_ylabel("oil pressure")
ax.set_title("simulated from the valve opening alone, from the first 3 measured samples")
ax.legend()
plt.show()

# %%
# What to take from it
# --------------------
# The source does not say whether the actuator was under feedback control while it was
# logged; if it was, the valve opening depends on the pressure noise and any model may partly
# learn the controller. With this budget the search is short and its outcome depends on the
# seed, as the table shows. A simulation-error fitness, which scores every program by
# simulating it, addresses that directly; the user guide covers it.
