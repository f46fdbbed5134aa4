"""One tracking experiment from names: robot, path, controller, mismatch -> result and metrics.

    >>> exp = tracking_experiment("amigobot", "figure8", "computed-torque", mismatch=0.2)
    >>> exp.metrics["rms_position_error_m"]

The plant is the robot's compiled model with each inertial parameter drawn within
+-mismatch (seeded); the controller keeps the nominal model.  The reference is
made feasible for the robot's limits first.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache


from .controllers import Gains, make_controller
from .loop import Sensing, TrackingResult, run_closed_loop
from .metrics import tracking_metrics
from .references import Reference, feasible_reference

DEFAULT_OFFSET = (0.05, -0.03, 0.1)     # m, m, rad: a visible initial transient


@dataclass(frozen=True, eq=False)
class Experiment:
    result: TrackingResult
    metrics: dict
    reference: Reference
    plant_parameters: dict
    model: object            # DynamicModel
    notes: tuple[str, ...]


def plant_with_mismatch(model, compiled, mismatch: float, seed: int, draw=None):
    """(plant CompiledModel, {name: value} of the drawn parameters); the plant's normal
    loads follow its drawn masses.  ``draw``: the names to draw (default the inertial
    parameters, :func:`appell.simulate.inertial_parameters`)."""
    from ..simulate import chosen_parameters, draw_parameters
    names = chosen_parameters(model, draw)
    row = draw_parameters(compiled, names, mismatch, 1, seed, model=model)[0]
    drawn = {n: float(row[compiled.parameter_names.index(n)]) for n in names}
    loads = {s.normal_load.name: float(row[compiled.parameter_names.index(s.normal_load.name)])
             for s in model.system.supports}
    return compiled.with_parameters(**drawn, **loads), drawn


def tracking_experiment(robot, trajectory, controller: str, *, mismatch: float = 0.0,
                        seed: int = 0, period: float = 0.01, duration: float | None = None,
                        gains: Gains | None = None, sensing: Sensing | None = None,
                        start_offset=DEFAULT_OFFSET, transient: float = 5.0,
                        check_slip: bool = True, compiled=None, reference=None,
                        model=None, path_options=None, draw=None) -> Experiment:
    """Build everything from names and run it (see the module docstring)."""
    from .. import derive
    from ..numeric import compile_model
    from ..robots.parts import RobotSpec
    spec = _spec(robot) if isinstance(robot, str) else robot
    if hasattr(spec, "__fspath__"):
        from .. import load_robot
        spec = load_robot(spec)
    if reference is None:              # a wrong path or option refused before deriving
        from ..inverse.dynamics import check_facing
        path = _path(trajectory, path_options or {})
        if isinstance(spec, RobotSpec):
            check_facing(spec, path)
    if mismatch and draw is not None and isinstance(spec, RobotSpec):
        from ..simulate.batch import check_draw
        check_draw(spec, draw)
    model = model or derive(spec)
    compiled = compiled or compile_model(model)
    limits = dict(getattr(spec, "limits", {}))
    if reference is None:
        reference = feasible_reference(compiled, path, limits, period=period, duration=duration)
    plant, drawn = plant_with_mismatch(model, compiled, mismatch, seed, draw) if mismatch else \
        (compiled, {})
    ctrl = make_controller(controller, compiled, model, gains)
    result = run_closed_loop(plant, ctrl, reference, torque_limit=limits.get("max_wheel_torque"),
                             sensing=sensing, start_offset=start_offset,
                             plant_parameters=plant.parameters)
    metrics = tracking_metrics(result, model if check_slip else None,
                               transient=min(transient, reference.t[-1] / 2), plant=plant)
    metrics["mismatch"] = mismatch
    metrics["seed"] = seed
    notes = list(reference.notes)
    if getattr(spec, "trailers", ()):
        from ..robots.parts import jackknife_notes
        notes += jackknife_notes(spec, result.motion.q_names, result.motion.t, result.motion.q)
    if result.saturated.any():
        notes.append(f"{controller} saturates: a torque was clipped at "
                     f"{result.torque_limit:g} N m at {result.saturated.mean():.1%} of the "
                     "control instants")
    return Experiment(result, metrics, reference, drawn, model, tuple(notes))


@lru_cache(maxsize=8)
def _spec(name: str):
    from .. import load_robot
    return load_robot(name)


def _path(trajectory, options):
    from ..paths import path_from
    return path_from(trajectory, **options)


def _num(value, scale: float = 1.0, digits: int = 4) -> str:
    """A metric for the summary; None (not a finite number, see tracking_metrics): n/a."""
    return "n/a" if value is None else f"{value * scale:.{digits}g}"


def _any_friction_coefficient(model) -> bool:
    return any(s.friction_coefficient is not None for s in model.system.supports)


def summary(exp: Experiment) -> str:
    m = exp.metrics
    lines = [f"appell track: {m['controller']} on {exp.model.name}, mismatch "
             f"{m['mismatch']:g} (seed {m['seed']}), {exp.reference.t[-1]:g} s at "
             f"{exp.reference.period * 1e3:g} ms"]
    lines += [f"  {n}" for n in exp.notes]
    if exp.plant_parameters:
        lines.append(f"  plant: drawn within +-{m['mismatch']:g}: " + ", ".join(
            f"{k} = {v:.4g}" for k, v in exp.plant_parameters.items()))
    lines.append(f"  position error after {m['transient_s']:g} s: RMS "
                 f"{_num(m['rms_position_error_m'], 1e3)} mm, max "
                 f"{_num(m['max_position_error_m'], 1e3)} mm; heading RMS "
                 f"{_num(m['rms_heading_error_rad'], digits=3)} rad")
    lines.append(f"  torque RMS {_num(m['rms_torque_Nm'])} N m, peak "
                 f"{_num(m['peak_torque_Nm'])} N m; energy {_num(m['energy_J'])} J")
    if m.get("slip_events") is not None:
        peak = m.get("peak_friction_use")
        if peak is not None:
            why = f"peak friction use {peak:.3f}"
        elif _any_friction_coefficient(exp.model):
            why = "peak friction use unbounded: a wheel lost its load"
        else:
            why = "no friction_coefficient in the robot file: the friction cone is not checked"
        lines.append(f"  slip events: {m['slip_events']} ({why})")
    return "\n".join(lines) + "\n"
