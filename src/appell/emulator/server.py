"""The TCP server: the robot protocol in front, the firmware and the appell model behind.

One asyncio event loop runs everything: a listener per robot (successive ports),
a connection handler per client (handshake, commands), the physics loop
(firmware and model at 1 kHz, kept in step with the clock) and the SIP clock
(every open connection of a robot gets a SIP every 100 ms).  The clock is the loop's
(:mod:`appell.emulator.clock`): the wall clock in service, virtual time in the tests.

When the physics falls behind the clock by more than MAX_CATCH_UP (an overloaded
machine, a debugger), the lag is dropped rather than caught up: the physics time (the
world's, which the SIPs' uC time, the odometry, the run log's ``t`` and the watchdog
go by) stays the time actually simulated, and the emulator counts the overruns and
the seconds dropped, says so on stderr (a warning line at most every WARN_EVERY s)
and in the run log's last columns and the live view's frames.  Malformed
input is dropped and counted, never raised: the parser resynchronizes on FA FB.
Several clients may talk to one robot; each has its own handshake.
"""
from __future__ import annotations

import asyncio
import logging
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import AppellError
from . import packets as K
from . import protocol as P
from . import geometry as G
from .laser import ScanSettings, nearest_hits
from .world import PHYSICS_DT, World

log = logging.getLogger("appell.emulator")

SIP_PERIOD = 0.1             # s
IDLE_LIMIT = 30.0            # s: a client that never speaks is dropped after this
MAX_CATCH_UP = 0.1           # s of physics done at once after a stall; more is skipped
WARN_EVERY = 10.0            # s between two warnings that the physics fell behind
DEG = math.pi / 180
#: the share of real time the physics may take (the rest: SIPs, clients, the view); a
#: world whose step costs more is refused at start-up rather than run late
PHYSICS_SHARE = 0.6
#: s of wall time the physics may step before it lets the event loop in
PHYSICS_SLICE = 0.002
#: ray-obstacle tests of the laser scans per SIP period, over every client (about 30 ms
#: of NumPy here): past it, the scans wait for the next period (a client's scans come
#: less often; nobody's SIPs come late); a scan is cast SLICE_TESTS at a time
TESTS_PER_PERIOD = 1_000_000
SLICE_TESTS = 100_000
_NO_WALLS = np.empty((0, 4))


@dataclass(frozen=True)
class _ScanJob:
    """One laser scan to cast: robot, settings, the laser's origin, its rays, and the
    walls and points they may hit."""
    robot: int
    settings: ScanSettings
    origin: np.ndarray
    rays: np.ndarray
    walls: np.ndarray
    points: np.ndarray

    @property
    def tests(self) -> int:
        return len(self.rays) * (len(self.walls) + len(self.points) + 1)


def physics_cost(world, steps: int = 40) -> float:
    """CPU seconds one physics step of ``world`` takes with every sensor firing (as when
    the view watches), measured by stepping it (robots at rest stay at rest)."""
    sensing, world.sensing = world.sensing, None
    start = time.thread_time()
    for _ in range(steps):
        world.step(PHYSICS_DT)
    cost = (time.thread_time() - start) / steps
    world.sensing = sensing
    return cost


def capacity_error(cost: float, count: int, robot: str) -> str | None:
    """Why ``count`` robots whose physics step costs ``cost`` s cannot run in real time
    (None if they can)."""
    budget = PHYSICS_SHARE * PHYSICS_DT
    if cost <= budget:
        return None
    most = int(count * budget / cost)
    return (f"{count} {robot} robots take {cost * 1e3:.2f} ms of CPU per "
            f"{PHYSICS_DT * 1e3:g} ms physics step on this machine, more than the "
            f"{budget * 1e3:.2f} ms the real-time loop can give them: "
            + (f"at most about {most} run in real time here (--robots)" if most else
               "one alone cannot run in real time here (a smaller map?)"))


@dataclass
class Connection:
    robot: int
    writer: asyncio.StreamWriter
    peer: str
    stage: int = 0                   # 0, 1, 2: next SYNC expected; 3: synced; 4: open
    # strict until the handshake completes: a browser's request is not a packet
    parser: P.Parser = field(default_factory=lambda: P.Parser(strict=True))
    last_heard: float = 0.0
    sips: int = 0
    laser: ScanSettings | None = None     # the simulated laser, if the robot has one
    simstat: bool = False                  # SIM_STAT 2: a SIMSTAT before every SIP
    scan_due: float = 0.0                  # when it last got a scan (who waits longest)

    @property
    def open(self) -> bool:
        return self.stage == 4


