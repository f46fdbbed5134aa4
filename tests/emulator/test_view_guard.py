"""The live view's web server against requests no page of its own would send.

In process (aiohttp's client and raw sockets against a View on port 0), with a source
that records what reaches it: a foreign ``Host`` (DNS rebinding) is refused on every route
before any handler; a WebSocket opens only from the view's own origin and a few per
client; a malformed request is one line in the log, not a traceback; a deep JSON body is
a 400; a connection that dribbles its request is closed; ``world.json`` is built once.
The gate's budget is tested on its own with a simulated clock.
"""
from __future__ import annotations

import asyncio
import gzip
import json
import logging
import socket

import pytest

from appell.emulator import guard as G
from appell.emulator.view import MAX_VIEWERS, VIEWERS_PER_CLIENT, View

aiohttp = pytest.importorskip("aiohttp")


class Source:
    """A view source that counts what the server asks of it."""

    def __init__(self):
        self.described = 0
        self.payloads = []

    def describe(self):
        self.described += 1
        return {"robot": "r", "robots": 1, "lines": [[0.0, 0.0, 1.0, 0.0]] * 2000}

    def frame(self, loop):
        return {"t": 0.0, "robots": []}

    def put_payload(self, robot, mass, com, inertia):
        self.payloads.append((robot, mass))
        return {"payload_mass": mass}


def serve(test, gate=None):
    """Run ``test(view, source, session)`` against a fresh view; its result."""
    async def run():
        source = Source()
        view = View(source, "127.0.0.1", 0)
        if gate is not None:
            view.gate = gate
        await view.start()
        try:
            async with aiohttp.ClientSession(auto_decompress=False) as session:
                return await test(view, source, session)
        finally:
            await view.stop()
    return asyncio.run(run())


WS_HEADERS = {"Connection": "Upgrade", "Upgrade": "websocket", "Sec-WebSocket-Version": "13",
              "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ=="}


def test_a_foreign_host_is_refused_on_every_route_before_any_handler():
    async def test(view, source, s):
        evil = {"Host": f"evil.example:{view.port}", "Origin": f"http://evil.example:{view.port}"}
        out = {}
        for path in ("", "world.json", "viewers.json", "favicon.ico", "ws"):
            async with s.get(view.url + path, headers={**evil, **(
                    WS_HEADERS if path == "ws" else {})}) as r:
                out[path] = r.status
        async with s.post(view.url + "payload", headers=evil,
                          json={"robot": 0, "mass": 50.0}) as r:
            out["payload"] = r.status
        own = {}
        for host in ("127.0.0.1", "localhost", "LOCALHOST"):
            async with s.get(view.url + "viewers.json",
                             headers={"Host": f"{host}:{view.port}"}) as r:
                own[host] = r.status
        async with s.get(view.url + "viewers.json",             # right name, wrong port
                         headers={"Host": f"127.0.0.1:{view.port + 1}"}) as r:
            own["other port"] = r.status
        return out, own, source.described, source.payloads, view.refused
    out, own, described, payloads, refused = serve(test)
    assert set(out.values()) == {403}, out
    assert payloads == [] and refused == 7          # the six and the wrong port
    assert own == {"127.0.0.1": 200, "localhost": 200, "LOCALHOST": 200, "other port": 403}
    assert described == 1            # built once at start, never for a refused request


def test_allowed_hosts_name_the_bound_address_and_the_loopback_names():
    hosts = G.allowed_hosts("127.0.0.1", 8180)
    assert {"127.0.0.1:8180", "localhost:8180", "[::1]:8180"} <= hosts
    assert G.allowed_hosts("::1", 1).issuperset({"[::1]:1"})
    assert "192.168.1.5:8180" in G.allowed_hosts("192.168.1.5", 8180)
    for bad in (None, "evil.example:8180", "127.0.0.1", "127.0.0.1:8181", "127.0.0.1.evil:8180",
                "localhost.:8180"):
        assert not G.host_allowed(bad, hosts), bad


