"""The ``appell`` command: a thin shell over the Python API.

    appell derive [ROBOT] [--format text|latex|json] [--output FILE]
    appell verify [ROBOT] [--numeric]
    appell simulate [ROBOT] --torques M1,M2|FILE.csv [--duration S] [--output CSV] [--plot PNG]
    appell inverse [ROBOT] --trajectory figure8|circle|line|FILE.csv [--output CSV] [--plot PNG]
    appell track [ROBOT] --trajectory figure8 --controller computed-torque|adaptive|pd [...]
    appell study [ROBOT] --controller computed-torque,adaptive --samples N --mismatch F [...]
    appell emulate [ROBOT] [--host 127.0.0.1] [--port 8101] [--robots N] [--map FILE.map]
                   [--log run.csv]
    appell robots
"""
from __future__ import annotations

import argparse
import sys

from .arguments import robot_spec
from .errors import AppellError
from .options import MAX_SEED, finite, fraction, integer, nonnegative, positive, positive_at_most
from .version import __version__

METHODS = ("DOP853", "RK45", "RK23", "Radau", "BDF", "LSODA", "rk4")
#: Physical bounds of the options (a wheeled robot's world), so that no option can push
#: floating point into overflow: lengths, speeds and times.
LENGTH = positive_at_most(1e4, "m")
SPEED = positive_at_most(100.0, "m/s")
TIME = positive_at_most(1e7, "s")


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors as the one ``appell: error:`` line every error gets."""

    def error(self, message):
        sys.stderr.write(f"appell: error: {message} (see '{self.prog} --help')\n")
        sys.exit(2)


def _host(text: str) -> str:
    """A host name or address: printable ASCII, at most 253 characters (as DNS allows)."""
    if not text or len(text) > 253 or not all(33 <= ord(c) < 127 for c in text):
        raise argparse.ArgumentTypeError("must be a host name or address (printable ASCII, "
                                         "at most 253 characters)")
    return text


def _namespace(text: str) -> str:
    """A ROS 2 name token: a letter, then letters, digits or single underscores (at most
    64 characters), as ROS 2's names allow."""
    import re
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]{0,63}", text) or "__" in text \
            or text.endswith("_"):
        raise argparse.ArgumentTypeError("must be a ROS 2 name: a letter, then letters, "
                                         "digits or single underscores (at most 64)")
    return text


def _speedup(text: str) -> float:
    """--speedup: a factor in 0.01..1000, or ``max`` (math.inf: as fast as it computes)."""
    if text.strip().lower() == "max":
        return float("inf")
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not 0.01 <= value <= 1000:
        raise argparse.ArgumentTypeError("must be a factor from 0.01 to 1000, or max")
    return value


def _robot(p) -> None:
    p.add_argument("robot", nargs="?", default="amigobot",
                   help="built-in robot name or path to a robot file (default: amigobot)")


def _quiet(p) -> None:
    p.add_argument("--quiet", action="store_true",
                   help="do not say on standard error what the command is doing (deriving, "
                   "compiling, ...); its data and report are the same")


def _slope(p) -> None:
    p.add_argument("--slope", type=finite, metavar="RAD",
                   help="the ground inclined by RAD radians, rising along the world x axis "
                   "(replaces the robot file's [ground] slope)")


