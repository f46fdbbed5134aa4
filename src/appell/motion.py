"""The ``appell simulate`` and ``appell inverse`` commands: the Python API, glued and reported.

Each command derives and compiles the model, computes the motion, recovers the
contact forces, writes the requested files and returns a report in words.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.integrate import simpson

from .errors import AppellError
from .progress import bar, stage

BAR_STEPS = 1000        # a simulation's bar moves by a thousandth of its duration


def _prepare(args, spec):
    from . import derive
    from .numeric import compile_model
    model = derive(spec)
    return model, compile_model(model, backend=args.backend)


def _targets(args):
    """Every output checked before the run (appell.files)."""
    from .files import CSV, PLOT, check_targets
    return check_targets(args, {"output": CSV, "plot": PLOT, "contacts": CSV})


def _input_names(spec) -> list[str]:
    return list(spec.input_names)


def _sample_bytes(spec) -> int:
    """Memory one recorded sample costs along the way: the motion, the recovered
    contact forces, the CSV text and the plot (a generous estimate)."""
    columns = 1 + 2 * len(spec.coordinate_names) + len(_input_names(spec))
    contacts = 4 * len(spec.wheels) + len(spec.passive_castors)
    return 8 * 12 * (columns + contacts) + 24 * columns


def check_run_size(spec, samples: int, what: str, advice: str) -> None:
    """A single run of ``samples`` recorded samples fits the limits (appell.options)."""
    from .options import check_memory, check_samples
    check_samples(samples, what, advice)
    check_memory(samples * _sample_bytes(spec), what, advice)


def parse_torques(text: str, input_names, flag: str = "--torques"):
    """'0.05,0.02' -> constants; otherwise the path of a CSV table (t and one column per
    input)."""
    from .options import number_list
    from .tables import exists
    if exists(text):
        return Path(text)
    if Path(text).suffix.lower() == ".csv":
        raise AppellError(f"{flag}: {text!r} is neither numbers "
                          f"({','.join(input_names)}) nor an existing CSV file")
    return number_list(text, flag, len(input_names), names=list(input_names))


def parse_initial(text: str, compiled) -> tuple[np.ndarray, np.ndarray]:
    """'beta=0.3,alpha1_dot=2' -> (q0, u0); everything else 0."""
    return initial_values(text, compiled.name, compiled.coordinate_names,
                          compiled.speed_names)


def initial_values(text: str, robot: str, coordinate_names, speed_names
                   ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`parse_initial` by the names alone: a robot file's, before it is derived."""
    from .options import number_list
    n, m = len(coordinate_names), len(speed_names)
    q0, u0 = np.zeros(n), np.zeros(m)
    items = list(filter(None, (s.strip() for s in text.split(","))))
    if len(items) > n + m:
        raise AppellError(f"--initial: {len(items)} values for {n + m} "
                          "coordinates and speeds")
    for item in items:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq:
            raise AppellError(f"--initial: {item[:40]!r} is not NAME=VALUE")
        v = number_list(value, f"--initial {name[:40]}", 1)[0]
        if name in coordinate_names:
            q0[coordinate_names.index(name)] = v
        elif name in speed_names:
            u0[speed_names.index(name)] = v
        else:
            raise AppellError(f"--initial: {name[:40]!r} is not a coordinate or independent "
                              f"speed of {robot} ({', '.join(coordinate_names)}; "
                              f"{', '.join(speed_names)})")
    return q0, u0


def speed_names(spec) -> tuple[str, ...]:
    """The independent speeds' names as the model has them (``alpha1_dot``)."""
    return tuple(f"{s}_dot" for s in spec.independent_speeds)


