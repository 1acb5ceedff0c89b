"""
From equation to controller: a PID designed on the identified arm, run on the arm itself
========================================================================================

The bundled arm is identified from its training record; the equation is linearised where the
arm will work (0.3 rad); a PID controller is tuned on that linear model; and the same PID then
closes the loop three times: around the linear model, around the identified nonlinear
equation (one :meth:`~skgp_ehsi.GPSystemIdentifier.state_update` per sample), and around the
arm simulator itself (:meth:`~skgp_ehsi.datasets.ArmSimulator.step`, with its sensor noise
and ADC), the ground truth. How close the last is to the first two says how far a design
made on the equation carries over to the plant.
"""

# %%
# Identify and linearise
# ----------------------
# The identifier at its defaults (models linear in evolved terms, lags from the data,
# refinement by free run) with the logger's speed filter, at a small budget.
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from scipy.optimize import minimize

from skgp_ehsi import GPSystemIdentifier
from skgp_ehsi.datasets import ArmSimulator, load_actuator_records
from skgp_ehsi.plotting import plot_bode, plot_measured_steps

records = load_actuator_records()
model = GPSystemIdentifier(speed="derived", speed_time_constant=0.02, population_size=60,
                           generations=6, random_state=0).fit(records["train"].iloc[:1500])
print(model.expression_)

arm = ArmSimulator(seed=0)
operating_angle = 0.3
hold = arm.equilibrium(operating_angle).command  # the command that holds the true arm there
linear = model.linearize(hold, y=operating_angle)
print(linear.pole_table().round(4).to_string(index=False))
print("static gain [rad/V]:", linear.static_gain.round(3))
plot_bode(linear, labels=[f"at {operating_angle} rad"])

# %%
# Before designing on it, look at the equation against steps it was not fitted on: the
# second validation record's four largest command steps, each a free run from the measured
# angle just before the step.
plot_measured_steps(model, records["validation_2"], min_hold=20, quantity="angle", unit="rad")

# %%
# Tune a PID on the linear model
# ------------------------------
# A discrete PID (backward differences, the integral summed per sample) on the angle error,
# its command limited to the drive's +-10 V; the gains minimise the integrated absolute
# error over a 0.1 rad reference step plus a small price on command moves, in closed loop
# around the linear model (deviations from the operating point).
dt = model.sampling_period_
n_samples = 300
reference = np.full(n_samples, operating_angle)
reference[20:] += 0.1
limit = arm.params.command_limit


class PID:
    def __init__(self, gains):
        self.kp, self.ki, self.kd = gains
        self.integral, self.previous = 0.0, None

    def __call__(self, error):
        self.integral += self.ki * dt * error
        derivative = 0.0 if self.previous is None else self.kd * (error - self.previous) / dt
        self.previous = error
        return float(np.clip(hold + self.kp * error + self.integral + derivative,
                             -limit, limit))


def loop_on_linear(gains):
    controller, state = PID(gains), np.zeros(linear.A.shape[0])
    angles, commands = [], []
    for target in reference:
        angle = operating_angle + float(linear.C[0] @ state)
        command = controller(target - angle)
        state = linear.A @ state + linear.B[:, 0] * (command - hold)
        angles.append(angle)
        commands.append(command)
    return np.array(angles), np.array(commands)


def cost(log_gains):
    angles, commands = loop_on_linear(np.exp(log_gains))
    if not np.all(np.isfinite(angles)):
        return np.inf
    return np.sum(np.abs(reference - angles)) * dt + 1e-4 * np.sum(np.diff(commands) ** 2)


result = minimize(cost, np.log([20.0, 5.0, 0.5]), method="Nelder-Mead",
                  options={"xatol": 1e-3, "fatol": 1e-6, "maxiter": 400})
gains = np.exp(result.x)
print("PID gains (kp, ki, kd):", gains.round(3))

# %%
# The same PID around the equation and around the arm
# ---------------------------------------------------
# Around the identified equation the loop steps the model's own state (its output, speed
# filter and lags); around the simulator it reads the potentiometer (noise, 11-bit ADC) and
# holds each command over a sampling period, as a real loop would.


def loop_on_equation(gains):
    controller, state = PID(gains), linear.state.copy()
    angles, commands = [], []
    for target in reference:
        command = controller(target - state[0])
        angles.append(state[0])
        commands.append(command)
        state = model.state_update(state, command)
    return np.array(angles), np.array(commands)


def loop_on_arm(gains):
    controller, state = PID(gains), arm.equilibrium(operating_angle).state
    rng = np.random.default_rng(0)
    angles, commands = [], []
    for target in reference:
        measured = float(arm.measure(state[:1], rng)[0])
        command = controller(target - measured)
        angles.append(state[0])  # the true angle
        commands.append(command)
        state = arm.step(state, command)
    return np.array(angles), np.array(commands)


runs = {"linear model": loop_on_linear(gains), "identified equation": loop_on_equation(gains),
        "arm simulator": loop_on_arm(gains)}
table = pd.DataFrame([
    {"loop around": name, "tracking RMS [mrad]": 1e3 * np.sqrt(np.mean((reference - a) ** 2)),
     "final error [mrad]": 1e3 * abs(reference[-1] - a[-1]),
     "largest command [V]": np.max(np.abs(c))}
    for name, (a, c) in runs.items()])
print(table.round(2).to_string(index=False))

fig, (angle_ax, command_ax) = plt.subplots(2, 1, figsize=(7, 5), sharex=True,
                                           layout="constrained")
time = np.arange(n_samples) * dt
angle_ax.plot(time, reference, "k:", label="reference")
for name, (angles, commands) in runs.items():
    angle_ax.plot(time, angles, label=name)
    command_ax.plot(time, commands, label=name)
angle_ax.set_ylabel("angle [rad]")
angle_ax.legend(fontsize="small")
command_ax.set_ylabel("command [V]")
command_ax.set_xlabel("time [s]")
angle_ax.set_title("The same PID around the linear model, the equation and the arm")
plt.show()

# %%
# The first two loops differ only by the equation's nonlinearity around the step; the third
# adds everything the equation does not hold (the sensor's noise and resolution, the
# dynamics the training record did not excite). The tracking errors of the table are this
# run's (seed 0 of the identifier, seed 0 of the sensor noise), not a claim over seeds.
