"""Discrete-time tracking controllers for wheeled robots, built on the model.

Every controller runs at the control instants t_i = i T with zero-order hold and
sees the measured (q, u).  The path is tracked in two layers:

* a kinematic law in the robot's frame (Kanayama, Kimura, Miyazaki and Noguchi
  1990) turns the pose error into commanded wheel speeds u_c, the reference
  speeds corrected, and their integral alpha_c; with steered wheels the commanded
  turn rate sets the steering angles (those at which it is feasible), which alpha_c
  aims at directly, and the drive speeds follow; a holonomic base (type (3,0))
  corrects its pose error in the world frame instead (k_pose), heading and position
  apart;
* a wheel-level law turns (alpha_c, u_c) and the reference acceleration into
  torques:

  - ``ComputedTorque``: tau = M(q) (u_r-dot + K_d (u_c - u) + K_p (alpha_c - alpha))
    + C(q, u) u + F(q, u) with the *controller's* model (which may differ from
    the plant), i.e. inverse dynamics cancelling the nonlinear dynamics;
  - ``AdaptiveSlotineLi``: u_r = u_c + Lambda (alpha_c - alpha), s = u - u_r,
    tau = Y(q, u, u_r, u_r-dot) theta_hat - K_D s, theta_hat' = -Gamma Y^T s
    (Slotine & Li 1987), with Y theta the regressor form of the derived model; the
    Lyapunov argument rests on M-dot - 2C being skew (eq. 17);
  - ``PD``: tau = K_P (alpha_c - alpha) + K_D (u_c - u), no model: the same
    stiffness and damping at each wheel as the computed torque's (its gains times
    the nominal wheel inertia M_jj), without feed-forward or cancellation.

Gains are in 1/s and 1/s^2 of the wheel loop, so the three share one budget.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import AppellError
from ..inverse.dynamics import speed_matrix, steering_coordinates, steering_for

CONTROLLERS = ("computed-torque", "adaptive", "pd", "kinematic")


@dataclass(frozen=True)
class Gains:
    """Gains shared by the controllers (the same budget for each)."""
    k_x: float = 3.0           # 1/s      Kanayama: along-track
    k_y: float = 25.0          # 1/m^2    Kanayama: cross-track
    k_beta: float = 10.0       # 1/m      Kanayama: heading
    k_pose: float = 1.0        # 1/s      holonomic base: pose error, world frame
    k_p: float = 25.0          # 1/s^2    wheel angle    (wheel loop: omega_n 5 rad/s, zeta 1)
    k_d: float = 10.0          # 1/s      wheel speed
    adapt: float = 200.0       # Gamma = adapt * diag(theta_0^2), in 1/W s: relative rate


def wrap(angle):
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


class Kanayama:
    """Commanded wheel speeds from the pose error in the robot's frame."""

    def __init__(self, compiled, gains: Gains):
        self.cm, self.g = compiled, gains
        names = compiled.coordinate_names
        self.pose = [names.index(n) for n in compiled.pose_names]
        if len(self.pose) != 3:
            raise AppellError(f"{compiled.name}: tracking a path needs a planar pose")
        self.steering = steering_coordinates(compiled, self.pose)
        self.drive = [j for j in range(compiled.m) if j not in {s for _, s in self.steering}]
        self.target = np.zeros(len(self.steering))     # the steering angles last commanded
        q = np.random.default_rng(0).uniform(-1.0, 1.0, compiled.n)
        self.holonomic = np.linalg.matrix_rank(speed_matrix(compiled, q)[self.pose]) == 3

    def speeds(self, q, ref, i) -> np.ndarray:
        """Commanded independent speeds u_c; with steered wheels their steering speeds are
        the reference's, and :attr:`target` holds the steering angles the command needs."""
        if self.holonomic:
            return self._holonomic(q, ref, i)
        x, y, beta = q[self.pose]
        xd, yd, betad = ref.q[i, self.pose]
        c, s = np.cos(beta), np.sin(beta)
        ex = c * (xd - x) + s * (yd - y)
        ey = -s * (xd - x) + c * (yd - y)
        eb = float(wrap(betad - beta))
        g, vd, wd = self.g, ref.v[i], ref.omega[i]
        v = vd * np.cos(eb) + g.k_x * ex
        w = wd + vd * (g.k_y * ey + g.k_beta * np.sin(eb))
        rate = np.array([v * c, v * s, w])
        if not self.steering:
            Dp = speed_matrix(self.cm, q)[self.pose]
            # least squares by the normal equations: D_p has full column rank, m is small
            return np.linalg.solve(Dp.T @ Dp, Dp.T @ rate)
        # a car turns at the rate its steering allows: steer to the angles at which the
        # commanded pose rate is feasible (the nearest to the present ones), drive for it
        idx = [k for k, _ in self.steering]
        self.target = steering_for(self.cm, q, self.pose, self.steering, rate, q[idx])
        steered = q.copy()
        steered[idx] = self.target
        Dp = speed_matrix(self.cm, steered)[np.ix_(self.pose, self.drive)]
        u = ref.u[i].astype(float).copy()
        u[self.drive] = np.linalg.lstsq(Dp, rate, rcond=None)[0]
        return u

    def _holonomic(self, q, ref, i) -> np.ndarray:
        """A base that moves in any direction while turning needs no Kanayama law: the
        pose error, in the world frame, is corrected at the rate k_pose (1/s) on top of
        the reference's pose rate, whatever the heading does (a path's own heading,
        Facing).  At 1/s the 6 cm start offset is taken up without slipping."""
        error = ref.q[i, self.pose] - q[self.pose]
        error[2] = wrap(error[2])
        rate = speed_matrix(self.cm, ref.q[i])[self.pose] @ ref.u[i] + self.g.k_pose * error
        return np.linalg.lstsq(speed_matrix(self.cm, q)[self.pose], rate, rcond=None)[0]


