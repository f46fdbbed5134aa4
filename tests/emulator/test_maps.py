"""Big maps: the grid's queries give what the brute force gives and examine only what is
near; repeats merged; refusals name the problem, not the file's content; memory bounded."""
from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from dataclasses import replace

import numpy as np
import pytest

import appell
from appell.emulator import geometry as G
from appell.emulator.grid import Grid
from appell.emulator.laser import Laser
from appell.emulator.maps import MAX_MAP_LINES, WorldMap, load_map, parse_map
from appell.emulator.sonar import SonarRing
from appell.emulator.world import World
from appell.errors import AppellError
from appell.robots.aria import LaserSpec, emulator_of


def random_map(rng, walls=300, points=300, span=10.0) -> WorldMap:
    """Walls of up to 3 m and points, in mm as a map holds them, over a square of ``span``."""
    a = rng.integers(-span * 500, span * 500, size=(walls, 2))
    b = a + rng.integers(-3000, 3000, size=(walls, 2))
    p = rng.integers(-span * 500, span * 500, size=(points, 2))
    text = "2D-Map\nLINES\n" + "".join(f"{x1} {y1} {x2} {y2}\n" for (x1, y1), (x2, y2)
                                         in zip(a, b))
    text += "DATA\n" + "".join(f"{x} {y}\n" for x, y in p)
    return parse_map(text, "random.map")


def far_copies(m: WorldMap, copies: int, offset: float = 1000.0) -> WorldMap:
    """The map and ``copies`` copies of it, each ``offset`` m further along x."""
    shift = offset * np.arange(copies + 1)
    lines = np.concatenate([m.lines + [s, 0, s, 0] for s in shift])
    points = np.concatenate([m.points + [s, 0] for s in shift])
    return WorldMap(m.file, lines, points, m.cairns, m.resolution)


def rows(a) -> set:
    return {tuple(r) for r in np.asarray(a).tolist()}


@pytest.fixture(scope="module")
def amigobot():
    return World("amigobot", 1)


def world_in(base: World, m: WorldMap, count: int = 1) -> World:
    return World("amigobot", count, model=base.model, compiled=base.compiled, world_map=m)


# -- the grid against the brute force ----------------------------------------------------------
@pytest.mark.parametrize("seed", range(4))
def test_the_grid_finds_exactly_the_walls_and_points_the_brute_force_finds(seed):
    rng = np.random.default_rng(seed)
    m = random_map(rng)
    grid = Grid(m.lines, m.points)
    for _ in range(60):
        center = rng.uniform(-7, 7, 2)
        reach = rng.choice([0.05, 0.3, 1.0, 2.5, 6.0, 40.0])
        expected = G.near(m.lines, center, reach)
        got = G.near(grid.segments_near(center, reach), center, reach)
        assert len(got) == len(expected) and rows(got) == rows(expected)
        near_points = m.points[np.hypot(*(m.points - center).T) <= reach]
        candidates = grid.points_near(center, reach)
        assert rows(candidates[np.hypot(*(candidates - center).T) <= reach]) == rows(near_points)
        assert len(grid.segments_near(center, reach)) <= len(m.lines)


def test_the_grid_of_no_place_or_any_reach():
    m = random_map(np.random.default_rng(9), 50, 50)
    grid = Grid(m.lines, m.points)
    assert len(grid.segments_near((math.nan, 0.0), 1.0)) == 0      # a diverged robot
    assert rows(grid.segments_near((0.0, 0.0), math.inf)) == rows(m.lines)
    assert len(grid.points_near((1e6, 1e6), 5.0)) == 0              # far off the map
    # a reach far beyond the map: the occupied cells, not a square of 10^12 cells
    assert rows(grid.points_near((0.0, 0.0), 1e6)) == rows(m.points)
    empty = Grid(np.zeros((0, 4)), np.zeros((0, 2)))
    assert empty.segments_near((0.0, 0.0), 5.0).shape == (0, 4)


@pytest.mark.parametrize("model", ["axis", "beam"])
def test_sonar_and_laser_through_the_world_read_what_they_read_against_the_whole_map(
        amigobot, model):
    rng = np.random.default_rng(3)
    m = random_map(rng, walls=200, points=200)
    world = world_in(amigobot, m, 2)              # another robot's outline is seen too
    spec = replace(emulator_of(appell.load_robot("amigobot")).sonar, model=model, noise=0.0)
    ring = SonarRing(spec)
    laser = Laser(LaserSpec(x=0.05, noise=0.0, max_range=8.0))
    angles = np.radians(np.arange(-90, 91))
    r = world.point_radius
    for _ in range(25):
        for i in (0, 1):
            world.set_pose(i, *rng.uniform(-4, 4, 2), rng.uniform(-math.pi, math.pi))
        pose = world.true_pose(0)
        others = world._robot_edges()[1]
        everything = np.concatenate([m.lines, others])
        for unit in range(len(spec.units)):
            assert ring.reading(unit, pose, world.walls_for(0, spec.max_range),
                                world.points_for(0, spec.max_range + r), r) == \
                ring.reading(unit, pose, everything, m.points, r)
        np.testing.assert_array_equal(
            laser.scan(pose, angles, world.walls_for(0, 8.0), world.points_for(0, 8.0 + r), r),
            laser.scan(pose, angles, everything, m.points, r))


