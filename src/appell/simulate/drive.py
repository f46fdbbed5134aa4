"""Driving a model through its motors: voltages or currents in, wheel torques out.

The model's inputs are the wheel torques (:mod:`appell.actuators.dc_motor`); a
:class:`MotorDrive` turns the commands of a simulation into them, and carries the
armature currents as states where the inductance is given and the command is a
voltage.  Alongside, it integrates the energies of the power balance

    electrical in = copper loss + magnetic energy change + gear loss + drive work,
    drive work    = kinetic energy change + the work of F (rolling resistance, gravity)

as four extra states, so that they come out as accurate as the motion.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..actuators.dc_motor import (DRIVES, DCMotor, armature_voltage, current_rate,
                                  gear_loss, limited_current, quasi_static_current, stacked,
                                  terminal_voltage, wheel_torque)
from ..errors import AppellError

#: The energies a MotorDrive integrates, J.
ENERGIES = ("electrical", "copper", "gear", "drive")


@dataclass(frozen=True, eq=False)
class MotorDrive:
    """Commands of kind ``drive`` ('current' or 'voltage') to a compiled model's inputs."""
    drive: str
    motors: tuple
    wheel_index: np.ndarray        # each motor's wheel coordinate in q
    stateful: np.ndarray           # bool per motor: its current is a state
    stack: DCMotor                 # the motors' numbers as arrays (dc_motor.stacked)

    @property
    def states(self) -> int:
        """Extra states: the stateful currents, then the energies."""
        return int(self.stateful.sum()) + len(ENERGIES)

    def derivatives(self, command, qdot, currents_state):
        """(tau, current, voltage, d/dt of the extra states) for one evaluation, every
        motor at once (``stack``: the motors' numbers as arrays)."""
        motor, on = self.stack, self.stateful
        w = qdot[self.wheel_index]
        c = np.asarray(command, dtype=float)
        cur = np.zeros(len(self.motors))
        cur[on] = currents_state[:int(on.sum())]
        if self.drive == "current":
            given = limited_current(motor, c)
        else:                   # L = 0: the current follows the voltage at once
            given = quasi_static_current(motor, c, w)
        cur = np.where(on, cur, given)
        volt = np.where(on, terminal_voltage(motor, c, cur, w),
                        armature_voltage(motor, cur, 0.0, w))
        with np.errstate(divide="ignore", invalid="ignore"):     # L = 0 where not a state
            di = current_rate(motor, volt, cur, w)[on]
        tau = wheel_torque(motor, cur)
        power = [volt @ cur if self.drive == "voltage" else 0.0,   # not known: L di/dt
                 motor.resistance @ (cur * cur), float(np.sum(gear_loss(motor, cur, w))),
                 tau @ w]
        return tau, cur, volt, np.concatenate([di, power])


def motor_drive(compiled, drive: str, motors) -> MotorDrive | None:
    """The drive of a simulation: None for torques (the model's own inputs)."""
    if drive not in DRIVES:
        raise AppellError(f"drive must be one of {', '.join(DRIVES)}, got {drive!r}")
    if drive == "torque":
        return None
    motors = tuple(motors or ())
    names = tuple(m.input for m in motors)
    if names != tuple(compiled.input_names):
        raise AppellError(f"{compiled.name}: a {drive} drive needs one motor per input "
                          f"({', '.join(compiled.input_names)}), got "
                          f"{', '.join(names) or 'none'}")
    index = np.array([compiled.coordinate_names.index(m.wheel) for m in motors])
    stateful = np.array([drive == "voltage" and m.inductance > 0 for m in motors])
    return MotorDrive(drive, motors, index, stateful, stacked(motors))