class _Tracking:
    """The kinematic layer and the wheel-angle command, shared by the wheel-level laws."""
    name = "kinematic"

    def __init__(self, model, gains: Gains | None = None):
        self.model, self.g = model, gains or Gains()
        self.kin = Kanayama(model, self.g)
        names = model.coordinate_names
        self.wheels = [names.index(s[:-4]) for s in model.speed_names]

    def reset(self, ref) -> None:
        self.ref = ref
        self.alpha_c = ref.q[0, self.wheels].astype(float).copy()
        self.u_c = ref.u[0].astype(float).copy()

    def command(self, i, q, u):
        """(u_c, alpha_c - alpha, reference u-dot over the hold interval); alpha_c
        integrates u_c by the trapezoidal rule (a rectangle rule leaves an O(T) offset)."""
        u_c = self.kin.speeds(q, self.ref, i)
        if i > 0:
            self.alpha_c = self.alpha_c + self.ref.period * (self.u_c + u_c) / 2
        for (_, j), angle in zip(self.kin.steering, self.kin.target):
            self.alpha_c[j] = angle          # a steering angle is aimed at, not integrated
        self.u_c = u_c
        ahead = self.ref.udot[min(i + 1, len(self.ref.t) - 1)]
        # the torque is held over [t_i, t_i + T]: aim at the middle of that interval
        return u_c, self.alpha_c - q[self.wheels], (self.ref.udot[i] + ahead) / 2

    def inputs_for(self, q, generalized) -> np.ndarray:
        """The inputs that apply a generalized force: itself where each input drives its own
        speed, the least-norm B^+ Q where inputs outnumber speeds (a car's rear wheels and
        steering, a mecanum base's four wheels)."""
        if self.model.k == self.model.m:
            return generalized
        B, _ = self.model.input_map(q)
        return np.linalg.pinv(B) @ generalized

    def __call__(self, i, q, u):
        """Kinematic only: speeds to torques through the reference's feed-forward."""
        u_c, _, _ = self.command(i, q, u)
        M = self.model.mass_matrix(q)
        return self.ref.tau[i] + self.inputs_for(q, M @ (self.g.k_d * (u_c - u)))


class ComputedTorque(_Tracking):
    name = "computed-torque"

    def __call__(self, i, q, u):
        u_c, e_alpha, udot_r = self.command(i, q, u)
        g = self.g
        accel = udot_r + g.k_d * (u_c - u) + g.k_p * e_alpha
        return self.model.inverse_dynamics(q, u, accel)


class PD(_Tracking):
    name = "pd"

    def reset(self, ref) -> None:
        super().reset(ref)
        self.inertia = np.diag(self.model.mass_matrix(ref.q[0])).copy()

    def __call__(self, i, q, u):
        u_c, e_alpha, _ = self.command(i, q, u)
        return self.inputs_for(q, self.inertia * (self.g.k_p * e_alpha + self.g.k_d * (u_c - u)))


class AdaptiveSlotineLi(_Tracking):
    """Slotine-Li with the base parameters theta of the regressor (appell.control.regressor)."""
    name = "adaptive"

    def __init__(self, model, dynamic_model, gains: Gains | None = None):
        super().__init__(model, gains)
        self.reg, self.Y = _regressor(dynamic_model, tuple(sorted(model.parameters.items())))
        self.theta0 = self.reg.theta_values(model.parameters)

    def reset(self, ref) -> None:
        super().reset(ref)
        self.theta = self.theta0.copy()
        self.gamma = self.g.adapt * self.theta0 ** 2
        self.inertia = np.diag(self.model.mass_matrix(ref.q[0])).copy()
        self.history = [self.theta.copy()]

    def __call__(self, i, q, u):
        u_c, e_alpha, udot_r = self.command(i, q, u)
        lam = self.g.k_p / self.g.k_d
        u_r = u_c + lam * e_alpha
        udot_rr = udot_r + lam * (u_c - u)
        s = u - u_r
        Y = self.Y(q, u, u_r, udot_rr)
        generalized = Y @ self.theta - self.inertia * self.g.k_d * s
        self.theta = self.theta - self.ref.period * self.gamma * (Y.T @ s)
        self.history.append(self.theta.copy())
        return self.inputs_for(q, generalized)


@lru_cache(maxsize=16)
def _regressor(dynamic_model, values: tuple):
    """The regressor of a model and its numeric function at the known parameters' values."""
    from .regressor import regressor, regressor_function
    reg = regressor(dynamic_model)
    return reg, regressor_function(reg, dynamic_model, dict(values))


def make_controller(name: str, model, dynamic_model=None, gains: Gains | None = None):
    """A controller by name: computed-torque, adaptive, pd or kinematic.

    ``model`` is the controller's CompiledModel (its parameters are what the
    controller believes); ``dynamic_model`` the DynamicModel (for the adaptive
    controller's regressor).
    """
    if name == "computed-torque":
        return ComputedTorque(model, gains)
    if name == "pd":
        return PD(model, gains)
    if name == "kinematic":
        return _Tracking(model, gains)
    if name == "adaptive":
        if dynamic_model is None:
            raise AppellError("the adaptive controller needs the DynamicModel for its regressor")
        return AdaptiveSlotineLi(model, dynamic_model, gains)
    raise AppellError(f"unknown controller {name!r}; choose one of {', '.join(CONTROLLERS)}")
