"""Reference paths: exact derivatives, flat outputs, waypoint files and their errors."""
import numpy as np
import pytest

from appell.errors import AppellError
from appell.paths import (
    PATHS,
    PlanarPath,
    builtin_path,
    circle,
    figure_eight,
    flat_outputs,
    line,
    load_waypoints,
    waypoints,
)

T_DATA = np.array([0.0, 1.0, 2.5, 3.0, 4.5, 6.0, 7.0])
X_DATA = np.array([0.0, 0.3, 0.8, 1.0, 1.2, 1.1, 0.9])
Y_DATA = np.array([0.0, 0.1, 0.2, 0.5, 0.9, 1.4, 1.6])


def _spline(ends="moving"):
    return waypoints(T_DATA, X_DATA, Y_DATA, ends)


def _chord_heading(i, j):
    return np.arctan2(Y_DATA[j] - Y_DATA[i], X_DATA[j] - X_DATA[i])


PATH_CASES = {
    "line": lambda: line(speed=0.4, heading=2.0, start=(1.0, -0.5)),
    "circle": lambda: circle(radius=0.7, speed=0.3, center=(0.2, 0.1)),
    "figure8": lambda: figure_eight(size=1.3, period=17.0),
    "waypoints": _spline,
    "waypoints-rest": lambda: _spline("rest"),
}


@pytest.mark.parametrize("name", PATH_CASES)
def test_each_derivative_is_the_central_difference_of_the_one_below(name):
    path = PATH_CASES[name]()
    # midpoints between the spline's knots: each piece is a polynomial there
    t = (T_DATA[:-1] + T_DATA[1:]) / 2
    h = 1e-4
    d, plus, minus = path.derivatives(t), path.derivatives(t + h), path.derivatives(t - h)
    assert d.shape == (4, len(t), 2)
    for k in range(3):
        fd = (plus[k] - minus[k]) / (2 * h)          # error h^2/6 |r^(k+3)| + rounding
        np.testing.assert_allclose(fd, d[k + 1], rtol=1e-7, atol=1e-9, err_msg=f"order {k + 1}")


def test_line_turns_nowhere_and_keeps_its_heading():
    for heading in (0.0, 2.0, -2.5):
        path = line(speed=0.4, heading=heading, start=(1.0, -0.5), duration=5.0)
        out = flat_outputs(path, np.linspace(0, path.duration, 11))
        np.testing.assert_allclose(out.beta, heading, atol=1e-14)
        np.testing.assert_allclose(out.v, 0.4, rtol=1e-14)
        np.testing.assert_allclose([out.omega, out.omega_dot, out.v_dot], 0, atol=1e-14)
        np.testing.assert_allclose(out.pose[-1, :2],
                                   [1 + 2 * np.cos(heading), -0.5 + 2 * np.sin(heading)],
                                   atol=1e-14)


def test_circle_has_constant_speed_and_turn_rate_v_over_r():
    path = circle(radius=0.5, speed=0.2)
    assert path.duration == pytest.approx(2 * np.pi * 0.5 / 0.2, rel=1e-15)
    t = np.linspace(0, 2 * path.duration, 2001)                       # two laps
    out = flat_outputs(path, t)
    np.testing.assert_allclose(out.v, 0.2, rtol=1e-13)
    np.testing.assert_allclose(out.omega, 0.2 / 0.5, rtol=1e-13)
    np.testing.assert_allclose(out.omega_dot, 0, atol=1e-13)
    np.testing.assert_allclose(out.beta, 0.4 * t, atol=1e-12)         # unwrapped over laps
    np.testing.assert_allclose(out.pose[0], [0, 0, 0], atol=1e-15)   # origin, heading +x
    np.testing.assert_allclose(np.hypot(out.x, out.y - 0.5), 0.5, rtol=1e-13)
    np.testing.assert_allclose(out.pose[-1], [0, 0, 4 * np.pi], atol=1e-12)


