"""The wheel-speed loop's gains, from the robot's own model.

The firmware runs one PI loop per driven wheel (:class:`appell.emulator.firmware.PID`),

    tau = kp (b r - w) + ki integral(r - w) dt,

with r the wheel's rate set point and w its measured rate.  What the loop drives is
read off the model: a torque on the driven wheels changes their rates by

    d(w)/dt = G tau + ...,    G = W M(q)^-1 B(q),

with q-dot = D(q) u (W: the driven wheels' rows of D), M the mass matrix and B the
inputs' map.  G's eigenvalues are the inverse inertias of the wheels' modes (a
differential drive's: driving straight and turning on the spot).  The gains are set for
the heaviest mode, J = 1 / min eig(G), over several configurations (a castor's swivel
changes M):

    kp = 2 J wn,  ki = J wn^2,  b = 1/2.

For that mode the closed loop is (b kp s + ki) / (J s^2 + kp s + ki) = wn / (s + wn): the
zero cancels one of the two poles at -wn, and a set point that rises or falls
monotonically (the firmware's trapezoids) is followed monotonically, without overshoot
or roll-back.  A lighter mode (inertia J/rho, rho > 1) has real poles, the slower
between -wn/2 and -wn and the faster beyond -wn, and the zero at -wn lies between them:
its step response is monotonic too.  Its fast pole, near -2 rho wn, is the one the
firmware's 1 ms steps must resolve, which bounds wn for a robot whose modes' inertias
differ widely.  A heavier payload than the one tuned for makes the loop underdamped;
:meth:`appell.emulator.world.World.set_payload` tunes again.

A sliding wheel (``--wheel-slip``) is another plant: the ground no longer ties it to the
chassis, and its torque turns the wheel alone, whose inertia (AmigoBot's: 1.25e-4 kg m^2)
is a small part of the rolling modes'.  The rolling gains on it would make the 1 ms loop
unstable (k_p dt / J = 5: torques banging from limit to limit, tick to tick).  While a
robot slides its loops keep k_i, which holds the effort against the ground's kinetic
friction, and take k_p <= STEP_RESOLUTION J_free / dt for its lightest free wheel
(:func:`free_wheel_inertias`, :func:`sliding_gains`); when it rolls again, the rolling
gains return.  (Retuning the whole loop for the free wheel, k_i included, leaves it too
weak to hold the friction torque: the wheel re-sticks, the rolling gains slide it again,
and the robot chatters between the two.)
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: the loop's bandwidth (rad/s): a set point step is followed in a time constant of 25 ms
BANDWIDTH = 40.0
#: set point weight of the proportional term (1/2: the zero cancels a pole)
SETPOINT_WEIGHT = 0.5
#: the lightest mode's fastest pole times the firmware step stays below this
STEP_RESOLUTION = 0.2
#: configurations at which the modes' inertias are read
CONFIGURATIONS = 4


@dataclass(frozen=True)
class Gains:
    """A wheel's PI gains: kp in N m/(rad/s), ki in N m/rad, weight b of the set point."""
    kp: float
    ki: float
    weight: float = SETPOINT_WEIGHT

    @property
    def lag(self) -> float:
        """s: how far behind a ramp of its set point a wheel runs, (1 - b) kp / ki: the
        ramp error of 1 - T(s) for a mode of any inertia."""
        return (1 - self.weight) * self.kp / self.ki


def mode_inertias(compiled, wheel_coordinates, seed: int = 0) -> tuple[float, float]:
    """(heaviest, lightest) inertia (kg m^2) of the driven wheels' modes, over
    CONFIGURATIONS random configurations (the model's parameters as compiled)."""
    rng = np.random.default_rng(seed)
    rows = list(wheel_coordinates)
    heaviest, lightest = 0.0, math.inf
    for _ in range(CONFIGURATIONS):
        q = rng.uniform(-math.pi, math.pi, compiled.n)
        D = np.column_stack([compiled.qdot(q, e) for e in np.eye(compiled.m)])
        M = np.array(compiled.mass_matrix(q))
        B = np.array(compiled.input_map(q)[0])
        G = D[rows] @ np.linalg.solve(M, B)
        eigen = np.linalg.eigvalsh((G + G.T) / 2)
        # a four-wheeled mecanum base has a mode no torque moves (the wheels fighting):
        # its set points never ask for it
        eigen = eigen[eigen > 1e-9 * eigen.max()]
        heaviest = max(heaviest, 1.0 / float(eigen.min()))
        lightest = min(lightest, 1.0 / float(eigen.max()))
    return heaviest, lightest


def free_wheel_inertias(full_model, wheel_coordinates, inputs: int) -> tuple[float, float]:
    """(heaviest, lightest) inertia (kg m^2) of the driven wheels' modes with no contact
    holding them (the model in all coordinates, ``inputs`` motor torques): G = W M^-1 B
    of the equations in all coordinates, at rest in the reference configuration."""
    n = full_model.n
    q = np.zeros(n)
    M, rhs0, *_ = full_model.parts(q, q, np.zeros(inputs))
    B = np.column_stack([full_model.parts(q, q, e)[1] - rhs0 for e in np.eye(inputs)])
    G = np.linalg.solve(np.array(M), B)[list(wheel_coordinates)]
    eigen = np.linalg.eigvalsh((G + G.T) / 2)
    eigen = eigen[eigen > 1e-9 * eigen.max()]
    return 1.0 / float(eigen.min()), 1.0 / float(eigen.max())


def wheel_gains(heaviest: float, lightest: float, dt: float,
                bandwidth: float = BANDWIDTH) -> Gains:
    """The PI gains for modes of these inertias, stepped every dt seconds."""
    ratio = heaviest / lightest
    wn = min(bandwidth, STEP_RESOLUTION / (2 * ratio * dt))
    return Gains(kp=2 * heaviest * wn, ki=heaviest * wn ** 2)


def sliding_gains(rolling: Gains, free_lightest: float, dt: float) -> Gains:
    """The loops' gains while the wheels slide: ``rolling``'s k_i, and k_p within what a
    free wheel of inertia ``free_lightest`` (kg m^2) resolves at steps of dt."""
    return Gains(kp=min(rolling.kp, STEP_RESOLUTION * free_lightest / dt), ki=rolling.ki,
                 weight=rolling.weight)
