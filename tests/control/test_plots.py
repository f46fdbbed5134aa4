"""The figures: the motion, tracking and study figures and the GIF: panels, estimates,
files, frames, the robot's outline, and what makes a figure readable (legends off the
curves they describe, every mark in a legend, one name per wheel, no tick labels run
together)."""
import re
from pathlib import Path

import matplotlib.path
import numpy as np
import pytest
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from PIL import Image

import appell
from appell.control.plots import (
    MAX_FRAMES,
    RobotShape,
    animate,
    animation_figure,
    frame_data,
    frame_indices,
    normalised_estimates,
    plot_tracking,
    theta_definitions,
)
from appell.control.study import StudyResult
from appell.control.study_plot import plot_study
from appell.control.tracking import tracking_experiment
from appell.errors import AppellError
from appell.plotting import plot_motion, wheel_labels

ROOT = Path(__file__).resolve().parents[2]

PANELS = ["path", "position error", "heading error", "wheel torques", "friction-cone use"]


@pytest.fixture(scope="module")
def adaptive(amigobot):
    """The adaptive controller, 30 % mismatch, seed 1: the 20 s figure eight."""
    return tracking_experiment("amigobot", "figure8", "adaptive", mismatch=0.3, seed=1,
                               model=amigobot)


@pytest.fixture(scope="module")
def saturating(amigobot):
    """PD from far off the path: the motors saturate at the start (6 s)."""
    return tracking_experiment("amigobot", "figure8", "pd", mismatch=0.3, seed=1, duration=6,
                               start_offset=(0.3, -0.3, 0.8), model=amigobot)


def _axes(fig):
    return {a.get_title(): a for a in fig.axes if a.get_title()}


# ----------------------------------------------------------------------------
# Readability, decided from what the renderer draws (independent of appell.plotting)

def _drawn(fig):
    fig.canvas.draw()
    return fig.canvas.get_renderer()


