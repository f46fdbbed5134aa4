"""Pictures of a tracking experiment: a summary figure and an animated GIF.

    >>> from appell.control.tracking import tracking_experiment
    >>> exp = tracking_experiment("amigobot", "figure8", "adaptive", mismatch=0.3, seed=1)
    >>> plot_tracking(exp, "tracking.png")
    >>> animate(exp, "tracking.gif")

:func:`plot_tracking` shows the path against the reference, the errors, the
torques against the motor limit, the friction-cone use and, for the adaptive
controller, the parameter estimates relative to the plant's true values.
:func:`animate` draws the robot (chassis outline and wheels, from the model's
contact points) following the reference.  matplotlib with the Agg backend.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import AppellError
from ..files import replace_atomically
from ..plotting import clear_legends, friction_panel, pyplot, save, wheel_labels

MAX_FRAMES = 200         # frames of a GIF when its length is not given (a few hundred kB)
GIF_DPI = 80
GIF_WIDTH = 5.6          # inches: 448 pixels at GIF_DPI, the height from the path


# ----------------------------------------------------------------------------
# The summary figure

def plot_tracking(exp, path=None, forces=None):
    """A figure of one tracking experiment (an ``Experiment``); saved to ``path`` if given.

    Panels: path, position error (log scale), heading error, torques (applied and
    commanded, the motor limit, clipped instants marked), friction-cone use
    |T| / (mu N) per wheel and, for the adaptive controller, the parameter
    estimates divided by the plant's true base parameters, with what each base
    parameter theta_j is (:func:`theta_definitions`).  ``forces``:
    ContactForces of the run (computed from the plant's parameters when None).
    Returns the matplotlib Figure (closed once saved).
    """
    plt = pyplot()
    result = exp.result
    adaptive = result.estimates is not None
    layout = [["path", "path"], ["position", "heading"], ["torque", "friction"]]
    heights = [1.4, 1, 1]
    if adaptive:
        definitions = _wrapped(theta_definitions(exp))
        layout += [["estimates", "estimates"], ["theta", "theta"]]
        heights += [1, 0.08 + 0.05 * (len(definitions) + 1)]
    fig, ax = plt.subplot_mosaic(layout, figsize=(11, 3.2 * sum(heights)),
                                 height_ratios=heights, layout="constrained")
    forces = forces if forces is not None else _forces(exp)
    motion = result.motion
    labels = wheel_labels(exp.model, motion.u_names, motion.input_names, forces.wheels)
    _path_panel(ax["path"], result)
    _error_panels(ax["position"], ax["heading"], result, exp.metrics)
    _torque_panel(ax["torque"], result, labels)
    friction_panel(ax["friction"], forces, labels=labels)
    if adaptive:
        _estimates_panel(ax["estimates"], exp)
        _definitions_panel(ax["theta"], definitions)
    m = exp.metrics
    fig.suptitle(f"{result.controller} on {exp.model.name}: mismatch {m['mismatch']:.0%} "
                 f"(seed {m['seed']}), RMS position error "
                 f"{m['rms_position_error_m'] * 1e3:.3g} mm after {m['transient_s']:g} s")
    clear_legends(fig)
    if path is not None:
        save(fig, path)
    return fig


def _pose_columns(result):
    names = result.motion.q_names
    return [names.index(p) for p in result.reference_pose]


def _path_panel(a, result):
    ix, iy, _ = _pose_columns(result)
    q, ref = result.motion.q, result.reference.q
    a.plot(ref[:, ix], ref[:, iy], color="0.7", lw=4, label="reference")
    a.plot(q[:, ix], q[:, iy], color="C0", lw=1.2, label="robot")
    a.plot(ref[0, ix], ref[0, iy], "s", color="0.5", label="reference start")
    a.plot(q[0, ix], q[0, iy], "o", color="C2", label="robot start")
    a.set(xlabel=f"{result.reference_pose[0]} [m]", ylabel=f"{result.reference_pose[1]} [m]",
          title="path", aspect="equal")
    a.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)


def _error_panels(a, b, result, metrics):
    t = result.motion.t
    transient = metrics["transient_s"]
    a.semilogy(t, result.position_error, color="C0")
    a.axhline(metrics["rms_position_error_m"], color="C1", ls="--", lw=1,
              label=f"RMS after {transient:g} s")
    a.axvline(transient, color="0.6", ls=":", lw=1)
    a.set(xlabel="t [s]", ylabel="|p - p_ref| [m]", title="position error")
    a.legend(fontsize=8)
    b.plot(t, result.heading_error, color="C0")
    b.axhline(0.0, color="0.6", lw=0.8)
    b.axvline(transient, color="0.6", ls=":", lw=1)
    b.set(xlabel="t [s]", ylabel="beta_ref - beta [rad]", title="heading error")


def _torque_panel(a, result, labels):
    """Applied torques solid (one colour per wheel), commanded dashed (gid
    "commanded <input>"), the motor limit, the clipped instants."""
    motion, t = result.motion, result.motion.t
    for j, name in enumerate(motion.input_names):
        a.plot(t, motion.tau[:, j], color=f"C{j}", lw=1.2, label=labels.get(name, name))
        a.plot(t, result.commanded[:, j], color=f"C{j}", lw=0.8, ls="--", alpha=0.7,
               gid=f"commanded {name}")
    a.plot([], [], color="0.3", lw=1.2, label="applied")
    a.plot([], [], color="0.3", lw=0.8, ls="--", label="commanded")
    if result.torque_limit is not None:
        for sign in (1, -1):
            a.axhline(sign * result.torque_limit, color="red", ls=":", lw=1,
                      label="motor limit" if sign > 0 else None)
        clipped = result.commanded != motion.tau
        rows, cols = np.nonzero(clipped)
        a.plot(t[rows], motion.tau[rows, cols], "x", color="red", ms=4,
               label=f"saturated ({int(result.saturated.sum())} instants)")
    a.set(xlabel="t [s]", ylabel="[N m]", title="wheel torques")
    a.legend(fontsize=7)


def _forces(exp):
    from ..contact import contact_forces
    from ..numeric import compile_model
    plant = compile_model(exp.model).with_parameters(**exp.result.plant_parameters)
    return contact_forces(exp.model, plant, exp.result.motion)


def normalised_estimates(exp) -> tuple[np.ndarray, tuple[str, ...]]:
    """The adaptive estimates divided by the plant's base parameters ((N, p), names).

    1 is the true value; a parameter whose true value is 0 is left as NaN.
    """
    reg = _regressor(exp.model)
    values = {n: p.value for n, p in exp.model.parameters.items()}
    true = reg.theta_values(values | exp.result.plant_parameters)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(true != 0, exp.result.estimates / true, np.nan)
    return ratio, reg.names


@lru_cache(maxsize=8)
def _regressor(model):
    from .regressor import regressor
    return regressor(model)


def _greek(name: str) -> str:
    return name.replace("theta", "\N{GREEK SMALL LETTER THETA}", 1)


def theta_definitions(exp) -> list[str]:
    """What each base parameter of the adaptive controller is, one line each:
    "θ1 = (2 Ix1 r^2 + ...)/l1^2" (products as spaces, powers as ^)."""
    import sympy as sp
    reg = _regressor(exp.model)
    return [f"{_greek(n)} = " + sp.sstr(t).replace("**", "^").replace("*", " ")
            for n, t in zip(reg.names, reg.theta)]


def _estimates_panel(a, exp):
    ratio, names = normalised_estimates(exp)
    t = exp.result.motion.t
    for j, name in enumerate(names):
        a.plot(t, ratio[:, j], color=f"C{j}",
               label=f"{_greek(name)}: {ratio[0, j]:.3g} \N{RIGHTWARDS ARROW} {ratio[-1, j]:.3g}")
        a.plot(t[0], ratio[0, j], "o", color=f"C{j}", ms=5)
    a.plot([], [], "o", color="0.4", ms=5, label="initial (nominal model)")
    a.axhline(1.0, color="k", ls="--", lw=1, label="plant's true value")
    a.set(xlabel="t [s]", ylabel="estimate / true value",
          title="parameter estimates")
    a.legend(fontsize=8, ncol=3)


def _wrapped(definitions: list[str], width: int = 150) -> list[str]:
    import textwrap
    lines = []
    for d in definitions:
        lines += textwrap.wrap(d, width, subsequent_indent="        ", break_on_hyphens=False)
    return lines


def _definitions_panel(a, lines: list[str]) -> None:
    """The base parameters in the robot file's parameters, as text."""
    a.set_axis_off()
    a.text(0.0, 1.0, "the base parameters, in the robot file's parameters:\n"
           + "\n".join(lines), transform=a.transAxes, va="top", ha="left", fontsize=8,
           linespacing=1.35)


# ----------------------------------------------------------------------------
# The animation

@dataclass(frozen=True)
class Frame:
    """What one GIF frame shows (world coordinates, metres)."""
    index: int                 # sample of the run
    t: float
    trail: np.ndarray          # (k, 2) the pose point's travelled path up to t
    chassis: np.ndarray        # (P, 2) chassis outline
    wheels: tuple[np.ndarray, ...]   # (4, 2) rectangle of each wheel
    reference: np.ndarray      # (2,) the reference point at t


class RobotShape:
    """The robot's outline from its model: wheels at their contact points, along their
    rolling directions (castors included), and a chassis rectangle around the supports."""

    def __init__(self, model, parameters: dict):
        import sympy as sp

        from ..symbolic.kinematics import pose
        system = model.system
        values = {p.symbol: p.value for p in model.parameters.values()}
        values |= {model.parameters[n].symbol: v for n, v in parameters.items()
                   if n in model.parameters}
        q = list(system.coords.q)
        self.pose = [system.coords.index(p) for p in system.pose]
        plane = lambda v: sp.Matrix(v[:2]).xreplace(values)
        bodies = {b.name: b for b in system.bodies}
        self._contacts = [sp.lambdify([q], [plane(c.point), plane(c.directions[0])], "numpy")
                          for c in system.contacts]
        self.radii = [float(pose(bodies[c.body].chain)[2, 3].xreplace(values))
                      for c in system.contacts]
        # support points in the robot frame (pose at the origin, every other angle 0)
        home = [sp.lambdify([q], plane(s.point), "numpy") for s in system.supports]
        pts = np.array([np.ravel(f(np.zeros(len(q)))) for f in home]) if home else np.zeros((1, 2))
        half = max(float(np.max(np.abs(pts[:, 1]))), 0.05)
        back = min(float(pts[:, 0].min()) - 0.25 * half, -half)
        front = max(float(pts[:, 0].max()) + 0.25 * half, half)
        self.chassis = np.array([[front, -half], [front + 0.5 * half, 0.0], [front, half],
                                 [back, half], [back, -half]])     # the nose points forward

    def outline(self, q) -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
        """(chassis (5, 2), wheel rectangles) in the world at the coordinates q."""
        x, y, beta = (float(q[i]) for i in self.pose)
        c, s = np.cos(beta), np.sin(beta)
        chassis = self.chassis @ np.array([[c, s], [-s, c]]) + [x, y]
        wheels = []
        for f, r in zip(self._contacts, self.radii):
            point, along = (np.ravel(np.asarray(v, dtype=float)) for v in f(q))
            across = np.array([-along[1], along[0]]) * 0.35 * r
            along = along * r
            wheels.append(point + np.array([along + across, along - across,
                                            -along - across, -along + across]))
        return chassis, tuple(wheels)


def frame_indices(t, fps: float = 20, seconds: float | None = None) -> np.ndarray:
    """Samples of a run at times ``t`` shown by a GIF of ``seconds`` at ``fps``.

    The whole run is always shown, the first and last samples included, in
    round(seconds * fps) + 1 frames (fewer if the run has fewer samples); ``seconds``
    is the GIF's length (default: real time, shortened to MAX_FRAMES frames).
    """
    if fps <= 0 or (seconds is not None and seconds <= 0):
        raise AppellError(f"animation: fps ({fps:g}) and seconds must be positive")
    duration = float(t[-1] - t[0])
    if seconds is None:
        seconds = min(duration, (MAX_FRAMES - 1) / fps)
    count = max(2, round(float(seconds) * fps) + 1)      # both ends of the run
    return np.unique(np.round(np.linspace(0, len(t) - 1, count)).astype(int))


def frame_data(exp, indices, shape: RobotShape | None = None) -> list[Frame]:
    """What each frame at the samples ``indices`` of the run shows."""
    result = exp.result
    shape = shape or RobotShape(exp.model, result.plant_parameters)
    ix, iy, _ = _pose_columns(result)
    q, t, ref = result.motion.q, result.motion.t, result.reference.q
    frames = []
    for i in indices:
        chassis, wheels = shape.outline(q[i])
        frames.append(Frame(int(i), float(t[i]), q[: i + 1][:, [ix, iy]], chassis, wheels,
                            ref[i, [ix, iy]]))
    return frames


def animate(exp, path, fps: float = 20, seconds: float | None = None) -> Path:
    """Write a GIF of the robot following its reference; returns the path written.

    ``seconds``: length of the GIF (the whole run is shown, sped up or slowed down);
    default real time, at most MAX_FRAMES frames (a 20 s run at 20 fps plays in 10 s).
    GIF delays are in 1/100 s, so an fps that does not divide 100 plays slightly off.
    The file is written atomically; an unwritable path or a suffix other than .gif
    is an AppellError.
    """
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise AppellError(f"{path}: an animation is written as .gif")
    if not path.parent.is_dir():
        raise AppellError(f"cannot write {path}: no directory {path.parent}")
    frames = frame_data(exp, frame_indices(exp.result.motion.t, fps, seconds))
    images = _render(exp, frames)
    replace_atomically(path, lambda tmp: images[0].save(
        tmp, format="GIF", save_all=True, append_images=images[1:],
        duration=round(1000 / fps), loop=0))
    return path


# How the moving parts of the animation look, shared by the artists and the legend.
_REFERENCE = dict(color="0.75", lw=3)
_TRAIL = dict(color="C0", lw=1.2)
_TARGET = dict(ls="", marker="x", color="red", ms=7, mew=2)
_CHASSIS = dict(closed=True, fc="#9ecae1", ec="k")


def animation_figure(exp, frames: list[Frame]):
    """The animation's figure and its moving artists (trail, chassis, wheels, target,
    clock) at the first frame, not drawn yet.  The legend names every mark (the red
    cross is the reference point at time t) and sits below the axes, where the
    robot never covers it."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Polygon
    plt = pyplot()
    result = exp.result
    ix, iy, _ = _pose_columns(result)
    ref, q = result.reference.q[:, [ix, iy]], result.motion.q[:, [ix, iy]]
    size = float(np.max(np.abs(frames[0].chassis - q[0])))
    lo = np.minimum(ref.min(axis=0), q.min(axis=0)) - 1.5 * size
    hi = np.maximum(ref.max(axis=0), q.max(axis=0)) + 1.5 * size
    width = GIF_WIDTH
    height = float(np.clip(width * (hi[1] - lo[1]) / (hi[0] - lo[0]) + 0.5, 2.5, width)) + 0.45
    fig, a = plt.subplots(figsize=(width, height), dpi=GIF_DPI, layout="constrained")
    a.plot(ref[:, 0], ref[:, 1], zorder=1, **_REFERENCE)
    a.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), aspect="equal", xlabel="x [m]",
          ylabel="y [m]")
    a.set_title(f"{result.controller} on {exp.model.name}", fontsize=10)
    a.tick_params(labelsize=8)
    a.legend(handles=[
        Line2D([], [], label="reference path", **_REFERENCE),
        Line2D([], [], label="reference point at t", **_TARGET),
        Line2D([], [], label="robot's path so far", **_TRAIL),
        Polygon([[0, 0]], label="robot (wheels black)", **_CHASSIS),
    ], loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7, frameon=False)
    moving = {
        "trail": a.plot([], [], zorder=2, animated=True, **_TRAIL)[0],
        "chassis": a.add_patch(Polygon(frames[0].chassis, zorder=3, animated=True,
                                       **_CHASSIS)),
        "wheels": [a.add_patch(Polygon(w, closed=True, fc="k", ec="k", zorder=4,
                                       animated=True)) for w in frames[0].wheels],
        "target": a.plot([], [], zorder=5, animated=True, **_TARGET)[0],
        "clock": a.text(0.02, 0.97, "", transform=a.transAxes, va="top", fontsize=9,
                        animated=True),
    }
    return fig, moving


def _render(exp, frames: list[Frame]) -> list:
    """The frames as PIL images with one shared palette.

    The still parts (axes, reference path, legend) are drawn once; each frame
    restores them and draws only the moving artists (blitting): a few ms a frame
    instead of a full figure draw.
    """
    from PIL import Image
    plt = pyplot()
    fig, moving = animation_figure(exp, frames)
    a = fig.axes[0]
    trail, chassis, wheels = moving["trail"], moving["chassis"], moving["wheels"]
    target, clock = moving["target"], moving["clock"]
    try:
        canvas = fig.canvas
        canvas.draw()
        fig.set_layout_engine("none")
        still = canvas.copy_from_bbox(fig.bbox)
        images = []
        for f in frames:
            canvas.restore_region(still)
            trail.set_data(f.trail[:, 0], f.trail[:, 1])
            chassis.set_xy(f.chassis)
            for patch, w in zip(wheels, f.wheels):
                patch.set_xy(w)
            target.set_data([f.reference[0]], [f.reference[1]])
            clock.set_text(f"t = {f.t:5.2f} s")
            for artist in (trail, chassis, *wheels, target, clock):
                a.draw_artist(artist)
            images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3].copy()))
    finally:
        plt.close(fig)
    palette = images[-1].quantize(colors=128, dither=Image.Dither.NONE)
    return [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
