"""SIP timing of ``appell emulate`` with 10 robots, and the real-time factor of its model.

    python benchmarks/emulator_timing.py [--seconds 30] [--robots 10] [--ticks 20000] [--log]
                                         [--map office] [--view] [--robot mecanum4]

1. Starts ``python -m appell.cli emulate --robots N --port P --quiet`` (a subprocess on
   free successive ports), connects one client per robot (the independent protocol
   client of ``tests/emulator/aria_client.py``: handshake, OPEN), and for ``--seconds``
   time-stamps every SIP as it arrives, all sockets in one ``selectors`` loop so that
   no client thread's scheduling blurs the stamps.  Prints a markdown table: per robot
   and overall, the SIPs received, the mean period, and the jitter |interval - 100 ms|
   at p50, p99 and max (ms), and the longest gap.  Target: p99 jitter <= 2 ms.
   ``--log``: the emulator also writes its run log (``--log`` of the CLI, to a
   temporary file), to see what the logging costs the SIP clock.
   ``--robot``: another robot than AmigoBot (a holonomic base strafes as well).
2. The real-time factor the model could reach unthrottled: ``World(robot, n).step()``
   (firmware + RK4 at 1 kHz, as the server's physics loop calls it) in a tight loop for
   ``--ticks`` ticks, for 1 and N robots, reported as simulated seconds per wall second
   (and with the run log's per-tick bookkeeping and flushes, as ``--log`` adds them).
   ``--map``: the emulator runs in that map with its sonar on, and the real-time factor
   is also measured with the world on (the map's collisions, every robot's sonar), in
   the same run as without it.  ``--view``: the emulator also serves its live view, and a
   viewer (a WebSocket client in a thread of this process) takes every frame meanwhile.

The numbers depend on the machine and its load; the load average is printed with them.
"""
from __future__ import annotations

import argparse
import math
import os
import selectors
import socket
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "emulator"))
import aria_client as A  # noqa: E402

SIP_PERIOD = 0.1


def start_emulator(robots: int, log=None, timeout: float = 120.0,
                   world_map=None, view: bool = False, robot: str = "amigobot"
                   ) -> A.EmulatorProcess:
    extra = (["--map", world_map] if world_map else []) + (
        ["--view", "--view-port", "0"] if view else [])
    return A.EmulatorProcess(robot=robot, robots=robots, log=log, startup_timeout=timeout,
                             extra=extra)


def watch(url: str, stop, frames: list) -> None:
    """A viewer: take the live view's WebSocket frames until ``stop`` is set."""
    import asyncio

    import aiohttp

    async def run():
        async with aiohttp.ClientSession() as session:
            async with session.ws_connect(url + "ws") as ws:
                while not stop.is_set():
                    try:
                        msg = await ws.receive(timeout=0.5)
                    except asyncio.TimeoutError:
                        continue
                    if msg.type != aiohttp.WSMsgType.TEXT:
                        break
                    frames.append(len(msg.data))
    asyncio.run(run())


def _recv_packet(sock: socket.socket, parser: A.FrameParser, pending: list,
                 timeout: float = 5.0) -> A.Packet:
    sock.settimeout(timeout)
    while not pending:
        data = sock.recv(4096)
        if not data:
            raise ConnectionError("the emulator closed the connection")
        pending.extend(parser.feed(data))
    return pending.pop(0)


def open_robot(host: str, port: int):
    """Blocking handshake (SYNC0, SYNC1, SYNC2) and OPEN on a raw socket."""
    sock = socket.create_connection((host, port), timeout=5.0)
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    parser, pending = A.FrameParser(), []
    for sync in (A.SYNC0, A.SYNC1, A.SYNC2):
        sock.sendall(A.frame(sync))
        pkt = _recv_packet(sock, parser, pending)
        if pkt.id != sync:
            raise RuntimeError(f"port {port}: SYNC{sync} answered with packet {pkt.id}")
    sock.sendall(A.frame(A.OPEN, A.int_arg(1)))
    sock.setblocking(False)
    return sock, parser


