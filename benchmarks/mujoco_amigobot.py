"""AmigoBot in MuJoCo, built from appell's parameters: the model, runs and timings
that ``benchmarks/throughput.py`` uses.

The robot (body frame at A, the axle midpoint, at the height r of the axle):

* chassis: free joint, mass m3 at (-l2, 0, h3 - r) (h3: the robot file's centre-of-mass
  height above the ground; r when the file has none), yaw inertia Iz3, roll and pitch
  inertias of a uniform 330 × 279 × 100 mm box;
* wheels 1 (right, y = -l1) and 2 (left, y = +l1): hinges about +y (positive = forward,
  as alpha1, alpha2 in appell), mass m1, spin inertia Iz1, diametral inertia Ix1; the
  rolling resistance N_i f_i of appell's F as the hinge's ``frictionloss`` (a dry-friction
  torque on the wheel's angle, which is what the generalized force N_i f_i sign(w_i) is);
  collision geometry a sphere of radius r at the wheel centre, so the contact is a point
  under the centre as in appell's model (a cylinder lying on the plane touches along its
  width, 25 mm, and its scrub resists turning);
* castor: a frictionless sphere (condim 1, priority 1 so the floor's friction does not
  apply) of radius 20 mm at (xc, 0), carrying its share of the load, massless like
  appell's passive castor;
* motors M1, M2 on the hinges, gear 1; a ground plane; friction μ of the robot file's
  ``mu`` (1 when it has none) unless ``friction`` is given.
"""
from __future__ import annotations

import numpy as np

CASTOR_RADIUS = 0.02
CHASSIS_BOX = (0.33, 0.279, 0.10)     # m: ARIA RobotLength, RobotWidth, a height estimate
SETTLE = 0.5                          # s at rest with zero torque before every run
LOSS = 0.01                           # s: a contact missing this long counts as lost


def mjcf(P: dict, dt: float, *, cone: str = "pyramidal", impratio: float = 1.0,
         noslip_iterations: int = 0, friction: float | None = None, solref=None,
         integrator: str = "Euler", brake: float | None = None) -> str:
    """``brake``: the wheel hinges' dry friction in N m instead of the rolling resistance
    N f (a brake that holds up to that torque)."""
    r, l1, l2, m1, m3 = P["r"], P["l1"], P["l2"], P["m1"], P["m3"]
    Iz1, Ix1, Iz3, xc = P["Iz1"], P["Ix1"], P["Iz3"], P["xc"]
    zs = P.get("h3", r) - r                 # centre of mass above the axle
    if friction is None:
        friction = P.get("mu", 1.0)
    L, W, H = CHASSIS_BOX
    Ixx, Iyy = m3 * (W * W + H * H) / 12, m3 * (L * L + H * H) / 12
    rc = CASTOR_RADIUS
    override, flag = "", ""
    if solref is not None:
        override = f' o_solref="{solref[0]} {solref[1]}"'
        flag = '<flag override="enable"/>'
    fr = f"{friction} 0.005 0.0001"

    def hold(i):
        return P[f"N{i}"] * P[f"f{i}"] if brake is None else brake

    def wheel(i, y):
        return f"""
      <body name="wheel{i}" pos="0 {y!r} 0">
        <joint name="alpha{i}" type="hinge" axis="0 1 0" frictionloss="{hold(i)!r}"/>
        <inertial pos="0 0 0" mass="{m1!r}" diaginertia="{Ix1!r} {Iz1!r} {Ix1!r}"/>
        <geom name="wheel{i}" type="sphere" size="{r!r}" friction="{fr}"/>
      </body>"""

    return f"""<mujoco model="amigobot">
  <option timestep="{dt!r}" integrator="{integrator}" cone="{cone}" impratio="{impratio}"
          noslip_iterations="{noslip_iterations}"{override}>{flag}</option>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" friction="{fr}"/>
    <body name="chassis" pos="0 0 {r!r}">
      <freejoint name="root"/>
      <inertial pos="{-l2!r} 0 {zs!r}" mass="{m3!r}" diaginertia="{Ixx!r} {Iyy!r} {Iz3!r}"/>
      <geom name="castor" type="sphere" size="{rc}" pos="{xc!r} 0 {-r + rc!r}" condim="1"
            priority="1" friction="0 0 0"/>{wheel(1, -l1)}{wheel(2, l1)}
    </body>
  </worldbody>
  <actuator>
    <motor name="M1" joint="alpha1" gear="1"/>
    <motor name="M2" joint="alpha2" gear="1"/>
  </actuator>
</mujoco>
"""


