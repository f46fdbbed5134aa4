"""The live view in a real headless browser (Debian's chromium, driven by Playwright).

Skipped, with the reason, where Playwright or a chromium binary is not installed
(.ci/run installs both).  The page must load from the emulator alone (no request to any
other host), draw the robot where the emulator puts it, and show its readings.  Waits
are for what the page shows (a pose, a number of frames), never for a time.
"""
from __future__ import annotations

import math
import re
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import aria_client as A  # noqa: E402

playwright = pytest.importorskip("playwright.sync_api", reason="Playwright is not installed")
CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary on PATH "
                                "(Debian: apt-get install chromium)")
#: ms a page may take to get where a test waits for it: a bound on a hang, not on the
#: machine's speed (a browser, the emulator and the suite share two cores)
HANG = 120_000


def _robot_painted(page, x, y, heading) -> bool:
    """Is the canvas painted in the robot's fill colour inside its outline at (x, y), a
    little behind and to the right of the centre (clear of its index and nose line)?"""
    return page.evaluate("""([x, y]) => {
        const [px, py] = window.appellView.toPixel(x, y);
        const c = document.getElementById('world').getContext('2d');
        const d = c.getImageData(Math.round(px), Math.round(py), 1, 1).data;
        return d[2] > d[0] + 40 && d[2] > 150;
    }""", [x - 0.06 * math.cos(heading) + 0.08 * math.sin(heading),
          y - 0.06 * math.sin(heading) - 0.08 * math.cos(heading)])


def test_the_view_draws_the_robot_at_its_true_pose_in_a_real_browser():
    emu = A.EmulatorProcess(extra=["--map", "office", "--view", "--view-port", "0"])
    try:
        line = emu.lines.get(timeout=120)
        url = re.search(r"live view on (http://127\.0\.0\.1:\d+/)", line).group(1)
        with emu.client(0) as client, playwright.sync_playwright() as pw:
            client.connect_robot()
            browser = pw.chromium.launch(executable_path=CHROMIUM, headless=True,
                                         args=["--no-sandbox"])
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            requests = []
            page.on("request", lambda r: requests.append(r.url))
            page.goto(url)
            page.wait_for_function("window.appellView && window.appellView.frames > 3",
                                   timeout=HANG)
            client.sim_set_pose(2000, 500, 90)
            page.wait_for_function("""() => {
                const p = window.appellView.state.robots[0].pose;
                return Math.abs(p[0] - 2) < 1e-6 && Math.abs(p[1] - 0.5) < 1e-6; }""",
                timeout=HANG)
            _two_more_frames(page)
            assert _robot_painted(page, 2.0, 0.5, math.pi / 2)
            assert not _robot_painted(page, 0.0, 0.25, 0.0)     # not at the start any more
            client.sim_set_pose(6000, 300, 0)
            page.wait_for_function(
                "Math.abs(window.appellView.state.robots[0].pose[0] - 6) < 1e-6", timeout=HANG)
            _two_more_frames(page)
            assert _robot_painted(page, 6.0, 0.3, 0.0) and not _robot_painted(page, 2.0, 0.5,
                                                                              math.pi / 2)
            # readings appear: sonar ranges and friction use in the state, the panel's text
            page.wait_for_function(
                "window.appellView.state.robots[0].sonar.some(r => r !== null)", timeout=HANG)
            page.wait_for_function(                 # its equations take seconds to build
                "(window.appellView.state.robots[0].friction_use || []).length > 0",
                timeout=HANG)
            _two_more_frames(page)
            text = page.inner_text("#panel")
            assert "robot 0" in text and "torques" in text and "wheel_1" in text
            assert re.search(r"real-time factor \d+\.\d\d", text), text    # the timing
            # the payload control: 1.5 kg put on robot 0 through the page's form
            page.fill("#p-mass", "1.5")
            page.fill("#p-x", "-0.02")
            page.click("#p-put")
            page.wait_for_function("window.appellView.payload !== undefined", timeout=HANG)
            assert page.evaluate("window.appellView.payload.ok")
            assert page.evaluate("window.appellView.payload.parameters.payload_mass") == 1.5
            assert "on: 1.5 kg" in page.inner_text("#p-result")
            browser.close()
        others = [u for u in requests if not u.startswith(url)]
        assert not others, others                   # nothing from the internet
    finally:
        emu.stop()


def _two_more_frames(page) -> None:
    """Wait until the page has drawn two frames more than it had (a time would be a
    guess at the machine's speed)."""
    seen = page.evaluate("window.appellView.frames")
    page.wait_for_function("(n) => window.appellView.frames >= n", arg=seen + 2, timeout=HANG)


def _launch(pw):
    return pw.chromium.launch(executable_path=CHROMIUM, headless=True, args=["--no-sandbox"])


def _view_url(process) -> str:
    line = process.lines.get(timeout=120)
    return re.search(r"(http://127\.0\.0\.1:\d+/)", line).group(1)


def _no_overlap(boxes) -> bool:
    return not any(a["x"] < b["x"] + b["w"] and b["x"] < a["x"] + a["w"] and
                   a["y"] < b["y"] + b["h"] and b["y"] < a["y"] + a["h"]
                   for k, a in enumerate(boxes) for b in boxes[k + 1:])