def motor_lines(motors, motion) -> list[str]:
    """Currents, voltages and the power balance of a run driven through its motors."""
    lines = []
    for j, (motor, name) in enumerate(zip(motors, motion.input_names)):
        i, v = motion.current[:, j], motion.voltage[:, j]
        lines.append(f"motor {name}: current {i.min():.4g} to {i.max():.4g} A, voltage "
                     f"{v.min():.4g} to {v.max():.4g} V (ratio {motor.gear_ratio:g}, "
                     f"rotor {motor.reflected_inertia:.3g} kg m^2 at the wheel)")
    E = {k: float(e[-1]) for k, e in motion.energy.items()}
    magnetic = sum(0.5 * m.inductance * (motion.current[-1, j] ** 2 - motion.current[0, j] ** 2)
                   for j, m in enumerate(motors))
    if np.isfinite(E["electrical"]):
        lines.append(f"energy: electrical {E['electrical']:.6g} J = copper loss "
                     f"{E['copper']:.6g} J + magnetic {magnetic:.3g} J + gear loss "
                     f"{E['gear']:.6g} J + drive work {E['drive']:.6g} J")
    else:
        lines.append(f"energy: copper loss {E['copper']:.6g} J, gear loss {E['gear']:.6g} J, "
                     f"drive work {E['drive']:.6g} J (driven by current: the voltage's "
                     "L di/dt is not known)")
    return lines


def stick_lines(motion) -> list[str]:
    """Where each wheel's rolling resistance held it at rest (stick-slip runs)."""
    if not motion.stick_intervals:
        return []
    held = {}
    for term, mode, t0, t1 in motion.stick_intervals:
        if mode == 0 and t1 > t0:
            held.setdefault(term, []).append((t0, t1))
    if not held:
        return ["stick-slip: no wheel was held at rest"]
    out = []
    for term, spans in sorted(held.items()):
        shown = ", ".join(f"from {a:.6g} to {b:.6g} s" for a, b in spans[:4])
        more = f" and {len(spans) - 4} more times" if len(spans) > 4 else ""
        out.append(f"stick-slip: {motion.friction_slips[term]} held at exactly 0 "
                   f"{shown}{more}")
    return out


def pose_lines(compiled, motion) -> list[str]:
    names = compiled.pose_names or compiled.coordinate_names[:3]
    idx = [compiled.coordinate_names.index(n) for n in names]
    from .formatting import number
    final = ", ".join(f"{n} = {number(motion.q[-1, i])}" for n, i in zip(names, idx))
    xy = motion.q[:, idx[:2]]
    length = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
    return [f"final pose: {final} (m, rad); path length {number(length, 1.0, 4)} m"]


def check_finite(motion, what: str) -> None:
    """Every number of a motion finite, or an error that says where it stops being."""
    table = motion.table()
    bad = ~np.all(np.isfinite(table), axis=1)
    if bad.any():
        i = int(np.argmax(bad))
        raise AppellError(f"{what}: the numbers stop being finite at t = {motion.t[i]:.6g} s "
                          "(the motion is beyond floating point: make it smaller or slower)")


def _finish(args, targets, model, compiled, motion, head: list[str], reference=None,
            motors=()) -> str:
    from .contact import contact_forces, slip_report
    from .energy import energy_lines
    from .formatting import number, scale_of
    from .plotting import plot_motion
    check_finite(motion, head[0].split(":")[0])
    lines = list(head)
    lines += pose_lines(compiled, motion)
    largest = scale_of(motion.tau)
    for j, name in enumerate(motion.input_names):
        tau = motion.tau[:, j]
        n = lambda x: number(x, largest, 4)
        lines.append(f"torque {name}: {n(tau.min())} to {n(tau.max())} N m, "
                     f"RMS {n(np.sqrt(np.mean(tau ** 2)))} N m")
    lines += motor_lines(motors, motion) if motion.current is not None else \
        energy_lines(model, compiled, motion)
    lines += stick_lines(motion)
    forces = contact_forces(model, compiled, motion, load_transfer=not args.no_load_transfer)
    lines.append(slip_report(forces).rstrip())
    lines += write_outputs(targets, motion.columns, motion.table(), forces, lambda tmp: (
        plot_motion(motion, forces, reference, title=head[0], path=tmp, model=model)))
    return "\n".join(lines) + "\n"


def write_outputs(targets, columns, table, forces, plot) -> list[str]:
    """The CSV, the contact forces and the figure (``plot(path)``) where asked, every file
    or none, after the whole run; the report's lines saying what was written."""
    from .files import Outputs, csv_text
    with Outputs() as outputs:
        outputs.add_text(targets["output"], csv_text(columns, table))
        outputs.add(targets["contacts"], forces.to_csv)
        if targets["plot"]:
            outputs.add(targets["plot"], plot)
    what = {"output": f"{len(table)} rows: {','.join(columns)}", "contacts": "contact forces",
            "plot": ""}
    return [f"wrote {targets[key]}" + (f" ({text})" if text else "")
            for key, text in what.items() if targets[key]]