def _polyline_points(xy, step=1.5):
    """Points along a polyline in display coordinates, at most ``step`` pixels apart."""
    xy = xy[np.all(np.isfinite(xy), axis=1)]
    if len(xy) < 2:
        return xy
    out = [xy[:1]]
    for a, b in zip(xy[:-1], xy[1:]):
        n = max(1, int(np.ceil(np.hypot(*(b - a)) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.concatenate(out)


def covered_curves(fig):
    """(panel title, curve label) of every curve that a legend drawn inside its panel
    covers: lines (markers by their points, lines along their length) and unfilled
    patches such as histogram steps."""
    renderer = _drawn(fig)
    hits = []
    for a in fig.axes:
        legend = a.get_legend()
        if legend is None:
            continue
        box = legend.get_window_extent(renderer)
        if not box.overlaps(a.bbox):
            continue
        artists = [*a.get_lines(), *[p for p in a.patches if not p.get_fill()]]
        for artist in artists:
            if isinstance(artist, Line2D):
                xy = artist.get_transform().transform(artist.get_xydata())
                if artist.get_linestyle() not in ("None", ""):
                    xy = _polyline_points(xy)
            else:
                xy = _polyline_points(artist.get_transform().transform(
                    artist.get_path().vertices))
            if len(xy) and np.any((xy[:, 0] > box.x0) & (xy[:, 0] < box.x1)
                                  & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1)):
                hits.append((a.get_title(), artist.get_label()))
    return hits


def overlapping_tick_labels(fig):
    """(panel title, label, label) for every two tick labels of an axis that overlap."""
    renderer = _drawn(fig)
    out = []
    for a in fig.axes:
        if not a.axison:
            continue
        for axis in (a.xaxis, a.yaxis):
            view = sorted(axis.get_view_interval())
            labels = [t for tick, t in
                      [(tk, tk.label1) for tk in axis.get_major_ticks() + axis.get_minor_ticks()]
                      if t.get_visible() and t.get_text()
                      and view[0] <= tick.get_loc() <= view[1]]
            boxes = [t.get_window_extent(renderer) for t in labels]
            for i in range(len(boxes)):
                for j in range(i + 1, len(boxes)):
                    if boxes[i].overlaps(boxes[j]):
                        out.append((a.get_title(), labels[i].get_text(), labels[j].get_text()))
    return out


def legend_texts(a):
    return [t.get_text() for t in a.get_legend().get_texts()]


def test_figure_panels_and_title(saturating):
    fig = plot_tracking(saturating)
    assert len(fig.axes) == 5
    assert sorted(_axes(fig)) == sorted(PANELS)
    title = fig.get_suptitle()
    rms = saturating.metrics["rms_position_error_m"]
    assert "pd" in title and "mismatch 30%" in title and f"{rms * 1e3:.3g} mm" in title
    assert _axes(fig)["position error"].get_yscale() == "log"


def test_torque_panel_marks_the_clipped_torques(saturating):
    r = saturating.result
    assert r.saturated.any()
    panel = _axes(plot_tracking(saturating))["wheel torques"]
    lines = {line.get_label(): line for line in panel.get_lines()}
    marks = lines[f"saturated ({r.saturated.sum()} instants)"]
    clipped = r.commanded != r.motion.tau
    assert len(marks.get_ydata()) == clipped.sum() > 0
    np.testing.assert_allclose(np.abs(marks.get_ydata()), r.torque_limit)
    limits = [line.get_ydata()[0] for line in panel.get_lines() if line.get_color() == "red"
              and line.get_linestyle() == ":"]
    assert sorted(limits) == [-r.torque_limit, r.torque_limit]
    commanded = {line.get_gid(): line for line in panel.get_lines()}
    np.testing.assert_allclose(commanded["commanded M1"].get_ydata(), r.commanded[:, 0])
    assert {"wheel 1 (M1)", "wheel 2 (M2)", "applied", "commanded", "motor limit"} \
        <= set(legend_texts(panel))


def test_adaptive_figure_shows_the_estimates(adaptive):
    fig = plot_tracking(adaptive)
    assert len(fig.axes) == 7                          # the last holds the definitions
    assert sorted(_axes(fig)) == sorted([*PANELS, "parameter estimates"])
    ratio, names = normalised_estimates(adaptive)
    assert ratio.shape == adaptive.result.estimates.shape
    panel = _axes(fig)["parameter estimates"]
    curves = [line for line in panel.get_lines() if line.get_label().startswith("\u03b8")]
    assert len(curves) == len(names)
    for j, line in enumerate(curves):
        np.testing.assert_allclose(line.get_ydata(), ratio[:, j])


def test_every_base_parameter_is_named(adaptive):
    """theta1..theta5 are said: each one's expression in the robot file's parameters."""
    from appell.control.regressor import regressor
    reg = regressor(adaptive.model)
    definitions = theta_definitions(adaptive)
    assert [d.split(" = ")[0] for d in definitions] == [f"\u03b8{j + 1}"
                                                         for j in range(len(reg.theta))]
    assert definitions[3] == "\u03b84 = N1 f1"      # rolling resistance of wheel 1
    fig = plot_tracking(adaptive)
    text = "\n".join(t.get_text() for a in fig.axes for t in a.texts)
    for j, theta in enumerate(reg.theta):
        assert f"\u03b8{j + 1} = " in text
        for symbol in theta.free_symbols:              # every parameter it holds is shown
            assert re.search(rf"\b{symbol.name}\b", text), symbol


@pytest.mark.parametrize("case", ["adaptive", "saturating"])
def test_tracking_legends_clear_of_the_curves(request, case):
    """The torque legend sits on no motor-limit line, the estimates legend on no estimate."""
    fig = plot_tracking(request.getfixturevalue(case))
    assert covered_curves(fig) == []
    assert overlapping_tick_labels(fig) == []


def test_every_wheel_named_one_way(adaptive):
    fig = plot_tracking(adaptive)
    names = set(legend_texts(_axes(fig)["wheel torques"]))
    names |= set(legend_texts(_axes(fig)["friction-cone use"]))
    wheels = {w for n in names for w in re.findall(r"wheel_\w+|alpha\d_dot|\bM\d\b", n)}
    assert {"wheel 1", "wheel 2"} <= names
    assert wheels == {"M1", "M2"}                      # only inside "wheel 1 (M1)"
    assert not any("wheel_" in n for n in names)


def test_the_worst_estimate_moves_toward_the_truth(adaptive):
    ratio, _ = normalised_estimates(adaptive)
    start, end = np.abs(ratio[0] - 1), np.abs(ratio[-1] - 1)
    j = int(np.nanargmax(start))
    assert start[j] > 0.1                      # the mismatch is visible at the start
    assert end[j] < start[j] - 0.1             # and the estimate has moved toward 1


def test_without_mismatch_the_estimates_start_at_the_truth(amigobot):
    exp = tracking_experiment("amigobot", "figure8", "adaptive", duration=1, model=amigobot)
    ratio, _ = normalised_estimates(exp)
    np.testing.assert_allclose(ratio[0], 1.0, rtol=1e-9)


def test_plot_written_as_png(adaptive, tmp_path):
    out = tmp_path / "track.png"
    plot_tracking(adaptive, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(tmp_path.iterdir()) == [out]          # no temporary file left


@pytest.mark.parametrize("name", ["missing/track.png", "track.txt"])
def test_plot_bad_path(saturating, tmp_path, name):
    out = tmp_path / name
    with pytest.raises(AppellError, match=str(out)):
        plot_tracking(saturating, out)
    assert not out.exists()


def test_gif_of_a_20_s_run(adaptive, tmp_path):
    out = tmp_path / "track.gif"
    assert animate(adaptive, out) == out
    data = out.read_bytes()
    assert data[:6] == b"GIF89a"
    assert len(data) < 2_000_000
    assert list(tmp_path.iterdir()) == [out]
    with Image.open(out) as gif:
        assert gif.n_frames == MAX_FRAMES == len(frame_indices(adaptive.result.motion.t))
        assert gif.info["duration"] == 50             # 20 fps
        assert max(gif.size) <= 500


def test_gif_length_and_rate(saturating, tmp_path):
    out = tmp_path / "short.gif"
    animate(saturating, out, fps=10, seconds=3)
    with Image.open(out) as gif:
        assert gif.n_frames == 31
        assert gif.info["duration"] == 100


@pytest.mark.parametrize("name", ["missing/track.gif", "track.txt"])
def test_gif_bad_path(saturating, tmp_path, name):
    out = tmp_path / name
    with pytest.raises(AppellError, match=str(out)):
        animate(saturating, out, fps=5, seconds=1)
    assert list(tmp_path.iterdir()) == []


def test_frame_indices():
    t = np.arange(2001) * 0.01                        # 20 s at 10 ms
    i = frame_indices(t)
    assert len(i) == MAX_FRAMES and i[0] == 0 and i[-1] == 2000
    assert np.all(np.diff(i) > 0)
    assert len(frame_indices(t, fps=10)) == 200       # real time fits: 10 fps x 20 s + 1
    assert len(frame_indices(t[:201], fps=10)) == 21
    assert len(frame_indices(t, fps=10, seconds=2)) == 21
    assert list(frame_indices(t[:5], fps=10, seconds=10)) == [0, 1, 2, 3, 4]
    with pytest.raises(AppellError):
        frame_indices(t, fps=0)


def test_last_frame_shows_the_robot_where_it_ended(adaptive):
    r = adaptive.result
    frames = frame_data(adaptive, frame_indices(r.motion.t))
    last, q = frames[-1], r.motion.q
    assert last.index == len(r.motion.t) - 1 and last.t == r.motion.t[-1]
    np.testing.assert_array_equal(last.trail[-1], q[-1, :2])
    np.testing.assert_array_equal(last.trail[0], q[0, :2])
    assert len(last.trail) == len(q)
    np.testing.assert_array_equal(last.reference, r.reference.q[-1, :2])
    assert [len(f.trail) for f in frames] == [f.index + 1 for f in frames]
    assert matplotlib.path.Path(last.chassis).contains_point(q[-1, :2])
    heading = np.array([np.cos(q[-1, 2]), np.sin(q[-1, 2])])
    nose = last.chassis[1] - q[-1, :2]               # the chassis points where the robot heads
    np.testing.assert_allclose(nose / np.linalg.norm(nose), heading, atol=1e-12)
    # the drive wheels: l1 either side of A, 2 r long along the heading
    l1, radius, beta = 0.0909090909, 0.05, q[-1, 2]
    centres = [w.mean(axis=0) for w in last.wheels]
    assert len(centres) == 2
    np.testing.assert_allclose([np.hypot(*(c - q[-1, :2])) for c in centres], l1)
    np.testing.assert_allclose((centres[0] + centres[1]) / 2, q[-1, :2], atol=1e-12)
    for w in last.wheels:
        np.testing.assert_allclose(w[0] - w[3], 2 * radius * np.array([np.cos(beta),
                                                                        np.sin(beta)]))


def test_castor_wheel_turns_with_its_swivel(derived):
    model = derived("amigobot_castor")
    shape = RobotShape(model, {})
    q = np.zeros(len(model.q))
    q[model.system.coords.index("psi")] = np.pi / 2
    _, wheels = shape.outline(q)
    assert len(wheels) == 3
    along = wheels[2][0] - wheels[2][3]               # the castor wheel's rolling direction
    np.testing.assert_allclose(along / np.linalg.norm(along), [0.0, 1.0], atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(along), 2 * shape.radii[2])


# ----------------------------------------------------------------------------
# The motion figure (simulate, inverse)

@pytest.fixture(scope="module")
def spiral(amigobot):
    """The README's simulate run: 10 s at torques (0.05, 0.02) N m, slipping from 5.3 s."""
    from appell.contact import contact_forces
    from appell.numeric import compile_model
    from appell.simulate import simulate
    compiled = compile_model(amigobot).with_parameters(sign_smoothing_speed=1e-4)
    n, m = len(compiled.coordinate_names), len(compiled.speed_names)
    motion = simulate(compiled, np.zeros(n), np.zeros(m), (0.05, 0.02), 10.0)
    return motion, contact_forces(amigobot, compiled, motion)


@pytest.mark.parametrize("with_model", [True, False])
def test_motion_figure_is_readable(amigobot, spiral, with_model):
    motion, forces = spiral
    fig = plot_motion(motion, forces, title="simulate", model=amigobot if with_model else None)
    panels = _axes(fig)
    assert covered_curves(fig) == []                   # the path legend covers no spiral
    assert overlapping_tick_labels(fig) == []
    friction = panels["friction use (slip above 1)"]
    assert "slip (shaded)" in legend_texts(friction)
    shading = [h for h in friction.get_legend().legend_handles if isinstance(h, Patch)]
    assert len(shading) == 1 and shading[0].get_facecolor()[0] == pytest.approx(1.0)
    assert legend_texts(panels["independent speeds"]) == ["wheel 1 (alpha1_dot)",
                                                           "wheel 2 (alpha2_dot)"]
    assert legend_texts(panels["drive torques"]) == ["wheel 1 (M1)", "wheel 2 (M2)"]
    assert legend_texts(friction)[:2] == ["wheel 1", "wheel 2"]


def test_no_slip_is_said_in_the_legend(amigobot, spiral):
    motion, forces = spiral
    calm = type(forces)(**{**forces.__dict__, "mu": forces.mu * 100})
    fig = plot_motion(motion, calm, model=amigobot)
    assert "slip: none" in legend_texts(_axes(fig)["friction use (slip above 1)"])


def test_wheel_labels_from_the_model_and_from_the_names(derived, tmp_path):
    """The model's links and the names' fallback agree on the built-in robots and the
    docs' minimal robot (wheels R and L, angles phiR and phiL, torques tauR and tauL)."""
    toml = re.search(r"```toml\n(.*?)```", (ROOT / "docs/robot-file.md").read_text(
        encoding="utf-8"), re.S).group(1)
    (tmp_path / "mini.toml").write_text(toml, encoding="utf-8")
    mini = appell.derive(appell.load_robot(tmp_path / "mini.toml"))
    for model in (derived("amigobot"), derived("amigobot_castor"), mini):
        wheels = [c.name for c in model.system.contacts]
        speeds, inputs = [s.name for s in model.u], [s.name for s in model.inputs]
        ours = wheel_labels(model, speeds, inputs, wheels)
        assert ours == wheel_labels(None, speeds, inputs, wheels)
        for name in (*speeds, *inputs):
            assert re.fullmatch(rf"wheel \w+ \({name}\)", ours[name]), ours
    labels = wheel_labels(mini, ["phiR_dot", "phiL_dot"], ["tauR", "tauL"])
    assert labels["wheel_R"] == "wheel R" and labels["phiR_dot"] == "wheel R (phiR_dot)"
    assert labels["tauL"] == "wheel L (tauL)"
    castor = wheel_labels(derived("amigobot_castor"))
    assert castor["wheel_3"] == "wheel 3" and "phi_dot" not in castor   # not independent


def test_wheel_labels_leave_unclear_names_alone():
    labels = wheel_labels(None, ["a1_dot", "b1_dot", "psi_dot"], ["M11"], ["wheel_1", "wheel_11"])
    assert "a1_dot" not in labels and "b1_dot" not in labels        # two claim wheel 1
    assert labels["M11"] == "wheel 11 (M11)"                        # the longest name wins
    assert "psi_dot" not in labels


# ----------------------------------------------------------------------------
# The study figure

def _study(errors_mm, torques, limit=0.3):
    rows = [{"sample": i, "controller": c, "gains": 0, "rms_position_error_m": e / 1e3,
             "peak_torque_Nm": t, "error": None}
            for c, (es, ts) in zip(("computed-torque", "adaptive"), zip(errors_mm, torques))
            for i, (e, t) in enumerate(zip(es, ts))]
    return StudyResult(rows=rows, robot="amigobot", trajectory="figure8",
                       controllers=("computed-torque", "adaptive"), samples=len(rows) // 2,
                       mismatch=0.3, seed=0, gains=[{}], gain_columns=(), plant_columns=(),
                       limits={"max_wheel_torque": limit}, scheduler="single")


STUDIES = {
    # the README's study: errors 0.02 to 0.5 mm, peaks near 0.04 N m against a 0.3 N m limit
    "readme": ((10 ** np.random.default_rng(0).uniform(np.log10(0.02), np.log10(0.5), 200),
                10 ** np.random.default_rng(1).uniform(np.log10(0.02), np.log10(0.3), 200)),
               (np.random.default_rng(2).uniform(0.036, 0.049, 200), np.full(200, 0.054))),
    "decades": ((10 ** np.random.default_rng(3).uniform(-4, 2, 300),
                 10 ** np.random.default_rng(4).uniform(-3, 1, 300)),
                (np.random.default_rng(5).uniform(0.1, 0.35, 300),
                 np.random.default_rng(6).uniform(0.1, 0.35, 300))),
    "narrow": ((np.random.default_rng(7).uniform(0.11, 0.12, 50),
                np.random.default_rng(8).uniform(0.115, 0.13, 50)),
               (np.random.default_rng(9).uniform(0.28, 0.31, 50),
                np.random.default_rng(10).uniform(0.27, 0.3, 50))),
}


@pytest.mark.parametrize("case", sorted(STUDIES))
def test_study_figure_is_readable(case):
    fig = plot_study(_study(*STUDIES[case]))
    assert overlapping_tick_labels(fig) == []           # no run of log labels
    assert covered_curves(fig) == []
    panel = _axes(fig)["peak torque (box: quartiles)"]
    lo, hi = panel.get_xlim()
    peaks = np.concatenate(STUDIES[case][1])
    assert (peaks.max() - peaks.min()) / (hi - lo) > 0.5   # the boxes use the axis
    assert lo <= peaks.min() and peaks.max() <= hi
    assert any(t.startswith("motor limit 0.3 N m") for t in legend_texts(panel))


def test_study_limit_off_the_axis_is_said():
    fig = plot_study(_study(*STUDIES["readme"]))
    panel = _axes(fig)["peak torque (box: quartiles)"]
    assert "motor limit 0.3 N m (off the axis, right)" in legend_texts(panel)
    assert panel.get_xlim()[1] < 0.3


# ----------------------------------------------------------------------------
# The GIF's legend

def test_gif_legend_names_every_mark(adaptive):
    frames = frame_data(adaptive, frame_indices(adaptive.result.motion.t)[:2])
    fig, moving = animation_figure(adaptive, frames)
    a = fig.axes[0]
    legend = a.get_legend()
    entries = dict(zip(legend_texts(a), legend.legend_handles))
    cross = entries["reference point at t"]
    target = moving["target"]
    assert (cross.get_marker(), cross.get_color()) == (target.get_marker(), target.get_color())
    assert entries["robot's path so far"].get_color() == moving["trail"].get_color()
    renderer = _drawn(fig)
    assert not legend.get_window_extent(renderer).overlaps(a.get_window_extent(renderer))
