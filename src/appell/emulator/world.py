"""The emulated world: the derived model of every robot, stepped together, in a map.

All robots share one CompiledModel; their states are the rows of one array,
advanced by the generated C RK4 at the physics rate with rolling resistance's exact
stick-slip law (``rk4_stick_slip_batch``: a robot at rest stays exactly still), each
row with its own motor torques and parameters (a payload).  Each robot has its firmware, its odometry and its
sonar ring.  The map's walls and points, and the other robots' outlines, are what
the sonar sees and what a robot collides with.

With ``wheel_slip`` the wheels may slide (appell.simulate.wheel_slip): a rolling robot's
friction forces are checked against their cones every SLIP_CHECK ticks (every tick once
they use more than NEAR_CONE of it); where they would leave it, that robot is stepped in
all coordinates by Moreau's time-stepping (Coulomb friction against the slip, load
transfer) until no wheel has slid for ROLL_AGAIN ticks, and then by the rolling model
again.  Its wheel encoders (the odometry) count the wheels' turns, so a slide shows as
odometry drift, as on the real robot.  ``slip_intervals`` lists (robot, start, end).

Collisions are kinematic, as in MobileSim: a step that would make a robot's
outline touch a wall, a map point or another robot is undone and the robot's
speeds are set to zero (a perfectly plastic stop, no impulse, no bounce, no
pushing); the firmware keeps its command, its PID saturates against the stopped
wheels and the stall flags come up.  Motion away from the obstacle (backing off,
turning where the outline stays clear) goes on.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import AppellError
from ..robots.aria import emulator_of, outline_of, with_sonar_model
from . import geometry as G
from .drive import drive_of
from .firmware import Firmware, Limits, Odometry
from .grid import Grid
from .laser import Laser
from .maps import empty_map
from .placement import start_poses
from .sonar import SonarRing
from .tuning import (Gains, free_wheel_inertias, mode_inertias, sliding_gains,
                     wheel_gains)

PHYSICS_DT = 1e-3        # s: the model is integrated at 1 kHz
NEAR_FOR = 0.1           # s for which the walls near a robot and the close pairs are cached
_NOWHERE = None          # a robot's pose last found clear, when it must be looked at again
SLIP_CHECK = 10          # ticks between friction-cone checks of a rolling robot
NEAR_CONE = 0.8          # friction use above which it is checked every tick
ROLL_AGAIN = 5           # ticks without a sliding wheel before a robot rolls again
SLIDING_SMOOTHING = 0.1  # rad/s: tanh(w / s) for rolling resistance while it slides


@dataclass
class RobotState:
    """One robot: its firmware, odometry, sonar and row in the world's state array."""
    index: int
    firmware: Firmware
    odometry: Odometry
    sonar: SonarRing | None = None
    laser: Laser | None = None
    collisions: int = 0                   # physics steps undone against an obstacle
    contacts: int = 0                     # times it came up against one (runs of those)
    rolling_gains: Gains | None = None    # while it slides: its wheel loops' rolling gains
    #: the world pose of the odometry's frame: where its (0, 0, 0) lies, set each time the
    #: odometry is reset (the pose then composed with the inverse of the reading set)
    odometry_origin: tuple[float, float, float] = (0.0, 0.0, 0.0)