def run_simulate(args) -> str:
    from .arguments import robot_spec
    from .options import MAX_ROBOT_STEPS, check_memory, whole_steps
    from .simulate import simulate
    from .simulate.batch import check_draw
    from .simulate.errors import StallError
    from .simulate.run import command_table
    targets = _targets(args)
    if args.batch is not None and (targets["plot"] or targets["contacts"]):
        raise AppellError("--plot and --contacts are for single runs; use --output with --batch")
    spec = robot_spec(args)
    steps = whole_steps(args.duration, args.dt, "--duration", "--dt")
    drive, flag, command = _command(args)
    if args.wheel_slip:
        _check_wheel_slip(args, drive, flag, spec)
    elif args.brake:
        raise AppellError("--brake is for --wheel-slip runs")
    motors = ()
    if drive != "torque":
        from .actuators import motors_of
        motors = motors_of(spec)
        if args.batch is not None:
            raise AppellError(f"{flag} drives single runs; --batch takes --torques")
    torques = parse_torques(command, _input_names(spec), flag)
    if args.batch is None:
        check_run_size(spec, steps + 1, f"--duration {args.duration:g} at --dt {args.dt:g}",
                       "raise --dt or shorten --duration")
    else:
        if isinstance(torques, Path):
            raise AppellError("--batch takes constant --torques, not a table")
        if args.batch * steps > MAX_ROBOT_STEPS:
            raise AppellError(f"--batch {args.batch} x {steps} steps is {args.batch * steps:.3g} "
                              f"robot-steps, more than the limit of {MAX_ROBOT_STEPS:.0e}; "
                              "lower --batch, raise --dt or shorten --duration")
        per_robot = 8 * (6 * len(spec.coordinate_names) + 3 * len(spec.parameters) + 8) + 400
        check_memory(args.batch * per_robot, f"--batch {args.batch}", "lower --batch")
        if args.draw is not None and not args.vary:
            raise AppellError("--draw names what --vary draws: give --vary too")
        if args.vary:
            check_draw(spec, args.draw)
    # every argument checked before the derivation: the start values by name, a table read
    initial_values(args.initial, spec.name, spec.coordinate_names, speed_names(spec))
    commands = command_table(torques, _input_names(spec)) if isinstance(torques, Path) \
        else torques
    model, compiled = _prepare(args, spec)
    q0, u0 = parse_initial(args.initial, compiled)
    if args.wheel_slip:
        return _simulate_wheel_slip(args, targets, model, compiled, torques, q0, u0, commands)
    dry = compiled.layout.friction_terms > 0
    if dry and args.friction == "smooth":
        compiled = compiled.with_parameters(sign_smoothing_speed=args.sign_smoothing)
    if args.batch is not None:
        return _simulate_batch(args, targets, model, compiled, torques, q0, u0, steps)
    try:
        with bar(f"simulating {args.duration:g} s", BAR_STEPS) as shown:
            motion = simulate(compiled, q0, u0, commands, args.duration, method=args.method,
                              dt=args.dt, drive=drive, motors=motors, friction=args.friction,
                              progress=lambda t: shown.reach(t / args.duration))
    except StallError as exc:           # the advice in the CLI's own words
        raise StallError(exc.t, exc.evaluations, "use --friction stick-slip (the default) "
                         "or smooth, or --method rk4") from None
    unit = {"torque": "N m", "voltage": "V", "current": "A"}[drive]
    names = [f"{n}" if drive == "torque" else f"{drive[0].upper()}_{n}"
             for n in compiled.input_names]
    what = (f"{drive}s from {torques}" if isinstance(torques, Path) else f"{drive}s " +
            ", ".join(f"{n} = {v:g}" for n, v in zip(names, torques)) + f" {unit}")
    how = {"stick-slip": "rolling resistance stick-slip, exact",
           "smooth": f"rolling-resistance sign smoothed below {args.sign_smoothing:g} rad/s",
           "sign": "rolling resistance by the plain sign"}[args.friction] if dry else ""
    head = [f"appell simulate {compiled.name}: {args.duration:g} s by {args.method}, {what}"
            f" ({compiled.backend} backend{'; ' + how if how else ''})"]
    return _finish(args, targets, model, compiled, motion, head, motors=motors)


