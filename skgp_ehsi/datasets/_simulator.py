"""Simulator of a one-joint arm moved by an electro-hydraulic actuator (EHA).

A servo motor turns a bidirectional fixed-displacement pump that feeds the two chambers of a
double-rod cylinder; the rod pushes a lever on the arm. The command is the drive's speed
reference in volts, the output is the arm angle read by a potentiometer. The equations, every
parameter and where its value comes from are in ``docs/simulator.md``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from skgp_ehsi.datasets._arm_parameters import ArmParameters
from skgp_ehsi.dynamics.derivative import derive_speed

__all__ = ["ArmParameters", "ArmSimulator", "Equilibrium", "fastest_rate"]

# RK4's stability region reaches -2.785 on the real axis and about +-2.83 on the imaginary one;
# aiming at 2.0 keeps every mode well inside it, with room for the estimate's looseness.
_RK4_TARGET = 2.0

STATE_NAMES = ("true_position", "true_speed", "pressure_a", "pressure_b", "motor_speed")


@dataclass(frozen=True)
class Equilibrium:
    """A state in which the arm rests at ``angle`` under a constant ``command``.

    The load pressure holds the payload and the pump just replaces the leakage, so the arm
    stays put (friction is zero at rest and not needed to hold it). Units as in
    :class:`ArmParameters`; ``command`` in V.
    """

    angle: float
    command: float
    motor_speed: float
    pressure_a: float
    pressure_b: float

    @property
    def state(self) -> np.ndarray:
        """The state vector ``(angle, speed, pressure_a, pressure_b, motor_speed)``."""
        return np.array([self.angle, 0.0, self.pressure_a, self.pressure_b, self.motor_speed])


def _softplus(x: float) -> float:
    # log(1 + e^x) without overflow; smooth opening of the valves.
    if x > 30.0:
        return x
    if x < -700.0:
        return 0.0
    return math.log1p(math.exp(x))


def _make_rhs(p: ArmParameters):
    """Right-hand side ``f(state, u) -> d state / dt`` as plain float arithmetic.

    Scalar ``math`` code takes about 1 us a call against some 50 us for the same arithmetic
    on numpy arrays (measured on a five-element state), and the integrator calls it some
    400,000 times per 30 s record.
    """
    sin, cos, sqrt, tanh, exp = math.sin, math.cos, math.sqrt, math.tanh, math.exp
    r, bx, by = p.lever_radius, p.base_pivot_x, p.base_pivot_y
    area, beta, v0 = p.piston_area, p.bulk_modulus, p.dead_volume
    length0 = float(p.cylinder_length(p.angle_min)) - p.stroke_margin
    stroke = p.stroke
    disp, c_int, c_ext = p.pump_displacement, p.internal_leakage, p.external_leakage
    p_relief, p_charge, w = p.relief_pressure, p.charge_pressure, p.valve_smoothing
    k_relief, k_makeup = p.relief_conductance * w, p.makeup_conductance * w
    f_s, f_c, v_s = p.static_friction, p.coulomb_friction, p.stribeck_velocity
    v_t, b_visc = p.friction_smoothing, p.viscous_friction
    inv_j, g_moment = 1.0 / p.inertia, p.gravity_moment
    a_min, a_max, k_stop, c_stop = p.angle_min, p.angle_max, p.stop_stiffness, p.stop_damping
    inv_tau = 1.0 / p.motor_time_constant
    softplus = _softplus

    def rhs(theta, omega, pa, pb, wm, w_ref):
        s, c = sin(theta), cos(theta)
        dx, dy = r * c - bx, r * s - by
        length = sqrt(dx * dx + dy * dy)
        lever = r * (bx * s - by * c) / length
        xp = length - length0
        v_piston = lever * omega
        # Pump flow goes from line B to line A; piston displacement, leakage, relief valves
        # (to the accumulator) and make-up check valves (from it) change each line's volume.
        q_cross = disp * wm - area * v_piston - c_int * (pa - pb)
        qa = q_cross - c_ext * pa
        qb = -q_cross - c_ext * pb
        # The valves open over a few ``w``; beyond 36 w from their opening the softplus is
        # below 1e-15 of full flow, so skipping it changes nothing and saves most calls.
        x = (pa - p_relief) / w
        if x > -36.0:
            qa -= k_relief * softplus(x)
        x = (pb - p_relief) / w
        if x > -36.0:
            qb -= k_relief * softplus(x)
        x = (p_charge - pa) / w
        if x > -36.0:
            qa += k_makeup * softplus(x)
        x = (p_charge - pb) / w
        if x > -36.0:
            qb += k_makeup * softplus(x)
        dpa = beta * qa / (v0 + area * xp)
        dpb = beta * qb / (v0 + area * (stroke - xp))
        z = v_piston / v_s
        f_slide = f_c + (f_s - f_c) * exp(-z * z) if -6.0 < z < 6.0 else f_c
        friction = f_slide * tanh(v_piston / v_t) + b_visc * v_piston
        torque = ((pa - pb) * area - friction) * lever - g_moment * c
        if theta > a_max:
            push = k_stop * (theta - a_max) + c_stop * omega
            if push > 0.0:  # a stop pushes, it never pulls the arm back
                torque -= push
        elif theta < a_min:
            push = k_stop * (a_min - theta) - c_stop * omega
            if push > 0.0:
                torque += push
        return omega, torque * inv_j, dpa, dpb, (w_ref - wm) * inv_tau

    return rhs


def fastest_rate(params: ArmParameters) -> float:
    """Upper estimate of the largest eigenvalue modulus of the dynamics [1/s].

    The stiff parts are the pressures behind an open valve (``beta K / V``), the friction
    near zero speed (its tanh slope over the equivalent piston mass), the oil spring against
    the arm inertia and the end stops. The integrator's inner step is chosen from this figure.

    Examples
    --------
    >>> 1_000 < fastest_rate(ArmParameters()) < 20_000
    True
    """
    p = params
    angles = np.linspace(p.angle_min, p.angle_max, 201)
    lever2 = float(np.max(p.moment_arm(angles)) ** 2)
    j = p.inertia
    valve = (p.bulk_modulus / p.dead_volume
             * (max(p.relief_conductance, p.makeup_conductance) + 2 * p.internal_leakage
                + p.external_leakage))
    friction = (p.static_friction / p.friction_smoothing + p.viscous_friction) * lever2 / j
    oil = math.sqrt(p.bulk_modulus * p.piston_area**2 * 2.0 / p.dead_volume * lever2 / j)
    stop = math.sqrt(p.stop_stiffness / j) + p.stop_damping / j
    return max(valve, friction, oil, stop, 1.0 / p.motor_time_constant)


def _integrate(rhs, state0, w_refs, sub_steps: int, h: float) -> np.ndarray:
    """Fixed-step RK4, ``sub_steps`` steps of ``h`` per sample, command held over a sample."""
    n = len(w_refs)
    out = np.empty((n, 5))
    th, om, pa, pb, wm = (float(v) for v in state0)
    h2, h6 = h / 2.0, h / 6.0
    for k in range(n):
        out[k] = th, om, pa, pb, wm
        if k == n - 1:
            break
        u = w_refs[k]
        for _ in range(sub_steps):
            a1, b1, c1, d1, e1 = rhs(th, om, pa, pb, wm, u)
            a2, b2, c2, d2, e2 = rhs(th + h2 * a1, om + h2 * b1, pa + h2 * c1, pb + h2 * d1,
                                     wm + h2 * e1, u)
            a3, b3, c3, d3, e3 = rhs(th + h2 * a2, om + h2 * b2, pa + h2 * c2, pb + h2 * d2,
                                     wm + h2 * e2, u)
            a4, b4, c4, d4, e4 = rhs(th + h * a3, om + h * b3, pa + h * c3, pb + h * d3,
                                     wm + h * e3, u)
            th += h6 * (a1 + 2.0 * (a2 + a3) + a4)
            om += h6 * (b1 + 2.0 * (b2 + b3) + b4)
            pa += h6 * (c1 + 2.0 * (c2 + c3) + c4)
            pb += h6 * (d1 + 2.0 * (d2 + d3) + d4)
            wm += h6 * (e1 + 2.0 * (e2 + e3) + e4)
        if not math.isfinite(th + om + pa + pb + wm):
            raise FloatingPointError(f"The simulation diverged at sample {k}; the inner step "
                                     f"{h:.3g} s is too long for these parameters.")
    return out


class ArmSimulator:
    """Simulated EHA arm logged like a real rig: command in, potentiometer angle out.

    The plant is integrated with fixed-step RK4 on a fine inner grid (the oil pressures and
    the regularised friction are stiff, see :func:`fastest_rate`) while the command is held
    constant over each sampling period, as a DAC holds it. Each sample records the measured
    angle (noise, then ADC quantisation), the speed derived from it with
    :func:`skgp_ehsi.dynamics.derivative.derive_speed`, and the true state.

    Parameters
    ----------
    params : ArmParameters or None, default=None
        Physical parameters; None means ``ArmParameters()``.
    sampling_period : float, default=0.01
        Logging period [s].
    seed : int, numpy.random.Generator or None, default=None
        Seed of the sensor noise. An int gives the same noise on every call of
        :meth:`simulate`; None draws fresh noise each time.
    max_inner_step : float or None, default=None
        Longest RK4 step [s]; None derives it from :func:`fastest_rate` so that every mode
        stays inside RK4's stability region.

    Attributes
    ----------
    sub_steps : int
        RK4 steps per sampling period.
    inner_step : float
        RK4 step ``sampling_period / sub_steps`` [s].

    Examples
    --------
    >>> import numpy as np
    >>> sim = ArmSimulator(seed=0)
    >>> record = sim.simulate(np.full(100, 3.0))
    >>> list(record.columns[:4])
    ['time', 'command', 'position', 'speed']
    >>> bool(record["true_position"].iloc[-1] > record["true_position"].iloc[0])
    True
    """

    def __init__(
        self,
        params: ArmParameters | None = None,
        sampling_period: float = 0.01,
        seed: int | np.random.Generator | None = None,
        *,
        max_inner_step: float | None = None,
    ) -> None:
        params = ArmParameters() if params is None else params
        if not isinstance(params, ArmParameters):
            raise TypeError(f"params must be an ArmParameters, got {type(params).__name__}.")
        if not (isinstance(sampling_period, numbers.Real) and 0 < sampling_period < 1):
            raise ValueError(f"sampling_period must be in (0, 1) s, got {sampling_period!r}.")
        if max_inner_step is None:
            max_inner_step = _RK4_TARGET / fastest_rate(params)
        elif not max_inner_step > 0:
            raise ValueError(f"max_inner_step must be > 0, got {max_inner_step!r}.")
        self.params = params
        self.sampling_period = float(sampling_period)
        self.seed = seed
        self.sub_steps = max(1, math.ceil(self.sampling_period / max_inner_step - 1e-9))
        self.inner_step = self.sampling_period / self.sub_steps

    def __repr__(self) -> str:
        return (f"ArmSimulator(sampling_period={self.sampling_period!r}, seed={self.seed!r}, "
                f"sub_steps={self.sub_steps})")

    def state_derivative(self, state: Any, command: float) -> np.ndarray:
        """Time derivative of ``state = (angle, speed, pressure_a, pressure_b, motor_speed)``.

        Examples
        --------
        >>> sim = ArmSimulator()
        >>> eq = sim.equilibrium(0.2)
        >>> rates = sim.state_derivative(eq.state, eq.command)  # rad/s, rad/s^2, Pa/s, ...
        >>> bool(np.max(np.abs(rates)) < 1e-3)
        True
        """
        rhs = _make_rhs(self.params)
        x = [float(v) for v in np.asarray(state, dtype=float).ravel()]
        if len(x) != 5:
            raise ValueError(f"state must have 5 elements, got {len(x)}.")
        return np.array(rhs(*x, self._motor_reference(command)))

    def equilibrium(self, angle: float) -> Equilibrium:
        """The constant command that holds the arm at rest at ``angle``, and its state.

        The load pressure balances gravity; the low-pressure line settles just under the
        charge pressure so that the make-up valves replace the external leakage; the motor
        turns just fast enough to feed the internal leakage.

        Examples
        --------
        >>> eq = ArmSimulator().equilibrium(0.0)
        >>> 0.0 < eq.command < 1.0 and eq.pressure_a > eq.pressure_b
        True
        """
        from scipy.optimize import brentq

        p = self.params
        angle = float(angle)
        if not p.angle_min <= angle <= p.angle_max:
            raise ValueError(f"angle must lie between the stops [{p.angle_min}, {p.angle_max}] "
                             f"rad, got {angle!r}.")
        dp = p.gravity_moment * math.cos(angle) / (p.piston_area * float(p.moment_arm(angle)))
        w = p.valve_smoothing

        def valves(pressure: float) -> float:
            # Net flow into a line from its make-up valve, relief valve and case leakage.
            return (p.makeup_conductance * w * _softplus((p.charge_pressure - pressure) / w)
                    - p.relief_conductance * w * _softplus((pressure - p.relief_pressure) / w)
                    - p.external_leakage * pressure)

        # Both lines together exchange no oil with the outside at rest; monotone in pb.
        lo, hi = -abs(dp) - 1e8, p.relief_pressure + 1e8
        pb = brentq(lambda x: valves(x) + valves(x + dp), lo, hi, xtol=1e-6, rtol=1e-15)
        pa = pb + dp
        wm = -(valves(pa) - p.internal_leakage * dp) / p.pump_displacement
        command = wm / p.motor_gain
        if abs(command) > p.command_limit:
            raise ValueError(f"Holding the arm at {angle!r} rad needs {command:.3g} V, beyond "
                             f"the command limit.")
        return Equilibrium(angle, command, wm, pa, pb)

    def step(self, state: Any, command: float) -> np.ndarray:
        """The true state one sampling period after ``state`` with ``command`` held: the
        sample-by-sample form of :meth:`simulate`, for a controller in the loop (it reads
        :meth:`measure` of the angle, ``state[0]``, and sets the next command).

        Examples
        --------
        >>> sim = ArmSimulator()
        >>> eq = sim.equilibrium(0.2)
        >>> after = sim.step(eq.state, eq.command + 1.0)  # more flow: the arm rises
        >>> bool(after[0] > 0.2)
        True
        """
        x = np.asarray(state, dtype=float).ravel()
        if x.size != 5:
            raise ValueError(f"state must have 5 elements, got {x.size}.")
        if not math.isfinite(float(command)):
            raise ValueError("command must be finite.")
        refs = [float(self._motor_reference(float(command))), 0.0]
        return _integrate(_make_rhs(self.params), x, refs, self.sub_steps, self.inner_step)[-1]

    def _motor_reference(self, command: Any) -> Any:
        p = self.params
        return np.clip(command, -p.command_limit, p.command_limit) * p.motor_gain

    def simulate(self, command: Any, initial_angle: float | None = None) -> pd.DataFrame:
        """Run the arm under ``command`` and return the logged record.

        Parameters
        ----------
        command : array-like of shape (n_samples,)
            Drive command [V], held over each sampling period; values beyond
            ``+-command_limit`` saturate in the drive (the column keeps what was sent).
        initial_angle : float or None, default=None
            Arm angle at ``t = 0`` [rad]; None means 0 (horizontal). The arm starts at rest in
            :meth:`equilibrium` at that angle, as if a controller had just parked it there.

        Returns
        -------
        record : pandas.DataFrame
            One row per sample: ``time`` [s], ``command`` [V], ``position`` (the measured arm
            angle [rad]), ``speed`` (derived from ``position`` [rad/s]), then the true state
            at the sampling instant: ``true_position`` [rad], ``true_speed`` [rad/s],
            ``pressure_a``, ``pressure_b`` (line A extends the cylinder and lifts the arm)
            [Pa], ``motor_speed`` [rad/s] and ``piston_position`` [m].

        Examples
        --------
        >>> sim = ArmSimulator(seed=1)
        >>> rec = sim.simulate(np.zeros(50), initial_angle=0.3)
        >>> rec.shape
        (50, 10)
        >>> bool(rec["true_position"].iloc[-1] < 0.3)  # the payload sags
        True
        """
        u = np.asarray(command, dtype=float)
        if u.ndim != 1 or u.size == 0:
            raise ValueError(f"command must be a non-empty 1-D array, got shape {u.shape}.")
        if not np.all(np.isfinite(u)):
            raise ValueError("command must be finite.")
        start = self.equilibrium(0.0 if initial_angle is None else initial_angle)
        # The equilibrium holds the arm with the motor turning at the holding speed; the
        # first command then acts through the motor lag, as on the rig.
        refs = [float(v) for v in self._motor_reference(u)]
        states = _integrate(_make_rhs(self.params), start.state, refs, self.sub_steps,
                            self.inner_step)
        time = np.arange(u.size) * self.sampling_period
        position = self.measure(states[:, 0])
        speed = derive_speed(position, self.sampling_period, self.params.speed_time_constant)
        columns = {"time": time, "command": u, "position": position, "speed": speed}
        columns.update(zip(STATE_NAMES, states.T, strict=True))
        columns["piston_position"] = self.params.piston_position(states[:, 0])
        return pd.DataFrame(columns)

    def measure(self, angle: Any, rng: np.random.Generator | None = None) -> np.ndarray:
        """The potentiometer reading of a true ``angle``: Gaussian noise, then the ADC.

        The ADC rounds to the nearest of ``2**adc_bits`` levels spanning
        ``[sensor_min, sensor_max)`` and clips outside it.

        Examples
        --------
        >>> sim = ArmSimulator(ArmParameters(sensor_noise_std=0.0))
        >>> sim.measure([0.0, 0.0003, 2.0]).tolist()  # 1 LSB = 2 / 4096 rad, range [-1, 1)
        [0.0, 0.00048828125, 0.99951171875]
        """
        p = self.params
        angle = np.asarray(angle, dtype=float)
        rng = np.random.default_rng(self.seed) if rng is None else rng
        value = angle + p.sensor_noise_std * rng.standard_normal(angle.shape)
        if p.adc_bits is None:
            return value
        levels = 2**p.adc_bits
        lsb = (p.sensor_max - p.sensor_min) / levels
        code = np.clip(np.round((value - p.sensor_min) / lsb), 0, levels - 1)
        return p.sensor_min + code * lsb
