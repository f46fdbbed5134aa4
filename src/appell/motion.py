"""The ``appell simulate`` and ``appell inverse`` commands: the Python API, glued and reported.

Each command derives and compiles the model, computes the motion, recovers the
contact forces, writes the requested files and returns a report in words.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.integrate import simpson

from .errors import AppellError


def _prepare(args):
    from . import derive, load_robot
    from .numeric import compile_model
    model = derive(load_robot(args.robot))
    return model, compile_model(model, backend=args.backend)


def _numbers(text: str, option: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise AppellError(f"{option}: {text!r} is not a comma-separated list of numbers") from None


def parse_torques(text: str, input_names):
    """'0.05,0.02' -> constants; otherwise the path of a CSV torque table."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        path = Path(text)
        if not path.is_file():
            raise AppellError(f"--torques: {text!r} is neither numbers ({','.join(input_names)}) "
                              "nor an existing CSV file") from None
        return path
    if len(values) != len(input_names):
        raise AppellError(f"--torques: expected {len(input_names)} values "
                          f"({', '.join(input_names)}), got {len(values)}")
    return values


def parse_initial(text: str, compiled) -> tuple[np.ndarray, np.ndarray]:
    """'beta=0.3,alpha1_dot=2' -> (q0, u0); everything else 0."""
    q0, u0 = np.zeros(compiled.n), np.zeros(compiled.m)
    for item in filter(None, (s.strip() for s in text.split(","))):
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq:
            raise AppellError(f"--initial: {item!r} is not NAME=VALUE")
        try:
            v = float(value)
        except ValueError:
            raise AppellError(f"--initial: {name} = {value!r} is not a number") from None
        if name in compiled.coordinate_names:
            q0[compiled.coordinate_names.index(name)] = v
        elif name in compiled.speed_names:
            u0[compiled.speed_names.index(name)] = v
        else:
            raise AppellError(f"--initial: {name!r} is not a coordinate or independent speed "
                              f"of {compiled.name} ({', '.join(compiled.coordinate_names)}; "
                              f"{', '.join(compiled.speed_names)})")
    return q0, u0


def energy_lines(compiled, motion) -> list[str]:
    """Drive work = kinetic energy change + dissipated energy, from the samples."""
    kinetic = [0.5 * u @ compiled.mass_matrix(q) @ u for q, u in
               zip(motion.q[[0, -1]], motion.u[[0, -1]])]
    power = [compiled.inputs(q, tau) @ u for q, u, tau in zip(motion.q, motion.u, motion.tau)]
    work = simpson(power, x=motion.t) if len(motion.t) > 2 else 0.0
    change = kinetic[1] - kinetic[0]
    return [f"energy: drive work {work:.6g} J = kinetic energy change {change:.6g} J "
            f"+ dissipated {work - change:.6g} J (rolling resistance)"]


def pose_lines(compiled, motion) -> list[str]:
    names = compiled.pose_names or compiled.coordinate_names[:3]
    idx = [compiled.coordinate_names.index(n) for n in names]
    final = ", ".join(f"{n} = {motion.q[-1, i]:.6g}" for n, i in zip(names, idx))
    xy = motion.q[:, idx[:2]]
    length = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
    return [f"final pose: {final} (m, rad); path length {length:.4g} m"]


def _finish(args, model, compiled, motion, head: list[str], reference=None) -> str:
    from .contact import contact_forces, slip_report
    lines = list(head)
    lines += pose_lines(compiled, motion)
    for j, name in enumerate(motion.input_names):
        tau = motion.tau[:, j]
        lines.append(f"torque {name}: {tau.min():.4g} to {tau.max():.4g} N m, "
                     f"RMS {np.sqrt(np.mean(tau ** 2)):.4g} N m")
    lines += energy_lines(compiled, motion)
    forces = contact_forces(model, compiled, motion, load_transfer=not args.no_load_transfer)
    lines.append(slip_report(forces).rstrip())
    if args.output:
        motion.to_csv(args.output)
        lines.append(f"wrote {args.output} ({len(motion.t)} rows: {','.join(motion.columns)})")
    if args.contacts:
        forces.to_csv(args.contacts)
        lines.append(f"wrote {args.contacts} (contact forces)")
    if args.plot:
        from .plotting import plot_motion
        plot_motion(motion, forces, reference, title=head[0], path=args.plot)
        lines.append(f"wrote {args.plot}")
    return "\n".join(lines) + "\n"


def run_simulate(args) -> str:
    from .simulate import simulate
    if args.duration <= 0 or args.dt <= 0:
        raise AppellError("--duration and --dt must be positive")
    if args.sign_smoothing < 0:
        raise AppellError("--sign-smoothing must not be negative")
    model, compiled = _prepare(args)
    torques = parse_torques(args.torques, compiled.input_names)
    q0, u0 = parse_initial(args.initial, compiled)
    if "sign_smoothing_speed" in compiled.parameter_names:
        compiled = compiled.with_parameters(sign_smoothing_speed=args.sign_smoothing)
    if args.batch is not None:
        return _simulate_batch(args, model, compiled, torques, q0, u0)
    motion = simulate(compiled, q0, u0, torques, args.duration, method=args.method,
                      dt=args.dt)
    what = (f"torques from {torques}" if isinstance(torques, Path) else "torques " +
            ", ".join(f"{n} = {v:g}" for n, v in zip(compiled.input_names, torques)) + " N m")
    smooth = (f"; rolling-resistance sign smoothed below {args.sign_smoothing:g} rad/s"
              if args.sign_smoothing > 0 and "sign_smoothing_speed" in compiled.parameter_names
              else "")
    head = [f"appell simulate {compiled.name}: {args.duration:g} s by {args.method}, {what}"
            f" ({compiled.backend} backend{smooth})"]
    return _finish(args, model, compiled, motion, head)