def _check_wheel_slip(args, drive: str, flag: str, spec) -> None:
    if drive != "torque":
        raise AppellError(f"--wheel-slip takes --torques, not {flag}")
    if args.batch is not None:
        raise AppellError("--wheel-slip simulates single runs, not --batch")
    if args.method != "DOP853":
        raise AppellError(f"--wheel-slip chooses its integrators (DOP853 while every wheel "
                          f"rolls, Radau while one slides): drop --method {args.method}")
    if args.friction != "stick-slip":
        raise AppellError("--wheel-slip smooths the rolling resistance (--sign-smoothing): "
                          f"drop --friction {args.friction}")
    names = spec.coordinate_names
    for b in _brakes(args):
        if b not in names:
            raise AppellError(f"--brake: {b[:40]!r} is not a coordinate of {spec.name} "
                              f"({', '.join(names)})")


def _brakes(args) -> tuple[str, ...]:
    return tuple(filter(None, (b.strip() for b in args.brake.split(","))))


def _simulate_wheel_slip(args, targets, model, compiled, torques, q0, u0, commands) -> str:
    """The --wheel-slip run; ``torques`` as given (constants or a path), ``commands`` read."""
    from .contact.report import ContactForces
    from .plotting import plot_motion
    from .simulate.run import SimulationResult
    from .simulate.wheel_slip import full_model, simulate_wheel_slip
    names = compiled.coordinate_names
    brakes = _brakes(args)                 # checked against the robot file's coordinates
    with stage(f"preparing {compiled.name}'s equations in all coordinates (wheel slip)"):
        fm = full_model(model, compiled.parameters, args.sign_smoothing)
    qd0 = compiled.qdot(q0, u0)
    for b in brakes:
        qd0[names.index(b)] = 0.0
    with bar(f"simulating {args.duration:g} s with wheel slip", BAR_STEPS) as shown:
        run = simulate_wheel_slip(model, compiled, q0, qd0, commands, args.duration,
                                  dt=args.dt, sign_smoothing=args.sign_smoothing,
                                  brakes=brakes, fm=fm,
                                  progress=lambda t: shown.reach(t / args.duration))
    u_index = [model.system.coords.qd.index(s) for s in model.u]
    motion = SimulationResult(run.t, run.q, run.qd[:, u_index], run.tau, names,
                              compiled.speed_names, compiled.input_names)
    forces = ContactForces(
        t=run.t, wheels=run.wheels, longitudinal=run.force[:, :, 0],
        lateral=run.force[:, :, 1], supports=run.supports, normal=run.normal,
        mu=np.where(np.isfinite(fm.mu), fm.mu, np.nan), load_transfer=True, indeterminate=(),
        determined=(), friction_names=tuple(s.name for s in model.friction), residual=0.0)
    what = (f"torques from {torques}" if isinstance(torques, Path) else "torques " +
            ", ".join(f"{n} = {v:g}" for n, v in zip(compiled.input_names, torques)) + " N m")
    braked = f"; {', '.join(brakes)} braked" if brakes else ""
    head = f"appell simulate {compiled.name} --wheel-slip: {args.duration:g} s, {what}{braked}"
    check_finite(motion, head.split(":")[0])
    lines = [head, *pose_lines(compiled, motion), *wheel_slip_lines(run, forces)]
    slid = [(iv.start, iv.end) for iv in run.intervals]
    lines += write_outputs(targets, run.columns, run.table(), forces, lambda tmp: plot_motion(
        motion, forces, title=head, path=tmp, model=model, slid=slid))
    return "\n".join(lines) + "\n"


def wheel_slip_lines(run, forces) -> list[str]:
    """The slip intervals a wheel-slip run simulated, its normal loads and its energy."""
    out = []
    for s, name in enumerate(run.supports):
        lo, hi = run.normal[:, s].min(), run.normal[:, s].max()
        lift = f" (lifts off from t = {run.t[int(np.argmax(run.normal[:, s] <= 0))]:.3f} s: " \
               "the rigid model is not valid there)" if lo <= 0 else ""
        out.append(f"normal load on {name}: {lo:.3f} to {hi:.3f} N{lift}")
    if not run.intervals:
        out.append(f"wheel slip: none; every wheel rolled (largest friction use "
                   f"{np.nanmax(forces.friction_use, initial=0.0):.3f} of its cone)")
    for iv in run.intervals:
        end = "the end of the run" if iv.open else f"{iv.end:.6g} s"
        out.append(f"wheel slip: {iv.wheel} slid from {iv.start:.6g} s to {end} "
                   f"(peak slip speed {iv.peak_slip:.4g} m/s)")
    power = np.einsum("nwk,nwk->n", run.force, run.slip)
    work = float(-simpson(power, x=run.t)) if len(run.t) > 2 else 0.0
    out.append(f"sliding friction dissipated {work:.6g} J; {run.switches} switch"
               f"{'' if run.switches == 1 else 'es'} of mode, the re-stick impulses took "
               f"{run.impulse_energy:.2g} J")
    return out


