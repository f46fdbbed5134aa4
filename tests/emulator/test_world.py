"""The emulated world without the network: maps, ray geometry, sonar and collisions."""
from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

import appell
from appell.emulator import geometry as G
from appell.emulator.maps import SHIPPED, load_map, parse_map
from appell.emulator.sonar import SonarRing
from appell.emulator.world import World
from appell.errors import AppellError
from appell.robots.aria import emulator_of

WALL_AHEAD = "2D-Map\nCairn: RobotHome 0 0 0 \"\" ICON \"Start\"\nLINES\n1000 -2000 1000 2000\n"


def amigo_sonar(**changes):
    return replace(emulator_of(appell.load_robot("amigobot")).sonar, **changes)


# -- maps ------------------------------------------------------------------------------------
def test_a_map_in_si_with_its_start_pose():
    m = parse_map("2D-Map\nResolution: 50\nNumLines: 99\n"
                  'Cairn: Goal 100 200 0 "" ICON "g"\n'
                  'Cairn: RobotHome 1500 -250 90 "" ICON "Home base"\n'
                  'Cairn: ForbiddenLine 0 0 0 "" ICON "" -10 -20 30 40\n'
                  "LINES\n0 0 1000 0\n\n-5 7 8 -9\nDATA\n3 4\nSICK_DATA\n1 1\n", "m.map")
    np.testing.assert_array_equal(m.lines, [[0, 0, 1, 0], [-0.005, 0.007, 0.008, -0.009]])
    np.testing.assert_array_equal(m.points, [[0.003, 0.004]])      # SICK_DATA is not walls
    assert m.resolution == 0.05
    assert m.starts() == [(1.5, -0.25, pytest.approx(math.pi / 2))]
    forbidden = next(c for c in m.cairns if c.kind == "ForbiddenLine")
    assert forbidden.points == (-0.01, -0.02, 0.03, 0.04) and forbidden.label == ""
    assert next(c for c in m.cairns if c.kind == "RobotHome").label == "Home base"


def test_without_a_robot_home_a_dock_then_the_origin():
    dock = parse_map('2D-Map\nCairn: Dock 1000 0 180 "" ICON "d"\nLINES\n')
    assert dock.starts() == [(1.0, 0.0, pytest.approx(math.pi))]
    assert parse_map("2D-Map\n").starts() == [(0.0, 0.0, 0.0)]


@pytest.mark.parametrize("text, problem", [
    ("", "line 1: not an ARIA map: an ARIA map starts with a line '2D-Map'"),
    ("3D-Map\n", "line 1: not an ARIA map: an ARIA map starts with a line '2D-Map'"),
    ("2D-Map\nLINES\n0 0 1000\n", "line 3: a line is 4 integers (mm), got 3 fields"),
    ("2D-Map\nLINES\n0 0 1000 1e3\n", "line 3: '1e3' is not an integer"),
    ("2D-Map\nDATA\n0 99999999999\n", "line 3: '99999999999' is not an integer"),
    ("2D-Map\nDATA\n0 20000000\n", "line 3: 20000000 mm is beyond the 10 km"),
    ("2D-Map\nnot a header\n", "line 2: not a 'Keyword: values' header line, nor LINES"),
    ('2D-Map\nCairn: RobotHome 0 0\n', "line 2: a Cairn needs at least"),
    ('2D-Map\nCairn: RobotHome 0 nan 0 "" ICON "x"\n', "line 2: the Cairn's y 'nan'"),
    ('2D-Map\nCairn: RobotHome 0 0 0 "" ICON "unclosed\n', "line 2: a Cairn that cannot be"),
    ('2D-Map\nCairn: $(rm) 0 0 0 "" ICON "x"\n', "line 2: '$(rm)' is not a Cairn type"),
    ("2D-Map\nResolution: 0\n", "line 2: the resolution must be a positive number"),
    ("2D-Map\n" + "x" * 5000 + "\n", "line 2: longer than 4096 characters"),
])
def test_a_malformed_map_is_one_clear_error(tmp_path, text, problem):
    file = tmp_path / "bad.map"
    file.write_text(text)
    with pytest.raises(AppellError) as info:
        load_map(file)
    assert str(info.value).startswith(f"{file}: ") and problem in str(info.value)
    assert "\n" not in str(info.value)


