"""The bad clients of the soak (``test_soak.py``, ``benchmarks/emulator_soak.py``).

Threads of the calling process, in real time, each looping over one kind of abuse:
random garbage, frames with bad checksums, impossible COUNT bytes, truncated packets,
1 MB floods, connections that never speak, connections that never read, abrupt
disconnects (RST) and reconnects.  ``server``: anything with ``host`` and ``ports``.
"""
from __future__ import annotations

import random
import socket
import struct
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import aria_client as A  # noqa: E402


def raw(server, robot=0, timeout=5.0) -> socket.socket:
    s = socket.create_connection((server.host, server.ports[robot]), timeout=timeout)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s


def rst(s: socket.socket) -> None:
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    except OSError:
        pass
    s.close()


def handshake_raw(s: socket.socket) -> None:
    """SYNC0..2 and OPEN without waiting for the replies (a rude but valid client)."""
    s.sendall(b"".join(A.frame(k) for k in (A.SYNC0, A.SYNC1, A.SYNC2)))
    time.sleep(0.05)
    s.sendall(A.frame(A.OPEN, A.int_arg(1)))


def bad_checksum(packet: bytes) -> bytes:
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
            rst(s)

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
        s = raw(self.server, self._robot())
        try:
            for _ in range(50):
                if self.stop.is_set():
                    break
                s.sendall(self.rng.randbytes(self.rng.randint(1, 600)))
                self.stop.wait(0.01)
        except OSError:
            pass        # closed at its first byte outside a packet: the round is done
        finally:
            s.close()

    def bad_checksums(self):
        """An open connection sending VEL 700 / RVEL 100 / VEL2 with wrong checksums: the
        robot must not move."""
        s = raw(self.server, 0)
        try:
            handshake_raw(s)
            for _ in range(100):
                if self.stop.is_set():
                    break
                pkt = self.rng.choice([A.frame(A.VEL, A.int_arg(700)),
                                       A.frame(A.RVEL, A.int_arg(100)),
                                       A.frame(A.VEL2, A.vel2_arg(30, 30)),
                                       A.frame(A.SIM_SET_POSE, b"\0" + A.int32_args(9, 9, 9))])
                s.sendall(bad_checksum(pkt))
                self.stop.wait(0.005)
        finally:
            s.close()

    def bad_counts(self):
        """Headers with COUNT 0, 1, 2, 201..255 followed by junk, and COUNT 200 frames that
        do not add up."""
        s = raw(self.server, self._robot())
        try:
            handshake_raw(s)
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
        s = raw(self.server, self._robot())
        try:
            handshake_raw(s)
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
        s = raw(self.server, self._robot())
        try:
            s.sendall(self.flood)
        finally:
            rst(s)
        self.stop.wait(0.5)

    def open_flooder(self):
        """The same 1 MB after a valid handshake, so the server parses it while open."""
        s = raw(self.server, 1)
        try:
            handshake_raw(s)
            s.sendall(self.flood)
        finally:
            rst(s)
        self.stop.wait(0.5)

    def silent(self):
        """Connections that connect and never speak (held until the end)."""
        if len(self.held) < 20:
            self.held.append(raw(self.server, self._robot()))
        self.stop.wait(0.2)

    def non_reader(self):
        """Opens, asks for config packets and SIPs, and never reads them."""
        s = raw(self.server, self._robot())
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
        try:
            handshake_raw(s)
            for _ in range(30):
                if self.stop.is_set():
                    break
                s.sendall(A.frame(A.CONFIG) * 10)
                self.stop.wait(0.05)
        finally:
            rst(s)

    def reconnector(self):
        """Connect, half a handshake or a full one, and RST; over and over."""
        s = raw(self.server, self._robot())
        if self.rng.random() < 0.5:
            s.sendall(A.frame(A.SYNC0))
            if self.rng.random() < 0.5:
                s.sendall(A.frame(A.SYNC1) + A.frame(A.SYNC2)[:3])
        else:
            handshake_raw(s)
            self.stop.wait(0.15)
        rst(s)
        self.stop.wait(0.02)


def stats(times):
    """The SIP intervals' deviations from 100 ms (p50, p95, p99, max) and longest gap."""
    dev = [abs(d - 0.1) for d in A.intervals(times)]
    return {"n": len(times), "p50": A.percentile(dev, 50), "p95": A.percentile(dev, 95),
            "p99": A.percentile(dev, 99),
            "max_dev": max(dev), "max_gap": max(A.intervals(times))}