def _command(args) -> tuple[str, str, str]:
    """(drive, flag, text) of simulate's --torques, --voltages or --currents."""
    for drive, flag in (("torque", "torques"), ("voltage", "voltages"),
                        ("current", "currents")):
        text = getattr(args, flag, None)
        if text is not None:
            return drive, f"--{flag}", text
    raise AppellError("give --torques, --voltages or --currents")


def _simulate_batch(args, targets, model, compiled, torques, q0, u0, steps: int) -> str:
    import time

    from .files import Outputs, csv_text
    from .simulate import chosen_parameters, draw_parameters, simulate_batch
    varied = chosen_parameters(model, args.draw) if args.vary else ()
    P = draw_parameters(compiled, varied, args.vary, args.batch, args.seed, model=model)
    clock = time.perf_counter()
    runs = simulate_batch(compiled, q0, u0, torques, args.duration, args.dt, parameters=P,
                          samples=2, friction="stick-slip" if args.friction == "stick-slip"
                          else "sign")
    wall = time.perf_counter() - clock
    work = args.batch * steps
    lines = [f"appell simulate {compiled.name}: {args.batch} robots, {args.duration:g} s in "
             f"RK4 steps of {args.dt:g} s ({compiled.backend} backend): {work:.3g} "
             f"robot-steps in {wall:.3g} s ({work / max(wall, 1e-9):.3g} robot-steps/s)"]
    smoothing = compiled.parameters.get("sign_smoothing_speed", 0.0)
    if runs.switches is not None:
        lines.append(f"rolling resistance stick-slip, exact: {int(runs.switches.sum())} "
                     f"switches in all, {int(np.count_nonzero(runs.switches))} robots switched")
    elif compiled.layout.friction_terms:
        lines.append(f"rolling resistance sign(w) smoothed to tanh(w/{smoothing:g} rad/s)"
                     if smoothing > 0 else "rolling resistance by the plain sign")
    if varied:
        lines.append(f"each of {', '.join(varied)} drawn within +-{args.vary:g} "
                     f"(seed {args.seed}; a draw that makes a body's inertia unphysical is "
                     "drawn again); normal loads from the statics of each draw")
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
    if targets["output"]:
        shown = list(varied) + ([s.normal_load.name for s in model.system.supports]
                                if varied else [])
        cols, rows = runs.final_table(
            {n: P[:, compiled.parameter_names.index(n)] for n in shown})
        with Outputs() as outputs:
            outputs.add_text(targets["output"], csv_text(cols, rows))
        lines.append(f"wrote {targets['output']} ({args.batch} rows: {','.join(cols)})")
    return "\n".join(lines) + "\n"


def _trajectory(args, spec):
    """(kind, object, words): a PlanarPath, or (t, angles) wheel trajectories from a CSV."""
    from .arguments import path_options
    options = path_options(args)
    ends = options.pop("ends", None)
    turning = {k: options.pop(k) for k in ("facing", "facing_rate") if k in options}
    kind, trajectory, words = _planar_or_wheels(args.trajectory, options, ends, spec)
    if turning and kind != "path":
        raise AppellError(f"--trajectory {args.trajectory}: --facing applies to paths, not "
                          "to wheel-angle trajectories")
    if turning:
        from .inverse.dynamics import check_facing
        from .paths import path_from
        trajectory = path_from(trajectory, **turning)
        check_facing(spec, trajectory)
        words += f", facing {trajectory.start:g} rad turning at {trajectory.rate:g} rad/s"
    return kind, trajectory, words