def collect(socks, seconds: float) -> list[list[float]]:
    """Arrival times of the SIPs on every socket for ``seconds`` (after the first SIP)."""
    sel = selectors.DefaultSelector()
    times: list[list[float]] = [[] for _ in socks]
    for i, (sock, parser) in enumerate(socks):
        sel.register(sock, selectors.EVENT_READ, (i, parser))
    start = time.monotonic()
    end = start + seconds + 1.0          # the first second is discarded (warm-up)
    while True:
        left = end - time.monotonic()
        if left <= 0:
            break
        for key, _ in sel.select(timeout=min(left, 0.5)):
            i, parser = key.data
            try:
                data = key.fileobj.recv(65536)
            except BlockingIOError:
                continue
            t = time.monotonic()
            if not data:
                sel.unregister(key.fileobj)
                continue
            for pkt in parser.feed(data):
                if pkt.id in (A.SIP_STOPPED, A.SIP_MOVING) and t >= start + 1.0:
                    times[i].append(t)
    sel.close()
    return times


def jitter_row(label: str, sips: int, intervals: list[float]) -> str:
    if not intervals:
        return f"| {label} | {sips} | - | - | - | - | - |"
    dev = [abs(d - SIP_PERIOD) * 1000 for d in intervals]
    mean = sum(intervals) / len(intervals) * 1000
    return (f"| {label} | {sips} | {mean:.3f} | {A.percentile(dev, 50):.3f} | "
            f"{A.percentile(dev, 99):.3f} | {max(dev):.3f} | {max(intervals) * 1000:.1f} |")


def sip_timing(robots: int, seconds: float, log=None, world_map=None,
               view: bool = False, robot: str = "amigobot") -> tuple[str, float]:
    import re
    import threading
    emu = start_emulator(robots, log, world_map=world_map, view=view, robot=robot)
    socks, frames, stop, viewer = [], [], threading.Event(), None
    try:
        if view:
            url = re.search(r"(http://\S+/)", emu.lines.get(timeout=10)).group(1)
            viewer = threading.Thread(target=watch, args=(url, stop, frames), daemon=True)
            viewer.start()
        socks = [open_robot(emu.host, p) for p in emu.ports]
        times = collect(socks, seconds)
        alive = emu.alive()
    finally:
        stop.set()
        if viewer is not None:
            viewer.join(5)
        for sock, _ in socks:
            try:
                sock.setblocking(True)
                sock.sendall(A.frame(A.CLOSE))
            except OSError:
                pass
            sock.close()
        emu.stop()
    lines = [f"SIP timing: {robots} robots, one client each, {seconds:g} s "
             f"(`{' '.join(emu.args[1:])}`)", "",
             "| robot | SIPs | mean period (ms) | jitter p50 (ms) | jitter p99 (ms) | "
             "jitter max (ms) | longest gap (ms) |",
             "|---|---|---|---|---|---|---|"]
    pooled = []
    for i, ts in enumerate(times):
        iv = A.intervals(ts)
        pooled += iv
        lines.append(jitter_row(str(i), len(ts), iv))
    lines.append(jitter_row("**all**", sum(map(len, times)), pooled))
    if view:
        size = sum(frames) / max(len(frames), 1)
        lines += ["", f"The viewer took {len(frames)} frames of the live view "
                  f"({len(frames) / (seconds + 1):.1f} per s, {size:.0f} bytes each) "
                  "meanwhile."]
    silent = [i for i, ts in enumerate(times) if not ts]
    if silent:
        lines += ["", f"robots without any SIP after OPEN: {silent}"]
    p99 = A.percentile([abs(d - SIP_PERIOD) for d in pooled], 99) * 1000 if pooled else math.nan
    lines += ["", f"p99 jitter {p99:.3f} ms: target <= 2 ms "
                  f"{'met' if p99 <= 2 else 'NOT met'}; emulator alive at the end: {alive}"]
    return "\n".join(lines), p99


