"""How much faster than real time ``appell emulate --speedup max`` runs.

    python benchmarks/headless.py [--robots 10] [--map office] [--seconds 60] [--robot amigobot]

Runs ``appell emulate --speedup max --duration SECONDS`` (a subprocess) with every robot
driven by a command table (each robot forward at 0.3 m/s, turning now and then, so the
sonar and the collision look work as on a wander) and the run log on, and measures the
wall time from its "listening" line (the model derived, the world built) to its exit:
the achieved speed-up is SECONDS / that.  Also prints the same world's cost of a tick
in this process (``World.step``, firmware + RK4 at 1 kHz, with and without the map's
sonar) to say what limits it.  The load average is printed with the figures.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def table(robots: int, seconds: float) -> str:
    rows = ["t,robot,v,w"]
    for i in range(robots):
        t = 0.0
        while t < seconds:
            rows.append(f"{t:g},{i},0.3,{0.4 if int(t / 5 + i) % 2 else -0.4}")
            t += 5.0
    rows.sort(key=lambda r: float(r.split(",")[0]) if r[0] != "t" else -1)
    return "\n".join(rows) + "\n"


def run(robots: int, world_map: str, seconds: float, robot: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        Path(tmp, "cmds.csv").write_text(table(robots, seconds))
        cmd = [sys.executable, "-m", "appell.cli", "emulate", robot, "--robots", str(robots),
               "--map", world_map, "--speedup", "max", "--duration", str(seconds),
               "--commands", "cmds.csv", "--log", "run.csv", "--port", "0", "--quiet"]
        proc = subprocess.Popen(cmd, cwd=tmp, stdout=subprocess.PIPE, text=True)
        for line in proc.stdout:
            if "listening" in line:
                began = time.perf_counter()
                break
        proc.wait()
        ended = time.perf_counter()
        if proc.returncode != 0:
            raise SystemExit(f"emulate failed ({proc.returncode})")
        return ended - began


def tick(robots: int, world_map: str, robot: str, ticks: int = 3000) -> tuple[float, float]:
    from appell.emulator.maps import load_map
    from appell.emulator.world import World
    out = []
    for with_map in (False, True):
        w = World(robot, robots, world_map=load_map(world_map) if with_map else None)
        w.compiled.threads(1)
        for r in w.robots:
            r.firmware.set_velocity(0.3)
            r.firmware.touch(0.0)
        for _ in range(200):
            w.step()
        began = time.perf_counter()
        for _ in range(ticks):
            w.step()
        out.append((time.perf_counter() - began) / ticks)
    return out[0], out[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--map", default="office")
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--robot", default="amigobot")
    a = ap.parse_args()
    load = os.getloadavg()
    wall = run(a.robots, a.map, a.seconds, a.robot)
    bare, mapped = tick(a.robots, a.map, a.robot)
    print(f"| {a.robots} x {a.robot}, {a.map}, sonar, log | {a.seconds:g} s simulated in "
          f"{wall:.1f} s | {a.seconds / wall:.1f}x | tick {bare * 1e6:.0f} us bare, "
          f"{mapped * 1e6:.0f} us with the map and sonar (at most {1e-3 / mapped:.1f}x) | "
          f"load {load[0]:.2f} |")


if __name__ == "__main__":
    main()