def test_a_map_that_is_not_a_regular_file_is_refused(tmp_path):
    fifo = tmp_path / "fifo.map"
    os.mkfifo(fifo)
    with pytest.raises(AppellError, match="FIFO"):
        load_map(fifo)                    # and does not block


@pytest.mark.parametrize("name", SHIPPED)
def test_the_shipped_maps_load_and_their_start_is_clear(name):
    m = load_map(name)
    assert len(m.lines) >= 4
    world = World("amigobot", 1, world_map=m)
    assert world._touching() == []        # the robot stands free at RobotHome
    assert world.true_pose(0) == m.starts()[0]


# -- geometry --------------------------------------------------------------------------------
def test_rays_meet_segments_and_circles_where_the_algebra_says():
    walls = np.array([[1.0, -1, 1.0, 1], [3.0, -1, 3.0, 1], [0, 2, 5, 2]])
    a = math.radians(30)
    rays = np.array([[1.0, 0.0], [math.cos(a), math.sin(a)], [-1.0, 0.0]])
    t = G.ray_segment_hits(np.zeros(2), rays, walls)
    np.testing.assert_allclose(t[0], [1.0, 3.0, np.inf])
    np.testing.assert_allclose(t[1], [1 / math.cos(a), np.inf, 2 / math.sin(a)])
    assert np.all(np.isinf(t[2]))
    c = G.ray_circle_hits(np.zeros(2), rays[:1], np.array([[2.0, 0.05], [2.0, 0.5]]), 0.1)
    np.testing.assert_allclose(c, [[2.0 - math.sqrt(0.01 - 0.0025), np.inf]])


def test_an_outline_touches_what_crosses_or_lies_inside_it():
    square = np.array([[1.0, 1], [-1, 1], [-1, -1], [1, -1]])
    assert G.polygon_touches(square, np.array([[0.5, 0, 3, 0]]))          # crosses an edge
    assert G.polygon_touches(square, np.array([[0.1, 0.1, 0.2, 0.2]]))    # inside
    assert not G.polygon_touches(square, np.array([[1.01, -5, 1.01, 5]]))
    assert G.polygon_touches(square, np.zeros((0, 4)), np.array([[1.05, 0.0]]), 0.1)
    assert not G.polygon_touches(square, np.zeros((0, 4)), np.array([[1.2, 0.0]]), 0.1)


# -- sonar -----------------------------------------------------------------------------------
def test_sonar_ranges_facing_a_wall_are_the_exact_distances():
    """AmigoBot at the origin facing a wall 1 m ahead: the axis model reads the distance
    along each axis; the beam model reads the head-on distance where the wall's nearest
    point is in the cone, and nothing (max range) where the wall is too oblique."""
    m = parse_map(WALL_AHEAD)
    units = amigo_sonar().units
    axis = SonarRing(amigo_sonar(model="axis", noise=0.0))
    beam = SonarRing(amigo_sonar(model="beam", noise=0.0))
    for n, (x, y, h) in enumerate(units):
        expected = (1 - x) / math.cos(h) if math.cos(h) > 0 else 4.335
        got = axis.reading(n, (0, 0, 0), m.lines, m.points, 0.01)
        assert got == pytest.approx(min(expected, 4.335), abs=1e-12), n
    head_on = [beam.reading(n, (0, 0, 0), m.lines, m.points, 0.01) for n in range(8)]
    assert head_on[2] == head_on[3] == pytest.approx(1 - 0.144, abs=1e-12)
    assert head_on[1] == head_on[4] == 4.335        # 41 degrees: beyond the specular limit


def _oblique_wall(distance: float):
    """A wall along the x axis at y = distance, which a robot at the origin heading 14
    degrees left closes on at 14 degrees (ARIA's wander meets walls so)."""
    return parse_map("2D-Map\nLINES\n"
                     f"-20000 {distance * 1000:.0f} 20000 {distance * 1000:.0f}\n")