def real_time_factor(robots_list, ticks: int, world_map=None, robot: str = "amigobot",
                     threads: int = 1) -> str:
    from appell.emulator.maps import load_map
    from appell.emulator.runlog import RunLog
    from appell.emulator.world import PHYSICS_DT, World
    lines = [f"Model real-time factor, unthrottled ({ticks} ticks of {PHYSICS_DT * 1000:g} ms "
             f"each, `World({robot!r}, n).step()` in a tight loop, {threads} thread(s) "
             "for the compiled model)", "",
             "| robots | world | run log | wall per tick (us) | simulated s per wall s | "
             "robot-seconds per wall s |", "|---|---|---|---|---|---|"]
    flushes = []
    settings = [(False, False), (False, True)] + ([(True, False)] if world_map else [])
    for n in robots_list:
        for in_world, with_log in settings:
            world = World(robot, n, world_map=load_map(world_map) if in_world else None)
            world.compiled.threads(threads)               # the server steps with 1
            if not in_world:
                for r in world.robots:
                    if r.sonar is not None:
                        r.sonar.enabled = False
            for k, r in enumerate(world.robots):         # moving, so the profiles work
                r.firmware.set_velocity(0.3)
                # in a map: straight on, so that no robot spends the run against a wall
                r.firmware.set_rot_velocity(0.0 if in_world else 0.2 * (-1) ** k)
                r.firmware.set_lat_velocity(0.0 if in_world else 0.1)   # a holonomic base
                r.firmware.touch(1e9)                    # no watchdog stop in the loop
            log = None
            if with_log:
                tmp = tempfile.NamedTemporaryFile(suffix=".csv", delete=False)
                tmp.close()
                log = RunLog(tmp.name, world)
            first_flush = 0.0
            for _ in range(1000 if with_log else 200):   # warm-up (with one log flush)
                t1 = time.perf_counter()
                world.step()
                if log is not None:
                    log.tick()
                first_flush = max(first_flush, time.perf_counter() - t1)
            if with_log:
                flushes.append((n, first_flush))
            t0 = time.perf_counter()
            for _ in range(ticks):
                world.step()
                if log is not None:
                    log.tick()
            wall = time.perf_counter() - t0
            if log is not None:
                log.close()
                os.unlink(tmp.name)
            rtf = ticks * PHYSICS_DT / wall
            where = f"{world_map} + sonar" if in_world else "none"
            if in_world:
                where += f" ({sum(r.collisions for r in world.robots)} collision steps)"
            lines.append(f"| {n} | {where} | {'yes' if with_log else 'no'} | "
                         f"{wall / ticks * 1e6:.1f} | {rtf:.1f} | {rtf * n:.1f} |")
    lines.append("")
    lines += [f"The slowest tick of the warm-up (the first run-log flush) took "
              f"{t * 1000:.0f} ms with {n} robot(s): the server's event loop is blocked "
              "that long." for n, t in flushes]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="SIP collection time (s)")
    ap.add_argument("--robots", type=int, default=10, help="robots of the emulator")
    ap.add_argument("--ticks", type=int, default=20000, help="physics ticks per timing")
    ap.add_argument("--no-sips", action="store_true", help="only the real-time factor")
    ap.add_argument("--log", action="store_true",
                    help="run the emulator with its run log (to a temporary file)")
    ap.add_argument("--map", help="run the emulator in this map (a shipped name or a file)")
    ap.add_argument("--view", action="store_true", help="serve the live view, and watch it")
    ap.add_argument("--robot", default="amigobot", help="the robot (default amigobot)")
    ap.add_argument("--threads", type=int, default=1,
                    help="threads of the compiled model for the unthrottled ticks (the "
                         "server uses 1)")
    args = ap.parse_args(argv)
    load = os.getloadavg()
    print(f"# appell emulator timing\n\n{os.cpu_count()} CPUs, load average "
          f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, Python {sys.version.split()[0]}\n")
    if not args.no_sips:
        with tempfile.TemporaryDirectory() as tmp:
            log = Path(tmp) / "run.csv" if args.log else None
            table, _ = sip_timing(args.robots, args.seconds, log, args.map, args.view,
                                  args.robot)
        print(table + "\n")
    print(real_time_factor(sorted({1, args.robots}), args.ticks, args.map, args.robot,
                           args.threads))
    return 0


if __name__ == "__main__":
    sys.exit(main())