class Emulator:
    """``count`` robots of ``robot`` on ``host``:``port``, ``port`` + 1, ...; with
    ``log_path``, a run log (:class:`~appell.emulator.runlog.RunLog`) with a row per robot
    every ``log_every`` ms.  ``listeners``: the robots' listening sockets, opened already
    (:mod:`appell.emulator.listen`); ``view_listener``: the live view's."""

    def __init__(self, robot="amigobot", count: int = 1, host: str = "127.0.0.1",
                 port: int = 8101, log_path=None, name: str = "appell", log_every: int = 10,
                 world_map=None, seed: int = 0, view=None, wheel_slip: bool = False,
                 sonar_model: str | None = None, listeners=None, view_listener=None):
        self.listeners = list(listeners or [])
        self.world = World(robot, count, world_map=world_map, seed=seed,
                           wheel_slip=wheel_slip, sonar_model=sonar_model)
        # one 1 ms step at a time: waking OpenMP's threads for it costs more than it saves
        # (100 robots: 4 ms a step with two threads on a busy machine, 0.8 ms with one)
        self.world.compiled.threads(1)
        self._slips_told = (0, 0)                   # slip intervals logged: started, ended
        self.latest_scans: dict[int, dict] = {}     # robot -> its last laser scan (the view)
        self.view = None
        self.watched = False                        # someone looks at the live view
        if view is not None:                        # (host, port) of the live view
            from .view import EmulatorSource, View
            self.view = View(EmulatorSource(self), *view, sock=view_listener)
        self.host, self.port, self.count, self.name = host, port, count, name
        self.connections: list[Connection] = []
        self.servers: list[asyncio.base_events.Server] = []
        self.ignored = 0
        self.refused = 0             # connections closed for bytes that were not packets
        self.overruns = 0            # times the physics fell behind and dropped the lag
        self.dropped = 0.0           # s of clock time never simulated, over all overruns
        self._told = (0, 0.0)        # the overruns and seconds dropped said on stderr
        self._told_at = -math.inf
        self.started = 0.0
        self._clock = time.monotonic             # the running loop's, from start()
        self._world_start = 0.0
        self.logger = None
        if log_path is not None:
            from .runlog import RunLog
            self.logger = RunLog(log_path, self.world, every=log_every)
        self._tasks: list[asyncio.Task] = []
        self._clients: set[asyncio.Task] = set()
        #: interfaces other than the robot protocol (:mod:`appell.ros2`): each has
        #: ``robots`` (the indices it serves) and ``on_sip(now, states)``, called every
        #: SIP period with those robots' :class:`~appell.emulator.packets.SipState`
        self.sip_listeners: list = []

    # -- life cycle -------------------------------------------------------------------
    async def start(self) -> None:
        """Listen, start the clocks and the view; a failure (a port taken) undoes it all,
        the run log's temporary included."""
        from .clock import VirtualTimeLoop
        loop = asyncio.get_running_loop()
        # on virtual time the physics costs nothing: whether it keeps up is no question
        if not isinstance(loop, VirtualTimeLoop):
            # a clock K times the machine's (--speedup K) leaves the physics 1/K of the time
            cost = physics_cost(self.world) * getattr(loop, "factor", 1.0)
            why = capacity_error(cost, self.count, self.world.spec.name)
            if why is not None:
                if self.logger is not None:
                    self.logger.discard()
                raise AppellError(why)
        self._clock = loop.time
        self._world_start = self.world.time
        self.started = self._clock() - self.world.time      # its clock reads world time
        try:
            await self._listen()
            self._tasks = [asyncio.create_task(self._physics()),
                           asyncio.create_task(self._sips())]
            if self.view is not None:
                await self.view.start()
        except BaseException:
            await self.stop(keep_log=False)
            raise

    async def _listen(self) -> None:
        """Serve robot i on its listening socket (opened now if not given: all or none)."""
        from .listen import close, open_listeners
        if not self.listeners:
            self.listeners = open_listeners(self.host, self.port, self.count)
        try:
            for i, sock in enumerate(self.listeners):
                self.servers.append(await asyncio.start_server(
                    lambda r, w, i=i: self._serve(i, r, w), sock=sock))
        except BaseException:
            for server in self.servers:
                server.close()
            self.servers = []
            close(self.listeners)
            raise
        self.port = self.ports[0]

    @property
    def ports(self) -> list[int]:
        return [s.sockets[0].getsockname()[1] for s in self.servers]

    async def stop(self, keep_log: bool = True) -> None:
        self._tell_behind(final=True)
        for r in self.world.robots:
            if r.contacts:
                log.info("robot %d: %d contacts with walls or robots (%d physics steps "
                         "undone)", r.index, r.contacts, r.collisions)
        if self.view is not None:
            await self.view.stop()
        for server in self.servers:
            server.close()
        tasks = [*self._tasks, *self._clients]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for server in self.servers:
            await server.wait_closed()
        if self.logger is not None and keep_log:
            self.logger.close()
        elif self.logger is not None:
            self.logger.discard()

    def now(self) -> float:
        """The clock, in s from when the world's time was 0."""
        return self._clock() - self.started

    @property
    def realtime_factor(self) -> float:
        """Physics time simulated per second of the clock since the start (1: in step)."""
        elapsed = self.now() - self._world_start
        return (self.world.time - self._world_start) / elapsed if elapsed > 0 else 1.0

    def timing(self) -> dict:
        """How the physics keeps up: the run log's and the view's figures."""
        return {"realtime_factor": round(self.realtime_factor, 4),
                "overruns": self.overruns, "dropped_s": round(self.dropped, 3)}

    def _tell_behind(self, final: bool = False) -> None:
        """The warning that physics time was dropped, at most one line every WARN_EVERY
        s (and the rest when the emulator stops)."""
        overruns, dropped = self.overruns - self._told[0], self.dropped - self._told[1]
        if not overruns or not final and self.now() - self._told_at < WARN_EVERY:
            return
        log.warning("warning: fell behind real time by %.2f s (%d overrun%s); physics time "
                    "dropped", dropped, overruns, "" if overruns == 1 else "s")
        self._told, self._told_at = (self.overruns, self.dropped), self.now()

    # -- clients ----------------------------------------------------------------------
    async def _serve(self, robot: int, reader: asyncio.StreamReader,
                     writer: asyncio.StreamWriter) -> None:
        peer = "%s:%s" % writer.get_extra_info("peername")[:2]
        conn = Connection(robot, writer, peer, last_heard=self.now())
        laser = self.world.robots[robot].laser
        conn.laser = laser.settings() if laser is not None else None
        self.connections.append(conn)
        self._clients.add(asyncio.current_task())
        log.info("robot %d: client %s connected", robot, peer)
        try:
            while True:
                try:
                    data = await asyncio.wait_for(reader.read(4096), timeout=1.0)
                except asyncio.TimeoutError:
                    conn.parser.poll(self.now())
                    if self.now() - conn.last_heard > IDLE_LIMIT:
                        log.info("robot %d: client %s silent for %g s, dropped", robot, peer,
                                 IDLE_LIMIT)
                        break
                    continue
                if not data:
                    break
                now = self.now()
                conn.last_heard = now
                packets = conn.parser.feed(data, now)
                if conn.parser.rejected:
                    self.refused += 1
                    log.info("robot %d: client %s closed: it sent bytes outside a robot "
                             "packet before its handshake (a browser's request?)", robot, peer)
                    break
                for pkt in packets:
                    self._packet(conn, pkt, now)
                await writer.drain()
        except (ConnectionError, OSError):
            pass
        except asyncio.CancelledError:
            pass
        finally:
            self.connections.remove(conn)
            if conn.open and not any(c.open and c.robot == robot for c in self.connections):
                self.world.robots[robot].firmware.end_session()      # gone without a CLOSE
            self._clients.discard(asyncio.current_task())
            writer.close()
            log.info("robot %d: client %s gone (%d bad checksums, %d garbage bytes)", robot,
                     peer, conn.parser.bad_checksum, conn.parser.garbage_bytes)

    def _send(self, conn: Connection, data: bytes) -> None:
        if not conn.writer.is_closing():
            # a client that does not read must not make us buffer without bound
            transport = conn.writer.transport
            if transport.get_write_buffer_size() < 1 << 20:
                conn.writer.write(data)

    def _packet(self, conn: Connection, pkt: P.Packet, now: float) -> None:
        if not conn.open:
            self._handshake(conn, pkt)
            return
        robot = self.world.robots[conn.robot]
        robot.firmware.touch(self.world.time)
        self._command(conn, pkt)

    def _handshake(self, conn: Connection, pkt: P.Packet) -> None:
        # after SYNC2, ID 1 is OPEN and ID 2 CLOSE (they share IDs with SYNC1 and SYNC2)
        if conn.stage == 3 and pkt.id in (P.Command.OPEN, P.Command.CLOSE):
            if pkt.id == P.Command.OPEN:
                conn.stage = 4
                conn.parser.strict = False
                self.world.new_session(conn.robot)
                log.info("robot %d: %s opened the connection", conn.robot, conn.peer)
            else:
                conn.stage = 0
        elif pkt.id in (P.SYNC0, P.SYNC1, P.SYNC2) and pkt.id <= conn.stage:
            if pkt.id < conn.stage:              # the client restarted: follow it
                conn.stage = pkt.id
            e = self.world.emulator
            self._send(conn, K.sync_reply(pkt.id, name=self.name, robot_type=e.type,
                                          subtype=e.subtype))
            conn.stage = pkt.id + 1
        else:
            conn.stage = 0                       # out of order: start again at SYNC0

    def _command(self, conn: Connection, pkt: P.Packet) -> None:
        C = P.Command
        w, i = self.world, conn.robot
        fw = w.robots[i].firmware
        arg = P.int_argument(pkt.data)
        cid = pkt.id
        if cid == C.PULSE:
            return
        if cid == C.CLOSE:
            conn.stage = 0
            conn.parser.strict = True
            fw.end_session()
            log.info("robot %d: %s closed the connection", i, conn.peer)
            return
        if cid == C.CONFIG:
            self._send(conn, K.config_packet(**self._config_values(fw)))
            return
        if cid == C.STOP:
            fw.stop()
        elif cid == C.ESTOP:
            fw.emergency_stop()
        elif cid == C.SIM_RESET:
            w.reset(i)
        elif cid == C.SIM_SET_POSE:
            values = P.int32_arguments(pkt.data, 3)
            if values is None:
                return self._ignore(conn, pkt, "bad arguments")
            w.set_pose(i, values[0] / 1000, values[1] / 1000, values[2] * DEG)
        elif cid == C.SETO:
            w.reset_odometry(i)
        elif cid == C.VEL2 and w.drive.holonomic:
            return self._ignore(conn, pkt, "VEL2 drives a differential drive's two wheels")
        elif cid == C.VEL2:
            pair = P.vel2_argument(pkt.data)
            if pair is None:
                return self._ignore(conn, pkt, "bad arguments")
            left, right = pair
            fw.set_wheels(left * 0.02, right * 0.02)          # Vel2Divisor 20 mm/s
        elif arg is None and cid in _INT_COMMANDS:
            return self._ignore(conn, pkt, "missing integer argument")
        elif cid == C.ENABLE:
            fw.enable(arg != 0)
        elif cid in _LASER_COMMANDS:
            if conn.laser is None:
                return self._ignore(conn, pkt, "this robot has no laser")
            self._laser_command(conn.laser, cid, arg)
        elif cid == C.SIM_STAT:
            conn.simstat = arg == 2
            if arg == 1:
                self._send(conn, self._simstat(i))
        elif cid == C.SONAR:
            sonar = w.robots[i].sonar
            if sonar is None:
                return self._ignore(conn, pkt, "this robot has no sonar")
            sonar.enable(arg != 0, w.time)
        elif cid == C.VEL:
            fw.set_velocity(arg / 1000)
        elif cid in (C.LATVEL, C.LATACCEL) and not w.drive.holonomic:
            return self._ignore(conn, pkt, "this robot cannot move sideways")
        elif cid == C.LATVEL:
            fw.set_lat_velocity(arg / 1000)
        elif cid == C.LATACCEL:
            fw.set_limits(**{"lat_accel" if arg > 0 else "lat_decel": arg / 1000})
        elif cid in (C.RVEL, C.ROTATE):
            fw.set_rot_velocity(arg * DEG)
        elif cid == C.SETV:
            fw.set_limits(max_velocity=arg / 1000)
        elif cid == C.SETRV:
            fw.set_limits(max_rot_velocity=arg * DEG)
        elif cid == C.SETA:
            fw.set_limits(**{"accel" if arg > 0 else "decel": arg / 1000})
        elif cid == C.SETRA:
            fw.set_limits(**{"rot_accel" if arg > 0 else "rot_decel": arg * DEG})
        elif cid == C.MOVE:
            fw.move(arg / 1000)
        elif cid == C.HEAD:
            fw.head(arg * DEG)
        elif cid == C.DHEAD:
            fw.turn(arg * DEG)
        elif cid == C.DCHEAD:
            fw.turn_from_setpoint(arg * DEG)
        else:
            self._ignore(conn, pkt, "not emulated")

    @staticmethod
    def _laser_command(laser: ScanSettings, cid: int, arg: int) -> None:
        """ARIA's ArSimulatedLaser: 36 start, 37 end (deg), 38 increment (1/100 deg),
        35 on (1: packets 0x60 with the pose, 2: extended 0x61) or off (0)."""
        C = P.Command
        if cid == C.LASER_ENABLE:
            laser.on, laser.extended = arg != 0, arg == 2
        elif cid == C.LASER_START and -180 <= arg <= 180:
            laser.start = arg * DEG
        elif cid == C.LASER_END and -180 <= arg <= 180:
            laser.end = arg * DEG
        elif cid == C.LASER_INCREMENT and 0 < arg <= 18000:
            laser.increment = arg / 100 * DEG

    def _simstat(self, i: int) -> bytes:
        return K.simstat_packet(self.world.true_pose(i), round(PHYSICS_DT * 1000),
                                round(SIP_PERIOD * 1000))

    def _ignore(self, conn, pkt, why: str) -> None:
        self.ignored += 1
        log.info("robot %d: ignored command %d from %s (%s)", conn.robot, pkt.id, conn.peer, why)

    def _config_values(self, fw) -> dict:
        lim, e = fw.limits, self.world.emulator
        return {"Type": e.type, "Subtype": e.subtype, "Serial": e.serial, "Name": self.name,
                "TransVelTop": round(lim.top_velocity * 1000),
                "RotVelTop": round(lim.top_rot_velocity / DEG),
                "TransAccTop": round(max(lim.accel, lim.decel) * 1000),
                "RotAccTop": round(max(lim.rot_accel, lim.rot_decel) / DEG),
                "FrontSonar": int(self.world.emulator.sonar is not None), "RearSonar": 0,
                "RotVelMax": round(lim.max_rot_velocity / DEG),
                "TransVelMax": round(lim.max_velocity * 1000),
                "RotAccel": round(lim.rot_accel / DEG), "RotDecel": round(lim.rot_decel / DEG),
                "TransAccel": round(lim.accel * 1000), "TransDecel": round(lim.decel * 1000),
                **(self._lateral_config(lim) if self.world.drive.holonomic else {})}

    def _lateral_config(self, lim) -> dict:
        """A holonomic base's lateral figures (ARIA reads them when its parameter file says
        HasLatVel); mm/s and mm/s^2."""
        return {"LatVelTop": round(self.world.emulator.top_lateral_speed * 1000),
                "LatAccTop": round(max(lim.lat_accel, lim.lat_decel) * 1000),
                "LatVelMax": round(lim.max_lat_velocity * 1000),
                "LatAccel": round(lim.lat_accel * 1000), "LatDecel": round(lim.lat_decel * 1000)}

    # -- the clocks -------------------------------------------------------------------
    async def _physics(self) -> None:
        """Firmware and model at 1 kHz, in step with the clock."""
        w = self.world
        while True:
            behind = self.now() - self.dropped - w.time
            if behind > MAX_CATCH_UP:                  # stalled (debugger, overload): skip
                self.overruns += 1
                self.dropped += behind - PHYSICS_DT
                behind = PHYSICS_DT
                self._tell_behind()
            # the sonar fires for robots a client listens to (readings nobody gets are waste)
            w.sensing = (None if self.watched
                         else {conn.robot for conn in self.connections if conn.open}
                         .union(*(lst.robots for lst in self.sip_listeners)))
            # in slices of PHYSICS_SLICE of wall time, the loop let in between: a SIP due
            # while the world catches up goes out on time
            until = self._clock() + PHYSICS_SLICE
            for _ in range(int(behind / PHYSICS_DT + 1e-9)):
                w.step(PHYSICS_DT)
                if self.logger is not None:
                    self.logger.tick(self.overruns, self.dropped)
                if self._clock() > until:
                    await asyncio.sleep(0)
                    until = self._clock() + PHYSICS_SLICE
            if w.wheel_slip:
                self._tell_slips()
            await asyncio.sleep(0.002)

    def _tell_slips(self) -> None:
        """Log each slip interval of the world as it starts and as it ends."""
        intervals = self.world.slip_intervals
        started, ended = self._slips_told
        for robot, start, _ in intervals[started:]:
            log.info("robot %d: wheels slide from t = %.3f s", robot, start)
        ends = [iv for iv in intervals if iv[2] is not None]
        for robot, start, end in ends[ended:]:
            log.info("robot %d: wheels roll again at t = %.3f s (slid %.3f s)", robot, end,
                     end - start)
        self._slips_told = (len(intervals), len(ends))

    async def _sips(self) -> None:
        """A SIP every 100 ms to every open connection, on a fixed schedule."""
        deadline = self.now()
        while True:
            deadline += SIP_PERIOD
            delay = deadline - self.now()
            if delay > 0:
                await asyncio.sleep(delay)
            else:
                deadline = self.now()                  # fell behind: restart the schedule
            states, packets = {}, {}
            for conn in self.connections:
                if conn.open:
                    if conn.simstat:
                        self._send(conn, self._simstat(conn.robot))
                    if conn.robot not in packets:
                        states[conn.robot] = self._sip_state(conn.robot)
                        packets[conn.robot] = K.sip(states[conn.robot])
                    self._send(conn, packets[conn.robot])
                    conn.sips += 1
            # the same SIP for the other interfaces (ROS 2): one reading of the sonar each
            for listener in self.sip_listeners:
                for i in listener.robots:
                    if i not in states:
                        states[i] = self._sip_state(i)
                listener.on_sip(self.now(), {i: states[i] for i in listener.robots})
            self._tell_behind()
            await self._scans()

    async def _scans(self) -> None:
        """Each laser client's scan after its SIP, at most TESTS_PER_PERIOD ray-obstacle
        tests in a period: the clients past that get theirs in a later period, in turn
        (the longest-waiting first), so no client's SIPs wait for another's scans.
        Clients of one robot with the same settings share one scan."""
        waiting = sorted((c for c in self.connections if c.open and c.laser is not None
                          and c.laser.on), key=lambda c: c.scan_due)
        scans, tests = {}, 0
        for conn in waiting:
            s = conn.laser
            key = (conn.robot, s.start, s.end, s.increment, s.extended)
            if key not in scans:
                job = self._scan_job(conn.robot, s)
                if tests and tests + job.tests > TESTS_PER_PERIOD:
                    continue                   # its turn comes in a later period
                tests += job.tests
                scans[key] = await self._scan(job)
            for pkt in scans[key]:
                self._send(conn, pkt)
            conn.scan_due = self.now()

    def _scan_job(self, i: int, settings: ScanSettings) -> "_ScanJob":
        """What robot i's scan with ``settings`` would cast, now: rays, what they may hit."""
        w = self.world
        laser = w.robots[i].laser
        reach = laser.spec.max_range
        origin, rays = laser.rays(w.true_pose(i), settings.angles())
        walls = G.near(w.walls_for(i, reach), origin, reach)
        points = w.points_for(i, reach + w.point_radius)
        return _ScanJob(i, settings, origin, rays, walls, points)

    async def _scan(self, job: "_ScanJob") -> list[bytes]:
        """The scan's packets, cast in slices of at most SLICE_TESTS ray-obstacle tests with
        the loop let in between (a dense map near a robot must not hold the SIPs)."""
        w = self.world
        laser = w.robots[job.robot].laser
        rays, radius = job.rays, w.point_radius
        nearest = np.full(len(rays), np.inf)
        step = max(1, SLICE_TESTS // max(len(rays), 1))
        for obstacles, walls in ((job.walls, True), (job.points, False)):
            for k in range(0, len(obstacles), step):
                chunk = obstacles[k:k + step]
                hits = nearest_hits(job.origin, rays, chunk if walls else _NO_WALLS,
                                    () if walls else chunk, radius)
                np.minimum(nearest, hits, out=nearest)
                if len(obstacles) > step:
                    await asyncio.sleep(0)
        ranges = laser.readings(nearest)
        odo = w.robots[job.robot].odometry
        echo = ranges < laser.spec.max_range            # where the beam came back
        hits = job.origin + ranges[echo, None] * job.rays[echo]
        self.latest_scans[job.robot] = {"start": job.settings.start,
                                        "increment": job.settings.increment,
                                        "ranges": np.round(ranges, 3).tolist(),
                                        # where the scan was cast from, and each echo's
                                        # point in the world (the view's rays end there)
                                        "origin": np.round(job.origin, 4).tolist(),
                                        "hits": np.round(hits, 3).tolist()}
        return K.laser_packets(ranges, job.settings.extended, (odo.x, odo.y, odo.theta))

    def _sip_state(self, i: int) -> K.SipState:
        w = self.world
        robot = w.robots[i]
        fw, odo = robot.firmware, robot.odometry
        v, lateral, rotation = (float(c) for c in w.body_velocity(i))
        right, left = w.drive.sides(v, rotation)
        stall_right, stall_left = w.drive.side_stall(fw.stall)
        sonar = robot.sonar
        return K.SipState(
            x=odo.x, y=odo.y, theta=odo.theta, left=left, right=right,
            battery=13.0, stall_left=stall_left, stall_right=stall_right,
            motors_enabled=fw.motors_enabled, estop=fw.estop, moving=fw.moving,
            rotvel=rotation, lateral_velocity=lateral,
            sonar_on=sonar is not None and sonar.enabled, uc_time=w.time,
            sonar=tuple(sonar.take()) if sonar is not None else ())


_LASER_COMMANDS = {P.Command.LASER_ENABLE, P.Command.LASER_START, P.Command.LASER_END,
                   P.Command.LASER_INCREMENT}
_INT_COMMANDS = _LASER_COMMANDS | {
    P.Command.SIM_STAT, P.Command.ENABLE, P.Command.VEL, P.Command.RVEL, P.Command.ROTATE,
    P.Command.SETV, P.Command.SETRV, P.Command.SETA, P.Command.SETRA, P.Command.MOVE,
    P.Command.HEAD, P.Command.DHEAD, P.Command.DCHEAD, P.Command.SONAR, P.Command.LATVEL,
    P.Command.LATACCEL}


async def serve(robot="amigobot", count=1, host="127.0.0.1", port=8101, log_path=None,
                duration: float | None = None, ready=None, log_every: int = 10,
                world_map=None, seed: int = 0, view=None, wheel_slip: bool = False,
                sonar_model: str | None = None) -> Emulator:
    """Run the emulator until cancelled (or for ``duration`` s); ``ready(emulator)`` is
    called once it listens.  ``log_every``: ms between the run log's rows per robot;
    ``wheel_slip``: the wheels may slide; ``sonar_model``: instead of the robot file's
    (:class:`~appell.emulator.world.World`)."""
    emu = Emulator(robot, count, host, port, log_path, log_every=log_every,
                   world_map=world_map, seed=seed, view=view, wheel_slip=wheel_slip,
                   sonar_model=sonar_model)
    return await run(emu, duration, ready)


async def run(emu: Emulator, duration: float | None = None, ready=None) -> Emulator:
    """Start ``emu`` (built already), call ``ready(emu)``, serve until cancelled or for
    ``duration`` s, then stop it."""
    import sys
    # the log thread holds the GIL for at most 1 ms at a time (default 5 ms): SIPs stay on time
    sys.setswitchinterval(0.001)
    await emu.start()
    try:
        if ready is not None:
            ready(emu)
        if duration is None:
            await asyncio.Event().wait()
        else:
            await asyncio.sleep(duration)
    finally:
        await emu.stop()
    return emu