def test_the_echo_model_hears_an_oblique_wall_near_and_not_far():
    """The front-left transducer (15 degrees) of an AmigoBot heading 14 degrees towards a
    wall meets it at 29 degrees; its cone's most normal ray (44 degrees) at incidence 46.
    No mirror-like echo comes back (beam: nothing).  The diffuse echo of that ray, heard
    to max_range sqrt(diffuse cos 46) = 0.80 m for AmigoBot's 4.335 m, comes from 0.46 m
    away when the wall is 0.5 m off, and from 3.5 m (unheard) when it is 2.5 m off."""
    pose = (0.0, 0.0, math.radians(14))
    spec = amigo_sonar(noise=0.0)
    x, y, h = spec.units[2]
    assert math.degrees(h) == pytest.approx(15)
    heard = spec.max_range * math.sqrt(spec.diffuse * math.cos(math.radians(46)))
    for distance, expect_heard in ((0.5, True), (2.5, False)):
        m = _oblique_wall(distance)
        echo = SonarRing(replace(spec, model="echo")).reading(2, pose, m.lines, m.points, 0.01)
        beam = SonarRing(replace(spec, model="beam")).reading(2, pose, m.lines, m.points, 0.01)
        # how far the transducer's 44-degree ray runs to the wall
        oy = x * math.sin(pose[2]) + y * math.cos(pose[2])
        along = (distance - oy) / math.sin(math.radians(44))
        assert beam == spec.max_range
        if expect_heard:
            assert along < heard
            # the nearest heard ray is the most normal one within 1 degree (15 rays)
            assert echo == pytest.approx(along, rel=0.03)
        else:
            assert along > heard and echo == spec.max_range


def test_sonar_fires_in_turn_and_is_reproducible():
    m = parse_map(WALL_AHEAD)
    rings = [SonarRing(amigo_sonar(), seed=7) for _ in range(2)]
    for ring in rings:
        ring.update(0.1999, (0, 0, 0), m.lines, m.points, 0.01)
    a, b = (ring.take() for ring in rings)
    assert [n for n, _ in a] == [0, 1, 2, 3, 4]     # one every 40 ms from t = 0
    assert a == b                                   # the same seed, the same noise
    assert a[2][1] != pytest.approx(0.856, abs=1e-9)     # noise there
    assert a[2][1] == pytest.approx(0.856, abs=0.005)
    other = SonarRing(amigo_sonar(), seed=8)
    other.update(0.1999, (0, 0, 0), m.lines, m.points, 0.01)
    assert other.take() != a
    ring = rings[0]
    ring.enable(False, 0.2)
    ring.update(1.0, (0, 0, 0), m.lines, m.points, 0.01)
    assert ring.take() == []


# -- collisions ------------------------------------------------------------------------------
@pytest.mark.parametrize("speed", [0.2, 0.75])
def test_a_robot_driven_into_a_wall_stops_at_it_and_stalls(speed):
    world = World("amigobot", 1, world_map=parse_map(WALL_AHEAD))
    fw = world.robots[0].firmware
    fw.set_velocity(speed)
    for _ in range(8000):
        fw.touch(world.time)
        world.step()
    x, y, _ = world.true_pose(0)
    front = world.outline[:, 0].max()
    assert 1.0 - 0.002 < x + front < 1.0            # at the wall, never through it
    assert world.robots[0].collisions > 100 and fw.stall == [True, True]
    fw.set_velocity(-0.2)            # backing off works (once the set point has come down)
    for _ in range(3000):
        fw.touch(world.time)
        world.step()
    assert world.true_pose(0)[0] < x - 0.05 and fw.stall == [False, False]


def test_robots_collide_with_each_other():
    world = World("amigobot", 2)
    world.set_pose(1, 1.0, 0.0, math.pi)             # face to face, 1 m apart
    for r in world.robots:
        r.firmware.set_velocity(0.3)
    for _ in range(5000):
        for r in world.robots:
            r.firmware.touch(world.time)
        world.step()
    gap = world.true_pose(1)[0] - world.true_pose(0)[0]
    front, rear = world.outline[:, 0].max(), world.outline[:, 0].min()
    assert 2 * front - 0.003 < gap < 2 * front + 0.01 and rear < 0
    assert all(r.collisions > 0 for r in world.robots)


