"""The ``appell track`` and ``appell study`` commands over the control API."""
from __future__ import annotations

import json

from ..errors import AppellError
from .controllers import CONTROLLERS, Gains


def gains_from(args) -> Gains:
    g = Gains()
    values = {k: getattr(args, k) for k in ("k_p", "k_d", "adapt") if getattr(args, k, None)
              is not None}
    for k, v in values.items():
        if not v > 0:
            raise AppellError(f"--{k.replace('_', '-')} must be positive, got {v:g}")
    return Gains(**{**g.__dict__, **values})


def _check(args):
    if not 0 <= args.mismatch < 1:
        raise AppellError(f"--mismatch must be in [0, 1), got {args.mismatch:g}")
    if args.period <= 0:
        raise AppellError("--period must be positive")


def run_track(args) -> str:
    from ..files import write_csv
    from .loop import Sensing
    from .tracking import summary, tracking_experiment
    _check(args)
    if args.controller not in CONTROLLERS:
        raise AppellError(f"--controller: unknown {args.controller!r}; choose one of "
                          f"{', '.join(CONTROLLERS)}")
    sensing = Sensing(pose_noise=args.pose_noise, heading_noise=args.heading_noise,
                      speed_noise=args.speed_noise, encoder_ticks=args.encoder_ticks,
                      seed=args.seed)
    exp = tracking_experiment(args.robot, args.trajectory, args.controller,
                              mismatch=args.mismatch, seed=args.seed, period=args.period,
                              duration=args.duration, gains=gains_from(args), sensing=sensing)
    written = []
    if args.output:
        motion = exp.result.motion
        ref = exp.result.reference
        cols = motion.columns + [f"{n}_ref" for n in motion.q_names[:3]] + ["position_error"]
        import numpy as np
        rows = np.column_stack([motion.table(), ref.q[:, :3], exp.result.position_error])
        write_csv(cols, rows, args.output)
        written.append(args.output)
    if args.plot:
        from .plots import plot_tracking
        plot_tracking(exp, args.plot)
        written.append(args.plot)
    if args.animate:
        from .plots import animate
        animate(exp, args.animate)
        written.append(args.animate)
    if args.format == "json":
        text = json.dumps({**exp.metrics, "notes": list(exp.notes),
                           "plant_parameters": exp.plant_parameters}, indent=2) + "\n"
    else:
        text = summary(exp) + "".join(f"wrote {w}\n" for w in written)
    return text


def run_study(args) -> str:
    from .study import plot_study, run_study
    _check(args)
    controllers = tuple(c.strip() for c in args.controller.split(",") if c.strip())
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown or not controllers:
        raise AppellError(f"--controller: unknown {', '.join(unknown) or '(none)'}; choose "
                          f"from {', '.join(CONTROLLERS)}")
    if args.samples < 1:
        raise AppellError("--samples must be at least 1")
    grid = None
    if args.kp_grid:
        try:
            grid = [{"k_p": float(v)} for v in args.kp_grid.split(",")]
        except ValueError:
            raise AppellError(f"--kp-grid: {args.kp_grid!r} is not a list of numbers") from None
    result = run_study(args.robot, args.trajectory, controllers, samples=args.samples,
                       mismatch=args.mismatch, seed=args.seed, gains_grid=grid,
                       scheduler=args.scheduler, check_slip=not args.no_slip_check,
                       duration=args.duration, period=args.period)
    lines = [result.summary().rstrip()]
    if args.output:
        result.to_csv(args.output)
        lines.append(f"wrote {args.output}")
    if args.plot:
        plot_study(result, args.plot)
        lines.append(f"wrote {args.plot}")
    return "\n".join(lines) + "\n"
