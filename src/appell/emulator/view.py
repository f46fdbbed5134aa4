"""The live view: a page on 127.0.0.1 that draws the emulated world as it runs.

``appell emulate --view`` serves, on the emulator's own event loop (aiohttp):

* ``/``: the page (``view/index.html``, shipped in the package: no internet needed);
* ``/world.json``: what does not move: the map's walls, points and objects, the robot's
  outline, its sonar transducers and laser, how many robots;
* ``/ws``: a WebSocket that sends first each robot's recent trail (:meth:`View.hello`,
  kept while nobody watches), then the state ten times a second (:func:`frame`): each
  robot's true and odometric pose and where its odometry was last reset (the page
  draws the reading composed with it), wheel speeds and their set points, motor torques,
  stall flags, its latest sonar ranges and laser scan (each echo as a segment from
  where the sensor was when it read), and the friction-cone use
  |T| / (mu N) of each wheel, recovered from the model (what only appell has).

The friction forces are recovered in a worker thread, once a second, so the SIP clock
does not wait for them.  Frames are JSON, floats rounded to what a screen shows.
"""
from __future__ import annotations

import asyncio
import gzip
import json
import logging
import math
import os
from importlib import resources

import numpy as np

from ..errors import AppellError
from ..robots.aria import emulator_of
from .guard import (MAX_JSON_DEPTH, REQUEST_DEADLINE, Gate, allowed_hosts, host_allowed,
                    json_depth, origin_allowed, quiet_server_logger)

log = logging.getLogger("appell.emulator.view")

FRAME_PERIOD = 0.1           # s between frames
#: frames between two recoveries of the friction forces (a worker thread that holds the
#: GIL for about 2 ms with 10 robots: more often and the SIP clock feels it)
FRICTION_EVERY = 10
MAX_VIEWERS = 16             # WebSockets open at once
VIEWERS_PER_CLIENT = 4       # ... from one address
MAX_PAYLOAD_BYTES = 1024
MAX_VIEW_POINTS = 200_000    # map points world.json carries (a big scan map is thinned)
TRAIL_POINTS = 600           # the recent trail kept per robot, sent to a new viewer
TRAIL_STEP = 0.02            # m moved before the trail takes a new point (rest: none)
TRAIL_BREAK = 1.0            # m in one frame period: a jump (SIM_SET_POSE), not a path


