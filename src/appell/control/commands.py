"""The ``appell track`` and ``appell study`` commands over the control API."""
from __future__ import annotations

import json

from ..arguments import path_options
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
    """The numbers that go together: a whole number of control periods, bounded runs."""
    from ..options import MAX_CONTROL_STEPS, whole_steps
    if not 0 <= args.mismatch < 1:
        raise AppellError(f"--mismatch must be in [0, 1), got {args.mismatch:g}")
    if args.period <= 0:
        raise AppellError("--period must be positive")
    if args.duration is not None:
        steps = whole_steps(args.duration, args.period, "--duration", "--period")
        if steps > MAX_CONTROL_STEPS:
            raise AppellError(f"--duration {args.duration:g} is {steps} control periods, more "
                              f"than the limit of {MAX_CONTROL_STEPS}; raise --period or "
                              "shorten --duration")


def _draw(args):
    if args.draw is not None and not args.mismatch:
        raise AppellError("--draw names what --mismatch draws: give --mismatch too")
    return args.draw


def run_track(args) -> str:
    from ..files import CSV, GIF, PLOT, Outputs, check_targets, csv_text
    from .loop import Sensing
    from .tracking import summary, tracking_experiment
    _check(args)
    if args.controller not in CONTROLLERS:
        raise AppellError(f"--controller: unknown {args.controller!r}; choose one of "
                          f"{', '.join(CONTROLLERS)}")
    targets = check_targets(args, {"output": CSV, "plot": PLOT, "animate": GIF})
    sensing = Sensing(pose_noise=args.pose_noise, heading_noise=args.heading_noise,
                      speed_noise=args.speed_noise, encoder_ticks=args.encoder_ticks,
                      seed=args.seed)
    exp = tracking_experiment(args.robot, args.trajectory, args.controller,
                              mismatch=args.mismatch, seed=args.seed, period=args.period,
                              duration=args.duration, gains=gains_from(args), sensing=sensing,
                              path_options=path_options(args), draw=_draw(args))
    with Outputs() as outputs:          # every file, or none: after the whole run
        if targets["output"]:
            import numpy as np
            motion, ref = exp.result.motion, exp.result.reference
            cols = motion.columns + [f"{n}_ref" for n in motion.q_names[:3]] + ["position_error"]
            rows = np.column_stack([motion.table(), ref.q[:, :3], exp.result.position_error])
            outputs.add_text(targets["output"], csv_text(cols, rows))
        if targets["plot"]:
            from .plots import plot_tracking
            outputs.add(targets["plot"], lambda tmp: plot_tracking(exp, tmp))
        if targets["animate"]:
            from .plots import animate
            outputs.add(targets["animate"], lambda tmp: animate(exp, tmp))
    written = [t for t in targets.values() if t is not None]
    if args.format == "json":
        text = json.dumps({**exp.metrics, "notes": list(exp.notes),
                           "plant_parameters": exp.plant_parameters}, indent=2,
                          allow_nan=False) + "\n"     # strict JSON: never NaN or Infinity
    else:
        text = summary(exp) + "".join(f"wrote {w}\n" for w in written)
    return text


def run_study(args) -> str:
    from ..files import CSV, PLOT, Outputs, check_targets
    from ..options import number_list
    from .study import run_study
    from .study_plot import plot_study
    _check(args)
    controllers = tuple(c.strip() for c in args.controller.split(",") if c.strip())
    unknown = [c for c in controllers if c not in CONTROLLERS]
    if unknown or not controllers:
        raise AppellError(f"--controller: unknown {', '.join(u[:40] for u in unknown) or '(none)'}"
                          f"; choose from {', '.join(CONTROLLERS)}")
    grid = None
    if args.kp_grid:
        gains = number_list(args.kp_grid, "--kp-grid", check=lambda v: v > 0, max_count=100)
        grid = [{"k_p": v} for v in gains]
    runs = args.samples * len(controllers) * (len(grid) if grid else 1)
    if runs > 10**6:
        raise AppellError(f"--samples x controllers x --kp-grid is {runs} runs, more than the "
                          "limit of 1000000")
    targets = check_targets(args, {"output": CSV, "plot": PLOT})
    result = run_study(args.robot, args.trajectory, controllers, samples=args.samples,
                       mismatch=args.mismatch, seed=args.seed, gains_grid=grid,
                       scheduler=args.scheduler, check_slip=not args.no_slip_check,
                       duration=args.duration, period=args.period,
                       path_options=path_options(args),
                       options={"draw": _draw(args)} if args.draw is not None else None)
    lines = [result.summary().rstrip()]
    with Outputs() as outputs:
        outputs.add(targets["output"], result.to_csv)
        outputs.add(targets["plot"], lambda tmp: plot_study(result, tmp))
    lines += [f"wrote {t}" for t in targets.values() if t is not None]
    return "\n".join(lines) + "\n"