def _simulate_batch(args, model, compiled, torques, q0, u0) -> str:
    import time

    from .files import write_csv
    from .simulate import draw_parameters, inertial_parameters, simulate_batch
    if args.batch < 1:
        raise AppellError("--batch must be at least 1")
    if isinstance(torques, Path):
        raise AppellError("--batch takes constant --torques, not a table")
    varied = inertial_parameters(model) if args.vary else ()
    P = draw_parameters(compiled, varied, args.vary, args.batch, args.seed, model=model)
    clock = time.perf_counter()
    runs = simulate_batch(compiled, q0, u0, torques, args.duration, args.dt, parameters=P,
                          samples=2)
    wall = time.perf_counter() - clock
    steps = args.batch * int(round(args.duration / args.dt))
    lines = [f"appell simulate {compiled.name}: {args.batch} robots, {args.duration:g} s in "
             f"RK4 steps of {args.dt:g} s ({compiled.backend} backend): {steps:.3g} "
             f"robot-steps in {wall:.3g} s ({steps / wall:.3g} robot-steps/s)"]
    if varied:
        lines.append(f"each of {', '.join(varied)} drawn within +-{args.vary:g} "
                     f"(seed {args.seed}); normal loads from the statics of each draw")
    ok = ~runs.failed
    for name in (compiled.pose_names or compiled.coordinate_names[:3]):
        j = compiled.coordinate_names.index(name)
        final = runs.q[ok, -1, j]
        if final.size:
            lines.append(f"final {name}: mean {final.mean():.6g}, std {final.std():.3g}, "
                         f"from {final.min():.6g} to {final.max():.6g}")
    if runs.failed.any():
        lines.append(f"{int(runs.failed.sum())} robot(s) stopped early (non-finite state or "
                     f"singular M): rows {np.flatnonzero(runs.failed)[:10].tolist()}")
    lines.append("(contact forces and slip are checked for single runs, not batches)")
    if args.output:
        shown = list(varied) + ([s.normal_load.name for s in model.system.supports]
                                if varied else [])
        cols, rows = runs.final_table(
            {n: P[:, compiled.parameter_names.index(n)] for n in shown})
        write_csv(cols, rows, args.output)
        lines.append(f"wrote {args.output} ({args.batch} rows: {','.join(cols)})")
    if args.plot:
        raise AppellError("--plot is for single runs; use --output with --batch")
    return "\n".join(lines) + "\n"


def _trajectory(args, compiled):
    """(kind, object, words): a PlanarPath, or (t, angles) wheel trajectories from a CSV."""
    from .paths import PATHS, path_from
    options = {k: getattr(args, k) for k in ("size", "period", "radius", "speed", "heading")
               if getattr(args, k) is not None}
    name = args.trajectory
    if name in PATHS:
        shown = ", ".join(f"{k} {v:g}" for k, v in options.items())
        return "path", path_from(name, **options), f"{name}{' (' + shown + ')' if shown else ''}"
    file = Path(name)
    if not file.is_file() or options:
        path_from(name, **options)             # the error that says what is wrong
    header = file.read_text(encoding="utf-8", errors="replace").splitlines()[:1]
    columns = [c.strip() for c in header[0].split(",")] if header else []
    wheels = [s[:-4] for s in compiled.speed_names]
    if "x" in columns and "y" in columns:
        return "path", path_from(file), f"waypoints from {file}"
    if all(w in columns for w in wheels):
        data = _wheel_table(file, columns, wheels)
        return "wheels", data, f"wheel trajectories from {file}"
    raise AppellError(f"{file}: a trajectory CSV needs columns t,x,y (waypoints) or "
                      f"t,{','.join(wheels)} (wheel angles); found {','.join(columns)}")


def _wheel_table(file: Path, columns, wheels):
    try:
        table = np.loadtxt(file, delimiter=",", skiprows=1, ndmin=2)
    except ValueError as exc:
        raise AppellError(f"{file}: bad number in the wheel table ({exc})") from None
    if "t" not in columns:
        raise AppellError(f"{file}: no column t")
    return table[:, columns.index("t")], table[:, [columns.index(w) for w in wheels]]


def run_inverse(args) -> str:
    from .inverse import inverse_path, inverse_wheels
    if args.dt <= 0 or (args.duration is not None and args.duration <= 0):
        raise AppellError("--duration and --dt must be positive")
    model, compiled = _prepare(args)
    kind, traj, words = _trajectory(args, compiled)
    reference = None
    if kind == "path":
        duration = args.duration if args.duration is not None else traj.duration
        motion = inverse_path(compiled, traj, duration=duration, dt=args.dt)
        reference = traj.position(np.linspace(0, duration, 400))
    else:
        t, angles = traj
        motion = inverse_wheels(compiled, t, angles)
    head = [f"appell inverse {compiled.name}: {words}, {motion.t[-1]:g} s sampled every "
            f"{args.dt:g} s ({compiled.backend} backend)"]
    return _finish(args, model, compiled, motion, head, reference)
