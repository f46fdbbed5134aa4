"""What a map's size costs the emulator: reading it, building the world, a physics tick.

    python benchmarks/map_scale.py [--walls 0 10000 100000 990000] [--points 0 1990000]
                                   [--ticks 2000] [--robot pioneer3dx]

For each size, a map file is written to a temporary directory: the walls of the
shipped ``office`` map around the robot's start, and then N walls (or N points) of
random place and length (up to 2 m) spread over the 10 km square a map may span,
far from the robot in the main.  Measured: ``load_map`` (the file read and checked),
the grid built (``Grid(lines, points)``, what ``World()`` adds for a map), the mean
``World.step()`` with the sonar firing (collisions and sonar against the map) over
``--ticks`` ticks with the robot driving, and one laser scan of 181 rays (``Laser.scan`` on ``walls_for`` /
``points_for``, as the server asks it after each SIP).  The emulator's physics runs at
1 kHz, so a tick must stay well below 1 ms.  Peak memory (ru_maxrss) of the process is
printed too (the model derived once, before; each size in a forked child so the
figures do not mix).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import resource
import tempfile
import time


def write_map(path: str, walls: int, points: int, seed: int = 0) -> None:
    import numpy as np
    from importlib import resources
    office = (resources.files("appell.emulator") / "maps" / "office.map").read_text()
    rng = np.random.default_rng(seed)
    head, _, rest = office.partition("LINES\n")
    lines, _, data = rest.partition("DATA\n")
    with open(path, "w") as f:
        f.write(head + "LINES\n" + lines)
        a = rng.integers(-9_000_000, 9_000_000, size=(walls, 2))
        b = a + rng.integers(-2000, 2000, size=(walls, 2))
        np.savetxt(f, np.hstack([a, b]), fmt="%d")
        f.write("DATA\n" + data)
        np.savetxt(f, rng.integers(-9_000_000, 9_000_000, size=(points, 2)), fmt="%d")


def measure(base, walls: int, points: int, ticks: int) -> dict:
    import numpy as np
    from appell.emulator.grid import Grid
    from appell.emulator.maps import load_map
    from appell.emulator.world import World
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "big.map")
        write_map(path, walls, points)
        size = os.path.getsize(path)
        t0 = time.perf_counter()
        m = load_map(path)
        t1 = time.perf_counter()
    Grid(m.lines, m.points)
    t2 = time.perf_counter()
    world = World(base.spec.name, 1, model=base.model, compiled=base.compiled, world_map=m)
    fw = world.robots[0].firmware
    fw.enable(True)
    fw.set_velocity(0.2)                # a circle of 0.67 m in the office's first room
    fw.set_rot_velocity(0.3)
    start = time.perf_counter()
    for _ in range(ticks):
        fw.touch(world.time)
        world.step()
    t3 = time.perf_counter()
    laser = world.robots[0].laser
    scan = math.nan
    if laser is not None:
        angles = np.radians(np.arange(-90, 91))
        reach = laser.spec.max_range
        s0 = time.perf_counter()
        for _ in range(20):
            laser.scan(world.true_pose(0), angles, world.walls_for(0, reach),
                       world.points_for(0, reach + world.point_radius), world.point_radius)
        scan = (time.perf_counter() - s0) / 20
    return {"walls": walls, "points": points, "MB": size / 1e6, "load_s": t1 - t0,
            "grid_s": t2 - t1, "tick_us": (t3 - start) / ticks * 1e6, "scan_ms": scan * 1e3,
            "rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--walls", type=int, nargs="*", default=[0, 10_000, 100_000, 990_000])
    ap.add_argument("--points", type=int, nargs="*", default=[0, 1_990_000])
    ap.add_argument("--ticks", type=int, default=2000)
    ap.add_argument("--robot", default="pioneer3dx")
    args = ap.parse_args()
    from appell.emulator.world import World
    base = World(args.robot, 1)               # derived and compiled once
    sizes = [(w, 0) for w in args.walls] + [(0, p) for p in args.points if p]
    print(f"load average {os.getloadavg()[0]:.2f}; robot {args.robot}\n")
    print("| walls | points | file MB | load_map s | grid s | step us | laser scan ms "
          "| peak RSS MB |\n|---|---|---|---|---|---|---|---|")
    for w, p in sizes:
        read, write = os.pipe()
        child = os.fork()
        if child == 0:
            os.close(read)
            try:
                out = json.dumps(measure(base, w, p, args.ticks))
            except Exception as exc:          # noqa: BLE001 (a refused map: shown)
                out = json.dumps({"error": str(exc)[-120:]})
            os.write(write, out.encode())
            os._exit(0)
        os.close(write)
        with os.fdopen(read) as f:
            r = json.loads(f.read())
        os.waitpid(child, 0)
        if "error" in r:
            print(f"| {w} | {p} | refused: {r['error']} |")
            continue
        print(f"| {w} | {p} | {r['MB']:.1f} | {r['load_s']:.2f} | {r['grid_s']:.2f} | "
              f"{r['tick_us']:.0f} | {r['scan_ms']:.2f} | {r['rss_MB']:.0f} |")


if __name__ == "__main__":
    main()
