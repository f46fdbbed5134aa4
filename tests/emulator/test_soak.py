"""Soak test of ``appell emulate``: one good client keeps its 100 ms SIP cycle while bad
clients attack the server, and random bytes never break a connection.

The bad clients (threads of this process) fire random garbage, frames with bad
checksums, impossible COUNT bytes, truncated packets, 1 MB floods, connections that
never speak, connections that never read, abrupt disconnects (RST) and reconnects.
The good client's reader thread time-stamps every SIP as it arrives.

Tolerance: the emulator, these threads and whatever else runs share a 2-core machine,
so a SIP can be late by an OS scheduling slice or by the server parsing a flood chunk.
The test asks for the 95th percentile of |interval - 100 ms| <= 25 ms (of about 100
intervals a p99 is the single worst one, which a busy 2-core CI machine decides, not the
server) and no gap over 500 ms (a loaded machine can hold up the server or this
process for a few periods, once; ARIA itself only gives up after 8 s without packets); the strict +-2 ms p99 figure is the job of
``benchmarks/emulator_timing.py`` on a quiet machine.  The thread switch interval of
this process is lowered during the soak so that the bad clients' Python work delays
the time stamps by well under a millisecond, and its garbage collector is paused (a
full collection of a test process that has run other tests can take tens of ms).
"""
from __future__ import annotations

import gc
import itertools
import random
import socket
import struct
import sys
import threading
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
import aria_client as A  # noqa: E402

SOAK_SECONDS = 10.0
P95_TOLERANCE = 0.025           # s, |interval - 100 ms|
MAX_GAP = 0.5                   # s


@pytest.fixture(scope="module")
def server():
    emu = A.EmulatorProcess(robots=2)
    yield emu
    emu.stop()


def _raw(server, robot=0, timeout=5.0) -> socket.socket:
    s = socket.create_connection((server.host, server.ports[robot]), timeout=timeout)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def _rst(s: socket.socket) -> None:
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    except OSError:
        pass
    s.close()


def _handshake_raw(s: socket.socket) -> None:
    """SYNC0..2 and OPEN without waiting for the replies (a rude but valid client)."""
    s.sendall(b"".join(A.frame(k) for k in (A.SYNC0, A.SYNC1, A.SYNC2)))
    time.sleep(0.05)
    s.sendall(A.frame(A.OPEN, A.int_arg(1)))


def _bad_checksum(packet: bytes) -> bytes:
    return packet[:-1] + bytes([packet[-1] ^ 0x5A])


