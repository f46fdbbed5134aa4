"""CPU per 1 ms tick of an emulated robot whose wheels slide (``appell emulate --wheel-slip``).

A robot told to go 0.3 m/s on ice (mu = 0.02: mu g is less than its 0.3 m/s^2 profile)
slides from the start; after 0.3 s of it, each ``World.step()`` of the next ``--ticks``
that ends sliding is timed by the thread's CPU clock, with one thread for the compiled
model as the server steps it.  Real time needs less than 1 ms a tick, and the SIPs and clients need some of it.

    python benchmarks/slip_tick.py                 # AmigoBot and the Pioneer 3-DX
"""
from __future__ import annotations

import argparse
import os
import sys
import time


def sliding_tick(robot: str, ticks: int) -> tuple[float, int]:
    """(CPU s per tick of those that slid, how many of ``ticks`` slid)."""
    from appell.emulator.world import World
    world = World(robot, 1, wheel_slip=True)
    world.compiled.threads(1)
    world.params[0, world.compiled.parameter_names.index("mu")] = 0.02
    fw = world.robots[0].firmware
    fw.set_velocity(0.3)
    for _ in range(300):
        fw.touch(world.time)
        world.step()
    spent, slid = 0.0, 0
    for _ in range(ticks):
        fw.touch(world.time)
        start = time.thread_time()
        world.step()
        if world.sliding[0]:
            spent += time.thread_time() - start
            slid += 1
    return spent / max(slid, 1), slid


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ticks", type=int, default=1000, help="ticks stepped per robot")
    ap.add_argument("robots", nargs="*", default=["amigobot", "pioneer3dx"])
    args = ap.parse_args(argv)
    load = os.getloadavg()
    print(f"{os.cpu_count()} CPUs, load average {load[0]:.2f}, Python "
          f"{sys.version.split()[0]}\n\n| robot | CPU per sliding tick (ms) | ticks that slid |"
          "\n|---|---|---|")
    for robot in args.robots:
        cost, slid = sliding_tick(robot, args.ticks)
        print(f"| {robot} | {cost * 1e3:.3f} | {slid} of {args.ticks} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
