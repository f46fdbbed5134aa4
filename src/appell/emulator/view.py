"""The live view: a page on 127.0.0.1 that draws the emulated world as it runs.

``appell emulate --view`` serves, on the emulator's own event loop (aiohttp):

* ``/``: the page (``view/index.html``, shipped in the package: no internet needed);
* ``/world.json``: what does not move: the map's walls, points and objects, the robot's
  outline, its sonar transducers and laser, how many robots;
* ``/ws``: a WebSocket that sends the state ten times a second (:func:`frame`): each
  robot's true and odometric pose, wheel speeds and their set points, motor torques,
  stall flags, its latest sonar ranges and laser scan, and the friction-cone use
  |T| / (mu N) of each wheel, recovered from the model (what only appell has).

The friction forces are recovered in a worker thread, once a second, so the SIP clock
does not wait for them.  Frames are JSON, floats rounded to what a screen shows.
"""
from __future__ import annotations

import asyncio
import json
import math
from importlib import resources

import numpy as np

from ..errors import AppellError
from ..robots.aria import emulator_of

FRAME_PERIOD = 0.1           # s between frames
#: frames between two recoveries of the friction forces (a worker thread that holds the
#: GIL for about 2 ms with 10 robots: more often and the SIP clock feels it)
FRICTION_EVERY = 10
MAX_VIEWERS = 16


def description(spec, world_map, robots: int, wheels, sonar: bool = True,
                laser: bool = True) -> dict:
    """What the view draws and does not move (SI: m, rad): the map's walls, points and
    objects, the robot's outline, its sonar transducers and laser (``sonar``, ``laser``:
    whether the frames carry their readings), how many robots, the wheels' names."""
    from ..robots.aria import outline_of
    e, m = emulator_of(spec), world_map
    return {
        "robot": spec.name, "robots": robots, "map": m.file,
        "lines": np.round(m.lines, 4).tolist(), "points": np.round(m.points, 4).tolist(),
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
            "wheel_speeds": [_r(right), _r(left)],
            "setpoints": [_r(s) for s in fw.wheel_setpoints],
            "torques": [_r(t) for t in w.tau[i]],
            "stall": [bool(s) for s in fw.stall],
            "sonar": ([_r(r, 3) for r in sonar.latest] if sonar is not None else []),
            "laser": emulator.latest_scans.get(i, []),
            "collisions": robot.collisions,
        }
        if friction_use is not None:
            entry["friction_use"] = [_r(u, 3) for u in friction_use[i]]
        robots.append(entry)
    return {"t": _r(w.time, 3), "robots": robots}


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
        from ..contact.report import _functions
        loop.run_in_executor(None, _functions, self.emulator.world.model)

    def describe(self) -> dict:
        return {**world_description(self.emulator), "payload_control": True}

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


class View:
    """The view's web server on the running loop; ``source`` gives what it shows
    (:class:`EmulatorSource`, or a replay's)."""

    def __init__(self, source, host: str = "127.0.0.1", port: int = 8180):
        self.source, self.host, self.port = source, host, port
        self.sockets: set = set()
        self.runner = None
        self.task = None
        self.frames = 0

    async def start(self) -> None:
        from aiohttp import web
        app = web.Application()
        app.router.add_get("/", self._index)
        app.router.add_get("/world.json", self._world)
        app.router.add_get("/ws", self._socket)
        app.router.add_get("/favicon.ico", self._no_icon)
        if hasattr(self.source, "put_payload"):
            app.router.add_post("/payload", self._payload)
        self.runner = web.AppRunner(app, access_log=None)
        await self.runner.setup()
        site = web.TCPSite(self.runner, self.host, self.port)
        await site.start()
        self.port = self.runner.addresses[0][1]          # the one bound (port 0: any)
        self.task = asyncio.create_task(self._broadcast())
        if hasattr(self.source, "start"):
            self.source.start(asyncio.get_running_loop())

    async def stop(self) -> None:
        if self.task is not None:
            self.task.cancel()
            await asyncio.gather(self.task, return_exceptions=True)
        for ws in list(self.sockets):
            await ws.close()
        if self.runner is not None:
            await self.runner.cleanup()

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
        return web.json_response(self.source.describe())

    async def _payload(self, request):
        """POST /payload, JSON {"robot": i, "mass": kg, "center_of_mass": [x, y, z] m,
        "inertia": [Ixx, Iyy, Izz] kg m^2 (optional)}: the view's payload control.  Only
        JSON from the page's own origin (a page elsewhere cannot post it: the browser
        asks first and gets no CORS answer); every field checked."""
        from aiohttp import web
        origin = request.headers.get("Origin")
        if request.content_type != "application/json" or (
                origin is not None and origin != f"http://{request.host}"):
            raise web.HTTPForbidden(text="JSON from the view's own page only")
        if (request.content_length or 0) > 1024:
            raise web.HTTPRequestEntityTooLarge(max_size=1024, actual_size=request.content_length)
        try:
            body = json.loads(await request.content.read(1025))
            robot, mass, com, inertia = _payload_fields(body)
            values = self.source.put_payload(robot, mass, com, inertia)
        except (ValueError, TypeError, KeyError) as exc:
            return web.json_response({"ok": False, "error": str(exc)[:200]}, status=400)
        except AppellError as exc:
            return web.json_response({"ok": False, "error": str(exc)[:300]}, status=422)
        return web.json_response({"ok": True, "parameters": values})

    async def _socket(self, request):
        from aiohttp import web
        if len(self.sockets) >= MAX_VIEWERS:
            raise web.HTTPServiceUnavailable(text="too many viewers")
        ws = web.WebSocketResponse(heartbeat=10.0, max_msg_size=4096)
        await ws.prepare(request)
        self.sockets.add(ws)
        try:
            async for _ in ws:               # the page sends nothing that matters
                pass
        finally:
            self.sockets.discard(ws)
        return ws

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
            if not self.sockets:
                continue
            text = json.dumps(self.source.frame(loop), separators=(",", ":"))
            self.frames += 1
            for ws in list(self.sockets):
                if not ws.closed:
                    try:
                        await ws.send_str(text)
                    except (ConnectionError, RuntimeError):     # it went away meanwhile
                        self.sockets.discard(ws)