class Attack:
    """The bad clients: each a thread looping until stop is set; errors are counted
    (the server may well drop a rude client), never raised."""

    def __init__(self, server, seed=1):
        self.server = server
        self.stop = threading.Event()
        self.rng = random.Random(seed)
        self.errors = 0
        self.rounds = {}
        self.threads = []
        self.held: list[socket.socket] = []
        self.flood = self.rng.randbytes(1 << 20)          # 1 MB of random bytes

    def start(self):
        for fn in (self.garbage, self.bad_checksums, self.bad_counts, self.truncated,
                   self.flooder, self.open_flooder, self.silent, self.non_reader,
                   self.reconnector):
            t = threading.Thread(target=self._loop, args=(fn,), daemon=True, name=fn.__name__)
            t.start()
            self.threads.append(t)

    def finish(self):
        self.stop.set()
        for t in self.threads:
            t.join(10)
        for s in self.held:
            _rst(s)

    def _loop(self, fn):
        name = fn.__name__
        self.rounds[name] = 0
        while not self.stop.is_set():
            try:
                fn()
                self.rounds[name] += 1
            except OSError:
                self.errors += 1
                self.stop.wait(0.05)

    def _robot(self):
        return self.rng.randrange(len(self.server.ports))

    # the attacks ---------------------------------------------------------------------
    def garbage(self):
        """Random bytes in random pieces, on a connection that never handshakes."""
        s = _raw(self.server, self._robot())
        try:
            for _ in range(50):
                if self.stop.is_set():
                    break
                s.sendall(self.rng.randbytes(self.rng.randint(1, 600)))
                self.stop.wait(0.01)
        finally:
            s.close()

    def bad_checksums(self):
        """An open connection sending VEL 700 / RVEL 100 / VEL2 with wrong checksums: the
        robot must not move."""
        s = _raw(self.server, 0)
        try:
            _handshake_raw(s)
            for _ in range(100):
                if self.stop.is_set():
                    break
                pkt = self.rng.choice([A.frame(A.VEL, A.int_arg(700)),
                                       A.frame(A.RVEL, A.int_arg(100)),
                                       A.frame(A.VEL2, A.vel2_arg(30, 30)),
                                       A.frame(A.SIM_SET_POSE, b"\0" + A.int32_args(9, 9, 9))])
                s.sendall(_bad_checksum(pkt))
                self.stop.wait(0.005)
        finally:
            s.close()

    def bad_counts(self):
        """Headers with COUNT 0, 1, 2, 201..255 followed by junk, and COUNT 200 frames that
        do not add up."""
        s = _raw(self.server, self._robot())
        try:
            _handshake_raw(s)
            for _ in range(100):
                if self.stop.is_set():
                    break
                count = self.rng.choice([0, 1, 2, 201, 230, 255, 200])
                junk = self.rng.randbytes(self.rng.randint(0, 256))
                s.sendall(A.HEADER + bytes([count]) + junk)
                self.stop.wait(0.005)
        finally:
            s.close()

    def truncated(self):
        """Packets cut short, then silence past the 100 ms drop time, then more."""
        s = _raw(self.server, self._robot())
        try:
            _handshake_raw(s)
            for _ in range(10):
                if self.stop.is_set():
                    break
                pkt = A.frame(A.PULSE) if self.rng.random() < 0.5 else A.frame(
                    A.SETV, A.int_arg(self.rng.randint(100, 700)))
                s.sendall(pkt[:self.rng.randint(1, len(pkt) - 1)])
                self.stop.wait(0.15)
                s.sendall(A.HEADER + bytes([200]) + b"\x00" * 50)    # promises 150 more
                self.stop.wait(0.15)
        finally:
            s.close()

    def flooder(self):
        """1 MB of random bytes as fast as the server takes them, then RST."""
        s = _raw(self.server, self._robot())
        try:
            s.sendall(self.flood)
        finally:
            _rst(s)
        self.stop.wait(0.5)

    def open_flooder(self):
        """The same 1 MB after a valid handshake, so the server parses it while open."""
        s = _raw(self.server, 1)
        try:
            _handshake_raw(s)
            s.sendall(self.flood)
        finally:
            _rst(s)
        self.stop.wait(0.5)

    def silent(self):
        """Connections that connect and never speak (held until the end)."""
        if len(self.held) < 20:
            self.held.append(_raw(self.server, self._robot()))
        self.stop.wait(0.2)

    def non_reader(self):
        """Opens, asks for config packets and SIPs, and never reads them."""
        s = _raw(self.server, self._robot())
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
        try:
            _handshake_raw(s)
            for _ in range(30):
                if self.stop.is_set():
                    break
                s.sendall(A.frame(A.CONFIG) * 10)
                self.stop.wait(0.05)
        finally:
            _rst(s)

    def reconnector(self):
        """Connect, half a handshake or a full one, and RST; over and over."""
        s = _raw(self.server, self._robot())
        if self.rng.random() < 0.5:
            s.sendall(A.frame(A.SYNC0))
            if self.rng.random() < 0.5:
                s.sendall(A.frame(A.SYNC1) + A.frame(A.SYNC2)[:3])
        else:
            _handshake_raw(s)
            self.stop.wait(0.15)
        _rst(s)
        self.stop.wait(0.02)