def test_collisions_through_the_grid_are_the_brute_force_ones(amigobot):
    rng = np.random.default_rng(5)
    m = random_map(rng, walls=150, points=400)
    world = world_in(amigobot, m)
    outcomes = []
    for _ in range(300):
        pose = (*rng.uniform(-5, 5, 2), rng.uniform(-math.pi, math.pi))
        world.set_pose(0, *pose)
        brute = G.polygon_touches(G.placed(world.outline, pose), m.lines, m.points,
                                  world.point_radius)
        assert (world._touching() == [0]) == brute, pose
        outcomes.append(brute)
    assert 20 < sum(outcomes) < 280                   # both outcomes were tested


def test_what_a_query_examines_does_not_grow_with_the_map(amigobot):
    """N copies of the map 1 km apart: the candidates the robot's collision, sonar and
    laser queries examine are the same in number (a work count) as with the map alone."""
    rng = np.random.default_rng(11)
    m = random_map(rng, walls=100, points=100)
    counts = []
    for copies in (0, 30):
        world = world_in(amigobot, far_copies(m, copies))
        world.set_pose(0, 0.3, -0.2, 0.4)
        world.grid.examined = 0
        world._touching()
        world.walls_for(0, 4.335)
        world.points_for(0, 32.0)
        counts.append(world.grid.examined)
        assert len(world.map.lines) == (copies + 1) * len(m.lines)
    assert counts[0] == counts[1] > 0


# -- repeats -------------------------------------------------------------------------------------
def test_repeated_points_and_walls_are_merged_and_zero_length_walls_dropped():
    m = parse_map("2D-Map\nLINES\n0 0 1000 0\n1000 0 0 0\n0 0 1000 0\n5 5 5 5\n0 0 0 1000\n"
                  "DATA\n" + "200 0\n" * 20000 + "300 0\n200 0\n")
    np.testing.assert_array_equal(m.lines, [[0, 0, 1, 0], [0, 0, 0, 1]])
    np.testing.assert_array_equal(m.points, [[0.2, 0], [0.3, 0]])


# -- refusals name the problem, not the content --------------------------------------------------
PASSWD = "root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n"


@pytest.mark.parametrize("text, problem", [
    (PASSWD, "line 1: not an ARIA map"),
    ("2D-Map\n" + PASSWD.replace(":", " "), "line 2: not a 'Keyword: values' header line"),
    ("2D-Map\nLINES\n" + PASSWD, "line 3: a line is 4 integers (mm), got 1 fields"),
])
def test_a_refusal_quotes_nothing_of_a_file_that_is_not_a_map(tmp_path, text, problem):
    file = tmp_path / "passwd"
    file.write_text(text)
    with pytest.raises(AppellError) as info:
        load_map(file)
    message = str(info.value).removeprefix(f"{file}: ")
    assert problem in message
    for word in ("root", "bash", "daemon", "nologin", "sbin"):
        assert word not in message


def test_an_offending_field_of_a_map_is_quoted_short_and_escaped(tmp_path):
    file = tmp_path / "m.map"
    file.write_text("2D-Map\nDATA\n1 \x1b[31m" + "9" * 100 + "\n")
    message = str(pytest.raises(AppellError, load_map, file).value)
    assert "\x1b" not in message and "9" * 21 not in message and "line 3" in message