def test_figure_eight_speed_bounds_closure_and_initial_heading():
    path = figure_eight(size=1.0, period=20.0)
    t = np.linspace(0, path.period, 200_001)
    d = path.derivatives(t)
    v = np.hypot(d[1, :, 0], d[1, :, 1])
    w = 2 * np.pi / 20
    assert v.min() >= path.min_speed * (1 - 1e-12) > 0
    assert path.min_speed == pytest.approx(w * np.sqrt(7) / 4)
    assert v.min() == pytest.approx(path.min_speed, rel=1e-8)
    assert v.max() == pytest.approx(w * np.sqrt(2), rel=1e-12)
    curvature = np.abs(d[1, :, 0] * d[2, :, 1] - d[1, :, 1] * d[2, :, 0]) / v**3
    assert 1 / curvature.max() == pytest.approx(path.min_curvature_radius, rel=1e-8)
    np.testing.assert_allclose(d[:2, -1], d[:2, 0], atol=1e-14)      # closed: r, r'
    np.testing.assert_allclose(d[0, 0], [0, 0], atol=1e-15)           # starts at the origin
    out = flat_outputs(path, t[::100])
    assert out.beta[0] == pytest.approx(np.arctan2(d[1, 0, 1], d[1, 0, 0]))
    assert out.beta[0] == pytest.approx(np.pi / 4)
    assert np.abs(np.diff(out.beta)).max() < 0.01                     # continuous heading
    assert out.beta.max() - out.beta.min() > np.pi                    # it does need unwrap


def test_figure_eight_curvature_radius_scales_with_size_only():
    a = figure_eight(size=2.0, period=7.0)
    b = figure_eight(size=2.0, period=30.0)
    assert a.min_curvature_radius == b.min_curvature_radius == pytest.approx(0.41751, rel=1e-4)


def test_waypoints_interpolate_the_data_exactly():
    path = _spline()
    assert path.duration == 7.0
    np.testing.assert_allclose(path.position(T_DATA), np.column_stack([X_DATA, Y_DATA]),
                               atol=1e-12)


def test_waypoints_time_starts_at_the_first_waypoint():
    shifted = waypoints(T_DATA + 3.0, X_DATA, Y_DATA)
    assert shifted.duration == pytest.approx(7.0)
    np.testing.assert_allclose(shifted.derivatives(T_DATA), _spline().derivatives(T_DATA),
                               atol=1e-9)


def test_waypoint_jerk_is_continuous_and_zero_at_the_ends():
    path = _spline()
    knots = T_DATA[1:-1]
    eps = 1e-7
    left, right = path.derivatives(knots - eps), path.derivatives(knots + eps)
    # jerk jumps by at most |snap| 2 eps; a cubic spline's would jump by O(1) here
    np.testing.assert_allclose(left[3], right[3], atol=1e-5)
    np.testing.assert_allclose(path.derivatives([0.0, 7.0])[3], 0, atol=1e-10)


def test_waypoint_csv_round_trip(tmp_path):
    file = tmp_path / "route.csv"
    lines = [" x , note, t ,y"]
    lines += [f"{float(x)!r}, p{i}, {float(t)!r} ,{float(y)!r}"
              for i, (t, x, y) in enumerate(zip(T_DATA, X_DATA, Y_DATA))]
    file.write_text("\n".join(lines) + "\n\n")
    loaded = load_waypoints(file)
    t = np.linspace(0, 7, 50)
    np.testing.assert_array_equal(loaded.derivatives(t), _spline().derivatives(t))


def _bad_csv(tmp_path, text, name="bad.csv"):
    file = tmp_path / name
    file.write_text(text)
    with pytest.raises(AppellError) as exc:
        load_waypoints(file)
    return str(exc.value)


def _rows(n=6, t=None):
    t = list(range(n)) if t is None else t
    return "".join(f"{ti},{0.1 * i},{0.2 * i}\n" for i, ti in enumerate(t))


@pytest.mark.parametrize("text, problem", [
    ("t,x,z\n" + _rows(), "missing column(s) y"),
    ("t,x,y\n" + _rows().replace("0.2", "abc", 1), "line 3, column 'y': 'abc' is not a number"),
    ("t,x,y\n" + _rows(t=[0, 1, 2, 2, 3, 4]), "line 5, column 't': t = 2 does not follow t = 2"),
    ("t,x,y\n" + _rows(t=[0, 1, 2, 3, 2.5, 4]), "strictly increasing"),
    ("t,x,y\n" + _rows(5), "5 waypoints: a quintic spline needs at least 6"),
    ("t,x,y\n" + _rows() + "6, nan, 1\n", "line 8, column 'x': 'nan' is not a finite number"),
    ("t,x,y\n" + _rows() + "6,1\n", "line 8: column 'y' is missing"),
    ("", "empty file"),
])
def test_load_waypoints_errors_name_the_file_and_the_problem(tmp_path, text, problem):
    message = _bad_csv(tmp_path, text, "route_17.csv")
    assert "route_17.csv" in message
    assert problem in message


def test_load_waypoints_missing_file(tmp_path):
    with pytest.raises(AppellError, match="nowhere.csv: cannot read"):
        load_waypoints(tmp_path / "nowhere.csv")