def description(spec, world_map, robots: int, wheels, sonar: bool = True,
                laser: bool = True) -> dict:
    """What the view draws and does not move (SI: m, rad): the map's walls, points and
    objects, the robot's outline, its sonar transducers and laser (``sonar``, ``laser``:
    whether the frames carry their readings), how many robots, the wheels' names."""
    from ..robots.aria import outline_of
    e, m = emulator_of(spec), world_map
    return {
        # the map's name, not where it lies on this machine: any page may read this
        "robot": spec.name, "robots": robots, "map": os.path.basename(m.file),
        "lines": np.round(m.lines, 4).tolist(),
        # a dot per point past a few hundred thousand draws nothing more: every k-th
        "points": np.round(m.points[::-(-len(m.points) // MAX_VIEW_POINTS) or 1],
                           4).tolist(),
        "points_total": len(m.points),
        "point_radius": m.resolution / 2,
        "cairns": [{"kind": c.kind, "x": c.x, "y": c.y, "theta": c.theta, "label": c.label,
                    "points": list(c.points)} for c in m.cairns],
        "outline": np.round(outline_of(spec), 4).tolist(),
        "sonar": [list(u) for u in e.sonar.units] if e.sonar and sonar else [],
        "sonar_max_range": e.sonar.max_range if e.sonar else 0.0,
        "laser": ({"x": e.laser.x, "y": e.laser.y, "heading": e.laser.heading,
                   "max_range": e.laser.max_range} if e.laser and laser else None),
        "wheels": list(wheels),
    }


def world_description(emulator) -> dict:
    """The running emulator's :func:`description`."""
    w = emulator.world
    return description(w.spec, w.map, len(w.robots), [c.name for c in w.model.system.contacts])


def _r(v, digits=4):
    return round(float(v), digits) if math.isfinite(v) else None


def frame(emulator, friction_use) -> dict:
    """The state of every robot now; ``friction_use``: (robots, wheels) or None."""
    w = emulator.world
    robots = []
    for robot in w.robots:
        i = robot.index
        x, y, theta = w.true_pose(i)
        odo, fw = robot.odometry, robot.firmware
        right, left = w.side_speeds(i)
        sonar = robot.sonar
        entry = {
            "pose": [_r(x), _r(y), _r(theta)],
            "odometry": [_r(odo.x), _r(odo.y), _r(odo.theta)],
            # where the odometry's (0, 0, 0) lies in the world: the page draws the
            # odometric pose composed with it (odometry starts at 0 at the start pose)
            "odometry_origin": [_r(v) for v in robot.odometry_origin],
            "wheel_speeds": [_r(right), _r(left)],
            "setpoints": [_r(s) for s in fw.wheel_setpoints],
            "torques": [_r(t) for t in w.tau[i]],
            "stall": [bool(s) for s in fw.stall],
            "sonar": ([_r(r, 3) for r in sonar.latest] if sonar is not None else []),
            # each echo from where its transducer was when it fired to its reading
            "sonar_beams": ([None if b is None else [_r(v, 3) for v in b]
                             for b in sonar.beams] if sonar is not None else []),
            "laser": emulator.latest_scans.get(i, []),
            "collisions": robot.collisions,
        }
        if friction_use is not None:
            entry["friction_use"] = [_r(u, 3) for u in friction_use[i]]
        robots.append(entry)
    # how the physics keeps up with the clock (the page says when it falls behind)
    return {"t": _r(w.time, 3), "robots": robots, "timing": emulator.timing()}


def friction_use(world) -> np.ndarray:
    """|T| / (mu N) of every robot's wheels now (robots, wheels), from the model (robots
    with the same parameters, payload and all, together)."""
    from ..contact import contact_forces
    from ..simulate.run import SimulationResult
    cm, n = world.compiled, world.compiled.n
    X, tau = world.x.copy(), world.tau.copy()
    sets, which = np.unique(world.params, axis=0, return_inverse=True)
    out = None
    for k, values in enumerate(sets):
        rows = np.flatnonzero(which.reshape(-1) == k)
        plant = cm.with_parameters(**dict(zip(cm.parameter_names, values)))
        motion = SimulationResult(rows.astype(float), X[rows, :n], X[rows, n:], tau[rows],
                                  cm.coordinate_names, cm.speed_names, cm.input_names)
        with np.errstate(all="ignore"):
            use = contact_forces(world.model, plant, motion).friction_use
        out = np.empty((len(X), use.shape[1])) if out is None else out
        out[rows] = use
    return out


class EmulatorSource:
    """What the view shows of a running emulator: its world, its state now."""

    def __init__(self, emulator):
        self.emulator = emulator
        self.use = None
        self.pending = None
        self.count = 0

    def start(self, loop) -> None:
        # the friction equations take a few seconds to build: in the background, now
        from ..contact.report import contact_functions
        loop.run_in_executor(None, contact_functions, self.emulator.world.model)

    def describe(self) -> dict:
        return {**world_description(self.emulator), "payload_control": True}

    def poses(self) -> list[tuple[float, float]]:
        """Every robot's position now (the trails)."""
        w = self.emulator.world
        return [w.true_pose(i)[:2] for i in range(len(w.robots))]

    def clock(self) -> float:
        """The emulator's clock, on which its SIPs fall every 100 ms."""
        return self.emulator.now()

    def frame(self, loop) -> dict:
        """The state now, with the friction-cone use of the last recovery (started in a
        worker thread every FRICTION_EVERY frames)."""
        self.count += 1
        if self.pending is None or self.pending.done() and self.count % FRICTION_EVERY == 0:
            if self.pending is not None:
                try:
                    self.use = self.pending.result()
                except Exception:                  # a frame without it, not a crash
                    self.use = None
            self.pending = loop.run_in_executor(None, friction_use, self.emulator.world)
        return frame(self.emulator, self.use)

    def watched(self, on: bool) -> None:
        """While someone watches, every robot's sonar fires."""
        self.emulator.watched = on

    def put_payload(self, robot: int, mass: float, center_of_mass, inertia) -> dict:
        """A payload on a robot now, from the view's control."""
        return self.emulator.world.set_payload(robot, mass, center_of_mass, inertia)


#: The payload the view's control accepts: robot index, mass, position and moments bounds.
PAYLOAD_LIMITS = {"mass": 1000.0, "position": 10.0, "inertia": 1000.0}


def _payload_fields(body) -> tuple[int, float, tuple, tuple]:
    """(robot, mass, centre of mass, inertia) from a POST /payload body, each checked."""
    if not isinstance(body, dict) or set(body) - {"robot", "mass", "center_of_mass", "inertia"}:
        raise ValueError("expected {robot, mass, center_of_mass, inertia}")
    robot = body["robot"]
    if isinstance(robot, bool) or not isinstance(robot, int) or not 0 <= robot < 100:
        raise ValueError("robot: an integer 0-99")

    def number(v, what, limit):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                or abs(v) > limit:
            raise ValueError(f"{what}: a finite number within +-{limit:g}")
        return float(v)

    def triple(v, what, limit):
        if not isinstance(v, list) or len(v) != 3:
            raise ValueError(f"{what}: three numbers")
        return tuple(number(x, what, limit) for x in v)
    mass = number(body["mass"], "mass", PAYLOAD_LIMITS["mass"])
    com = triple(body.get("center_of_mass", [0, 0, 0]), "center_of_mass",
                 PAYLOAD_LIMITS["position"])
    inertia = triple(body.get("inertia", [0, 0, 0]), "inertia", PAYLOAD_LIMITS["inertia"])
    return robot, mass, com, inertia


def _world_body(source) -> tuple[bytes, bytes]:
    """``source.describe()`` as JSON, plain and gzip-compressed (built once)."""
    raw = json.dumps(source.describe(), separators=(",", ":"), allow_nan=False).encode()
    return raw, gzip.compress(raw, compresslevel=6)


class View:
    """The view's web server on the running loop; ``source`` gives what it shows
    (:class:`EmulatorSource`, or a replay's)."""

    def __init__(self, source, host: str = "127.0.0.1", port: int = 8180, sock=None):
        self.source, self.host, self.port = source, host, port
        self.sock = sock                  # a listening socket opened already, if any
        self.sockets: dict = {}                  # WebSocket -> its client's address
        self.gate = Gate()
        self.hosts = allowed_hosts(host, port)
        self.runner = self.server = self.task = self.watchdog = None
        self.world_body = None
        self.frames = 0
        self.refused = 0                         # requests refused by Host or Origin
        self.trails: list[Trail] = []            # each robot's recent path
        self.frame_errors = 0                    # frames that could not be built

    async def start(self) -> None:
        from aiohttp import web

        @web.middleware
        async def guard(request, handler):
            return await self._guard(request, handler)
        app = web.Application(middlewares=[guard], client_max_size=4096)
        app.router.add_get("/", self._index)
        app.router.add_get("/world.json", self._world)
        app.router.add_get("/viewers.json", self._viewers)
        app.router.add_get("/ws", self._socket)
        app.router.add_get("/favicon.ico", self._no_icon)
        if hasattr(self.source, "put_payload"):
            app.router.add_post("/payload", self._payload)
        self.runner = web.AppRunner(app, access_log=None, logger=quiet_server_logger())
        await self.runner.setup()
        loop = asyncio.get_running_loop()
        # aiohttp's protocol behind the gate (TCPSite would hand it every connection)
        if self.sock is not None:
            self.server = await loop.create_server(self.gate.wrap(self.runner.server),
                                                   sock=self.sock)
        else:
            self.server = await loop.create_server(self.gate.wrap(self.runner.server),
                                                   self.host, self.port)
        self.port = self.server.sockets[0].getsockname()[1]   # the one bound (port 0: any)
        self.hosts = allowed_hosts(self.host, self.port)
        # what does not move, built once, off the loop: a big map takes a while
        self.world_body = loop.run_in_executor(None, _world_body, self.source)
        self.task = asyncio.create_task(self._broadcast())
        self.watchdog = asyncio.create_task(self.gate.watch())
        if hasattr(self.source, "start"):
            self.source.start(loop)

    async def stop(self) -> None:
        for task in (self.task, self.watchdog):
            if task is not None:
                task.cancel()
                await asyncio.gather(task, return_exceptions=True)
        if self.server is not None:
            self.server.close()
        for ws in list(self.sockets):
            await ws.close()
        if self.runner is not None:
            await self.runner.cleanup()

    async def _guard(self, request, handler):
        """Every route: a foreign ``Host`` (DNS rebinding) is refused before any handler;
        the connection's deadline pauses while its request is served."""
        from aiohttp import web
        if not host_allowed(request.headers.get("Host"), self.hosts):
            self.refused += 1
            log.info("view: refused a request for a foreign Host (DNS rebinding?)")
            raise web.HTTPForbidden(text="this server answers only to "
                                    f"http://{self.host}:{self.port}/ (its own address)")
        transport = request.transport
        self.gate.begin(transport)
        try:
            return await handler(request)
        finally:
            self.gate.end(transport)

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    async def _index(self, request):
        from aiohttp import web
        page = (resources.files("appell.emulator") / "view" / "index.html").read_text(
            encoding="utf-8")
        return web.Response(text=page, content_type="text/html")

    async def _no_icon(self, request):
        from aiohttp import web
        return web.Response(status=204)

    async def _world(self, request):
        from aiohttp import web
        raw, packed = await asyncio.shield(self.world_body)
        if "gzip" in request.headers.get("Accept-Encoding", ""):
            return web.Response(body=packed, content_type="application/json",
                                headers={"Content-Encoding": "gzip"})
        return web.Response(body=raw, content_type="application/json")

    async def _viewers(self, request):
        """How many views are open, and the limits (the page says why it was refused)."""
        from aiohttp import web
        client = request.remote
        return web.json_response({
            "open": len(self.sockets), "max": MAX_VIEWERS, "per_client": VIEWERS_PER_CLIENT,
            "yours": sum(1 for c in self.sockets.values() if c == client)})

    async def _payload(self, request):
        """POST /payload, JSON {"robot": i, "mass": kg, "center_of_mass": [x, y, z] m,
        "inertia": [Ixx, Iyy, Izz] kg m^2 (optional)}: the view's payload control.  Only
        JSON from the page's own origin (a page elsewhere cannot post it: the browser
        asks first and gets no CORS answer); every field checked."""
        from aiohttp import web
        if request.content_type != "application/json" or not origin_allowed(
                request.headers.get("Origin"), request.host):
            raise web.HTTPForbidden(text="JSON from the view's own page only")
        if (request.content_length or 0) > MAX_PAYLOAD_BYTES:
            raise web.HTTPRequestEntityTooLarge(max_size=MAX_PAYLOAD_BYTES,
                                                actual_size=request.content_length)
        try:
            async with asyncio.timeout(REQUEST_DEADLINE):       # a body dribbled slowly
                raw = await request.content.read(MAX_PAYLOAD_BYTES + 1)
        except TimeoutError:
            raise web.HTTPRequestTimeout(text="the body took too long") from None
        if len(raw) > MAX_PAYLOAD_BYTES:
            raise web.HTTPRequestEntityTooLarge(max_size=MAX_PAYLOAD_BYTES,
                                                actual_size=len(raw))
        try:
            text = raw.decode("utf-8")
            if json_depth(text) > MAX_JSON_DEPTH:
                raise ValueError(f"JSON nested deeper than {MAX_JSON_DEPTH}")
            body = json.loads(text)
            robot, mass, com, inertia = _payload_fields(body)
            values = self.source.put_payload(robot, mass, com, inertia)
        except (ValueError, TypeError, KeyError, RecursionError) as exc:
            return web.json_response({"ok": False, "error": str(exc)[:200]}, status=400)
        except AppellError as exc:
            return web.json_response({"ok": False, "error": str(exc)[:300]}, status=422)
        return web.json_response({"ok": True, "parameters": values})

    async def _socket(self, request):
        from aiohttp import web
        if not origin_allowed(request.headers.get("Origin"), request.host):
            self.refused += 1
            log.info("view: refused a WebSocket from a page elsewhere")
            raise web.HTTPForbidden(text="the view's own page only")
        client = request.remote
        for gone in [ws for ws in self.sockets if ws.closed]:   # closed, not yet reaped
            self.sockets.pop(gone, None)
        if len(self.sockets) >= MAX_VIEWERS or sum(
                1 for c in self.sockets.values() if c == client) >= VIEWERS_PER_CLIENT:
            raise web.HTTPServiceUnavailable(
                text=f"at most {VIEWERS_PER_CLIENT} views from one client, {MAX_VIEWERS} in all")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=4096)
        await ws.prepare(request)
        # first what the page did not see: each robot's recent trail (the frames follow)
        try:
            await ws.send_str(json.dumps(self.hello(), separators=(",", ":"),
                                         allow_nan=False))
        except (ConnectionError, RuntimeError):             # it went away already
            return ws
        self.sockets[ws] = client
        try:
            async for _ in ws:               # the page sends nothing that matters
                pass
        finally:
            self.sockets.pop(ws, None)
        return ws

    def hello(self) -> dict:
        """A new viewer's first message: the robots' trails so far (``null`` between
        two pieces: a jump), and how the page extends them from the frames."""
        return {"trails": [t.points() for t in self.trails], "trail_points": TRAIL_POINTS,
                "trail_step": TRAIL_STEP, "trail_break": TRAIL_BREAK}

    def _record(self) -> None:
        poses = self.source.poses() if hasattr(self.source, "poses") else []
        while len(self.trails) < len(poses):
            self.trails.append(Trail())
        for trail, (x, y) in zip(self.trails, poses):
            trail.add(x, y)

    async def _broadcast(self) -> None:
        loop = asyncio.get_running_loop()
        clock = getattr(self.source, "clock", None)
        while True:
            if clock is None:
                await asyncio.sleep(FRAME_PERIOD)
            else:       # halfway between two SIPs, so that a frame never delays one
                now = clock()
                await asyncio.sleep((math.floor(now / FRAME_PERIOD) + 1.5) * FRAME_PERIOD - now)
            if hasattr(self.source, "watched"):
                self.source.watched(bool(self.sockets))
            try:
                self._record()                   # watched or not: a new viewer gets it
                if not self.sockets:
                    continue
                # strict JSON: a non-finite number would stop the page's parser
                text = json.dumps(self.source.frame(loop), separators=(",", ":"),
                                  allow_nan=False)
            except Exception:                    # one frame lost, not every frame after it
                self.frame_errors += 1
                if self.frame_errors == 1:       # once: ten a second would flood the log
                    log.exception("view: a frame could not be built")
                continue
            self.frames += 1
            for ws in list(self.sockets):
                if not ws.closed:
                    try:
                        await ws.send_str(text)
                    except (ConnectionError, RuntimeError):     # it went away meanwhile
                        self.sockets.pop(ws, None)


class Trail:
    """A robot's recent path: a point each time it has moved TRAIL_STEP, the last
    TRAIL_POINTS of them; a jump of TRAIL_BREAK or more (the robot was put elsewhere)
    starts a new piece (``None`` between the pieces)."""

    def __init__(self, size: int = TRAIL_POINTS):
        from collections import deque
        self.kept: deque = deque(maxlen=size)
        self.last = None

    def add(self, x: float, y: float) -> None:
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        if self.last is not None:
            step = math.hypot(x - self.last[0], y - self.last[1])
            if step < TRAIL_STEP:
                return
            if step >= TRAIL_BREAK:
                self.kept.append(None)
        self.last = (x, y)
        self.kept.append((round(x, 3), round(y, 3)))

    def points(self) -> list:
        out = list(self.kept)
        while out and out[0] is None:
            out.pop(0)
        return [None if p is None else list(p) for p in out]