def build(P: dict, dt: float, **kw):
    """(model, data) settled at rest (zero torque, SETTLE s), time reset to 0."""
    import mujoco
    m = mujoco.MjModel.from_xml_string(mjcf(P, dt, **kw))
    d = mujoco.MjData(m)
    for _ in range(round(SETTLE / dt)):
        mujoco.mj_step(m, d)
    d.time = 0.0
    return m, d


def yaw(quat) -> float:
    w, x, y, z = quat
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def _frame(d):
    """Position of A on the ground and heading of the settled robot (the origin of a run)."""
    return d.qpos[:2].copy(), yaw(d.qpos[3:7])


def _relative(A, beta, A0, beta0):
    c, s = np.cos(beta0), np.sin(beta0)
    rel = A - A0
    return np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]]), \
        np.unwrap(np.asarray(beta)) - beta0


def path(P: dict, dt: float, tau, duration: float, sample: float, **kw) -> dict:
    """A every ``sample`` s (from t = 0), the fewest contacts and the deepest penetration."""
    import mujoco
    m, d = build(P, dt, **kw)
    A0, b0 = _frame(d)
    d.ctrl[:] = tau
    every = round(sample / dt)
    A, beta = [d.qpos[:2].copy()], [yaw(d.qpos[3:7])]
    min_contacts, pen = 3, 0.0
    for i in range(round(duration / dt)):
        mujoco.mj_step(m, d)
        if not np.all(np.isfinite(d.qpos)) or np.max(np.abs(d.qpos)) > 1e6:
            return {"A": np.full((1, 2), np.nan), "min_contacts": 0, "max_penetration": np.inf}
        min_contacts = min(min_contacts, d.ncon)
        if d.ncon:
            pen = max(pen, -float(np.min(d.contact.dist)))
        if (i + 1) % every == 0:
            A.append(d.qpos[:2].copy())
            beta.append(yaw(d.qpos[3:7]))
    A, _ = _relative(np.array(A), beta, A0, b0)
    return {"A": A, "min_contacts": min_contacts, "max_penetration": pen}


def drift(P: dict, dt: float, tau, duration: float, sample: float = 0.01, **kw) -> dict:
    """A and the heading every ``sample`` s; the wheels' slip: the velocity of the
    material point of each wheel at its contact (centre − r z), split along and across
    the chassis heading; the first time one of the three contacts stays open for LOSS s,
    and the share of steps with one open (a light, stiff castor contact flickers)."""
    import mujoco
    m, d = build(P, dt, **kw)
    A0, b0 = _frame(d)
    d.ctrl[:] = tau
    r = P["r"]
    body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"wheel{i}") for i in (1, 2)]
    geoms = {mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, g) for g in ("castor", "wheel1",
                                                                      "wheel2")}
    v6 = np.zeros(6)
    down = np.array([0.0, 0.0, -r])
    every = round(sample / dt)
    A, beta = [d.qpos[:2].copy()], [yaw(d.qpos[3:7])]
    slip_long = slip_lat = slip_dist = 0.0
    first_loss, gap_start, missing = None, None, 0
    steps = round(duration / dt)
    for i in range(steps):
        mujoco.mj_step(m, d)        # afterwards, the kinematics of d are those of the step's start
        R = d.xmat[1].reshape(3, 3)
        ex, ey = R[:, 0].copy(), R[:, 1].copy()
        ex[2] = ey[2] = 0.0
        ex /= np.linalg.norm(ex)
        ey /= np.linalg.norm(ey)
        for b in body:
            mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_BODY, b, v6, 0)
            s = v6[3:] + np.cross(v6[:3], down)
            slip_long = max(slip_long, abs(s @ ex))
            slip_lat = max(slip_lat, abs(s @ ey))
            slip_dist += np.hypot(s[0], s[1]) * dt
        if geoms <= set(d.contact.geom[:d.ncon].ravel().tolist()):
            gap_start = None
        else:
            missing += 1
            if gap_start is None:
                gap_start = float(d.time) - dt
            if first_loss is None and d.time - gap_start >= LOSS - 1e-12:
                first_loss = gap_start
        if (i + 1) % every == 0:
            A.append(d.qpos[:2].copy())
            beta.append(yaw(d.qpos[3:7]))
    A, beta = _relative(np.array(A), beta, A0, b0)
    return {"A": A, "beta": beta, "slip_max_long": slip_long, "slip_max_lat": slip_lat,
            "slip_distance": slip_dist, "first_contact_loss": first_loss,
            "contact_missing": missing / steps}


