"""What the motion plot promises, drawn: heading arrows that show, curves that do not hide."""
from __future__ import annotations

import matplotlib
import numpy as np

matplotlib.use("Agg")

from matplotlib.colors import to_rgba  # noqa: E402
from matplotlib.quiver import Quiver  # noqa: E402

from appell.inverse import inverse_path  # noqa: E402
from appell.numeric import compile_model  # noqa: E402
from appell.paths import circle  # noqa: E402
from appell.plotting import plot_motion  # noqa: E402


def _circle_plot(derived):
    model = derived("mecanum4")
    motion = inverse_path(compile_model(model), circle(radius=0.5, speed=0.2), dt=0.01)
    return plot_motion(motion, model=model)


def test_the_heading_arrows_are_drawn_apart_from_the_path(derived):
    fig = _circle_plot(derived)
    path = fig.axes[0]
    assert "arrows: heading" in path.get_title()
    arrows = [c for c in path.collections if isinstance(c, Quiver)]
    assert len(arrows) == 1 and arrows[0].N >= 20
    line = next(l for l in path.get_lines() if l.get_label() == "robot (point A)")
    # the arrows lie along a path the robot drives along: in its colour they vanish
    assert to_rgba(arrows[0].get_facecolor()[0])[:3] != to_rgba(line.get_color())[:3]
    assert arrows[0].scale_units == "width" and 1 / arrows[0].scale >= 0.03


def test_equal_curves_are_told_apart(derived):
    """On a circle the mecanum base's diagonal wheels need the same torques: the second
    of each pair is dashed over the first and its legend names the one it equals."""
    fig = _circle_plot(derived)
    torques = next(a for a in fig.axes if a.get_title() == "drive torques")
    lines = {l.get_label(): l for l in torques.get_lines()}
    dashed = [k for k, l in lines.items() if l.get_linestyle() != "-"]
    assert len(dashed) == 2 and all(" = wheel F" in k for k in dashed), list(lines)
    solid = [l for l in lines.values() if l.get_linestyle() == "-"]
    assert len(solid) == 2
    assert not np.allclose(solid[0].get_ydata(), solid[1].get_ydata())


def test_a_study_group_without_spread_is_a_marked_point_inside_the_axis():
    """Every adaptive run peaking at the same torque: its box has no width; it is marked
    and named, away from the axis' edge (it used to be a bare line on the frame)."""
    from types import SimpleNamespace

    from appell.control.study_plot import plot_study
    rows = {"computed-torque": [0.036, 0.041, 0.045, 0.0453],
            "adaptive": [0.0538] * 4}
    groups = [(c, [{"rms_position_error_m": 1e-4 * (k + 1), "peak_torque_Nm": v}
                   for k, v in enumerate(vs)]) for c, vs in rows.items()]
    result = SimpleNamespace(groups=lambda: groups, limits={"max_wheel_torque": 0.3},
                             robot="amigobot", trajectory="figure8", samples=4,
                             mismatch=0.3, seed=0)
    fig = plot_study(result)
    a = fig.axes[1]
    marks = [l for l in a.get_lines() if l.get_marker() == "D"]
    assert len(marks) == 1 and marks[0].get_xdata()[0] == 0.0538
    assert any(t.get_text() == "all 0.0538 N m" for t in a.texts)
    lo, hi = a.get_xlim()
    assert (hi - 0.0538) >= 0.08 * (hi - lo)          # not on the frame