def test_a_websocket_opens_only_from_the_views_own_origin_and_a_few_per_client():
    async def test(view, source, s):
        statuses = []
        for origin in (f"http://evil.example:{view.port}", "null",
                       f"http://127.0.0.1:{view.port + 1}"):
            async with s.get(view.url + "ws", headers={**WS_HEADERS, "Origin": origin}) as r:
                statuses.append(r.status)
        own = f"http://127.0.0.1:{view.port}"
        sockets = [await s.ws_connect(view.url + "ws", origin=own)
                   for _ in range(VIEWERS_PER_CLIENT)]
        async with s.get(view.url + "ws", headers={**WS_HEADERS, "Origin": own}) as r:
            full = r.status, await r.text()
        async with s.get(view.url + "viewers.json") as r:
            counts = json.loads(await r.read())
        hello = await sockets[0].receive(timeout=60)         # the trails so far, then
        first = await sockets[0].receive(timeout=60)         # the ones open get frames
        assert json.loads(hello.data)["trails"] == []
        for ws in sockets:
            await ws.close()
        for _ in range(6000):          # until the view has seen them go (not a time: a count)
            async with s.get(view.url + "viewers.json") as r:
                if json.loads(await r.read())["open"] == 0:
                    break
            await asyncio.sleep(0.01)
        again = await s.ws_connect(view.url + "ws", origin=own)
        await again.close()
        return statuses, full, counts, json.loads(first.data)
    statuses, full, counts, frame = serve(test)
    assert statuses == [403, 403, 403]
    assert full[0] == 503 and f"at most {VIEWERS_PER_CLIENT} views" in full[1]
    assert counts == {"open": VIEWERS_PER_CLIENT, "max": MAX_VIEWERS,
                      "per_client": VIEWERS_PER_CLIENT, "yours": VIEWERS_PER_CLIENT}
    assert frame == {"t": 0.0, "robots": []}


def test_the_page_says_why_a_view_was_refused():
    from importlib import resources
    page = (resources.files("appell.emulator") / "view" / "index.html").read_text()
    assert "viewers.json" in page and "views from one client" in page


def test_malformed_requests_are_one_line_each_and_a_deep_body_is_a_400(caplog):
    async def test(view, source, s):
        loop = asyncio.get_running_loop()

        def raw(data: bytes) -> bytes:
            with socket.create_connection(("127.0.0.1", view.port), timeout=5) as c:
                c.sendall(data)
                return c.recv(200)
        long_url = await loop.run_in_executor(
            None, raw, b"GET /" + b"a" * 9000 + b" HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n")
        bad_header = await loop.run_in_executor(
            None, raw, b"GET / HTTP/1.1\r\nHost 127.0.0.1\r\n\r\n")
        deep = "[" * 1024
        async with s.post(view.url + "payload", data=deep,
                          headers={"Content-Type": "application/json"}) as r:
            deep_answer = r.status, json.loads(await r.read())
        async with s.post(view.url + "payload", data="x" * 2000,
                          headers={"Content-Type": "application/json"}) as r:
            big = r.status
        return long_url, bad_header, deep_answer, big, source.payloads
    with caplog.at_level(logging.INFO):
        long_url, bad_header, deep, big, payloads = serve(test)
    assert long_url.split(b"\r\n")[0].endswith(b" 400 Bad Request")
    assert bad_header.split(b"\r\n")[0].endswith(b" 400 Bad Request")
    assert deep[0] == 400 and "nested deeper" in deep[1]["error"] and big == 413
    assert payloads == []
    records = [r for r in caplog.records if r.name.startswith("appell.emulator.view")]
    refused = [r for r in records if "malformed" in r.getMessage()]
    assert len(refused) == 2 and all(r.exc_info is None for r in records)
    assert all(r.levelno == logging.INFO for r in refused)     # the client's fault, not ours
    assert all("aaaa" not in r.getMessage() for r in records)      # no echo of the request


def test_json_depth_counts_brackets_outside_strings():
    assert G.json_depth('{"robot": 0, "center_of_mass": [0, 0, 0]}') == 2
    assert G.json_depth('{"a": "[[[[[[[[\\"[[["}') == 1
    assert G.json_depth("[" * 1024) == 1024
    assert G.json_depth("[[]][[[]]]") == 3