# -- memory ------------------------------------------------------------------------------------
def peak_mb(code: str) -> tuple[float, str]:
    """Peak resident memory (MB) of a fresh Python running ``code``, and what it printed."""
    run = subprocess.run([sys.executable, "-c", textwrap.dedent(code) + textwrap.dedent("""
        # VmHWM is this process's own peak: ru_maxrss would carry over the peak of the
        # (large) pytest process that spawned it.
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                print(int(line.split()[1]) / 1024)
        """)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    *out, peak = run.stdout.strip().splitlines()
    return float(peak), "\n".join(out)


def test_a_64_mib_map_of_blank_lines_is_refused_in_little_memory(tmp_path):
    """(The whole-text reader peaked at 1.9 GB on it.)"""
    file = tmp_path / "blank.map"
    with open(file, "wb") as f:
        f.write(b"2D-Map\n")
        f.write(b"\n" * ((64 << 20) - 7))
    peak, out = peak_mb(f"""
        from appell.emulator.maps import load_map
        from appell.errors import AppellError
        try:
            load_map({str(file)!r})
        except AppellError as exc:
            print(exc)
        """)
    assert out == (f"{file}: line {MAX_MAP_LINES + 1}: more than {MAX_MAP_LINES} lines (a map "
                   "holds at most 1000000 walls, 2000000 points and 100000 Cairns)")
    assert peak < 300, peak


def test_a_map_of_many_points_is_kept_in_arrays_not_lists(tmp_path):
    """About 500 000 distinct points (8 MB of text): the peak stays far below what the
    text, its lines and a Python list per row take (150 MB more with such a reader)."""
    file = tmp_path / "points.map"
    points = np.unique(np.random.default_rng(0).integers(-5_000_000, 5_000_000,
                                                         (500_000, 2)), axis=0)
    with open(file, "w") as f:
        f.write("2D-Map\nDATA\n")
        np.savetxt(f, points, fmt="%d")
    base, _ = peak_mb("import numpy, appell.emulator.maps")
    peak, out = peak_mb(f"""
        from appell.emulator.maps import load_map
        print(len(load_map({str(file)!r}).points))
        """)
    assert out == str(len(points))
    assert peak - base < 100, (base, peak)


def test_distances_from_points_to_segments_are_those_of_the_closest_points():
    rng = np.random.default_rng(2)
    segments = np.concatenate([rng.uniform(-2, 2, (30, 4)), [[0.5, 0.5, 0.5, 0.5]]])
    points = rng.uniform(-3, 3, (20, 2))
    d = G.distances(points, segments)
    for p, row in zip(points, d):
        np.testing.assert_allclose(row, np.hypot(*(G.closest_points(p, segments) - p).T),
                                   rtol=1e-12, atol=1e-15)


def test_a_big_map_read_in_blocks_is_the_map_read_line_by_line(tmp_path):
    """Rows apart by other white space than spaces and tabs, blank lines and a section
    that is skipped take the line-by-line reading inside a block; the map is the same."""
    rng = np.random.default_rng(4)
    walls, points = rng.integers(-9999, 9999, (30_000, 4)), rng.integers(-9999, 9999, (50_000, 2))
    plain = ("2D-Map\nLINES\n" + "".join(f"{a} {b}\t{c}  {d}\n" for a, b, c, d in walls)
             + "DATA\n" + "".join(f" {x} {y}\n" for x, y in points))
    odd = plain.replace("\nDATA\n", "\nSICK_DATA\n1 2\n\nDATA\n").replace(
        f"\n {points[40_000][0]} ", f"\n\n{points[40_000][0]}\u00a0", 1)
    _, first = np.unique(points, axis=0, return_index=True)
    distinct = points[np.sort(first)]                 # the first of each, in order
    assert "\u00a0" in odd and "SICK_DATA" in odd
    for text in (plain, odd):
        file = tmp_path / "m.map"
        file.write_text(text)
        m = load_map(file)
        np.testing.assert_array_equal(m.lines, walls / 1000)
        np.testing.assert_array_equal(m.points, distinct / 1000)


def test_a_bad_row_deep_in_a_block_is_named_by_its_line(tmp_path):
    file = tmp_path / "m.map"
    rows = [f"{k} {k}" for k in range(60_000)]
    rows[45_000] = "1 2 3"
    file.write_text("2D-Map\nDATA\n" + "\n".join(rows) + "\n")
    with pytest.raises(AppellError, match=r"m.map: line 45003: a point is 2 integers \(mm\), "
                                          r"got 3 fields"):
        load_map(file)
    rows[45_000] = "1 20000000"
    file.write_text("2D-Map\nDATA\n" + "\n".join(rows) + "\n")
    with pytest.raises(AppellError, match=r"line 45003: 20000000 mm is beyond the 10 km"):
        load_map(file)


def test_the_bounded_reader_names_a_bad_byte_or_a_long_line_by_its_line(tmp_path):
    from appell.files import CHUNK
    file = tmp_path / "m.map"
    file.write_bytes(b"2D-Map\r\nDATA\r\n1 2\r\n3 \xff4\r\n")
    with pytest.raises(AppellError,
                       match=r"m.map: line 4, column 3: not UTF-8 text \(byte 0xff\)"):
        load_map(file)
    file.write_bytes(b"2D-Map\r\nDATA\r\n1 2\r\n")                 # CR LF: the same map
    np.testing.assert_array_equal(load_map(file).points, [[0.001, 0.002]])
    # a line that runs across the first block of bytes read
    file.write_bytes(b"2D-Map\nDATA\n" + b"1 2\n" * (CHUNK // 4 - 10) + b" " * 5000 + b"1 2\n")
    with pytest.raises(AppellError, match=rf"line {CHUNK // 4 - 7}: longer than 4096 characters"):
        load_map(file)