def _stats(times):
    dev = [abs(d - 0.1) for d in A.intervals(times)]
    return {"n": len(times), "p50": A.percentile(dev, 50), "p95": A.percentile(dev, 95),
            "p99": A.percentile(dev, 99),
            "max_dev": max(dev), "max_gap": max(A.intervals(times))}


def test_soak_good_client_keeps_its_sip_cycle(server):
    switch = sys.getswitchinterval()
    sys.setswitchinterval(0.0005)
    gc.collect()
    gc.disable()            # no collector pause of this process in the time stamps
    good = server.client(0)
    attack = Attack(server)
    try:
        good.connect_robot()
        good.next_sip(3.0)
        good.sips_for(0.5)
        attack.start()
        sips = good.sips_for(SOAK_SECONDS)
    finally:
        attack.finish()
        gc.enable()
        sys.setswitchinterval(switch)
    try:
        stats = _stats([s.t for s in sips])
        print("soak:", {k: round(v, 4) for k, v in stats.items()}, "attack rounds:",
              attack.rounds, "errors:", attack.errors)
        assert server.alive(), server.stderr_text()[-2000:]
        assert not good.closed.is_set(), "the server dropped the good client"
        assert all(n > 0 for n in attack.rounds.values()), attack.rounds
        expected = SOAK_SECONDS / 0.1
        assert expected - 8 <= stats["n"] <= expected + 2, stats     # one late stretch
        assert stats["max_gap"] < MAX_GAP, stats
        assert stats["p95"] <= P95_TOLERANCE, stats
        # bad-checksum motion commands were dropped: the robot never moved
        assert all(max(abs(s.left), abs(s.right)) < 0.001 for s in sips)
        assert all((s.x_raw, s.y_raw) == (0, 0) and s.id == A.SIP_STOPPED for s in sips)
        assert good.parser.bad_checksum == 0 and good.parser.garbage == 0
    finally:
        good.close()
    # still responsive: fresh handshakes on every robot, SIPs at the usual rate
    for i in range(len(server.ports)):
        with server.client(i) as c:
            info = c.connect_robot()
            assert info.subtype == "amigo-sh"
            c.next_sip(3.0)
            assert len(c.sips_for(1.0)) >= 6          # 10 at 100 ms, less one late stretch
    assert server.alive()


# -- random bytes after the handshake ---------------------------------------------------------
_chunk = st.one_of(
    st.binary(max_size=600),                                            # raw noise
    st.builds(lambda c, b: A.HEADER + bytes([c]) + b,                   # header + any COUNT
              st.integers(0, 255), st.binary(max_size=260)),
    st.builds(lambda i, d: _bad_checksum(A.frame(i, d)),                # wrong checksum
              st.integers(0, 255), st.binary(max_size=40)),
    st.builds(lambda i, d: A.frame(i, d),                               # valid, not CLOSE
              st.integers(3, 255), st.binary(max_size=40)),
)


def _closes(data: bytes) -> bool:
    """Whether any valid CLOSE packet hides in data (it would legitimately stop SIPs)."""
    return any(p.id == A.CLOSE for p in A.FrameParser().feed(data))


@settings(max_examples=20, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(chunks=st.lists(_chunk, min_size=1, max_size=8))
def test_random_bytes_after_handshake_do_not_break_the_connection(server, chunks):
    data = b"".join(chunks)
    if _closes(data):
        data = data.replace(A.frame(A.CLOSE), b"")
        if _closes(data):
            return
    with server.client(1) as c:
        c.connect_robot()
        c.next_sip(3.0)
        cuts = sorted({0, len(data), *(len(b"".join(chunks[:k])) for k in range(len(chunks)))})
        for lo, hi in itertools.pairwise(cuts):
            c.send_raw(data[lo:hi])
        # SIPs keep coming on this very connection (an unfinished packet at the end is
        # simply dropped after 100 ms)
        sips = c.sips_for(0.45)
        assert len(sips) >= 3, (len(sips), data[:80])
        assert not c.closed.is_set()
        c.stop()
