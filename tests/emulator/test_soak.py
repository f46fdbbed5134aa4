"""Soak test of the emulator: one good client keeps its 100 ms SIP cycle while bad
clients attack the server, and random bytes never break a connection.

The bad clients (``attacks.Attack``: threads of this process, in real time) fire random
garbage, frames with bad checksums, impossible COUNT bytes, truncated packets, 1 MB
floods, connections that never speak, connections that never read, abrupt
disconnects (RST) and reconnects.

The emulator runs on the simulated clock (``simulated.SimulatedEmulator``) with the
work it does charged at fixed prices (COSTS): a physics step, a byte parsed, a packet
handled.  An input that could hold the loop (a flood parsed in one go, a connection
served ahead of the SIP clock) then makes the good client's SIPs late in the clock's
time, by as much as that work costs, on any machine: the bounds below are the loop's,
not the machine's, and no load breaks them.  The prices are about twice what the work
takes on the 2-core VM of BENCHMARKS.md (a step of two AmigoBots with every sensor
firing: 88 us; a byte of noise 1.7 ns to parse, a byte of valid packets 245 ns).  The wall-clock soak, SIP jitter and all, is ``benchmarks/emulator_soak.py``.
"""
from __future__ import annotations

import itertools
import sys
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).parent))
import aria_client as A  # noqa: E402
from attacks import Attack, bad_checksum, stats  # noqa: E402
from simulated import SimulatedEmulator  # noqa: E402

SOAK_SECONDS = 10.0             # s of the clock at least, and until every attack has run
#: s of the clock a physics step, a byte parsed and a packet handled cost (a byte at the
#: price of a byte of valid packets, the parser's dearest input); at these prices a loop
#: that parsed a connection's whole buffer before the SIP clock's turn (read(1 MB)
#: instead of read(4096)) gave p95 45 ms and a 166 ms gap, and fails here
COSTS = {"step": 200e-6, "byte": 500e-9, "packet": 10e-6}
P95_TOLERANCE = 0.010           # s, |interval - 100 ms|
MAX_GAP = 0.15                  # s
PATIENCE = 300.0                # s of real time the attacks get to run each once


@pytest.fixture(scope="module")
def server():
    emu = SimulatedEmulator(robots=2, costs=COSTS)
    yield emu
    emu.stop()


def test_soak_good_client_keeps_its_sip_cycle(server):
    good = server.client(0)
    attack = Attack(server)
    try:
        good.connect_robot()
        good.next_sip(3.0)
        good.sips_for(0.5)
        attack.start()
        start, sips = good.now(), []
        give_up = time.monotonic() + PATIENCE
        # the attacks pace themselves in real time: the window lasts until each has
        # done a round (however fast the clock runs beside them)
        while (good.now() - start < SOAK_SECONDS or len(attack.rounds) < 9
               or not all(attack.rounds.values())) and time.monotonic() < give_up:
            good.pulse()                 # as ARIA does when it has nothing to say
            sips += good.sips_for(0.5)
        window = good.now() - start
        real = time.monotonic() - give_up + PATIENCE
    finally:
        attack.finish()
    try:
        figures = stats([s.t for s in sips])
        print("soak:", {k: round(v, 4) for k, v in figures.items()}, "window", window,
              "real", round(real, 1), "attack rounds:", attack.rounds, "errors:", attack.errors)
        assert not good.closed.is_set(), "the server dropped the good client"
        assert len(attack.rounds) == 9 and all(attack.rounds.values()), attack.rounds
        expected = window / 0.1
        assert expected - 2 <= figures["n"] <= expected + 1, (figures, window)
        assert figures["max_gap"] < MAX_GAP, figures
        assert figures["p95"] <= P95_TOLERANCE, figures
        # bad-checksum motion commands were dropped: the robot never moved
        assert all(max(abs(s.left), abs(s.right)) < 0.001 for s in sips)
        assert all((s.x_raw, s.y_raw) == (0, 0) and s.id == A.SIP_STOPPED for s in sips)
        assert good.parser.bad_checksum == 0 and good.parser.garbage == 0
    finally:
        good.close()
    # still responsive: fresh handshakes on every robot, a SIP every 100 ms
    for i in range(len(server.ports)):
        with server.client(i) as c:
            info = c.connect_robot()
            assert info.subtype == "amigo-sh"
            c.next_sip(3.0)
            assert len(c.sips_for(1.0)) >= 9
    assert server.alive()


# -- random bytes after the handshake ---------------------------------------------------------
_chunk = st.one_of(
    st.binary(max_size=600),                                            # raw noise
    st.builds(lambda c, b: A.HEADER + bytes([c]) + b,                   # header + any COUNT
              st.integers(0, 255), st.binary(max_size=260)),
    st.builds(lambda i, d: bad_checksum(A.frame(i, d)),                # wrong checksum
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
