"""Pictures of a motion: path, wheel speeds, torques, and the friction check.

matplotlib with the Agg backend (files only, no display needed).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import AppellError


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_motion(motion, forces=None, reference=None, title: str = "", path=None):
    """A 2 x 2 figure: the path (x, y) with heading ticks, speeds, torques, friction use.

    ``motion``: a SimulationResult (pose columns ``x_A, y_A, beta`` if present, else
    the first three coordinates); ``forces``: ContactForces or None; ``reference``:
    (N, 2) points of a reference path to draw under it.  Saved to ``path`` when
    given (PNG, PDF or SVG by its suffix); the Figure is returned.
    """
    plt = _pyplot()
    fig, ax = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    q, t = motion.q, motion.t
    x, y, beta = q[:, 0], q[:, 1], q[:, 2]
    a = ax[0, 0]
    if reference is not None:
        a.plot(reference[:, 0], reference[:, 1], color="0.7", lw=3, label="reference")
    a.plot(x, y, color="C0", label="robot (point A)")
    every = max(1, len(t) // 25)
    a.quiver(x[::every], y[::every], np.cos(beta[::every]), np.sin(beta[::every]),
             angles="xy", scale=25, width=0.004, color="C0", alpha=0.6)
    a.plot(x[:1], y[:1], "o", color="C2", label="start")
    a.set(xlabel="x [m]", ylabel="y [m]", title="path", aspect="equal")
    a.legend(loc="best", fontsize=8)
    a = ax[0, 1]
    for j, name in enumerate(motion.u_names):
        a.plot(t, motion.u[:, j], label=name)
    a.set(xlabel="t [s]", ylabel="[rad/s]", title="independent speeds")
    a.legend(fontsize=8)
    a = ax[1, 0]
    for j, name in enumerate(motion.input_names):
        a.plot(t, motion.tau[:, j], label=name)
    a.set(xlabel="t [s]", ylabel="[N m]", title="drive torques")
    a.legend(fontsize=8)
    friction_panel(ax[1, 1], forces, "friction use (slip above 1)")
    if title:
        import textwrap
        fig.suptitle("\n".join(textwrap.wrap(title, 110)))
    if path is not None:
        save(fig, path)
    return fig


def friction_panel(a, forces, title: str = "friction-cone use") -> None:
    """|T| / (mu N) per wheel against time, the limit 1, slip intervals shaded."""
    from .contact.report import slip_events
    a.set_title(title)
    if forces is None or np.all(np.isnan(forces.mu)):
        a.text(0.5, 0.5, "no friction coefficient:\nslip not checked", ha="center",
               va="center", transform=a.transAxes)
        a.set_axis_off()
        return
    use = forces.friction_use
    for j, wheel in enumerate(forces.wheels):
        a.plot(forces.t, use[:, j], label=wheel)
    a.axhline(1.0, color="red", ls="--", lw=1, label="friction limit")
    for e in slip_events(forces):
        a.axvspan(e.start, max(e.end, e.start + 1e-9), color="red", alpha=0.15)
    top = float(np.nanmax(np.where(np.isfinite(use), use, 0.0), initial=0.0))
    a.set(xlabel="t [s]", ylabel="|T| / (mu N)", ylim=(0, max(1.2, 1.1 * top)))
    a.legend(fontsize=8)


def save(fig, path) -> None:
    """Save atomically by suffix; an unwritable path is an AppellError."""
    from .files import replace_atomically
    plt = _pyplot()
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    if fmt not in ("png", "pdf", "svg"):
        raise AppellError(f"{path}: plot format must be .png, .pdf or .svg")
    try:
        replace_atomically(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110))
    finally:
        plt.close(fig)