@pytest.mark.slow
def test_every_load_of_a_two_robot_view_goes_live_draws_both_and_their_trails():
    """Four loads of the two-Pioneer office view: each leaves "connecting…", draws both
    robots where they are and the odometric twin on them (odometry composed with where
    it was reset), and a later load gets the trail the robot left before it opened."""
    emu = A.EmulatorProcess(robot="pioneer3dx", robots=2,
                            extra=["--map", "office", "--view", "--view-port", "0"])
    try:
        url = _view_url(emu)
        with emu.client(0) as client, playwright.sync_playwright() as pw:
            client.connect_robot()                    # a new session: odometry (0, 0, 0)
            browser = _launch(pw)
            for load in range(4):
                page = browser.new_page(viewport={"width": 1000, "height": 700})
                errors = []
                page.on("pageerror", lambda e: errors.append(str(e)))
                page.goto(url)
                page.wait_for_function("""() => {
                    const v = window.appellView, s = document.getElementById('status');
                    return v && v.frames > 2 && v.state.robots.length === 2
                        && s.textContent === 'live'; }""", timeout=HANG)
                _two_more_frames(page)
                state = page.evaluate("window.appellView.state")
                for r in state["robots"]:
                    assert _robot_painted(page, *r["pose"]), (load, r["pose"])
                    twin = page.evaluate("(i) => window.appellView.odometricPose(i)",
                                         state["robots"].index(r))
                    # perfect odometry (no slip, nothing in the way): the twin on the robot
                    assert math.dist(twin[:2], r["pose"][:2]) < 0.01, (load, twin, r)
                start = state["robots"][0]["pose"]
                # robot 0's odometry began at the session's start, at office's RobotHome
                assert math.dist(state["robots"][0]["odometry_origin"][:2], (0, 0.25)) < 0.01
                assert page.evaluate("window.appellView.errors") == [] and not errors
                if load == 1:                          # drive robot 0 before the next loads
                    client.enable()
                    client.vel(300)
                    page.wait_for_function(
                        f"window.appellView.state.robots[0].pose[0] > {start[0] + 0.4}",
                        timeout=HANG)
                    client.vel(0)
                if load >= 2:                          # the trail from before it opened
                    hello = page.evaluate("window.appellView.hello")
                    xs = [p[0] for p in hello["trails"][0] if p]
                    assert xs and max(xs) - min(xs) > 0.3, hello["trails"][0]
                    assert len(hello["trails"]) == 2
                page.close()
            browser.close()
    finally:
        emu.stop()


def test_a_replay_says_so_with_its_time_a_scale_bar_and_labels_apart(tmp_path):
    """`appell replay` in the page: the status names the log (its name only) and its
    time; a scale bar of a round length; crowded map labels laid out without overlap."""
    from test_replay import HEADER, _row
    log = tmp_path / "run.csv"
    log.write_text(HEADER + "\n" + "\n".join(_row(k * 0.1, 0, k * 0.01)
                                             for k in range(300)) + "\n")
    crowded = tmp_path / "crowded.map"
    crowded.write_text("2D-Map\nMinPos: -1000 -1000\nMaxPos: 5000 3000\nNumPoints: 0\n"
                       "LineMinPos: -1000 -1000\nLineMaxPos: 5000 3000\nNumLines: 1\n"
                       "Resolution: 20\n" + "".join(
                           f'Cairn: Goal {1000 + 40 * k} {1000 + 20 * k} 0 "" ICON '
                           f'"ChargeHome{k}"\n' for k in range(6))
                       + "LINES\n-1000 -1000 5000 -1000\nDATA\n")
    import subprocess
    proc = subprocess.Popen([sys.executable, "-m", "appell.cli", "replay", str(log),
                             "--map", str(crowded), "--view-port", "0", "--duration", "120"],
                            stdout=subprocess.PIPE, text=True)
    import queue
    import threading
    lines = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()

    class P:
        pass
    p = P()
    p.lines = lines
    try:
        url = _view_url(p)
        with playwright.sync_playwright() as pw:
            browser = _launch(pw)
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            page.goto(url)
            page.wait_for_function("window.appellView && window.appellView.frames > 2",
                                   timeout=HANG)
            status = page.inner_text("#status")
            assert re.fullmatch(r"replay of run\.csv, t = \d+\.\d s", status), status
            assert str(tmp_path) not in status and "live" not in status
            assert page.inner_text("h1").startswith("appell replay")
            bar = page.evaluate("window.appellView.scaleBar")
            mantissa = bar["metres"] / 10 ** math.floor(math.log10(bar["metres"]) + 1e-9)
            assert round(mantissa, 6) in (1, 2, 5) and 40 < bar["pixels"] <= 120, bar
            boxes = page.evaluate("window.appellView.labels")
            texts = [b["text"] for b in boxes]
            assert "ChargeHome0" in texts and _no_overlap(boxes), boxes
            assert len([t for t in texts if t.startswith("ChargeHome")]) + page.evaluate(
                "window.appellView.labelsLeftOut") == 6
            browser.close()
    finally:
        proc.terminate()
        proc.wait(20)