def _seed(p, what: str = "the draws") -> None:
    p.add_argument("--seed", type=integer(0, MAX_SEED), default=0,
                   help=f"random seed of {what} (default 0)")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="appell", description="Exact dynamic models of wheeled "
                "mobile robots by Appell's and Maggi's equations.")
    p.add_argument("--version", action="version", version=f"appell {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    d = sub.add_parser("derive", help="derive and print a robot's model M, C, F, Q")
    _robot(d)
    _slope(d)
    _quiet(d)
    d.add_argument("--format", choices=["text", "latex", "json"],
                   help="text (default), latex or json; with --output, the file's extension "
                   "(.txt, .tex, .json) chooses it")
    d.add_argument("--output", "-o", metavar="FILE",
                   help="write to FILE (.txt, .tex or .json) instead of standard output")
    v = sub.add_parser("verify", help="check the model against Lagrange's and Kane's equations")
    _robot(v)
    _slope(v)
    _quiet(v)
    v.add_argument("--numeric", action="store_true",
                   help="compare at 20 random points with 50 digits instead of simplifying "
                   "(for a model whose simplification is slow; the built-ins take about as "
                   "long either way, BENCHMARKS.md)")
    _motion_parsers(sub)
    _control_parsers(sub)
    e = sub.add_parser("emulate", help="serve the robot's own protocol (ARIA clients) with "
                       "the dynamic model behind it")
    _robot(e)
    e.add_argument("--host", default="127.0.0.1", type=_host,
                   help="address to listen on (default 127.0.0.1: this machine only)")
    e.add_argument("--port", type=integer(0, 65535), default=8101,
                   help="TCP port of the first robot (default 8101); robot i listens on PORT+i")
    e.add_argument("--robots", type=integer(1, 100), default=1,
                   help="how many robots (default 1, at most 100)")
    e.add_argument("--log", metavar="CSV", help="CSV of commanded and actual wheel speeds, "
                   "torques, pose and recovered friction forces (written when the emulator "
                   "stops; 25-65 MB per robot-hour at the default rate)")
    e.add_argument("--log-every", type=integer(1, 60_000), default=10, metavar="MS",
                   help="milliseconds between the log's rows of each robot (default 10)")
    e.add_argument("--map", metavar="FILE.map", help="an ARIA map: its lines and points are "
                   "the walls the sonar sees and the robots collide with, RobotHome the start; "
                   "or a shipped map: corridor, office, obstacles")
    _seed(e, "the sonar's noise")
    e.add_argument("--view", action="store_true", help="serve a live view of the world on "
                   "http://127.0.0.1:VIEW_PORT/ (map, robots, sonar, laser, friction use)")
    e.add_argument("--view-port", type=integer(0, 65535), default=8180,
                   help="port of the live view (default 8180; 0: any free port)")
    from .robots.aria import SONAR_MODELS       # light: no SymPy
    e.add_argument("--sonar", metavar="MODEL", choices=SONAR_MODELS,
                   help="how the sonar hears instead of the robot file's model: echo "
                   "(default: mirror-like and, weaker, diffuse echoes of oblique walls), "
                   "beam (mirror-like only: smooth walls), axis (MobileSim's: the nearest "
                   "obstacle on each transducer's axis)")
    e.add_argument("--wheel-slip", action="store_true", help="let the wheels slide where "
                   "their friction force would leave the friction cone (Coulomb, load "
                   "transfer; logged as it starts and ends): the odometry then drifts from "
                   "the true pose as on the real robot")
    e.add_argument("--aria-params", metavar="FILE.p", help="write the ARIA parameter file "
                   "of the robot as served (size, speeds, conversion factors, lateral "
                   "velocity, sonar): ARIA connects only to a subtype it has parameters for; "
                   "put it in ARIA's params directory as SUBTYPE.p")
    e.add_argument("--ros2", action="store_true", help="also serve each robot as a ROS 2 "
                   "node with RosAria's interface (cmd_vel, pose, sonar, motors, ...; "
                   "needs appell[ros2]; docs/ros2.md)")
    e.add_argument("--namespace", type=_namespace, help="--ros2: the robots' namespaces are "
                   "NAMESPACE0, NAMESPACE1, ... (default: none for one robot, robot0, ... "
                   "for several)")
    e.add_argument("--speedup", type=_speedup, metavar="K", help="run the emulator's clock "
                   "K times faster than real time (physics, SIPs, timeouts, --duration), or "
                   "'max': as fast as the machine computes, on the emulator's own time (the "
                   "same run on any machine)")
    e.add_argument("--commands", metavar="CSV", help="drive the robots from a table of "
                   "timed commands: columns t,robot,v,w (s, index, m/s, rad/s; v_lat on a "
                   "holonomic base), each applied from its time on")
    e.add_argument("--bag", metavar="DIR", help="record what the RosAria nodes publish "
                   "(pose, ground_truth, battery, motors; stamped with the robot's clock) as "
                   "a rosbag2 in MCAP, in the new directory DIR (needs appell[ros2])")
    e.add_argument("--duration", type=TIME, help="stop after this many seconds")
    e.add_argument("--quiet", action="store_true", help="do not log client events nor "
                   "say what the start-up is doing (deriving, compiling); warnings still")
    r = sub.add_parser("replay", help="play a run log (appell emulate --log) back in the "
                       "live view")
    r.add_argument("log", metavar="LOG.csv", help="the run log")
    _robot(r)
    r.add_argument("--map", metavar="FILE.map", help="the map the run had (or a shipped one)")
    r.add_argument("--view-port", type=integer(0, 65535), default=8180,
                   help="port of the view on 127.0.0.1 (default 8180; 0: any free port)")
    r.add_argument("--speed", type=positive_at_most(1000, "x"), default=1.0,
                   help="times the recorded speed (default 1)")
    r.add_argument("--duration", type=TIME, help="stop after this many seconds")
    sub.add_parser("robots", help="list the built-in robots")
    p.subcommands = dict(sub.choices)
    return p


def _motion_options(p, what: str) -> None:
    _robot(p)
    _slope(p)
    _quiet(p)
    p.add_argument("--output", "-o", metavar="CSV",
                   help=f"write the {what} (CSV, SI units) to FILE ('-': standard output)")
    p.add_argument("--plot", metavar="FILE", help="draw path, speeds, torques and friction use "
                   "(.png, .pdf or .svg)")
    p.add_argument("--contacts", metavar="CSV", help="write the recovered contact forces, "
                   "normal loads and friction use to a CSV")
    p.add_argument("--no-load-transfer", action="store_true",
                   help="use the static normal loads instead of Newton-Euler along the motion")
    p.add_argument("--backend", choices=["auto", "c", "numpy"], default="auto",
                   help="generated C (c), NumPy (numpy), or C where a compiler is found "
                   "(auto, the default)")


def _motion_parsers(sub) -> None:
    s = sub.add_parser("simulate", help="forward dynamics: the motion that given torques make")
    _motion_options(s, "motion t, q, u, torques")
    drive = s.add_mutually_exclusive_group(required=True)
    drive.add_argument("--torques",
                       help="constant drive torques 'M1,M2' in N m, or a CSV table with "
                       "columns t and one per input (interpolated linearly)")
    drive.add_argument("--voltages", help="drive through the robot's motors ([wheel.motor]): "
                       "terminal voltages in V, constants or a CSV table as for --torques")
    drive.add_argument("--currents", help="drive through the robot's motors: armature "
                       "currents in A, constants or a CSV table as for --torques")
    s.add_argument("--duration", type=TIME, default=10.0, help="seconds (default 10)")
    s.add_argument("--dt", type=TIME, default=0.01,
                   help="output sampling, and the step of --method rk4 (default 0.01 s); "
                   "--duration must be a whole number of steps")
    s.add_argument("--method", default="DOP853", choices=METHODS,
                   help="DOP853 (default), RK45, RK23, Radau, BDF, LSODA (scipy solve_ivp) "
                   "or rk4")
    s.add_argument("--initial", default="",
                   help="start values NAME=VALUE,... of coordinates and speeds (default 0)")
    s.add_argument("--friction", choices=["stick-slip", "smooth", "sign"], default="stick-slip",
                   help="rolling resistance N f sign(w): stick-slip (default: exact, a wheel "
                   "below break-away stays at rest, switches located as events), smooth "
                   "(tanh(w/SPEED) with --sign-smoothing) or sign (plain, no events)")
    s.add_argument("--sign-smoothing", type=positive, default=1e-4, metavar="SPEED",
                   help="with --friction smooth: the speed of tanh(w/SPEED), rad/s "
                   "(default 1e-4)")
    s.add_argument("--wheel-slip", action="store_true",
                   help="let the wheels slide where their friction force would leave the "
                   "friction cone (mu N with load transfer): the reduced model while every "
                   "wheel rolls, Coulomb sliding in all coordinates while one slides; the "
                   "report names each slip interval (rolling resistance smoothed with "
                   "--sign-smoothing; DOP853 while rolling, Radau while sliding)")
    s.add_argument("--brake", default="", metavar="ANGLES",
                   help="with --wheel-slip: wheel angles (e.g. alpha1,alpha2) locked from "
                   "t = 0 by a brake that holds them (their speed set to 0, the rest of "
                   "--initial kept): a robot whose wheels lock at speed")
    s.add_argument("--batch", type=integer(1, 10**8), metavar="N",
                   help="simulate N robots at once (RK4 steps of --dt, constant torques); "
                   "--output gets each robot's final state and parameters")
    s.add_argument("--vary", type=fraction, default=0.0, metavar="FRACTION",
                   help="with --batch: draw each inertial parameter (masses, inertias, "
                   "centre-of-mass offsets that are not kinematic) within +-FRACTION")
    _draw(s, "--vary")
    _seed(s)
    i = sub.add_parser("inverse", help="inverse dynamics: the torques a prescribed motion needs")
    _motion_options(i, "motion t, q, u and the torques")
    i.add_argument("--trajectory", default="figure8",
                   help="figure8 (default), circle, line, or a CSV: timed waypoints t,x,y "
                   "(a path), or t and the wheel angles (e.g. t,alpha1,alpha2)")
    i.add_argument("--duration", type=TIME, help="seconds (default: the path's own)")
    i.add_argument("--dt", type=TIME, default=0.01, help="sampling (default 0.01 s)")
    _path_options(i, "--period", "--path-period")


def _path_options(p, *period_flags) -> None:
    """The built-in paths' options; the figure-eight's period is ``period_flags`` (track
    and study use --period for the control period)."""
    p.add_argument("--size", type=LENGTH, help="figure8: half-width a in m (default 1)")
    p.add_argument(*period_flags, dest="path_period", type=TIME,
                   help="figure8: period in s (default 20)")
    p.add_argument("--radius", type=LENGTH, help="circle: radius in m (default 0.5)")
    p.add_argument("--speed", type=SPEED, help="circle, line: speed in m/s "
                   "(default 0.2 and 0.3)")
    p.add_argument("--heading", type=finite, help="line: heading in rad (default 0)")
    p.add_argument("--facing", type=finite, metavar="RAD",
                   help="the robot's heading held at RAD (turning at --facing-rate) "
                   "instead of along the path: a holonomic base strafes")
    p.add_argument("--facing-rate", type=finite, metavar="RAD_PER_S",
                   help="with --facing: the heading turns at this rate (default 0)")
    p.add_argument("--ends", choices=("moving", "rest"),      # paths.ENDS, without SciPy
                   help="waypoints: the spline starts and ends "
                   "moving (default; zero jerk) or at rest (heading along the first and "
                   "last chords)")


def _draw(p, spread: str) -> None:
    p.add_argument("--draw", metavar="NAMES",
                   help=f"the parameters {spread} draws, comma-separated (default: the "
                   "inertial ones; a wheel radius or track changes the kinematics)")


def _control_options(p) -> None:
    _robot(p)
    _quiet(p)
    p.add_argument("--trajectory", default="figure8",
                   help="figure8 (default), circle, line, or a CSV of timed waypoints t,x,y")
    _path_options(p, "--path-period")
    p.add_argument("--mismatch", type=fraction, default=0.0, metavar="F",
                   help="draw each inertial parameter of the simulated plant (masses, "
                   "inertias, centre-of-mass offsets that are not kinematic) within +-F "
                   "(e.g. 0.2); the controller keeps the nominal model")
    _draw(p, "--mismatch")
    _seed(p)
    p.add_argument("--period", type=TIME, default=0.01,
                   help="control sample period in s, zero-order hold (default 0.01)")
    p.add_argument("--duration", type=TIME, help="seconds of the path (default: its own)")
    p.add_argument("--k-p", dest="k_p", type=positive,
                   help="wheel-angle gain, 1/s^2 (default 25)")
    p.add_argument("--k-d", dest="k_d", type=positive, help="wheel-speed gain, 1/s (default 10)")
    p.add_argument("--adapt", type=positive, help="adaptation rate of the adaptive controller "
                   "(default 200)")


def _control_parsers(sub) -> None:
    t = sub.add_parser("track", help="track a path with a model-based controller")
    _control_options(t)
    t.add_argument("--controller", default="computed-torque",
                   help="computed-torque (default), adaptive, pd or kinematic")
    t.add_argument("--plot", metavar="FILE",
                   help="path, errors, torques, friction use (.png/.pdf/.svg)")
    t.add_argument("--animate", metavar="GIF", help="a GIF of the robot following the path")
    t.add_argument("--output", "-o", metavar="CSV",
                   help="the run as CSV (SI units; '-': standard output)")
    t.add_argument("--format", choices=["text", "json"], default="text",
                   help="the report as text (default) or JSON (strict: no NaN)")
    t.add_argument("--pose-noise", type=nonnegative, default=0.0, metavar="M",
                   help="measurement noise on x, y (standard deviation, m)")
    t.add_argument("--heading-noise", type=nonnegative, default=0.0, metavar="RAD",
                   help="measurement noise on the heading (standard deviation, rad)")
    t.add_argument("--speed-noise", type=nonnegative, default=0.0, metavar="RAD_PER_S",
                   help="measurement noise on the wheel speeds (standard deviation, rad/s)")
    t.add_argument("--encoder-ticks", type=integer(1, 2**30), metavar="N",
                   help="quantize the wheel angles to N ticks per turn (speeds from ticks)")
    s = sub.add_parser("study", help="Monte Carlo of controllers over parameter uncertainty "
                       "(Dask)")
    _control_options(s)
    s.add_argument("--controller", default="computed-torque,adaptive",
                   help="comma-separated controllers (default computed-torque,adaptive)")
    s.add_argument("--samples", type=integer(1, 10**6), default=100,
                   help="plants drawn (default 100, at most 10^6)")
    s.add_argument("--scheduler", default=None,
                   help="a Dask scheduler ADDRESS; default: a LocalCluster on this machine; "
                   "'single' runs in this process")
    s.add_argument("--kp-grid", help="also vary the wheel-angle gain over these values")
    s.add_argument("--no-slip-check", action="store_true",
                   help="skip the friction-force recovery (faster)")
    s.add_argument("--plot", metavar="FILE", help="error distribution per controller")
    s.add_argument("--output", "-o", metavar="CSV",
                   help="every run's parameters and metrics (CSV; '-': standard output)")


#: The format of ``appell derive`` that each output extension stands for.
DERIVE_EXTENSIONS = {".txt": "text", ".tex": "latex", ".json": "json"}


def _derive(args) -> int:
    from . import derive
    from .files import Outputs, check_target
    from .printing import FORMATS
    target = check_target(args.output, "--output", tuple(DERIVE_EXTENSIONS), stdout=True)
    fmt = args.format or "text"
    if target is not None and target.path is not None:
        implied = DERIVE_EXTENSIONS[target.path.suffix.lower()]
        if args.format is not None and args.format != implied:
            raise AppellError(f"--output {args.output}: the extension says {implied}, "
                              f"--format says {args.format}")
        fmt = implied
    text = FORMATS[fmt](derive(robot_spec(args)))
    if target is None:
        sys.stdout.write(text)
    else:
        with Outputs() as outputs:
            outputs.add_text(target, text)
        if target.path is not None:
            print(f"wrote {target} ({fmt})")
    return 0


def _verify(args) -> int:
    from .verify.report import verify_robot
    report = verify_robot(robot_spec(args), numeric=args.numeric, source=args.robot)
    sys.stdout.write(report.text())
    return 0 if report.ok else 1


def _report(text: str, args) -> int:
    """The report in words: on standard output, or standard error when the data went
    there (``--output -``)."""
    stream = sys.stderr if getattr(args, "output", None) == "-" else sys.stdout
    stream.write(text)
    return 0


def _simulate(args) -> int:
    from .motion import run_simulate
    return _report(run_simulate(args), args)


def _inverse(args) -> int:
    from .motion import run_inverse
    return _report(run_inverse(args), args)


def _track(args) -> int:
    from .control.commands import run_track
    return _report(run_track(args), args)


def _study(args) -> int:
    from .control.commands import run_study
    return _report(run_study(args), args)


def _emulate(args) -> int:
    import asyncio
    import logging

    from .emulator.listen import close, open_listeners
    from .emulator.stop import Stopper
    from .files import CSV, check_targets
    from .progress import set_quiet, stage
    if args.port and args.port + args.robots - 1 > 65535:
        raise AppellError(f"--port {args.port} + --robots {args.robots} - 1 is not a valid "
                          "port (at most 65535)")
    if args.namespace is not None and not (args.ros2 or args.bag):
        raise AppellError("--namespace names the ROS 2 nodes: give --ros2 or --bag too")
    if args.ros2:                   # what to install is said before any derivation
        from .ros2.node import require
        require()
    speed = args.speedup or 1.0
    commands = None
    if args.commands is not None:
        from .emulator.script import read_commands
        from .robots import load_robot
        from .robots.mobility import mobility
        holonomic = mobility(load_robot(args.robot)).type[0] == 3   # no derivation
        commands = read_commands(args.commands, args.robots, holonomic)
    bag_path = None
    if args.bag is not None:
        from .ros2.bag import check_target
        bag_path = check_target(args.bag)
    targets = check_targets(args, {"log": CSV, "aria_params": (".p",)})
    log = targets["log"]
    set_quiet(args.quiet)
    logging.basicConfig(level=logging.WARNING if args.quiet else logging.INFO,
                        format="appell emulate: %(message)s", stream=sys.stderr)
    # the ports first: one taken is said now, not after the model's derivation
    last = f"-{args.port + args.robots - 1}" if args.robots > 1 else ""
    where = (f"port {args.host}:{args.port}{last}" if args.port else
             f"{args.robots} successive free port{'s' if args.robots > 1 else ''} on {args.host}")
    listeners, view_listener = [], None
    try:
        with stage(f"opening {where}"):
            listeners = open_listeners(args.host, args.port, args.robots)
    except (OSError, UnicodeError) as exc:      # UnicodeError: a host name IDNA refuses
        raise AppellError(f"cannot listen on {args.host}:{args.port}: "
                          f"{getattr(exc, 'strerror', None) or exc}") from None
    try:
        if args.view:
            try:
                with stage(f"opening the live view's port 127.0.0.1:{args.view_port}"):
                    view_listener = open_listeners("127.0.0.1", args.view_port, 1)[0]
            except OSError as exc:
                raise AppellError(f"cannot listen on 127.0.0.1:{args.view_port} (--view-port)"
                                  f": {exc.strerror or exc}") from None
        emu = _emulator(args, log, listeners, view_listener, stage)
    except BaseException:
        close([*listeners, *([view_listener] if view_listener else [])])
        raise

    bridge = recorder = None

    def ready(emu):
        nonlocal bridge, recorder
        if args.ros2:
            from .ros2.node import RosBridge
            bridge = RosBridge(emu, args.namespace, sim_time=speed != 1.0)
            bridge.start()
        if commands is not None:
            from .emulator.script import CommandScript
            emu.sip_listeners.append(CommandScript(emu, commands))
        if bag_path is not None:
            from .ros2.bag import BagRecorder
            from .ros2.rosaria import names
            recorder = BagRecorder(emu, bag_path, names(emu.count, args.namespace))
            emu.sip_listeners.append(recorder)
        if targets["aria_params"] is not None:
            from .files import Outputs
            from .robots.aria import parameter_file
            drive = emu.world.drive
            with Outputs() as outputs:
                outputs.add_text(targets["aria_params"], parameter_file(
                    emu.world.spec, drive.half_track, drive.holonomic))
            from .robots.aria import emulator_of
            subtype = emulator_of(emu.world.spec).subtype
            print(f"appell emulate: wrote {targets['aria_params']}, ARIA's parameter file for "
                  f"subtype {subtype}: copy it into ARIA's params directory as "
                  f"{subtype}.p", file=sys.stderr, flush=True)   # stdout: the ready line
        ports = emu.ports
        where = f"{args.host}:{ports[0]}" + (f"-{ports[-1]}" if len(ports) > 1 else "")
        print(f"appell emulate: {emu.world.spec.name} x {len(ports)} listening on {where}",
              flush=True)
        if emu.view is not None:
            print(f"appell emulate: live view on {emu.view.url}", flush=True)

    async def run():
        from .emulator.server import run as serve
        # SIGTERM, Ctrl-C and --duration stop the emulator whatever its loop is doing:
        # clients closed, the log put in place (--duration counts from here, the world
        # built: a long derivation does not eat it)
        # the forced stop's timer is on the wall clock: --duration in it, or none at 'max'
        wall = None if args.duration is None or speed == float("inf") else args.duration / speed
        stopper = Stopper().install(wall)
        try:
            await serve(emu, args.duration, ready)
        finally:
            stopper.uninstall()
            if bridge is not None:
                bridge.stop()
            if recorder is not None:
                recorder.close()
                print(f"appell emulate: wrote {bag_path} ({recorder.messages} messages)",
                      file=sys.stderr)
    try:
        with asyncio.Runner(loop_factory=_loop_factory(speed)) as runner:
            runner.run(run())
    except (asyncio.CancelledError, KeyboardInterrupt):
        print("appell emulate: stopped", file=sys.stderr)
    except (OSError, UnicodeError) as exc:
        raise AppellError(f"cannot listen on {args.host}:{args.port}: "
                          f"{getattr(exc, 'strerror', None) or exc}") from None
    return 0


def _loop_factory(speed: float):
    """The emulator's event loop: the machine's clock, K times it, or its own time."""
    import asyncio
    if speed == 1.0:
        return asyncio.new_event_loop
    from .emulator.clock import ScaledTimeLoop, VirtualTimeLoop
    return VirtualTimeLoop if speed == float("inf") else lambda: ScaledTimeLoop(speed)


def _emulator(args, log, listeners, view_listener, stage):
    """The emulator of ``appell emulate``'s arguments on its open sockets, its map loaded
    and its world built (the model derived and compiled), each a stage line."""
    from .emulator.server import Emulator
    world_map = None
    if args.map is not None:
        from .emulator.maps import load_map
        with stage(f"loading map {args.map}"):
            world_map = load_map(args.map)
    robots = (f"{args.robots} robots, their" if args.robots > 1 else "the robot, its")
    with stage(f"building the world: {robots} model and placement"):
        return Emulator(args.robot, args.robots, args.host, args.port, log,
                        log_every=args.log_every, world_map=world_map, seed=args.seed,
                        view=("127.0.0.1", args.view_port) if args.view else None,
                        wheel_slip=args.wheel_slip, sonar_model=args.sonar,
                        listeners=listeners, view_listener=view_listener)


def _replay(args) -> int:
    import asyncio

    from . import load_robot
    from .emulator.replay import ReplaySource
    from .emulator.stop import Stopper
    from .emulator.view import View
    world_map = None
    if args.map is not None:
        from .emulator.maps import load_map
        world_map = load_map(args.map)
    source = ReplaySource(args.log, load_robot(args.robot), world_map, args.speed)

    async def run():
        stopper = Stopper().install(args.duration)
        view = View(source, "127.0.0.1", args.view_port)
        try:
            await view.start()
            print(f"appell replay: {source.count} robot(s), {source.t1 - source.t0:.1f} s of "
                  f"{args.log}, on {view.url}", flush=True)
            if args.duration is None:
                await asyncio.Event().wait()
            else:
                await asyncio.sleep(args.duration)
        finally:
            stopper.uninstall()
            await view.stop()
    try:
        asyncio.run(run())
    except (asyncio.CancelledError, KeyboardInterrupt):
        print("appell replay: stopped", file=sys.stderr)
    except OSError as exc:
        raise AppellError(f"cannot serve the view on 127.0.0.1:{args.view_port}: "
                          f"{exc.strerror or exc}") from None
    return 0


def _robots(args) -> int:
    from .robots import builtin_robots, load_robot
    from .robots.mobility import mobility
    for name in builtin_robots():
        spec = load_robot(name)
        kind = mobility(spec).type
        print(f"{name:<18} ({kind[0]},{kind[1]})  {spec.description}")
    return 0


def _error(message: str) -> None:
    """The one line a user sees: control characters from file names, CSV headers or
    robot files shown as escapes, never sent to the terminal."""
    from .escaping import plain_text
    print(f"appell: error: {plain_text(message)}", file=sys.stderr)


def _one_line_warnings() -> None:
    """Warnings as ``appell: warning: ...``, one line each, not Python's two-line form."""
    import warnings
    from .escaping import plain_text

    def show(message, category, filename, lineno, file=None, line=None):
        from .progress import break_line
        break_line()                       # a stage's begun line is ended first
        print(f"appell: warning: {plain_text(str(message))}", file=file or sys.stderr)
    warnings.showwarning = show


def main(argv: list[str] | None = None) -> int:
    _one_line_warnings()
    parser = _parser()
    if not (sys.argv[1:] if argv is None else argv):
        parser.print_help(sys.stderr)          # bare `appell`: the commands
        return 2
    args, unknown = parser.parse_known_args(argv)
    if unknown:                                # the subcommand's own usage, not the top's
        parser.subcommands[args.command].error(f"unrecognized arguments: {' '.join(unknown)}")
    from .progress import quiet, set_quiet
    was_quiet = quiet()             # the library is silent; a command says its stages
    set_quiet(getattr(args, "quiet", False))
    try:
        commands = {"derive": _derive, "verify": _verify, "simulate": _simulate,
                    "inverse": _inverse, "track": _track, "study": _study, "emulate": _emulate,
                    "replay": _replay, "robots": _robots}
        import numpy as np
        with np.errstate(all="ignore"):     # results are checked for being finite instead
            return commands[args.command](args)
    except AppellError as exc:
        _error(str(exc))
        return 2
    except OSError as exc:              # the machine said no (a name too long, a full disk)
        where = f"{exc.filename}: " if exc.filename else ""
        _error(f"{where}{exc.strerror or exc}")
        return 2
    except KeyboardInterrupt:
        print("appell: interrupted", file=sys.stderr)
        return 130
    finally:
        set_quiet(was_quiet)


if __name__ == "__main__":
    sys.exit(main())