def test_waypoints_reject_bad_arrays():
    with pytest.raises(AppellError, match="waypoint 2, column 'x'.*NaN"):
        waypoints(T_DATA, np.where(T_DATA == 2.5, np.nan, X_DATA), Y_DATA)
    with pytest.raises(AppellError, match="lengths 7, 6, 7"):
        waypoints(T_DATA, X_DATA[:-1], Y_DATA)


class _Stopping(PlanarPath):
    """x = (t - 3.2)**3: the speed vanishes at t = 3.2 s."""

    duration = 5.0

    def derivatives(self, t):
        s = np.asarray(t, float) - 3.2
        d = np.zeros((4, s.size, 2))
        d[:, :, 0] = [s**3, 3 * s**2, 6 * s, 6 + 0 * s]
        return d


def test_flat_outputs_of_a_path_that_stops_name_the_time():
    with pytest.raises(AppellError, match=r"path stops at t = 3\.2 s: the heading .* undefined"):
        flat_outputs(_Stopping(), np.linspace(0, 5, 51))
    flat_outputs(_Stopping(), np.linspace(0, 3.1, 32))                # before the stop: fine


@pytest.mark.parametrize("name", ["figure8", "waypoints", "waypoints-rest"])
def test_turn_rate_and_accelerations_are_derivatives_of_heading_and_speed(name):
    path = PATH_CASES[name]()
    t = np.linspace(0, path.duration, 70_001)
    out = flat_outputs(path, t)
    inner = slice(1, -1)          # np.gradient is second order inside: h^2 |f'''| / 6 < 1e-6
    for f, df in [(out.beta, out.omega), (out.omega, out.omega_dot), (out.v, out.v_dot),
                  (out.x, out.xdot), (out.xdot, out.xddot), (out.ydot, out.yddot)]:
        np.testing.assert_allclose(np.gradient(f, t)[inner], df[inner], rtol=1e-5, atol=1e-6)
    np.testing.assert_array_equal(out.pose_rate[:, 2], out.omega)
    np.testing.assert_array_equal(out.pose_acceleration[:, 2], out.betaddot)


def test_builtin_paths_by_name():
    assert set(PATHS) == {"line", "circle", "figure8", "figure-eight"}
    assert builtin_path("figure-eight", period=12.0) == builtin_path("figure8", period=12.0)
    assert builtin_path("circle", radius=2.0).radius == 2.0
    with pytest.raises(AppellError, match="unknown path 'spiral'.*figure8"):
        builtin_path("spiral")
    with pytest.raises(AppellError, match="path 'circle' has no option 'size'.*radius"):
        builtin_path("circle", size=1.0)
    with pytest.raises(AppellError, match="circle radius must be a positive number"):
        circle(radius=0.0)


# ------------------------------------------------------------- ends at rest

def test_a_spline_that_ends_at_rest_interpolates_and_stands_still_at_both_ends():
    path = _spline("rest")
    np.testing.assert_allclose(path.position(T_DATA), np.column_stack([X_DATA, Y_DATA]),
                               atol=1e-12)
    _, vel, acc, jerk = path.derivatives([0.0, 7.0])
    np.testing.assert_allclose(vel, 0, atol=1e-12)
    np.testing.assert_allclose(jerk, 0, atol=1e-9)
    for k, (i, j) in enumerate([(0, 1), (5, 6)]):                 # r'' along the chord
        chord = np.array([X_DATA[j] - X_DATA[i], Y_DATA[j] - Y_DATA[i]])
        assert abs(acc[k, 0] * chord[1] - acc[k, 1] * chord[0]) < 1e-9 * np.hypot(*acc[k])
    out = flat_outputs(path, [0.0, 7.0])
    np.testing.assert_allclose(out.beta, [_chord_heading(0, 1), _chord_heading(5, 6)],
                               atol=1e-12)
    np.testing.assert_array_equal([out.v, out.omega, out.xdot, out.ydot], 0.0)
    # it moves forward out of the start and into the end: v' = +|r''| and -|r''|
    np.testing.assert_allclose(out.v_dot, [np.hypot(*acc[0]), -np.hypot(*acc[1])], rtol=1e-12)


def test_a_spline_that_ends_at_rest_stays_smooth_between_the_waypoints():
    """Its speed stays of the order of the moving spline's (no oscillation)."""
    t = np.linspace(0, 7, 7001)
    rest, moving = (flat_outputs(_spline(e), t) for e in ("rest", "moving"))
    assert rest.v.max() < 1.5 * moving.v.max()
    assert rest.v[1:-1].min() > 0


