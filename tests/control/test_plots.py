"""The tracking figure and the GIF: panels, estimates, files, frames and the robot's outline."""
import matplotlib.path
import numpy as np
import pytest
from PIL import Image

from appell.control.plots import (
    MAX_FRAMES,
    RobotShape,
    animate,
    frame_data,
    frame_indices,
    normalised_estimates,
    plot_tracking,
)
from appell.control.tracking import tracking_experiment
from appell.errors import AppellError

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
    return {a.get_title(): a for a in fig.axes}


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
    np.testing.assert_allclose(lines["M1 commanded"].get_ydata(), r.commanded[:, 0])


def test_adaptive_figure_shows_the_estimates(adaptive):
    fig = plot_tracking(adaptive)
    assert len(fig.axes) == 6
    assert sorted(_axes(fig)) == sorted([*PANELS, "parameter estimates"])
    ratio, names = normalised_estimates(adaptive)
    assert ratio.shape == adaptive.result.estimates.shape
    panel = _axes(fig)["parameter estimates"]
    curves = [line for line in panel.get_lines() if line.get_label().startswith("theta")]
    assert len(curves) == len(names)
    for j, line in enumerate(curves):
        np.testing.assert_allclose(line.get_ydata(), ratio[:, j])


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