def _planar_or_wheels(name, options, ends, spec):
    from .paths import PATHS, path_from
    from .escaping import plain_text
    from .tables import exists, read_table
    if name in PATHS:
        shown = ", ".join(f"{k} {v:g}" for k, v in options.items())
        return "path", path_from(name, ends=ends, **options), \
            f"{name}{' (' + shown + ')' if shown else ''}"
    if options or not (Path(name).suffix.lower() == ".csv" or exists(name)):
        path_from(name, **options)             # the error that says what is wrong
    wheels = [w.angle for w in spec.wheels if w.driven]
    header = read_table(name, [], "trajectory table", min_rows=0).header
    if {"t", "x", "y"} <= set(header):
        return "path", path_from(name, ends=ends), \
            f"waypoints from {name}{f' (ends at {ends})' if ends else ''}"
    if ends:
        raise AppellError(f"--trajectory {name}: --ends applies to waypoints (t,x,y), not to "
                          "wheel-angle trajectories")
    if {"t", *wheels} <= set(header):
        from .tables import check_increasing
        table = read_table(name, ["t", *wheels], "wheel-angle table", min_rows=2)
        check_increasing(table, "t")
        angles = np.column_stack([table.column(w) for w in wheels])
        return "wheels", (table.column("t"), angles), f"wheel trajectories from {name}"
    raise AppellError(f"{name}: a trajectory CSV needs columns t,x,y (waypoints) or "
                      f"t,{','.join(wheels)} (wheel angles); found "
                      f"{','.join(plain_text(h[:40]) for h in header[:20])}")


def run_inverse(args) -> str:
    from .arguments import robot_spec
    from .inverse import inverse_path, inverse_wheels
    from .options import steps_within, whole_steps
    targets = _targets(args)
    spec = robot_spec(args)
    kind, traj, words = _trajectory(args, spec)
    if kind == "path":
        if args.duration is not None:      # asked for: exactly that long
            steps = whole_steps(args.duration, args.dt, "--duration", "--dt")
        else:                              # the path's own: up to its last whole step
            if args.dt > traj.duration:
                raise AppellError(f"--dt {args.dt:g} is longer than the path's duration "
                                  f"{traj.duration:g} s")
            steps = steps_within(traj.duration, args.dt)
        duration = steps * args.dt
        samples = steps + 1
    else:
        samples = len(traj[0])
    check_run_size(spec, samples, f"{words} at --dt {args.dt:g}" if kind == "path" else words,
                   "raise --dt or shorten --duration" if kind == "path" else "use fewer rows")
    model, compiled = _prepare(args, spec)
    reference = None
    if kind == "path":
        motion = inverse_path(compiled, traj, duration=duration, dt=args.dt)
        reference = traj.position(np.linspace(0, duration, 400))
    else:
        t, angles = traj
        motion = inverse_wheels(compiled, t, angles)
    head = [f"appell inverse {compiled.name}: {words}, {motion.t[-1]:g} s sampled every "
            f"{args.dt:g} s ({compiled.backend} backend)"]
    if kind == "path" and args.duration is None and duration < traj.duration - 1e-9:
        head.append(f"  the path lasts {traj.duration:.6g} s: sampled to its last whole "
                    f"--dt step ({duration:g} s; --duration sets another)")
    if kind == "path":
        head += limit_lines(spec, traj, motion)
    from .robots.parts import jackknife_notes
    head += [f"  {n}" for n in jackknife_notes(spec, compiled.coordinate_names, motion.t,
                                                motion.q)]
    return _finish(args, targets, model, compiled, motion, head, reference)


def limit_lines(spec, path, motion) -> list[str]:
    """What the motion asks beyond the robot file's [limits] (inverse dynamics computes
    any motion; the report says which the robot could not make)."""
    from .control.references import LIMIT_UNITS, limit_ratios
    from .paths import flat_outputs
    if not spec.limits:
        return []
    flat = flat_outputs(path, motion.t)
    ratios = limit_ratios(flat.v, flat.v_dot, flat.omega, motion.tau, spec.limits)
    over = [f"{n} {r * spec.limits[n]:.3g} > {spec.limits[n]:g} {LIMIT_UNITS[n]}"
            for n, r in ratios.items() if r > 1 + 1e-9]
    return ([f"beyond the robot file's [limits]: {', '.join(over)} (the real robot cannot "
             "make this motion; appell track slows a path down until it can)"] if over else [])