def test_the_flat_outputs_at_a_rest_end_continue_the_general_quotients():
    """Within its reach an end's own polynomial gives the outputs; outside it the
    quotients of turn_rate etc. do; where both are accurate they agree, and the
    limit at the end is the one the quotients tend to."""
    from appell.paths.planar import speed_rate, turn_acceleration, turn_rate
    path = _spline("rest")
    for end in path.rest_ends():
        s = end.side * end.reach * np.array([1.0, 0.5, 0.2])     # closer, the quotients cancel
        mine = end.flat(end.time + s)
        _, vel, acc, jerk = path.derivatives(end.time + s)
        general = (np.hypot(*vel.T), speed_rate(vel, acc), turn_rate(vel, acc),
                   turn_acceleration(vel, acc, jerk), vel, acc)
        for a, b in zip(mine[1:], general):
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
        # omega/s tends to omega'(end): Richardson on the quotient at s and 2s
        h = end.side * 5e-3                     # Richardson error O(h^2), rounding O(1/h^3)
        _, vel, acc, _ = path.derivatives(end.time + np.array([h, 2 * h]))
        w = turn_rate(vel, acc) / np.array([h, 2 * h])
        assert end.flat([end.time])[4][0] == pytest.approx(2 * w[0] - w[1], rel=1e-5)


def test_a_path_that_ends_at_rest_stays_there_past_its_ends():
    path = _spline("rest")
    t = np.array([-0.5, 0.0, 7.0, 7.3])
    d = path.derivatives(t)
    np.testing.assert_allclose(d[0, [0, 1]], [[X_DATA[0], Y_DATA[0]]] * 2, atol=1e-12)
    np.testing.assert_allclose(d[0, [2, 3]], [[X_DATA[-1], Y_DATA[-1]]] * 2, atol=1e-12)
    np.testing.assert_array_equal(d[1:, [0, 3]], 0.0)
    out = flat_outputs(path, t)
    np.testing.assert_array_equal([out.v[[0, 3]], out.v_dot[[0, 3]], out.omega[[0, 3]],
                                   out.omega_dot[[0, 3]]], 0.0)
    np.testing.assert_allclose(out.beta, [_chord_heading(0, 1)] * 2 + [_chord_heading(5, 6)] * 2,
                               atol=1e-12)


def test_a_slowed_rest_path_keeps_its_rest_ends():
    from appell.control.references import TimeScaled
    path, k = _spline("rest"), 1.7
    slow = TimeScaled(path, k)
    t = np.linspace(0, 7, 141)
    a, b = flat_outputs(path, t), flat_outputs(slow, k * t)
    np.testing.assert_allclose(b.beta, a.beta, atol=1e-12)
    np.testing.assert_allclose([b.v, b.omega], [a.v / k, a.omega / k], atol=1e-12)
    np.testing.assert_allclose([b.v_dot, b.omega_dot], [a.v_dot / k**2, a.omega_dot / k**2],
                               atol=1e-12)


def test_rest_ends_are_refused_where_they_are_undefined():
    x = X_DATA.copy()
    x[1], y = x[0], Y_DATA.copy()
    y[1] = y[0]
    with pytest.raises(AppellError, match="first two waypoints coincide"):
        waypoints(T_DATA, x, y, "rest")
    with pytest.raises(AppellError, match="ends must be moving or rest, not 'still'"):
        waypoints(T_DATA, X_DATA, Y_DATA, "still")
    assert _spline().rest_ends() == ()                       # moving: the old behaviour


def test_rest_ends_from_a_csv_and_the_cli_choices_agree(tmp_path):
    from appell.cli import _parser
    from appell.paths import ENDS, path_from
    file = tmp_path / "route.csv"
    file.write_text("t,x,y\n" + "".join(f"{t},{x},{y}\n" for t, x, y in
                                        zip(T_DATA, X_DATA, Y_DATA)))
    t = np.linspace(0, 7, 29)
    np.testing.assert_array_equal(path_from(str(file), ends="rest").derivatives(t),
                                  _spline("rest").derivatives(t))
    with pytest.raises(AppellError, match="--ends applies to waypoint files only"):
        path_from("circle", ends="rest")
    parser = _parser()
    assert parser.parse_args(["inverse", "--ends", "rest"]).ends == "rest"
    for command in ("inverse", "track", "study"):
        sub = parser._subparsers._group_actions[0].choices[command]
        assert tuple(next(a for a in sub._actions if a.dest == "ends").choices) == ENDS
