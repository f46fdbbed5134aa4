"""The emulator in this process on a simulated clock, for the tests that time things.

:class:`SimulatedEmulator` has the face of ``aria_client.EmulatorProcess`` (``host``,
``ports``, ``client()``, ``stop()``) but runs :class:`appell.emulator.server.Emulator`
on a :class:`appell.emulator.clock.SimulatedClock`: its physics, SIPs and timeouts go by
virtual time, which runs only while a test waits (``client.sips_for``, ``clock.sleep``)
and stops the moment a packet the test waits for arrives.  What the test sees then
depends on the commands and their order, not on how busy the machine is.

``costs``: the virtual time a unit of the emulator's work takes (``step``: a physics
step of the world, or ``"cpu"``: the CPU time the step took, which a busy machine
barely changes, unlike its wall time; ``byte``: a byte a connection's parser is fed; ``packet``: a packet
handled; ``test``: a ray-obstacle test of a laser scan), charged while the work is done; with none, work is free (the emulator
never falls behind).  A test of a bound on the work an input causes charges that work,
so that a loop that let one input hold the others up shows as late SIPs in virtual time
on any machine.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import aria_client as A  # noqa: E402

from appell.emulator import server as S  # noqa: E402
from appell.emulator.clock import SimulatedClock  # noqa: E402


def _costs() -> dict:
    """The running loop's costs (none for any loop but a costly SimulatedEmulator's)."""
    import asyncio
    try:
        return getattr(asyncio.get_running_loop(), "costs", {})
    except RuntimeError:
        return {}


def _charging(fn, unit, amount):
    """``fn`` that charges the running loop ``amount(*args)`` units of ``unit``."""
    def charged(*args, **kw):
        costs = _costs()
        if unit in costs:
            import asyncio
            asyncio.get_running_loop().charge(costs[unit] * amount(*args, **kw))
        return fn(*args, **kw)
    return charged


# once per process; inert where the loop has no costs
if not getattr(S.P.Parser.feed, "charged", False):
    S.P.Parser.feed = _charging(S.P.Parser.feed, "byte", lambda self, data, now: len(data))
    S.P.Parser.feed.charged = True
    S.nearest_hits = _charging(
        S.nearest_hits, "test",
        lambda origin, rays, walls, points, radius: len(rays) * (len(walls) + len(points) + 1))


class SimulatedEmulator:
    """``robots`` of ``robot`` on successive free ports of 127.0.0.1, on virtual time."""

    def __init__(self, robot="amigobot", robots: int = 1, costs: dict | None = None, **kw):
        """``kw``: :class:`~appell.emulator.server.Emulator`'s (``world_map`` may be a
        map's file or name, ``log_path`` a run log)."""
        if isinstance(kw.get("world_map"), (str, Path)):
            from appell.emulator.maps import load_map
            kw["world_map"] = load_map(kw["world_map"])
        self.clock = SimulatedClock()
        self.emulator = S.Emulator(robot, robots, "127.0.0.1", 0, **kw)
        self.costs = dict(costs or {})
        if self.costs:
            self._charge_costs()
        try:
            self.clock.run(self.emulator.start())
        except BaseException:
            self.clock.close()
            raise
        self.host, self.ports = "127.0.0.1", self.emulator.ports
        self.port, self.count = self.ports[0], len(self.ports)
        self.robot_name = self.emulator.world.spec.name

    def _charge_costs(self) -> None:
        loop, costs = self.clock.loop, self.costs
        loop.costs = costs                 # read by the wrappers below, for this loop only
        if "step" in costs:
            world = self.emulator.world
            step = world.step

            def costly_step(*args, **kw):
                if costs["step"] != "cpu":
                    loop.charge(costs["step"])
                    return step(*args, **kw)
                began = time.thread_time()
                try:
                    return step(*args, **kw)
                finally:
                    loop.charge(time.thread_time() - began)
            world.step = costly_step
        if "packet" in costs:
            handle = self.emulator._packet

            def costly_packet(*args, **kw):
                loop.charge(costs["packet"])
                return handle(*args, **kw)
            self.emulator._packet = costly_packet

    def client(self, robot: int = 0, **kw) -> A.AriaClient:
        return A.AriaClient(self.host, self.ports[robot], clock=self.clock, **kw)

    def now(self) -> float:
        return self.clock.now()

    def sleep(self, seconds: float) -> None:
        self.clock.sleep(seconds)

    def alive(self) -> bool:
        return self.clock.thread.is_alive()

    def stop(self) -> None:
        try:
            self.clock.run(self.emulator.stop())
        finally:
            self.clock.close()