def test_a_connection_that_dribbles_its_request_is_closed_and_others_are_served():
    async def test(view, source, s):
        loop = asyncio.get_running_loop()

        def dribble() -> bytes:
            with socket.create_connection(("127.0.0.1", view.port), timeout=20) as c:
                c.sendall(b"GET / HTTP/1.1\r\nHo")
                return c.recv(100)                 # b"" once the server closes it
        slow = loop.run_in_executor(None, dribble)
        async with s.get(view.url + "viewers.json") as r:
            served = r.status
        return await slow, served, view.gate.timed_out
    closed, served, timed_out = serve(test, gate=G.Gate(deadline=0.3))
    assert closed == b"" and served == 200 and timed_out >= 1


def test_world_json_is_built_once_and_sent_compressed():
    async def test(view, source, s):
        bodies = []
        for _ in range(20):
            async with s.get(view.url + "world.json",
                             headers={"Accept-Encoding": "gzip"}) as r:
                bodies.append((r.headers.get("Content-Encoding"), await r.read()))
        async with s.get(view.url + "world.json", headers={"Accept-Encoding": ""}) as r:
            plain = await r.read()
        return bodies, plain, source.described
    bodies, plain, described = serve(test)
    assert described == 1
    assert {enc for enc, _ in bodies} == {"gzip"}
    assert len(bodies[0][1]) < len(plain) / 10
    assert json.loads(gzip.decompress(bodies[0][1])) == json.loads(plain)
    assert json.loads(plain)["lines"][0] == [0.0, 0.0, 1.0, 0.0]


class FakeTransport:
    def __init__(self, address):
        self.address, self.aborted = address, False

    def get_extra_info(self, key):
        return (self.address, 1234) if key == "peername" else None

    def abort(self):
        self.aborted = True


def test_the_gate_caps_connections_and_closes_idle_ones_on_its_clock():
    now = [0.0]
    gate = G.Gate(deadline=10.0, total=5, per_client=3, clock=lambda: now[0])
    mine = [FakeTransport("127.0.0.1") for _ in range(4)]
    other = [FakeTransport("127.0.0.2") for _ in range(3)]
    assert [gate.admit(t) for t in mine] == [True, True, True, False]      # per client
    assert [gate.admit(t) for t in other] == [True, True, False]           # in all
    assert gate.refused == 2
    gate.begin(mine[0])                        # serving a request: no deadline
    now[0] = 9.0
    assert gate.close_expired() == 0
    now[0] = 10.5
    assert gate.close_expired() == 4           # all but the busy one
    assert not mine[0].aborted and all(t.aborted for t in mine[1:3] + other[:2])
    gate.end(mine[0])                          # answered: its deadline starts now
    now[0] = 20.0
    assert gate.close_expired() == 0
    now[0] = 20.6
    assert gate.close_expired() == 1 and mine[0].aborted
    for t in mine[:3] + other[:2]:
        gate.forget(t)
    assert gate.open == {} and gate.admit(mine[3])


def test_world_json_thins_a_big_scan_map_and_names_the_map_by_its_file_name(monkeypatch,
                                                                            tmp_path):
    import appell
    from appell.emulator import view as V
    from appell.emulator.maps import parse_map
    dots = "\n".join(f"{k * 10} {k * 7}" for k in range(25))
    m = parse_map(f"2D-Map\nLINES\n0 0 1000 0\nDATA\n{dots}\n", str(tmp_path / "scan.map"))
    monkeypatch.setattr(V, "MAX_VIEW_POINTS", 10)
    d = V.description(appell.load_robot("amigobot"), m, 1, ["wheel_1", "wheel_2"])
    assert d["points_total"] == 25 and len(d["points"]) == 9        # every third
    assert d["points"][1] == [0.03, 0.021] and d["lines"] == [[0.0, 0.0, 1.0, 0.0]]
    assert d["map"] == "scan.map" and str(tmp_path) not in json.dumps(d)
