"""Where --robots N places the robots: clear of walls, points and each other, inside the
map and in sight of their start, or a clear refusal; and a robot put into a wall can get
out of it (issue 23, section 2)."""
from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from appell.emulator import geometry as G
from appell.emulator.maps import SHIPPED, load_map, parse_map
from appell.emulator.world import World
from appell.errors import AppellError


def _clear_of_the_whole_map(world, pose) -> bool:
    """Every wall and point of the map, not the grid's pick of them."""
    m = world.map
    return not G.polygon_touches(G.placed(world.outline, pose), m.lines, m.points,
                                 m.resolution / 2)


@pytest.mark.parametrize("name", SHIPPED)
@pytest.mark.parametrize("robot,count", [("pioneer3dx", 3), ("amigobot", 10)])
def test_every_robot_starts_clear_inside_and_in_sight(name, robot, count):
    world = World(robot, count, world_map=load_map(name))
    poses = [world.start_pose(i) for i in range(count)]
    x_lo, y_lo, x_hi, y_hi = world.map.bounds()
    home = world.map.starts()[0]
    for pose in poses:
        assert _clear_of_the_whole_map(world, pose), pose
        assert x_lo <= pose[0] <= x_hi and y_lo <= pose[1] <= y_hi, pose
        sight = np.array([[home[0], home[1], pose[0], pose[1]]])
        assert pose[:2] == home[:2] or not G.segments_cross(sight, world.map.lines), pose
    for a, b in itertools.combinations(poses, 2):
        outline_a = G.edges(G.placed(world.outline, a))
        assert not G.polygon_touches(G.placed(world.outline, b), outline_a)
    # and each can drive: 0.5 s forward at 0.1 m/s, no step of it undone
    for r in world.robots:
        r.firmware.set_velocity(0.1)
    for _ in range(500):
        for r in world.robots:
            r.firmware.touch(world.time)
        world.step()
    assert all(r.collisions == 0 for r in world.robots)
    assert all(world.true_pose(i)[0] > poses[i][0] + 0.01 for i in range(count))


BOX = """2D-Map
LineMinPos: -500 -500
LineMaxPos: 500 500
NumLines: 4
Cairn: RobotHome 0 0 0 "" ICON "home"
LINES
-500 -500 500 -500
500 -500 500 500
500 500 -500 500
-500 500 -500 -500
DATA
"""


def test_a_map_without_room_is_refused_with_a_reason():
    World("amigobot", 1, world_map=parse_map(BOX, "box.map"))          # one fits
    with pytest.raises(AppellError, match=r"box.map: no room for robot \d+ of 12"):
        World("amigobot", 12, world_map=parse_map(BOX, "box.map"))


TWO_ROOMS = """2D-Map
NumLines: 5
Cairn: RobotHome 400 0 0 "" ICON "home"
LINES
-3000 -600 3000 -600
3000 -600 3000 600
3000 600 -3000 600
-3000 600 -3000 -600
600 -600 600 600
DATA
"""


def test_robots_queue_in_the_room_of_their_start():
    # the home room (x from 0.6 m west to -3 m) has room for 8 AmigoBots; behind the
    # wall at x = 0.6 m lies another room, which a robot must not be put into
    world = World("amigobot", 6, world_map=parse_map(TWO_ROOMS, "rooms.map"))
    assert all(world.start_pose(i)[0] < 0.6 for i in range(6))


def test_a_robot_put_into_a_wall_can_back_out_but_not_push_in():
    world = World("amigobot", 1, world_map=parse_map(BOX, "box.map"))
    front = world.outline[:, 0].max()
    world.set_pose(0, 0.5 - front + 0.02, 0.0, 0.0)     # its nose 2 cm into the east wall
    fw = world.robots[0].firmware
    fw.set_velocity(0.1)                                 # deeper in: undone
    for _ in range(300):
        fw.touch(world.time)
        world.step()
    x_in = world.true_pose(0)[0]
    assert x_in == pytest.approx(0.5 - front + 0.02, abs=1e-6)
    fw.set_velocity(-0.1)                                # out of it: taken
    for _ in range(2000):
        fw.touch(world.time)
        world.step()
    assert world.true_pose(0)[0] < x_in - 0.05
    assert not world.overlapping[0]
    assert _clear_of_the_whole_map(world, world.true_pose(0))


def test_robots_at_rest_cost_no_collision_tests(monkeypatch):
    world = World("pioneer3dx", 3, world_map=load_map("obstacles"))
    world.step()
    calls = []
    real = G.polygon_touches
    monkeypatch.setattr(G, "polygon_touches", lambda *a, **k: calls.append(1) or real(*a, **k))
    for _ in range(50):
        world.step()
    assert calls == []
    x1, y1, _ = world.true_pose(1)
    world.set_pose(0, x1 + 1.9 * world.reach, y1, 0.0)   # beside robot 1: circles overlap
    world.robots[0].firmware.set_velocity(0.2)
    for _ in range(50):
        world.robots[0].firmware.touch(world.time)
        world.step()
    assert calls                          # a moving robot near another is tested
    assert math.isfinite(world.true_pose(0)[0])