class Bench:
    """Timed MuJoCo runs: ``mj_step`` in a Python loop, ``rollout`` of one robot, and
    batched ``rollout`` of ``count`` robots on 1 and ``threads`` threads.

    Robot i starts at rest at (X0[i, 0], X0[i, 1]) with heading X0[i, 2] (from the settled
    rest state) and holds the torques T[i].  Every array is allocated beforehand and
    ``rollout`` is called with ``skip_checks=True``.
    """

    def __init__(self, P: dict, dt: float, count: int, steps: int, T, X0, threads: int = 2,
                 single_steps: int = 2000, **kw):
        import mujoco
        from mujoco import rollout
        self.mujoco = mujoco
        self.m, self.d = build(P, dt, **kw)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        size = mujoco.mj_stateSize(self.m, spec)
        s0 = np.empty(size)
        mujoco.mj_getState(self.m, self.d, s0, spec)
        q0 = s0[4:8].copy()                      # state = (time, qpos, qvel, ...)
        self.init = np.tile(s0, (count, 1))
        qyaw = np.empty(4)
        for i in range(count):
            self.init[i, 1:3] = X0[i, :2]
            h = X0[i, 2]
            mujoco.mju_mulQuat(qyaw, np.array([np.cos(h / 2), 0, 0, np.sin(h / 2)]), q0)
            self.init[i, 4:8] = qyaw
        self.steps, self.single_steps, self.count = steps, single_steps, count
        self.ctrl = np.ascontiguousarray(np.repeat(np.asarray(T, float)[:, None, :], steps, axis=1))
        self.ctrl1 = np.ascontiguousarray(np.repeat(np.asarray(T[:1], float)[:, None, :],
                                                    single_steps, axis=1))
        self.state = np.empty((count, steps, size))
        self.state1 = np.empty((1, single_steps, size))
        self.spec = spec
        self.tau0 = np.asarray(T[0], float)
        self.threads = threads
        self.models1, self.models = [self.m], [self.m] * count
        self.datas = [mujoco.MjData(self.m) for _ in range(threads)]
        self.pool0 = rollout.Rollout(nthread=0)
        self.pooln = rollout.Rollout(nthread=threads)

    def step_loop(self):
        mj, m, d = self.mujoco, self.m, self.d
        mj.mj_setState(m, d, self.init[0], self.spec)
        d.ctrl[:] = self.tau0
        step = mj.mj_step
        for _ in range(self.single_steps):
            step(m, d)

    def rollout_single(self):
        self.pool0.rollout(self.models1, [self.d], self.init[:1], self.ctrl1, nstep=self.single_steps,
                           state=self.state1, skip_checks=True)

    def rollout_batch_1thread(self):
        self.pool0.rollout(self.models, [self.d], self.init, self.ctrl, nstep=self.steps,
                           state=self.state, skip_checks=True)

    def rollout_batch_nthread(self):
        self.pooln.rollout(self.models, self.datas, self.init, self.ctrl, nstep=self.steps,
                           state=self.state, skip_checks=True)

    def close(self):
        self.pool0.close()
        self.pooln.close()
