"""
Export to C for a controller
============================

An identified model is most useful inside the controller: as a model-based observer, a
feed-forward term or the prediction model of an MPC. :func:`skgp_ehsi.export.to_c` writes a
fitted model as one self-contained C99 function that needs only ``<math.h>`` and keeps the
engine's protected operators, so it computes what ``predict`` computes. This example exports a
model of the actuator, embeds it in a small C program that simulates the arm in free run, and
checks that the C simulation follows the Python one. At the end, an identified model writes its
whole step, speed filter and lags included, with
:meth:`~skgp_ehsi.GPSystemIdentifier.to_c_step`.
"""

# %%
# A model to export
# -----------------
# The model predicts the increment of the arm angle from the angle ``x1``, the speed ``x2`` and
# the command ``x3``. The features are given as a DataFrame, so the equation uses their names.
import shutil
import subprocess
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from skgp_ehsi import GPRegressor
from skgp_ehsi.datasets import load_actuator
from skgp_ehsi.dynamics import (
    DynamicFeatures,
    filter_coefficient,
    make_one_step_data,
    simulate_free_run,
)
from skgp_ehsi.export import to_c, to_latex

train = load_actuator("train")
features = DynamicFeatures(speed_time_constant=train.speed_time_constant).set_output(
    transform="pandas"
)
rows, increment = make_one_step_data(train.record, target="increment")
X = features.fit_transform(rows)
model = GPRegressor(population_size=100, generations=10, random_state=0).fit(X, increment)
print(model.expression_)

# %%
# The C function
# --------------
# ``arguments="scalar"`` gives one argument per input, named after the features; ``static``
# makes it ``static inline`` so that it can live in a header.
source = to_c(model, "arm_increment", arguments="scalar", static=True)
print(source)

# %%
# The same equation in LaTeX, for the report (needs the ``sympy`` extra):
print(to_latex(model))

# %%
# A free-run simulation in C
# --------------------------
# The simulator has to derive the speed from its own predictions exactly as the training
# speed was derived: a backward difference through a first-order low-pass with the pole
# ``alpha``. The loop below is what would run in the controller, one sample per call.
dt = train.sampling_period
alpha = filter_coefficient(dt, train.speed_time_constant)
simulation = """
#include <stdio.h>
#include "arm_increment.h"

int main(void)
{
    int n;
    double dt, alpha, position, speed, command;
    if (scanf("%d %lf %lf %lf %lf", &n, &dt, &alpha, &position, &speed) != 5) return 1;
    for (int k = 0; k < n; ++k) {
        if (scanf("%lf", &command) != 1) return 1;
        printf("%.17g\\n", position);
        const double next = position + arm_increment(position, speed, command);
        speed = alpha * speed + (1.0 - alpha) * ((next - position) / dt);
        position = next;
    }
    return 0;
}
"""

# A validation command the model has not seen.
validation = load_actuator("validation_2").record.iloc[:1000]
command = validation["command"].to_numpy()
start = float(validation["position"].iloc[0])
python_run = simulate_free_run(model, command, start, sampling_period=dt, target="increment",
                               features=features)

compiler = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
if compiler is None:
    print("No C compiler found: the C simulation is skipped.")
    c_position = None
else:
    with tempfile.TemporaryDirectory() as build:
        build = Path(build)
        (build / "arm_increment.h").write_text(source)
        (build / "simulate.c").write_text(simulation)
        subprocess.run(
            [compiler, "-std=c99", "-O2", "-o", str(build / "simulate"),
             str(build / "simulate.c"), "-lm"],
            check=True,
        )
        stdin = f"{command.size} {dt!r} {alpha!r} {start!r} 0.0\n" + "\n".join(
            repr(float(u)) for u in command
        )
        output = subprocess.run(
            [str(build / "simulate")], input=stdin, capture_output=True, text=True, check=True
        ).stdout
    c_position = np.array(output.split(), dtype=float)
    difference = np.max(np.abs(c_position - python_run.position))
    print(f"{compiler}: largest difference between the C and Python runs {difference:.3g} rad")

# %%
# The two simulations beside the measured angle:
fig, ax = plt.subplots(figsize=(8, 4), layout="constrained")
ax.plot(validation["time"], validation["position"], color="black", lw=2, label="measured")
ax.plot(python_run.time, python_run.position, label="free run, Python")
if c_position is not None:
    ax.plot(python_run.time, c_position, ls="--", label="free run, C")
ax.set_xlabel("time [s]")
ax.set_ylabel("angle [rad]")
ax.legend()
plt.show()

# %%
# The whole step of an identified model
# -------------------------------------
# The loop above writes the speed filter by hand. A
# :class:`~skgp_ehsi.GPSystemIdentifier` knows its own state (the output, the filtered speed,
# the lags) and writes the whole step, ``next = F(state, u)``, as one C function:
# :meth:`~skgp_ehsi.GPSystemIdentifier.to_c_step`. Built with ``-ffp-contract=off`` it is
# ``state_update`` to the bit where the equation has no ``tanh``, ``exp``, ``log``, ``sin`` or
# ``cos`` (those come from the target's libm).
from skgp_ehsi import GPSystemIdentifier

identifier = GPSystemIdentifier(population_size=60, generations=5, random_state=0,
                                speed_time_constant=train.speed_time_constant,
                                function_set=("add", "sub", "mul")).fit(train.record)
print(identifier.to_c_step("arm_step"))
