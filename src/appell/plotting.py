"""Pictures of a motion: path, wheel speeds, torques, and the friction check.

matplotlib with the Agg backend (files only, no display needed).  Every wheel is
named one way in every panel (:func:`wheel_labels`: "wheel 1", its speed
"wheel 1 (alpha1_dot)", its torque "wheel 1 (M1)"), and :func:`clear_legends`
moves a legend that would cover the curves outside its panel.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .errors import AppellError


def pyplot():
    """matplotlib's pyplot on the Agg backend: figures are written to files, never shown
    (no display needed), and matplotlib is imported only by the commands that draw."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_motion(motion, forces=None, reference=None, title: str = "", path=None, model=None,
                slid=None):
    """A 2 x 2 figure: the path (x, y) with heading ticks, speeds, torques, friction use.

    ``motion``: a SimulationResult (pose columns ``x_A, y_A, beta`` if present, else
    the first three coordinates); ``forces``: ContactForces or None; ``reference``:
    (N, 2) points of a reference path to draw under it; ``model``: the DynamicModel,
    which ties each speed and torque to its wheel (see :func:`wheel_labels`); ``slid``:
    the (start, end) intervals a wheel-slip run simulated sliding (shaded, and the path
    drawn red there).  Saved to ``path`` when given (PNG, PDF or SVG by its suffix); the
    Figure is returned.
    """
    plt = pyplot()
    fig, ax = plt.subplots(2, 2, figsize=(11, 8), constrained_layout=True)
    q, t = motion.q, motion.t
    x, y, beta = q[:, 0], q[:, 1], q[:, 2]
    labels = wheel_labels(model, motion.u_names, motion.input_names,
                          forces.wheels if forces is not None else ())
    a = ax[0, 0]
    if reference is not None:
        a.plot(reference[:, 0], reference[:, 1], color="0.7", lw=3, label="reference")
    a.plot(x, y, color="C0", label="robot (point A)")
    for k, (t0, t1) in enumerate(slid or ()):
        inside = (t >= t0) & (t <= t1)
        a.plot(x[inside], y[inside], color="red", lw=2.5, label="sliding" if k == 0 else None)
    heading_arrows(a, x, y, beta)
    a.plot(x[:1], y[:1], "o", color="C2", label="start")
    a.set(xlabel="x [m]", ylabel="y [m]", title="path (arrows: heading)", aspect="equal")
    spans = np.array([np.ptp(x), np.ptp(y)])
    if spans.max() > 0 and spans.min() < 0.2 * spans.max():   # a straight run: not a sliver
        half, cx, cy = 0.55 * spans.max(), (x.min() + x.max()) / 2, (y.min() + y.max()) / 2
        a.set(xlim=(cx - half, cx + half), ylim=(cy - half, cy + half))
    a.legend(loc="best", fontsize=8)
    a = ax[0, 1]
    linear = {f"{n}_dot" for n in motion.q_names[:2]}      # a holonomic robot's x, y speeds
    curves(a, t, motion.u, [labels.get(n, n) + (" [m/s]" if n in linear else "")
                            for n in motion.u_names])
    a.set(xlabel="t [s]", ylabel="[m/s]" if set(motion.u_names) <= linear else
          "[rad/s]" if not linear & set(motion.u_names) else "[rad/s; m/s as marked]",
          title="independent speeds")
    a.legend(fontsize=8)
    a = ax[1, 0]
    curves(a, t, motion.tau, [labels.get(n, n) for n in motion.input_names])
    a.set(xlabel="t [s]", ylabel="[N m]", title="drive torques")
    a.legend(fontsize=8)
    friction_panel(ax[1, 1], forces, "friction use (slip above 1)" if slid is None else
                   "friction use (1: on the cone, sliding)", labels, slid)
    if title:
        import textwrap
        fig.suptitle("\n".join(textwrap.wrap(title, 110)))
    clear_legends(fig)
    if path is not None:
        save(fig, path)
    return fig


