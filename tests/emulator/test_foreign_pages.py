"""A web page elsewhere against a running emulator: it must neither drive nor read it.

Any page the user's browser opens may send requests to 127.0.0.1: a "no-cors" POST whose
body holds a robot handshake and commands, a WebSocket to the view, and, after DNS
rebinding, requests whose ``Host`` is the page's own name.  The emulator runs as the CLI
in a subprocess; the page is served by this test on another port (another origin) and
opened in a real headless Chromium, whose resolver maps ``evil.example`` to 127.0.0.1
(what rebinding achieves).  A raw-socket version of the POST runs without a browser.
"""
from __future__ import annotations

import http.server
import re
import shutil
import socket
import sys
import threading
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import aria_client as A  # noqa: E402

CHROMIUM = next((shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")
                 if shutil.which(n)), None)

#: SYNC0..2, OPEN, ENABLE 1, SIM_SET_POSE (7777 mm, 3333 mm, 90 deg): what a page would send
ATTACK = b"".join([A.frame(A.SYNC0), A.frame(A.SYNC1), A.frame(A.SYNC2),
                   A.frame(A.OPEN), A.frame(A.ENABLE, A.int_arg(1)),
                   A.frame(A.SIM_SET_POSE, b"\0" + A.int32_args(7777, 3333, 90))])


@pytest.fixture(scope="module")
def emulator():
    emu = A.EmulatorProcess(extra=["--view", "--view-port", "0"], quiet=False)
    line = emu.lines.get(timeout=30)
    emu.view_port = int(re.search(r"live view on http://127\.0\.0\.1:(\d+)/", line).group(1))
    yield emu
    emu.stop()


def pose_of(emu) -> tuple[float, float]:
    """The robot's true pose (m), from a good client's SIM_STAT 1 (the SIP's odometry
    starts at zero on every connection): docs/emulator-protocol.md's SIMSTAT layout."""
    with emu.client(0) as c:
        c.connect_robot()
        c.com_int(A.SIM_STAT, 1)
        r = A.Reader(c.expect((0x62,), timeout=60).data)
        r.string(), r.string(), r.u32(), r.u16(), r.u16(), r.u16()
        return r.i32() / 1000, r.i32() / 1000


def test_a_browser_style_post_with_packets_in_its_body_is_closed_unheard(emulator):
    request = (b"POST / HTTP/1.1\r\nHost: 127.0.0.1:%d\r\nOrigin: http://evil.example\r\n"
               b"Content-Type: text/plain;charset=UTF-8\r\nContent-Length: %d\r\n\r\n"
               % (emulator.port, len(ATTACK))) + ATTACK
    with socket.create_connection((emulator.host, emulator.port), timeout=10) as s:
        s.sendall(request)
        assert s.recv(4096) == b""                # closed, no SYNC reply sent
    x, y = pose_of(emulator)
    assert abs(x) < 0.01 and abs(y) < 0.01, "the page's SIM_SET_POSE moved the robot"
    # the same bytes without the HTTP lines are a real client's: they are obeyed
    with socket.create_connection((emulator.host, emulator.port), timeout=10) as s:
        s.sendall(ATTACK)
        parser, replies = A.FrameParser(), []
        while len(replies) < 3:
            data = s.recv(4096)
            assert data, "a valid handshake was refused"
            replies += parser.feed(data)
        assert [p.id for p in replies[:3]] == [A.SYNC0, A.SYNC1, A.SYNC2]
    x, y = pose_of(emulator)
    assert abs(x - 7.777) < 0.01 and abs(y - 3.333) < 0.01
    with emulator.client(0) as c:
        c.connect_robot()
        c.sim_set_pose(0, 0, 0)
    x, y = pose_of(emulator)
    assert abs(x) < 0.01 and abs(y) < 0.01


class _Page(http.server.BaseHTTPRequestHandler):
    """The foreign origin: one page that attacks the emulator's two ports."""
    body = b""

    def do_GET(self):
        self.send_response(200)
        self.send_header("Content-Type", "text/html")
        self.end_headers()
        self.wfile.write(self.body)

    def log_message(self, *args):
        pass


def _attack_page(aria: int, view: int) -> bytes:
    data = ",".join(str(b) for b in ATTACK)
    return f"""<!doctype html><html><body><script>
window.results = {{}};
fetch("http://127.0.0.1:{aria}/", {{method: "POST", mode: "no-cors",
                                    body: new Uint8Array([{data}])}})
  .then(() => results.aria = "answered", e => results.aria = "failed");
const ws = new WebSocket("ws://127.0.0.1:{view}/ws");
ws.onopen = () => results.ws = "open";
ws.onmessage = (e) => results.frame = e.data;
ws.onclose = () => results.wsClosed = true;
fetch("http://127.0.0.1:{view}/world.json")
  .then(r => r.text()).then(t => results.world = t, e => results.world = "failed");
</script></body></html>""".encode()


@pytest.mark.skipif(CHROMIUM is None, reason="no chromium binary on PATH "
                    "(Debian: apt-get install chromium)")
def test_a_foreign_page_in_chromium_neither_drives_nor_reads_the_emulator(emulator):
    playwright = pytest.importorskip("playwright.sync_api",
                                     reason="Playwright is not installed")
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _Page)
    _Page.body = _attack_page(emulator.port, emulator.view_port)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        with playwright.sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=CHROMIUM, headless=True,
                args=["--no-sandbox", "--host-resolver-rules=MAP evil.example 127.0.0.1"])
            page = browser.new_page()
            page.goto(f"http://127.0.0.1:{server.server_address[1]}/")
            page.wait_for_function("results.aria && results.wsClosed && results.world",
                                   timeout=20000)
            results = page.evaluate("results")
            # DNS rebinding: the page's own name now resolves to the view
            rebound = f"http://evil.example:{emulator.view_port}"
            first = page.goto(rebound + "/world.json")
            status_world = first.status
            post = page.evaluate("""() => fetch("/payload", {method: "POST",
                headers: {"Content-Type": "application/json"},
                body: JSON.stringify({robot: 0, mass: 50, center_of_mass: [0, 0, 0.1]})})
                .then(r => r.status)""")
            socket_state = page.evaluate("""() => new Promise(done => {
                const ws = new WebSocket(`ws://${location.host}/ws`);
                ws.onopen = () => done("open"); ws.onclose = () => done("closed"); })""")
            # the view's own page, at its own address, still works
            own = browser.new_page()
            own.goto(f"http://127.0.0.1:{emulator.view_port}/")
            own.wait_for_function("window.appellView && window.appellView.frames > 1",
                                  timeout=20000)
            browser.close()
    finally:
        server.shutdown()
    assert results["aria"] == "failed"            # closed on the first byte: no answer
    assert "ws" not in results and "frame" not in results
    assert results["world"] == "failed"           # no CORS answer: nothing readable
    assert status_world == 403 and post == 403 and socket_state == "closed"
    x, y = pose_of(emulator)
    assert abs(x) < 0.01 and abs(y) < 0.01, "the page's SIM_SET_POSE moved the robot"
    log = emulator.stderr_text()
    assert "bytes outside a robot packet before its handshake" in log
    assert "refused a WebSocket from a page elsewhere" in log
    assert "foreign Host" in log
    assert "Traceback" not in log