# -- a sensing client wanders ----------------------------------------------------------------
def _wander(world, seconds: float, sonar_on: bool = True):
    """The test client's AvoidFront on the emulated sonar, at ARIA's 100 ms cycle: the
    robot's collisions and its x every 0.1 s."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    import aria_client as A
    robot = world.robots[0]
    robot.sonar.enable(sonar_on, world.time)
    brain, fw = A.AvoidFront(), robot.firmware
    xs = []
    for _ in range(int(seconds / 0.1)):
        xs.append(world.true_pose(0)[0])
        brain.update({n: round(r * 1000) for n, r in robot.sonar.take()})
        vel, rvel = brain.command()
        fw.set_velocity(vel / 1000)
        fw.set_rot_velocity(math.radians(rvel))
        fw.touch(world.time)
        for _ in range(100):
            world.step()
    return robot.collisions, np.array(xs)


@pytest.mark.slow
@pytest.mark.parametrize("model", ["echo", "beam", "axis"])
def test_a_wandering_client_stays_off_the_corridor_walls_for_two_minutes(model):
    world = World("amigobot", 1, world_map=load_map("corridor"))
    world.robots[0].sonar = SonarRing(amigo_sonar(model=model), seed=3)
    collisions, xs = _wander(world, 120.0)
    assert collisions == 0
    # it went to both ends of the corridor (walls at x = -1 and 19 m) and back
    assert xs.max() > 17.5 and xs.min() < 0.5
    assert np.sum(np.abs(np.diff(xs))) > 25


@pytest.mark.slow
@pytest.mark.parametrize("name", ["office", "obstacles"])
def test_with_the_default_sonar_the_wandering_client_stays_off_every_wall(name):
    world = World("amigobot", 1, world_map=load_map(name))      # the echo model
    assert world.robots[0].sonar.spec.model == "echo"
    collisions, xs = _wander(world, 120.0)
    assert collisions == 0
    assert world.robots[0].odometry.x != 0 and np.sum(np.abs(np.diff(xs))) > 5


def test_with_its_sonar_off_the_wandering_client_hits_a_wall():
    world = World("amigobot", 1, world_map=load_map("corridor"))
    assert _wander(world, 60.0, sonar_on=False)[0] > 0
    assert world.robots[0].firmware.stall == [True, True]


@pytest.mark.parametrize("wall_mm", [4100, 4200, 4300])
def test_a_fast_robot_does_not_slip_through_a_wall_between_two_looks(tmp_path, wall_mm):
    """The walls near a robot are looked up every 0.1 s; the margin of that look comes
    from the robot's top speed, so a robot file that allows 6 m/s stops at the wall too
    (a fixed 0.25 m margin let it 0.09-0.29 m into these walls)."""
    from importlib import resources
    text = (resources.files("appell.robots") / "data" / "amigobot.toml").read_text()
    text = text.replace("max_speed = 0.75          # m/s: MobileSim's amigo-sh model",
                        "max_speed = 6.0 #", 1)
    text = text.replace("max_speed = 0.75           # m/s: MobileSim's AmigoBot model",
                        "max_speed = 6.0\ntop_speed = 6.0\n#", 1)
    text = text.replace("acceleration = 0.3         # m/s^2", "acceleration = 6.0 #", 1)
    text = text.replace("max_wheel_torque = 0.3", "max_wheel_torque = 5.0", 1)
    robot = tmp_path / "fast.toml"
    robot.write_text(text)
    world = World(robot, 1, world_map=parse_map(f"2D-Map\nLINES\n{wall_mm} -2000 {wall_mm} 2000\n"))
    assert world.emulator.top_speed == 6.0
    fw = world.robots[0].firmware
    fw.set_velocity(6.0)
    fastest = 0.0
    for _ in range(4000):
        fw.touch(world.time)
        world.step()
        fastest = max(fastest, world.side_speeds(0)[0])
    assert fastest > 5.0                              # it did go fast
    assert world.true_pose(0)[0] + world.outline[:, 0].max() < wall_mm / 1000
    assert world.robots[0].collisions > 0