def heading_arrows(a, x, y, beta, count: int = 25) -> None:
    """About ``count`` arrows along the path, each pointing where the robot faces: black
    over the path's colour, long enough (4 % of the axes' width) for their heads to show
    even where they lie along the path (a robot that drives where it faces)."""
    every = max(1, len(x) // count)
    a.quiver(x[::every], y[::every], np.cos(beta[::every]), np.sin(beta[::every]),
             angles="xy", scale_units="width", scale=25, width=0.005, headwidth=4,
             headlength=5, color="black", alpha=0.75, zorder=3, label="heading")


def curves(a, t, columns, labels) -> None:
    """One line per column; a column equal to an earlier one (a mecanum base's diagonal
    pair, the two wheels of a straight run) is drawn dashed over it, its legend entry
    naming the one it equals, so neither hides the other."""
    columns = np.asarray(columns, dtype=float).reshape(len(t), -1)
    scale = float(np.nanmax(np.abs(columns), initial=0.0)) or 1.0
    for j in range(columns.shape[1]):
        same = next((k for k in range(j) if np.allclose(columns[:, j], columns[:, k],
                                                        rtol=0, atol=1e-9 * scale,
                                                        equal_nan=True)), None)
        if same is None:
            a.plot(t, columns[:, j], color=f"C{j}", label=labels[j])
        else:
            a.plot(t, columns[:, j], color=f"C{j}", ls=(0, (4, 4)), lw=1.8, zorder=2.5,
                   label=f"{labels[j]} = {labels[same]}")


def friction_panel(a, forces, title: str = "friction-cone use", labels=None,
                   slid=None) -> None:
    """|T| / (mu N) per wheel against time, the limit 1, slip intervals shaded.

    ``labels``: display names of the wheels (default :func:`wheel_labels` of the
    contact names); ``slid``: the intervals a wheel-slip run simulated sliding (shaded
    instead of where the use exceeds 1, which it then never does)."""
    from matplotlib.patches import Patch

    from .contact.report import slip_events
    a.set_title(title)
    if forces is None or np.all(np.isnan(forces.mu)):
        a.text(0.5, 0.5, "no friction coefficient:\nslip not checked", ha="center",
               va="center", transform=a.transAxes)
        a.set_axis_off()
        return
    labels = labels if labels is not None else wheel_labels(wheels=forces.wheels)
    use = forces.friction_use
    curves(a, forces.t, use, [labels.get(w, w) for w in forces.wheels])
    a.axhline(1.0, color="red", ls="--", lw=1, label="friction limit")
    events = [(e.start, e.end) for e in slip_events(forces)] if slid is None else slid
    for start, end in events:
        a.axvspan(start, max(end, start + 1e-9), color="red", alpha=0.15)
    top = float(np.nanmax(np.where(np.isfinite(use), use, 0.0), initial=0.0))
    a.set(xlabel="t [s]", ylabel="|T| / (mu N)", ylim=(0, max(1.2, 1.1 * top)))
    handles, names = a.get_legend_handles_labels()
    handles.append(Patch(color="red", alpha=0.15))
    names.append(("slip (shaded)" if slid is None else "simulated sliding (shaded)")
                 if events else "slip: none")
    a.legend(handles, names, fontsize=8)


# ----------------------------------------------------------------------------
# One name per wheel

def wheel_labels(model=None, speeds=(), inputs=(), wheels=()) -> dict[str, str]:
    """Display names that call every wheel one way: {name in the data: label}.

    A wheel's contact ``wheel_1`` reads "wheel 1", its independent speed
    "wheel 1 (alpha1_dot)", its drive torque "wheel 1 (M1)".  With the ``model``
    the links are the model's (the spin angle of the wheel's body, the input torque
    acting on it); without it a speed or torque belongs to the wheel whose name ends
    it (alpha1 and M1 to wheel 1, phiR and tauR to wheel R), when exactly one wheel
    does and no other speed or torque claims it.  Anything else keeps its own name.
    """
    out: dict[str, str] = {}
    links: dict[str, dict[str, str]] = {}         # contact -> {"speed": .., "torque": ..}
    if model is not None:
        wheels = tuple(c.name for c in model.system.contacts) or tuple(wheels)
        links = _model_links(model)
    else:
        links = _name_links(wheels, speeds, inputs)
    for w in wheels:
        label = _wheel_name(w)
        out[w] = label
        for name in links.get(w, {}).values():
            out[name] = f"{label} ({name})"
    return out


def _wheel_name(contact: str) -> str:
    return contact.replace("_", " ", 1) if contact.startswith("wheel_") else contact


def _model_links(model) -> dict[str, dict[str, str]]:
    import sympy as sp

    from .symbolic.kinematics import Rotation
    from .symbolic.system import INPUT, Torque
    system = model.system
    bodies = {b.name: b for b in system.bodies}
    speed_of = {q: qd.name for q, qd in zip(model.q, model.qd)}
    independent = {s.name for s in model.u}
    links: dict[str, dict[str, str]] = {}
    for c in system.contacts:
        found = links.setdefault(c.name, {})
        spins = [r.angle for r in bodies[c.body].chain
                 if isinstance(r, Rotation) and r.angle in speed_of]
        if spins and speed_of[spins[-1]] in independent:
            found["speed"] = speed_of[spins[-1]]
        torques = [ld.magnitude for ld in system.loads if isinstance(ld, Torque)
                   and ld.role == INPUT and ld.body == c.body
                   and isinstance(ld.magnitude, sp.Symbol)]
        if len(torques) == 1:
            found["torque"] = torques[0].name
    return links


def _name_links(wheels, speeds, inputs) -> dict[str, dict[str, str]]:
    suffix = {w: w.removeprefix("wheel_") for w in wheels if w.startswith("wheel_")}
    links: dict[str, dict[str, str]] = {w: {} for w in suffix}
    for kind, names in (("speed", speeds), ("torque", inputs)):
        claims: dict[str, list[str]] = {}
        for name in names:
            stem = name.removesuffix("_dot") if kind == "speed" else name
            ends = [w for w, s in suffix.items() if s and stem.endswith(s) and stem != s]
            longest = max((len(suffix[w]) for w in ends), default=0)
            ends = [w for w in ends if len(suffix[w]) == longest]
            if len(ends) == 1:
                claims.setdefault(ends[0], []).append(name)
        for w, claimed in claims.items():
            if len(claimed) == 1:
                links[w][kind] = claimed[0]
    return links


# ----------------------------------------------------------------------------
# Legends clear of the data

def legend_overlaps(a, renderer) -> list:
    """The lines (and unfilled patches, e.g. histogram steps) of the axes ``a`` that
    its legend covers, as drawn by ``renderer``; [] without a legend inside the axes."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    legend = a.get_legend()
    if legend is None or not legend.get_visible():
        return []
    box = legend.get_window_extent(renderer)
    if not box.overlaps(a.bbox):
        return []
    box = box.padded(2)
    hit = []
    for artist in [*a.get_lines(), *a.patches]:
        if not artist.get_visible() or (isinstance(artist, Patch) and artist.get_fill()):
            continue
        path = artist.get_transform().transform_path(artist.get_path())
        path = path.cleaned(remove_nans=True) if isinstance(artist, Line2D) else path
        vertices = path.vertices
        if not len(vertices):
            continue
        markers_only = isinstance(artist, Line2D) and artist.get_linestyle() in ("None", "")
        if markers_only or len(vertices) == 1:
            x, y = vertices.T
            if np.any((x >= box.x0) & (x <= box.x1) & (y >= box.y0) & (y <= box.y1)):
                hit.append(artist)
        elif path.intersects_bbox(box, filled=False):
            hit.append(artist)
    return hit


def clear_legends(fig, rounds: int = 4) -> None:
    """Keep every legend off the curves of its panel.

    The figure is drawn to see where ``loc="best"`` put each legend.  One that
    covers a curve goes to the top of its panel, the y range raised to leave it a
    band above the data; if it still covers one (or needs more than 45 % of the
    height) it goes to the panel's right side.  Moving one changes the layout, so
    this repeats, at most ``rounds`` draws."""
    tried = set()
    for _ in range(rounds):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        moved = False
        for a in fig.axes:
            if not legend_overlaps(a, renderer):
                continue
            moved = True
            if a in tried or not _legend_above_data(a, renderer):
                _legend_outside(a)
            tried.add(a)
        if not moved:
            return


def _legend_parts(a):
    old = a.get_legend()
    texts = old.get_texts()
    return (old.legend_handles, [t.get_text() for t in texts],
            texts[0].get_fontsize() if texts else 8)


def _legend_above_data(a, renderer) -> bool:
    """Legend at the top left in up to 3 columns, the y range raised to free a band
    for it; False (nothing changed) if it would need more than 45 % of the height."""
    handles, labels, size = _legend_parts(a)
    old = a.get_legend()
    new = a.legend(handles, labels, loc="upper left", fontsize=size, ncol=min(3, len(labels)))
    share = new.get_window_extent(renderer).height / a.bbox.height + 0.04
    if share > 0.45:
        new.remove()
        a.legend_ = old
        return False
    scale = a.yaxis.get_transform()
    lo, hi = a.get_ylim()
    s_lo, s_hi = scale.transform([lo, hi])
    top = scale.inverted().transform([s_lo + (s_hi - s_lo) / (1.0 - share)])[0]
    a.set_ylim(lo, top)
    return True


def _legend_outside(a) -> None:
    handles, labels, size = _legend_parts(a)
    a.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=size,
             borderaxespad=0.0)


def save(fig, path) -> None:
    """Save atomically by suffix; an unwritable path is an AppellError."""
    from .files import replace_atomically
    plt = pyplot()
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower() or "png"
    if fmt not in ("png", "pdf", "svg"):
        raise AppellError(f"{path}: plot format must be .png, .pdf or .svg")
    try:
        replace_atomically(path, lambda tmp: fig.savefig(tmp, format=fmt, dpi=110))
    finally:
        plt.close(fig)
