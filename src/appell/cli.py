"""The ``appell`` command: a thin shell over the Python API.

    appell derive [ROBOT] [--format text|latex|json] [--output FILE]
    appell verify [ROBOT] [--numeric]
    appell simulate [ROBOT] --torques M1,M2|FILE.csv [--duration S] [--output CSV] [--plot PNG]
    appell inverse [ROBOT] --trajectory figure8|circle|line|FILE.csv [--output CSV] [--plot PNG]
    appell track [ROBOT] --trajectory figure8 --controller computed-torque|adaptive|pd [...]
    appell study [ROBOT] --controller computed-torque,adaptive --samples N --mismatch F [...]
    appell emulate [ROBOT] [--host 127.0.0.1] [--port 8101] [--robots N] [--log run.csv]
    appell robots
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import AppellError
from .files import write_text


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="appell", description="Exact dynamic models of wheeled "
                                "mobile robots by Appell's and Maggi's equations.")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    d = sub.add_parser("derive", help="derive and print a robot's model M, C, F, Q")
    d.add_argument("robot", nargs="?", default="amigobot",
                   help="built-in robot name or path to a robot file (default: amigobot)")
    d.add_argument("--format", choices=["text", "latex", "json"], default="text")
    d.add_argument("--output", "-o", type=Path, help="write to FILE instead of standard output")
    v = sub.add_parser("verify", help="check the model against Lagrange's and Kane's equations")
    v.add_argument("robot", nargs="?", default="amigobot")
    v.add_argument("--numeric", action="store_true",
                   help="compare at 20 random points with 50 digits instead of simplifying")
    _motion_parsers(sub)
    _control_parsers(sub)
    e = sub.add_parser("emulate", help="serve the robot's own protocol (ARIA clients) with "
                       "the dynamic model behind it")
    e.add_argument("robot", nargs="?", default="amigobot",
                   help="built-in robot name or path to a robot file (default: amigobot)")
    e.add_argument("--host", default="127.0.0.1",
                   help="address to listen on (default 127.0.0.1: this machine only)")
    e.add_argument("--port", type=int, default=8101,
                   help="TCP port of the first robot (default 8101); robot i listens on PORT+i")
    e.add_argument("--robots", type=int, default=1, help="how many robots (default 1)")
    e.add_argument("--log", type=Path, help="CSV of commanded and actual wheel speeds, "
                   "torques, pose and recovered friction forces, every 10 ms")
    e.add_argument("--duration", type=float, help="stop after this many seconds")
    e.add_argument("--quiet", action="store_true", help="do not log client events")
    sub.add_parser("robots", help="list the built-in robots")
    return p


def _motion_options(p, what: str) -> None:
    p.add_argument("robot", nargs="?", default="amigobot",
                   help="built-in robot name or path to a robot file (default: amigobot)")
    p.add_argument("--output", "-o", type=Path, help=f"write the {what} (CSV, SI units) to FILE")
    p.add_argument("--plot", type=Path, help="draw path, speeds, torques and friction use "
                   "(.png, .pdf or .svg)")
    p.add_argument("--contacts", type=Path, help="write the recovered contact forces, normal "
                   "loads and friction use to a CSV")
    p.add_argument("--no-load-transfer", action="store_true",
                   help="use the static normal loads instead of Newton-Euler along the motion")
    p.add_argument("--backend", choices=["auto", "c", "numpy"], default="auto")


def _motion_parsers(sub) -> None:
    s = sub.add_parser("simulate", help="forward dynamics: the motion that given torques make")
    _motion_options(s, "motion t, q, u, torques")
    s.add_argument("--torques", required=True,
                   help="constant drive torques 'M1,M2' in N m, or a CSV table with columns "
                   "t and one per input (interpolated linearly)")
    s.add_argument("--duration", type=float, default=10.0, help="seconds (default 10)")
    s.add_argument("--dt", type=float, default=0.01,
                   help="output sampling, and the step of --method rk4 (default 0.01 s)")
    s.add_argument("--method", default="DOP853",
                   help="DOP853 (default), RK45, Radau, ... (scipy solve_ivp) or rk4")
    s.add_argument("--initial", default="",
                   help="start values NAME=VALUE,... of coordinates and speeds (default 0)")
    s.add_argument("--sign-smoothing", type=float, default=1e-4, metavar="SPEED",
                   help="rolling resistance sign(w) -> tanh(w/SPEED), in rad/s, so that the "
                   "integrator steps over w = 0 (default 1e-4; 0 = the exact sign)")
    s.add_argument("--batch", type=int, metavar="N",
                   help="simulate N robots at once (RK4 steps of --dt, constant torques); "
                   "--output gets each robot's final state and parameters")
    s.add_argument("--vary", type=float, default=0.0, metavar="FRACTION",
                   help="with --batch: draw each mass and inertia within +-FRACTION")
    s.add_argument("--seed", type=int, default=0, help="with --batch --vary: random seed")
    i = sub.add_parser("inverse", help="inverse dynamics: the torques a prescribed motion needs")
    _motion_options(i, "motion t, q, u and the torques")
    i.add_argument("--trajectory", default="figure8",
                   help="figure8 (default), circle, line, or a CSV: timed waypoints t,x,y "
                   "(a path), or t and the wheel angles (e.g. t,alpha1,alpha2)")
    i.add_argument("--duration", type=float, help="seconds (default: the path's own)")
    i.add_argument("--dt", type=float, default=0.01, help="sampling (default 0.01 s)")
    i.add_argument("--size", type=float, help="figure8: half-width a in m (default 1)")
    i.add_argument("--period", type=float, help="figure8: period in s (default 20)")
    i.add_argument("--radius", type=float, help="circle: radius in m (default 0.5)")
    i.add_argument("--speed", type=float, help="circle, line: speed in m/s")
    i.add_argument("--heading", type=float, help="line: heading in rad (default 0)")


def _control_options(p) -> None:
    p.add_argument("robot", nargs="?", default="amigobot",
                   help="built-in robot name or path to a robot file (default: amigobot)")
    p.add_argument("--trajectory", default="figure8",
                   help="figure8 (default), circle, line, or a CSV of timed waypoints t,x,y")
    p.add_argument("--mismatch", type=float, default=0.0, metavar="F",
                   help="draw each mass and inertia of the simulated plant within +-F "
                   "(e.g. 0.2); the controller keeps the nominal model")
    p.add_argument("--seed", type=int, default=0, help="random seed of the draws (default 0)")
    p.add_argument("--period", type=float, default=0.01,
                   help="control sample period in s, zero-order hold (default 0.01)")
    p.add_argument("--duration", type=float, help="seconds of the path (default: its own)")
    p.add_argument("--k-p", dest="k_p", type=float, help="wheel-angle gain, 1/s^2 (default 25)")
    p.add_argument("--k-d", dest="k_d", type=float, help="wheel-speed gain, 1/s (default 10)")
    p.add_argument("--adapt", type=float, help="adaptation rate of the adaptive controller "
                   "(default 200)")


def _control_parsers(sub) -> None:
    t = sub.add_parser("track", help="track a path with a model-based controller")
    _control_options(t)
    t.add_argument("--controller", default="computed-torque",
                   help="computed-torque (default), adaptive, pd or kinematic")
    t.add_argument("--plot", type=Path, help="path, errors, torques, friction use (.png/.pdf/.svg)")
    t.add_argument("--animate", type=Path, help="a GIF of the robot following the path")
    t.add_argument("--output", "-o", type=Path, help="the run as CSV (SI units)")
    t.add_argument("--format", choices=["text", "json"], default="text")
    t.add_argument("--pose-noise", type=float, default=0.0, metavar="M",
                   help="measurement noise on x, y (standard deviation, m)")
    t.add_argument("--heading-noise", type=float, default=0.0, metavar="RAD")
    t.add_argument("--speed-noise", type=float, default=0.0, metavar="RAD_PER_S")
    t.add_argument("--encoder-ticks", type=int, metavar="N",
                   help="quantize the wheel angles to N ticks per turn (speeds from ticks)")
    s = sub.add_parser("study", help="Monte Carlo of controllers over parameter uncertainty "
                       "(Dask)")
    _control_options(s)
    s.add_argument("--controller", default="computed-torque,adaptive",
                   help="comma-separated controllers (default computed-torque,adaptive)")
    s.add_argument("--samples", type=int, default=100, help="plants drawn (default 100)")
    s.add_argument("--scheduler", default=None,
                   help="a Dask scheduler ADDRESS; default: a LocalCluster on this machine; "
                   "'single' runs in this process")
    s.add_argument("--kp-grid", help="also vary the wheel-angle gain over these values")
    s.add_argument("--no-slip-check", action="store_true",
                   help="skip the friction-force recovery (faster)")
    s.add_argument("--plot", type=Path, help="error distribution per controller")
    s.add_argument("--output", "-o", type=Path, help="every run's parameters and metrics (CSV)")


def write_output(text: str, path: Path | None) -> None:
    """Write atomically: a failed run never leaves a half-written or emptied file."""
    write_text(text, path)


def _derive(args) -> int:
    from . import derive, load_robot
    from .printing import FORMATS
    model = derive(load_robot(args.robot))
    write_output(FORMATS[args.format](model), args.output)
    return 0


def _verify(args) -> int:
    from . import load_robot
    from .verify.report import verify_robot
    report = verify_robot(load_robot(args.robot), numeric=args.numeric)
    sys.stdout.write(report.text())
    return 0 if report.ok else 1


def _simulate(args) -> int:
    from .motion import run_simulate
    sys.stdout.write(run_simulate(args))
    return 0


def _inverse(args) -> int:
    from .motion import run_inverse
    sys.stdout.write(run_inverse(args))
    return 0


def _track(args) -> int:
    from .control.commands import run_track
    sys.stdout.write(run_track(args))
    return 0


def _study(args) -> int:
    from .control.commands import run_study
    sys.stdout.write(run_study(args))
    return 0


def _emulate(args) -> int:
    import asyncio
    import logging

    from .emulator.server import serve
    if args.robots < 1 or not 0 <= args.port <= 65535 - args.robots + 1:
        raise AppellError("--robots must be at least 1 and --port + --robots - 1 a valid port")
    if args.duration is not None and args.duration <= 0:
        raise AppellError("--duration must be positive")
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="appell emulate: %(message)s", stream=sys.stderr)

    def ready(emu):
        ports = emu.ports
        where = f"{args.host}:{ports[0]}" + (f"-{ports[-1]}" if len(ports) > 1 else "")
        print(f"appell emulate: {emu.world.spec.name} x {len(ports)} listening on {where}",
              flush=True)
    try:
        asyncio.run(serve(args.robot, args.robots, args.host, args.port, args.log,
                          args.duration, ready))
    except OSError as exc:
        raise AppellError(f"cannot listen on {args.host}:{args.port}: {exc.strerror or exc}"
                          ) from None
    return 0


def _robots(args) -> int:
    from .robots import builtin_robots, load_robot
    for name in builtin_robots():
        print(f"{name:<18} {load_robot(name).description}")
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        commands = {"derive": _derive, "verify": _verify, "simulate": _simulate,
                    "inverse": _inverse, "track": _track, "study": _study, "emulate": _emulate,
                    "robots": _robots}
        return commands[args.command](args)
    except AppellError as exc:
        print(f"appell: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("appell: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
