"""The DC motor and gearbox of a driven wheel: armature circuit, torque, back-EMF.

With the armature current i, the voltage V at the terminals and the wheel's speed
w relative to the chassis (the rotor turns at n w):

    L di/dt = V - R i - k_e n w          (armature circuit)
    tau     = eta n k_t i                 (the torque at the wheel: the model's input)

The rotor's inertia is not here: it is a body of the mechanical system
(:func:`appell.robots.build.rotor_body`), so M holds n^2 J_m exactly.  The gearbox
passes the fraction eta of the torque in both directions of power flow (a constant
efficiency): its loss (1 - eta) n k_t i w is the motor's output power that does not
reach the wheel, and it is negative while the wheel drives the motor, so the model
understates the braking a back-driven gearbox gives (use eta = 1 where that matters).

Power, per motor: V i = R i^2 + d/dt(L i^2 / 2) + k_e n w i, and with k_e = k_t
(SI units, an ideal machine) k_e n w i = tau w + (1 - eta) n k_t i w.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import sympy as sp

from ..errors import AppellError

#: What a simulation's inputs are: wheel torques (the model's own inputs), motor
#: currents or terminal voltages.
DRIVES = ("torque", "current", "voltage")


@dataclass(frozen=True)
class DCMotor:
    """One driven wheel's motor and gearbox, in numbers (SI units)."""
    input: str                  # the model input (wheel torque) it produces, e.g. "M1"
    wheel: str                  # the wheel's angle coordinate (its speed turns the rotor)
    resistance: float           # ohm
    inductance: float           # H (0: the current follows the voltage at once)
    torque_constant: float      # N m / A
    back_emf_constant: float    # V s / rad
    rotor_inertia: float        # kg m^2
    gear_ratio: float           # rotor turns per wheel turn
    gear_efficiency: float      # (0, 1]
    max_voltage: float = math.inf
    max_current: float = math.inf

    @property
    def torque_per_ampere(self) -> float:
        """eta n k_t: the wheel torque one ampere gives."""
        return self.gear_efficiency * self.gear_ratio * self.torque_constant

    @property
    def reflected_inertia(self) -> float:
        """n^2 J_m: the rotor's inertia as the wheel feels it."""
        return self.gear_ratio ** 2 * self.rotor_inertia

    @property
    def electrical_time_constant(self) -> float:
        """L / R, s."""
        return self.inductance / self.resistance


def motors_of(spec, values: dict | None = None) -> tuple[DCMotor, ...]:
    """The motors of a robot file's driven wheels, in the order of its inputs.

    Every driven wheel must have one (a robot whose wheels have none is driven by
    torque alone).  ``values``: parameter values (symbol -> float) other than the file's.
    """
    values = spec.values() if values is None else values
    driven = [w for w in spec.wheels if w.driven]
    missing = [w.name for w in driven if w.motor is None]
    if missing:
        raise AppellError(f"{spec.file}: wheel(s) {', '.join(missing)} have no [wheel.motor]; "
                          "a robot driven by voltage or current needs a motor on every driven "
                          "wheel (docs/robot-file.md)")
    num = lambda e: float(sp.sympify(e).xreplace(values)) if e is not None else math.inf
    return tuple(DCMotor(w.torque, w.angle, num(m.resistance), num(m.inductance),
                         num(m.torque_constant), num(m.back_emf_constant), num(m.rotor_inertia),
                         num(m.gear_ratio), num(m.gear_efficiency), num(m.max_voltage),
                         num(m.max_current))
                 for w in driven for m in [w.motor])


def stacked(motors) -> DCMotor:
    """The motors as one DCMotor whose numbers are arrays (one entry per motor): every
    function of this module then evaluates all of them at once."""
    names = [f.name for f in fields(DCMotor)]
    return DCMotor(*(tuple(getattr(m, n) for m in motors) if n in ("input", "wheel")
                     else np.array([getattr(m, n) for m in motors], dtype=float)
                     for n in names))


def _clip(x, limit):
    """x held to +-limit (an infinite limit holds nothing; limit may be one per motor)."""
    return np.clip(x, -np.asarray(limit), limit)


def wheel_torque(motor: DCMotor, current):
    """tau = eta n k_t i."""
    return motor.torque_per_ampere * np.asarray(current)


def back_emf(motor: DCMotor, wheel_speed):
    """k_e n w, V."""
    return motor.back_emf_constant * motor.gear_ratio * np.asarray(wheel_speed)


def armature_voltage(motor: DCMotor, current, current_rate, wheel_speed):
    """V = R i + L di/dt + k_e n w: the voltage across the armature."""
    return (motor.resistance * np.asarray(current) + motor.inductance * np.asarray(current_rate)
            + back_emf(motor, wheel_speed))


def limited_current(motor: DCMotor, current):
    """The current held to +-max_current."""
    return _clip(np.asarray(current, dtype=float), motor.max_current)


def gear_loss(motor: DCMotor, current, wheel_speed):
    """(1 - eta) n k_t i w: the motor's output power that does not reach the wheel, W."""
    return ((1 - motor.gear_efficiency) * motor.gear_ratio * motor.torque_constant
            * np.asarray(current) * np.asarray(wheel_speed))


def terminal_voltage(motor: DCMotor, command, current, wheel_speed):
    """The voltage the driver puts on the motor: the command held to +-max_voltage, and,
    where the current has reached +-max_current, no more than holds it there (a
    current-limiting driver: di/dt = 0 at the limit)."""
    v = _clip(np.asarray(command, dtype=float), motor.max_voltage)
    if np.any(np.isfinite(motor.max_current)):
        hold = armature_voltage(motor, current, 0.0, wheel_speed)
        over = np.abs(current) >= motor.max_current
        outward = np.sign(current) * (v - hold) > 0
        v = np.where(over & outward, hold, v)
    return v


def current_rate(motor: DCMotor, voltage, current, wheel_speed):
    """di/dt = (V - R i - k_e n w) / L (L > 0), V the terminal voltage."""
    return (voltage - motor.resistance * np.asarray(current)
            - back_emf(motor, wheel_speed)) / motor.inductance


def quasi_static_current(motor: DCMotor, voltage, wheel_speed):
    """i = (V - k_e n w) / R, held to +-max_current: the current where L = 0."""
    v = _clip(np.asarray(voltage, dtype=float), motor.max_voltage)
    return limited_current(motor, (v - back_emf(motor, wheel_speed)) / motor.resistance)


def voltage_for(motor: DCMotor, torque, torque_rate, wheel_speed):
    """The terminal voltage a wheel torque needs: V = R i + L di/dt + k_e n w,
    i = tau / (eta n k_t) (inverse dynamics through the motor; no limits applied)."""
    k = motor.torque_per_ampere
    return armature_voltage(motor, np.asarray(torque) / k, np.asarray(torque_rate) / k,
                            wheel_speed)