class World:
    """N robots of one model. ``x`` rows are (q, u) in the model's order."""

    def __init__(self, spec_name_or_path="amigobot", count: int = 1, *, compiled=None,
                 model=None, world_map=None, seed: int = 0, wheel_slip: bool = False,
                 sonar_model: str | None = None):
        from .. import derive, load_robot
        from ..numeric import compile_model
        from ..robots.spec import with_payload
        spec = load_robot(spec_name_or_path)
        if spec.trailers:
            raise AppellError(f"{spec.name}: the emulator does not pull trailers (its world "
                              "knows the chassis's outline, sonar and laser only); "
                              "`appell simulate` and `appell track` do")
        if model is None:               # a payload slot (mass 0): payloads at run time
            spec = with_payload(spec)
        self.spec = spec
        self.emulator = emulator_of(spec)
        if sonar_model is not None:
            self.emulator = with_sonar_model(self.emulator, sonar_model, spec.name)
        self.model = model or derive(spec)
        cm = compiled or compile_model(self.model)
        if cm.parameters.get("sign_smoothing_speed", 0.0) != 0.0:   # the exact law, always
            cm = cm.with_parameters(sign_smoothing_speed=0.0)
        names = cm.coordinate_names
        self.drive = drive_of(spec, cm)
        self.pose = [names.index(n) for n in cm.pose_names]
        self.wheels = list(self.drive.wheel_coordinates)        # the driven wheels' angles
        rates = [names[c] + "_dot" for c in self.wheels]
        # a differential drive's speeds are its wheels' rates: read them off the state
        self._rates_in_u = ([cm.speed_names.index(r) for r in rates]
                            if set(rates) <= set(cm.speed_names) else None)
        torque = spec.limits.get("max_wheel_torque", 0.3)
        n = cm.n + cm.m
        self.x = np.zeros((count, n))
        self.tau = np.zeros((count, cm.k))
        self._encoders = np.zeros((count, len(self.wheels)))   # the odometry's last angles
        self.compiled = cm              # and each robot's parameter row (its payload)
        # rolling resistance's stick-slip modes (appell.simulate.stick_slip); 2: decide anew
        self.modes = np.full((count, max(cm.layout.friction_terms, 1)), 2, dtype=np.int32)
        self.status = np.zeros(count, dtype=np.int32)
        self.time = 0.0
        self.map = world_map if world_map is not None else empty_map()
        self.outline = np.array(outline_of(spec))
        self.reach = float(np.hypot(*self.outline.T).max())     # outline's bounding circle
        self.point_radius = self.map.resolution / 2
        self.grid = Grid(self.map.lines, self.map.points)       # what lies near a place
        self._sensors_reach = self._sensor_offset()
        self._nearby: list = [None] * count                     # walls near each robot
        self._nearby_until = np.full(count, -1.0)
        self._clearance = [(np.inf, 0.0, 0.0)] * count
        self._clear_at = [_NOWHERE] * count        # poses last found clear
        self._edges_at, self._edges = None, None
        self._walled = bool(len(self.map.lines) or len(self.map.points))
        # the caches look this much further than the outline: two robots closing at their
        # top speed within NEAR_FOR, and a little more
        self._margin = 2 * self.emulator.top_speed * NEAR_FOR + 0.05
        self._pairs, self._pairs_until = np.zeros((0, 2), dtype=int), -1.0
        #: the robots whose sensors run (the server: those with an open connection); all if None
        self.sensing: set[int] | None = None
        sonar, laser = self.emulator.sonar, self.emulator.laser
        gains = self._gains(cm)
        self.robots = [RobotState(i, Firmware(self.drive, torque, self._limits(), gains),
                                  Odometry(),
                                  SonarRing(sonar, seed=seed * 1000 + i,
                                            phase=sonar.cycle * i / count) if sonar else None,
                                  Laser(laser, seed=seed * 1000 + 500 + i) if laser else None)
                       for i in range(count)]
        self.wheel_slip = bool(wheel_slip)
        self.sliding = np.zeros(count, dtype=bool)
        self.full = np.zeros((count, 2 * cm.n))       # (q, q-dot) of the sliding robots
        self.full_qdd = np.zeros((count, cm.n))
        self.friction_use = np.zeros(count)           # rolling robots' last least use
        self.slip_intervals: list[list] = []          # [robot, start, end or None]
        self._next_check = np.zeros(count, dtype=int)
        self._rolled_for = np.zeros(count, dtype=int)
        if self.wheel_slip:
            from ..simulate.wheel_slip import full_model
            self._full_model = full_model(self.model, cm.parameters, SLIDING_SMOOTHING)
            self._full_columns = [cm.parameter_names.index(p)
                                  for p in self._full_model.parameter_names]
            self._u_index = [self.model.system.coords.qd.index(u) for u in self.model.u]
            self._full_rows: dict = {}
            self._free_wheel = free_wheel_inertias(self._full_model, self.wheels, cm.k)[1]
        self._impulses: dict = {}                     # each sliding robot's last impulses
        self._starts = start_poses(self.map, self.grid, self.outline, count)
        self.overlapping = np.zeros(count, dtype=bool)   # placed overlapping something
        self._undone: set[int] = set()                   # the robots the last step undid
        for i in range(count):
            self.set_pose(i, *self.start_pose(i))

    def start_pose(self, i: int) -> tuple[float, float, float]:
        """Robot i's start: the map's i-th RobotHome (or Dock), or a free pose near the
        last one (:mod:`appell.emulator.placement`); without a map the robots stand 10 m
        apart on the y axis, out of each other's way and sonar."""
        return self._starts[i]

    def _sensor_offset(self) -> float:
        """m: how far from the robot's pose its outline or a sensor reaches."""
        e = self.emulator
        offsets = [self.reach]
        if e.sonar is not None:
            offsets += [math.hypot(x, y) for x, y, _ in e.sonar.units]
        if e.laser is not None:
            offsets.append(math.hypot(e.laser.x, e.laser.y))
        return max(offsets)

    def _limits(self) -> Limits:
        """The firmware's limits at the start of a session: the robot file's [emulator]."""
        e = self.emulator
        return Limits(max_velocity=e.max_speed, max_rot_velocity=e.max_turn_rate,
                      accel=e.acceleration, decel=e.deceleration, rot_accel=e.turn_acceleration,
                      rot_decel=e.turn_deceleration, top_velocity=e.top_speed,
                      top_rot_velocity=e.top_turn_rate, max_lat_velocity=e.max_lateral_speed,
                      lat_accel=e.lateral_acceleration, lat_decel=e.lateral_deceleration)

    def _gains(self, compiled) -> Gains:
        """The wheel loops' gains for this model's modes (appell.emulator.tuning)."""
        return wheel_gains(*mode_inertias(compiled, self.wheels), PHYSICS_DT)

    @property
    def half_track(self) -> float:
        """m: the SIP's wheel speeds are v +- w half_track (a differential drive's own)."""
        return self.drive.half_track

    @property
    def compiled(self):
        """The robots' compiled model; each robot steps with its row of :attr:`params`."""
        return self._compiled

    @compiled.setter
    def compiled(self, cm) -> None:
        """A model with other values for every robot (their payloads are taken off)."""
        self._compiled = cm
        self.params = np.tile(cm.parameter_vector, (len(self.x), 1))
        self._stepper = None

    def set_payload(self, i: int, mass: float, center_of_mass=(0.0, 0.0, 0.0),
                    inertia=(0.0, 0.0, 0.0)) -> dict[str, float]:
        """Put a payload on robot i now (mass 0 takes it off): its figures and the normal
        loads the statics give with it become that robot's parameters; nothing is
        derived again.  The parameter values set (a ModelError if the robot would tip)."""
        from ..robots.build import payload_values
        if not 0 <= i < len(self.robots):
            raise AppellError(f"no robot {i} (there are {len(self.robots)})")
        values = payload_values(self.spec, mass, center_of_mass, inertia)
        names = self.compiled.parameter_names
        for name, value in values.items():
            self.params[i, names.index(name)] = value
        robot = self.robots[i]
        gains = self._gains(self.plant(i))                         # a heavier robot
        if robot.rolling_gains is not None:                        # sliding now
            robot.rolling_gains = gains
        else:
            robot.firmware.tune(gains)
        return values

    def plant(self, i: int):
        """Robot i's model with its own parameters (its payload)."""
        return self.compiled.with_parameters(**dict(zip(self.compiled.parameter_names,
                                                       self.params[i])))

    def wheel_speeds(self, i: int) -> list[float]:
        """Robot i's driven wheels' rates now (rad/s, the inputs' order)."""
        n = self.compiled.n
        if self._rates_in_u is not None:
            return self.x[i, n:][self._rates_in_u].tolist()
        return self.compiled.qdot(self.x[i, :n], self.x[i, n:])[self.wheels].tolist()

    def _all_wheel_speeds(self) -> np.ndarray:
        """Every robot's driven wheels' rates: (robots, wheels)."""
        n = self.compiled.n
        if self._rates_in_u is not None:
            return self.x[:, n:][:, self._rates_in_u]
        try:                # one C call for all (q-dot comes with u-dot: cheaper still)
            qd, _ = self.compiled.forward_dynamics_batch(self.x[:, :n], self.x[:, n:],
                                                         self.tau)
        except AppellError:     # M singular in some row (a diverged robot): one by one
            qd = np.array([self.compiled.qdot(x[:n], x[n:]) for x in self.x])
        return qd[:, self.wheels]

    def body_velocity(self, i: int) -> list[float]:
        """Robot i's (v, v_lat, w) from its wheels' rates (what its encoders measure)."""
        return self.drive.body_velocity(self.wheel_speeds(i))

    def side_speeds(self, i: int) -> tuple[float, float]:
        """(right, left) wheel speeds (m/s) of the differential drive moving as robot i does:
        a differential drive's own, what the SIP reports as RVEL and LVEL."""
        v, _, w = self.body_velocity(i)
        return self.drive.sides(float(v), float(w))

    def step(self, dt: float = PHYSICS_DT) -> None:
        """One firmware tick for every robot, one RK4 step of the model, collisions undone,
        then odometry and the sonar transducers that are due."""
        # every robot's wheel speeds and forward speed at once: the per-robot Python is
        # what limits the real-time factor of a world of many robots
        rates = self._all_wheel_speeds()
        body = (rates @ self.drive.to_body.T).tolist()
        for r, w, b in zip(self.robots, rates.tolist(), body):
            self.tau[r.index] = r.firmware.step(self.time, dt, w, r.odometry.theta, b)
        before = self.x.copy()
        if self._stepper is None:               # made again when the model changes
            self._stepper = self.compiled.stick_slip_stepper(self.x, self.modes, self.tau,
                                                             self.params, self.status)
        self._stepper(dt, 1)
        if self.wheel_slip:
            self._slip(dt, before)
        self.time += dt
        touching = self._touching()
        undone = set()
        for i in touching:
            if self.overlapping[i] and self._gap(i, self.x[i]) > self._gap(i, before[i]):
                continue                            # placed in a wall: getting out of it
            undone.add(i)
            if i not in self._undone:
                self.robots[i].contacts += 1
            self.x[i] = before[i]
            self.x[i, self.compiled.n:] = 0.0
            self.modes[i] = 2
            self._roll_again(i)
            self.robots[i].collisions += 1
            self.robots[i].firmware.blocked = True
            self._edges_at = None                   # it is back where it was
        self._undone = undone
        if self.overlapping.any():                  # rare: only after a jump
            clear = np.ones(len(self.robots), dtype=bool)
            clear[touching] = False
            self.overlapping[clear] = False
        angles = self.x[:, self.wheels]
        moved = ((angles - self._encoders) @ self.drive.to_body.T).tolist()
        self._encoders = angles
        for r, (forward, lateral, turn) in zip(self.robots, moved):
            r.odometry.advance(forward, lateral, turn)
            if (r.sonar is not None and r.sonar.enabled and r.sonar.next_time <= self.time
                    and (self.sensing is None or r.index in self.sensing)):
                reach = r.sonar.spec.max_range
                r.sonar.update(self.time, self.true_pose(r.index),
                               self.walls_for(r.index, reach),
                               self.points_for(r.index, reach + self.point_radius),
                               self.point_radius)

    # -- wheel slip --------------------------------------------------------------------
    def _full_of(self, i: int):
        """Robot i's model in all coordinates, at its parameters (its payload)."""
        fm = self._full_model
        row = self.params[i, self._full_columns]
        key = row.tobytes()
        if key not in self._full_rows:
            if len(self._full_rows) > 4 * len(self.robots):
                self._full_rows.clear()
            self._full_rows[key] = fm.with_values(row)
        return self._full_rows[key]

    def _slip(self, dt: float, before: np.ndarray) -> None:
        """The sliding robots' Moreau steps (their rolling step undone), and the cone check
        of the rolling ones that are due."""
        from ..simulate.wheel_slip import ROLLING, contact_state
        n = self.compiled.n
        for i in range(len(self.robots)):
            if self.sliding[i]:
                step = self._moreau(i, dt)
                self._rolled_for[i] = 0 if step.sliding.any() else self._rolled_for[i] + 1
                if self._rolled_for[i] >= ROLL_AGAIN:
                    self._roll_again(i)
                continue
            self._next_check[i] -= 1
            if self._next_check[i] > 0:
                continue
            q, u = self.x[i, :n], self.x[i, n:]
            qd = self.compiled.qdot(q, u)
            fm = self._full_of(i)
            state = contact_state(fm, q, qd, self.tau[i], np.full(len(fm.wheels), ROLLING))
            self.friction_use[i] = state.least_use
            self._next_check[i] = 1 if state.least_use > NEAR_CONE else SLIP_CHECK
            if state.least_use > 1.0:        # from the start of the tick, by Moreau's step
                q0, u0 = before[i, :n], before[i, n:]
                self.full[i] = np.concatenate([q0, self.compiled.qdot(q0, u0)])
                self.full_qdd[i] = state.qdd
                self.sliding[i] = True
                fw = self.robots[i].firmware
                self.robots[i].rolling_gains = fw.gains
                fw.tune(sliding_gains(fw.gains, self._free_wheel, PHYSICS_DT))
                self._rolled_for[i] = 0
                self.slip_intervals.append([i, self.time, None])
                self._moreau(i, dt)

    def _moreau(self, i: int, dt: float):
        """One Moreau step of sliding robot i from its full state; its row of x follows."""
        from ..simulate.wheel_slip import moreau_step
        n = self.compiled.n
        step = moreau_step(self._full_of(i), self.full[i, :n], self.full[i, n:], self.tau[i],
                           dt, qdd=self.full_qdd[i], impulse=self._impulses.get(i))
        self.full[i] = np.concatenate([step.q, step.qd])
        self.full_qdd[i] = step.qdd
        self._impulses[i] = step.impulse
        self.x[i, :n], self.x[i, n:] = step.q, step.qd[self._u_index]
        return step

    def _roll_again(self, i: int) -> None:
        """Robot i rolls (the reduced model, from its q and independent speeds)."""
        if not self.sliding[i]:
            return
        self.sliding[i] = False
        self._impulses.pop(i, None)
        robot = self.robots[i]
        if robot.rolling_gains is not None:
            robot.firmware.tune(robot.rolling_gains)
            robot.rolling_gains = None
        self.modes[i] = 2
        self._next_check[i] = 0
        for interval in reversed(self.slip_intervals):
            if interval[0] == i and interval[2] is None:
                interval[2] = self.time
                break

    # -- obstacles ---------------------------------------------------------------------
    def walls_for(self, i: int, reach: float = math.inf) -> np.ndarray:
        """What robot i's sensors may see within ``reach`` (m) of them: the map's walls near
        it (from the grid: a superset, the sensors' own tests decide) and the outlines of
        the other robots that close."""
        pose = self.x[i, self.pose]
        walls = self.grid.segments_near(pose[:2], reach + self._sensors_reach)
        if len(self.robots) == 1:
            return walls
        gaps = np.hypot(self.x[:, self.pose[0]] - pose[0], self.x[:, self.pose[1]] - pose[1])
        seen = gaps <= reach + self._sensors_reach + self.reach
        seen[i] = False
        if not seen.any():
            return walls
        return np.concatenate([walls, self._robot_edges()[seen].reshape(-1, 4)])

    def points_for(self, i: int, reach: float = math.inf) -> np.ndarray:
        """The map points that may lie within ``reach`` (m) of robot i's sensors (a superset
        from the grid)."""
        return self.grid.points_near(self.x[i, self.pose[:2]], reach + self._sensors_reach)

    def _robot_edges(self) -> np.ndarray:
        """Every robot's outline edges now: (N, K, 4), computed once per step."""
        if self._edges_at != self.time:
            self._edges = G.edges(G.placed(self.outline, self.x[:, self.pose]))
            self._edges_at = self.time
        return self._edges

    def _near_obstacles(self, i: int, pose) -> tuple[np.ndarray, np.ndarray]:
        """The walls and map points within reach of robot i in the next NEAR_FOR s (cached
        that long: the margin covers its travel at top speed)."""
        if self.time > self._nearby_until[i]:
            reach = self.reach + self._margin
            points = self.grid.points_near(pose[:2], reach + self.point_radius)
            if len(points):
                points = points[np.hypot(points[:, 0] - pose[0], points[:, 1] - pose[1])
                                <= reach + self.point_radius]
            walls = G.near(self.grid.segments_near(pose[:2], reach), pose[:2], reach)
            self._nearby[i] = (walls, points)
            self._nearby_until[i] = self.time + NEAR_FOR
            # how far the nearest of them is: until the robot has moved that far less its
            # reach, no polygon test is needed
            gaps = [np.inf]
            if len(walls):
                gaps.append(np.hypot(*(G.closest_points(pose[:2], walls) - pose[:2]).T).min())
            if len(points):
                gaps.append(np.hypot(*(points - pose[:2]).T).min() - self.point_radius)
            self._clearance[i] = (float(min(gaps)), float(pose[0]), float(pose[1]))
        return self._nearby[i]

    def _clear(self, i: int, pose) -> bool:
        """Robot i is certainly clear of the map (it has not moved as far as its cached
        clearance less its reach)."""
        gap, x0, y0 = self._clearance[i]
        return gap - math.hypot(pose[0] - x0, pose[1] - y0) > self.reach

    def _touching(self) -> list[int]:
        """The robots whose outline touches a wall, a map point or another robot now.

        A robot that has not moved since it was last found clear is clear (robots at rest
        cost nothing), and so is a pair whose bounding circles are apart."""
        poses = self.x[:, self.pose]
        # plain floats: per robot and per step, NumPy's call overhead is the cost
        rows = poses.tolist()
        still = [p == c for p, c in zip(rows, self._clear_at)]
        out = set()
        for i, pose in enumerate(rows if self._walled else ()):
            if still[i]:
                continue
            walls, points = self._near_obstacles(i, poses[i])
            if not self._clear(i, pose) and G.polygon_touches(
                    G.placed(self.outline, poses[i]), walls, points, self.point_radius):
                out.add(i)
        if len(rows) > 1 and self.time > self._pairs_until:
            # the pairs that can meet in the next NEAR_FOR s
            gaps = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
            self._pairs = np.argwhere(np.triu(gaps <= 2 * self.reach + self._margin, 1))
            self._pairs_until = self.time + NEAR_FOR
        for i, j in self._pairs if len(rows) > 1 else ():
            if still[i] and still[j]:
                continue
            if math.hypot(rows[i][0] - rows[j][0], rows[i][1] - rows[j][1]) > 2 * self.reach:
                continue
            if G.polygon_touches(G.placed(self.outline, poses[i]), self._robot_edges()[j]):
                out.update((int(i), int(j)))
        self._clear_at = rows
        for i in out:
            self._clear_at[i] = _NOWHERE          # undone: look again after its next step
        return sorted(out)

    def _gap(self, i: int, state) -> float:
        """m from robot i's centre, in ``state``, to the nearest wall, map point or other
        robot's centre: a step that makes it larger moves out of an overlap."""
        pose = state[self.pose]
        walls, points = self._near_obstacles(i, pose)
        gaps = [math.inf]
        if len(walls):
            gaps.append(np.hypot(*(G.closest_points(pose[:2], walls) - pose[:2]).T).min())
        if len(points):
            gaps.append(np.hypot(*(points - pose[:2]).T).min())
        others = np.delete(self.x[:, self.pose[:2]], i, axis=0)
        if len(others):
            gaps.append(np.hypot(*(others - pose[:2]).T).min())
        return float(min(gaps))

    def true_pose(self, i: int) -> tuple[float, float, float]:
        x, y, b = self.x[i, self.pose]
        return float(x), float(y), float(b)

    def set_pose(self, i: int, x: float, y: float, theta: float) -> None:
        """SIM_SET_POSE: the robot is put there at rest; odometry says so too."""
        self.x[i] = 0.0
        self.x[i, self.pose] = (x, y, theta)
        self._roll_again(i)
        self.modes[i] = 2
        self.status[i] = 0
        robot = self.robots[i]
        self.reset_odometry(i, x, y, theta)
        self._encoders[i] = 0.0                 # the wheel angles were just zeroed
        robot.firmware.halt()
        robot.firmware.heading = theta
        self._nearby_until[i] = self._pairs_until = -1.0      # it jumped: look again
        self._clear_at[i] = _NOWHERE
        self.overlapping[i] = True              # until a step finds it clear

    def new_session(self, i: int) -> None:
        """A client opened the connection: the firmware's defaults and odometry (0, 0, 0),
        as MobileSim starts every connection; the robot stays where it is."""
        robot = self.robots[i]
        robot.firmware = Firmware(self.drive, robot.firmware.torque_limit, self._limits(),
                                  robot.firmware.gains)
        robot.firmware.last_command = self.time
        self.reset_odometry(i)
        self._encoders[i] = self.x[i, self.wheels]

    def reset_odometry(self, i: int, x: float = 0.0, y: float = 0.0,
                       theta: float = 0.0) -> None:
        """Robot i's odometry reads (x, y, theta) now (SETO, a new session: 0, 0, 0;
        SIM_SET_POSE: the pose set), and its frame's origin in the world is recorded: the
        true pose composed with the inverse of that reading, so that origin o reading is
        where the robot truly is (the view draws the odometric pose there)."""
        self.robots[i].odometry.reset(x, y, theta)
        self.robots[i].odometry_origin = G.frame_origin(self.true_pose(i), (x, y, theta))

    def reset(self, i: int) -> None:
        """SIM_RESET: back to the start pose, firmware defaults, odometry (0, 0, 0)."""
        self.set_pose(i, *self.start_pose(i))
        self.new_session(i)

    def diverged(self, i: int) -> bool:
        return bool(self.status[i]) or not math.isfinite(float(self.x[i].sum()))
