"""
Identification by simulation error with GPSystemIdentifier
==========================================================

A model chosen by its one-step error is chosen for the wrong job: the controller runs it on
its own predictions. :class:`~skgp_ehsi.GPSystemIdentifier` ranks candidates by how well
they *simulate* the training record instead: by default over segments of ``horizon`` steps,
each started from the measured state (multiple shooting), after a few generations of the
cheaper one-step ranking. It takes records directly, and ``predict`` simulates in free run.
"""

# %%
# One-step against simulation-error fitness
# -----------------------------------------
# The same GP settings and seeds, with ``fitness="one_step"`` and with the default
# ``fitness="multiple_shooting"``. The speed column of the record is a regressor, and in
# simulation the speed is derived from the simulated position with the logger's filter.
# With only 10 generations, the switch to the simulation error comes after the first one
# (``switch_generation=1``; the default, 5, suits longer runs).
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi.datasets import load_actuator, load_actuator_records
from skgp_ehsi.dynamics import rms_error

records = load_actuator_records()
speed_time_constant = load_actuator().speed_time_constant
validation_names = ["validation_1", "validation_2"]


def free_run_rms(model, record):
    """RMS position error [rad] of the model's free run on a record; inf if it diverged."""
    simulated = model.predict(record)
    if not np.all(np.isfinite(simulated)):
        return np.inf
    return rms_error(record["position"], simulated)


rows, models = [], {}
for fitness in ("one_step", "multiple_shooting"):
    for seed in range(3):
        model = GPSystemIdentifier(
            speed="measured",
            speed_time_constant=speed_time_constant,
            fitness=fitness,
            switch_generation=1,
            # Single trees as evolved, without lags or refinement by free run, so that the
            # fitness is the only difference (the defaults are compared on measured records
            # in the user guide).
            max_terms=1,
            output_lags=0,
            input_lags=0,
            refine_by_free_run=False,
            population_size=80,
            generations=10,
            random_state=seed,
        ).fit(records["train"])
        models[fitness, seed] = model
        row = {"fitness": fitness, "random_state": seed, "nodes": model.program_.size}
        for name in validation_names:
            row[f"{name} RMS [rad]"] = free_run_rms(model, records[name])
        rows.append(row)
results = pd.DataFrame(rows)
print(results.round(5).to_string(index=False))
print(results.groupby("fitness")[[f"{n} RMS [rad]" for n in validation_names]].median())

# %%
# The spread over seeds
# ---------------------
# Free-run errors depend on the seed, so compare the spreads and the medians above rather
# than single runs; each dot is one seed on one validation record.
fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
fitnesses = ["one_step", "multiple_shooting"]
for i, fitness in enumerate(fitnesses):
    group = results[results["fitness"] == fitness]
    for j, name in enumerate(validation_names):
        values = group[f"{name} RMS [rad]"]
        ax.scatter(values, np.full(values.size, 2 * i + 0.3 * j), color=f"C{j}",
                   label=name if i == 0 else None)
ax.set_yticks([0.15, 2.15], fitnesses)
ax.set_xscale("log")
ax.set_xlabel("free-run RMS error [rad]")
ax.legend()
plt.show()

# %%
# What the simulation-error model does
# ------------------------------------
# The multiple-shooting model with the lowest error on the first validation record, in free run
# on the second. The history's ``fitness`` column says which loss ranked each generation.
best = min(
    (m for (fitness, _), m in models.items() if fitness == "multiple_shooting"),
    key=lambda m: free_run_rms(m, records["validation_1"]),
)
print("equation of the increment:", best.expression_)
print(best.history_[["fitness", "best_error"]].to_string())

record = records["validation_2"]
fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
ax.plot(record["time"], record["position"], color="black", lw=2, label="measured")
ax.plot(record["time"], best.predict(record), label="GPSystemIdentifier, free run")
ax.set_xlabel("time [s]")
ax.set_ylabel("angle [rad]")
ax.set_title("validation_2: steps beyond the training amplitude, then a chirp")
ax.legend()
plt.show()
