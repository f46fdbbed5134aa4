"""What the live view's server sends: the odometry's origin, the trails, the sensors' rays."""
from __future__ import annotations

import asyncio
import json
import math
from dataclasses import replace
from types import SimpleNamespace

import aiohttp
import numpy as np
import pytest

from appell.emulator import geometry as G
from appell.emulator.maps import load_map
from appell.emulator.view import TRAIL_POINTS, TRAIL_STEP, Trail, View, frame
from appell.emulator.world import World


@pytest.fixture(scope="module")
def office_world():
    return World("amigobot", 1, world_map=load_map("office"))


def _drive(world, ticks, v=0.3, w=0.0):
    fw = world.robots[0].firmware
    fw.set_velocity(v)
    fw.set_rot_velocity(w)
    for _ in range(ticks):
        fw.touch(world.time)
        world.step()


def _twin(world):
    """Where the view draws the odometric pose: its origin composed with the reading."""
    timing = {"realtime_factor": 1.0, "overruns": 0, "dropped_s": 0.0}
    whole = frame(SimpleNamespace(world=world, latest_scans={}, timing=lambda: timing), None)
    assert whole["timing"] == timing                 # how the physics keeps up, as told
    r = whole["robots"][0]
    return G.compose(r["odometry_origin"], r["odometry"]), r


def test_the_odometric_pose_is_drawn_from_where_odometry_was_reset(office_world):
    world = office_world
    start = world.true_pose(0)
    world.new_session(0)                          # a client connects: odometry (0, 0, 0)
    twin, r = _twin(world)
    assert r["odometry"] == [0.0, 0.0, 0.0]
    assert r["odometry_origin"] == pytest.approx(list(start), abs=1e-4)
    assert twin == pytest.approx(start, abs=1e-4)   # not 0.25 m away at the world's origin
    _drive(world, 1500, w=0.4)                   # along an arc: the origin's heading counts
    twin, r = _twin(world)
    assert r["odometry"][0] > 0.2
    assert math.dist(twin[:2], world.true_pose(0)[:2]) < 0.01
    here = world.true_pose(0)
    world.reset_odometry(0)                       # SETO
    twin, r = _twin(world)
    assert r["odometry_origin"] == pytest.approx(list(here), abs=1e-4)
    assert twin == pytest.approx(here, abs=1e-4)
    world.set_pose(0, 2.0, 0.5, 1.0)              # SIM_SET_POSE: odometry reads the pose
    twin, r = _twin(world)
    assert r["odometry_origin"] == pytest.approx([0.0, 0.0, 0.0], abs=1e-4)
    assert twin == pytest.approx((2.0, 0.5, 1.0), abs=1e-4)
    world.reset(0)                                # SIM_RESET: the start, odometry 0
    twin, r = _twin(world)
    assert r["odometry_origin"] == pytest.approx(list(world.start_pose(0)), abs=1e-4)


def test_sonar_beams_end_at_their_reading_from_where_they_fired_not_through_walls(
        office_world):
    """A robot turning beside a wall: each beam is its transducer's reading, drawn from
    where the transducer was when it fired (the ring takes 0.6 s: from the pose now a
    stale reading would cross the wall); no echo, no beam."""
    world = office_world
    world.set_pose(0, 0.0, 1.2, 0.0)             # 0.3 m below the wall at y = 1.5
    ring = world.robots[0].sonar
    # the axis model: a reading is where the axis meets a wall (the beam model's echo may
    # come from past where the axis meets one obliquely: the specular failure, drawn so)
    ring.spec = spec = replace(ring.spec, model="axis")
    walls = world.map.lines
    crossed_now = 0
    for _ in range(40):
        _drive(world, 25, v=0.0, w=1.5)
        _, r = _twin(world)
        for n, (beam, reading) in enumerate(zip(r["sonar_beams"], r["sonar"])):
            if reading is None or reading >= spec.max_range:
                assert beam is None
                continue
            x0, y0, x1, y1 = beam
            assert math.hypot(x1 - x0, y1 - y0) == pytest.approx(reading, abs=2e-3)
            # shortened by the noise's few standard deviations: it meets no wall
            k = max(0.0, 1 - 5 * spec.noise / reading)
            seg = np.array([[x0, y0, x0 + k * (x1 - x0), y0 + k * (y1 - y0)]])
            assert not any(G.segments_cross(seg, w[None]) for w in walls), (n, beam)
            # the same reading from the pose now (what the page drew) often does
            (ox, oy), axis = world.robots[0].sonar.origin(n, world.true_pose(0))
            now = np.array([[ox, oy, ox + k * reading * math.cos(axis),
                             oy + k * reading * math.sin(axis)]])
            crossed_now += any(G.segments_cross(now, w[None]) for w in walls)
    assert crossed_now > 0            # the test's turn is fast enough to tell them apart


def test_the_trail_is_bounded_steps_and_breaks_at_a_jump():
    trail = Trail()
    trail.add(0.0, 0.0)
    trail.add(TRAIL_STEP / 2, 0.0)                # at rest (or nearly): no new point
    assert trail.points() == [[0.0, 0.0]]
    for k in range(1, 2 * TRAIL_POINTS):
        trail.add(k * 0.05, 0.0)
    points = trail.points()
    assert len(points) == TRAIL_POINTS and points[-1] == [round((2 * TRAIL_POINTS - 1) * 0.05,
                                                                 3), 0.0]
    trail.add(100.0, 100.0)                       # put elsewhere: a new piece
    assert trail.points()[-2:] == [None, [100.0, 100.0]]


class Moving:
    """A view source whose two robots move along x (robot 1 twice as fast)."""

    def __init__(self):
        self.k = 0

    def describe(self):
        return {"robot": "r", "robots": 2, "lines": []}

    def poses(self):
        self.k += 1
        return [(0.05 * self.k, 0.0), (0.1 * self.k, 1.0)]

    def frame(self, loop):
        return {"t": self.k / 10, "robots": []}


def test_a_new_viewer_gets_the_trail_from_before_it_connected():
    async def run():
        source = Moving()
        view = View(source, "127.0.0.1", 0)
        await view.start()
        try:
            for _ in range(600):                   # nobody watches meanwhile
                if source.k >= 12:
                    break
                await asyncio.sleep(0.05)
            async with aiohttp.ClientSession() as s:
                async with s.ws_connect(view.url + "ws") as ws:
                    hello = json.loads((await ws.receive(timeout=10)).data)
                    following = json.loads((await ws.receive(timeout=10)).data)
        finally:
            await view.stop()
        return hello, following
    hello, following = asyncio.run(run())
    a, b = hello["trails"]
    assert len(a) >= 12 and len(b) >= 12
    assert a[0] == [0.05, 0.0] and b[0] == [0.1, 1.0]
    assert [p[0] for p in a] == sorted(p[0] for p in a)
    assert "t" in following and "trails" not in following        # then the frames
