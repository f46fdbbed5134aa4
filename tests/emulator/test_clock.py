"""The simulated clock (``appell.emulator.clock``): virtual time that jumps when the loop
is idle, frozen until a test lets it run, stopped at the packet the test waits for, and
held while bytes are on their way between two of its sockets."""
from __future__ import annotations

import asyncio
import queue
import select
import socket
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from simulated import SimulatedEmulator  # noqa: E402

from appell.emulator.clock import SimulatedClock, VirtualTimeLoop  # noqa: E402


def test_an_idle_loop_jumps_to_its_next_timer_and_work_costs_what_is_charged():
    loop = VirtualTimeLoop()
    try:
        async def main():
            woke = []
            for delay in (3600.0, 0.25, 7.5):
                await asyncio.sleep(delay)
                woke.append(loop.time())
            loop.charge(2.0)                     # work that costs 2 s of the clock
            woke.append(loop.time())
            return woke
        assert loop.run_until_complete(main()) == [3600.0, 3600.25, 3607.75, 3609.75]
    finally:
        loop.close()


def test_the_clock_runs_only_while_the_test_waits():
    clock = SimulatedClock()
    try:
        ticks = []

        async def ticker():
            while True:
                await asyncio.sleep(0.1)
                ticks.append(round(clock.loop.time(), 9))
        clock.loop.call_soon_threadsafe(lambda: clock.loop.create_task(ticker()))
        clock.advance(0)
        assert clock.now() == 0 and ticks == []
        clock.sleep(0.35)
        assert clock.now() == 0.35 and ticks == [0.1, 0.2, 0.3]
        clock.sleep(0.05)
        assert ticks == [0.1, 0.2, 0.3, 0.4]
    finally:
        clock.close()


def test_a_wait_stops_at_the_packet_it_waits_for():
    """A box the loop fills at t = 0.7: the wait returns then, the clock stopped there,
    not at its limit of 5 s."""
    clock = SimulatedClock()
    box = queue.Queue()
    try:
        def put():
            box.put("packet")
            clock.delivered(box)
        clock.loop.call_soon_threadsafe(lambda: clock.loop.call_later(0.7, put))
        assert clock.wait(5.0, box) is True
        assert abs(clock.now() - 0.7) < 1e-9
        clock.sleep(1.0)                         # and it goes on from there when let
        assert abs(clock.now() - 1.7) < 1e-9
    finally:
        clock.close()


def test_bytes_on_their_way_between_two_of_its_sockets_hold_the_clock():
    """A connection whose both ends the loop watches: bytes written that the other end's
    kernel has not received (here: held back by a full receive window) are in flight."""
    loop = VirtualTimeLoop()
    server = socket.create_server(("127.0.0.1", 0))
    a = socket.create_connection(server.getsockname())
    b, _ = server.accept()
    try:
        b.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        a.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 8192)
        selector = loop._selector
        for s in (a, b):
            loop.add_reader(s.fileno(), lambda: None)
        assert not selector.in_flight()
        a.setblocking(False)
        sent = 0
        try:
            while sent < 1 << 22:
                sent += a.send(b"x" * 65536)
        except BlockingIOError:
            pass
        assert selector.in_flight()              # more written than b's kernel took
        b.setblocking(False)
        received = 0
        while received < sent:                   # b reads it all: nothing in flight
            ready, _, _ = select.select([b], [], [], 60)
            assert ready, (received, sent)       # (a bound on a hang only)
            received += len(b.recv(1 << 20))
        assert received == sent and not selector.in_flight()
        a.send(b"y" * 10)                        # a new count: in flight until b has it
        assert selector.in_flight() or len(b.recv(100)) == 10
    finally:
        for s in (a, b):
            loop.remove_reader(s.fileno())
        loop.close()
        for s in (a, b, server):
            s.close()


def _drive() -> list[tuple]:
    """VEL 300 for 2 s, then STOP, on a fresh emulator: every SIP as the client saw it."""
    emu = SimulatedEmulator(robots=1)
    try:
        with emu.client(0) as c:
            c.connect_robot()
            sips = [c.next_sip(3.0)]
            for _ in range(4):
                c.vel(300)
                sips += c.sips_for(0.5)
            c.stop()
            sips += c.sips_for(1.0)
    finally:
        emu.stop()
    return [(s.t, s.x_raw, s.y_raw, s.theta, s.left, s.right, s.tail["uc_time"]) for s in sips]


def test_the_same_exchange_gives_the_same_sips():
    """What a test on the simulated clock decides depends on the exchange alone: two runs
    of one drive see the same SIPs at the same times (a load would change neither)."""
    first, second = _drive(), _drive()
    assert len(first) >= 30
    # the same SIPs, to the bit; their arrival the same to the microsecond but for one
    # physics wake-up (2 ms) a loaded machine once added to one (test_emulator's EXACT)
    assert [s[1:] for s in first] == [s[1:] for s in second]
    assert all(abs(a[0] - b[0]) <= 0.0021 for a, b in zip(first, second)), [
        (a[0], b[0]) for a, b in zip(first, second) if abs(a[0] - b[0]) > 1e-6]
