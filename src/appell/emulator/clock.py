"""The emulator's clocks: the wall clock in service, a simulated one in its tests, and
either for a run faster than real time (``appell emulate --speedup``).

The emulator (:mod:`appell.emulator.server`) keeps no time of its own: it reads the
clock of the asyncio loop it runs in (``loop.time()``) and sleeps on that loop's timers.
On an ordinary loop that is the machine's monotonic clock.  On a
:class:`VirtualTimeLoop` it is virtual time, which passes only when the loop has
nothing to do: then it jumps to the next timer.  The physics, the SIPs and every
timeout of the emulator then depend on the bytes exchanged and their order, never on
how fast the machine runs, so that a test decides the same on an idle and on a
loaded machine.

What makes it sound:

- Time jumps only when no callback is ready, the selector, polled with timeout 0, has
  no event, and no byte is on its way between two sockets of the loop: for each
  connection whose both ends the loop watches (the emulator's side and a client's it
  reads, ``attach``), the bytes one end's program wrote (TCP_INFO's bytes acknowledged
  and the send queue) against those the other end's kernel received.  Loopback usually
  delivers a send before it returns, but not on a loaded machine (its softirq deferred,
  a small write autocorked): without that check a SIP's arrival time would depend on the
  load.  (Linux only; a virtual loop is for tests over loopback.)
- A test drives it from its own thread through a :class:`SimulatedClock`: virtual time
  may run up to a *limit* the test grants (``advance``, ``sleep``), and no further, so
  that however long the test's thread takes to look at a SIP and answer, the emulator
  waits for it, frozen at the SIP's instant.  A client whose packets the loop itself
  reads (``attach``) stops the time the moment a packet for the queue the test waits
  on arrives: the test answers at the instant a real client would.
- Work costs no virtual time unless someone says what it costs (:meth:`charge`): a test
  may charge a physics step or a parsed byte a fixed price, to make the emulator fall
  behind, or to check that an attacker's input cannot starve a good client, measured in
  the work the emulator does, whatever the machine.

Tests that run ``appell emulate`` as a subprocess and talk to it in real time are left
to what does not depend on time (the CLI's lines, its refusals, the handshake); the
timed ones run the emulator in-process on a virtual loop (``tests/emulator/simulated.py``).
``--speedup K`` runs the emulator on a :class:`ScaledTimeLoop` (its clock K times the
machine's), ``--speedup max`` on a free-running :class:`VirtualTimeLoop` (time jumps to
the next timer whenever the work is done: as fast as the machine computes, and the same
run on any machine).  A "lockstep" CLI option was not made: a subprocess cannot see whether its client is
still thinking about the last SIP, so its virtual time could not wait for it.
"""
from __future__ import annotations

import array
import asyncio
import fcntl
import math
import selectors
import socket
import struct
import termios
import threading
import time

#: s of real time a frozen loop waits for input before it looks again at its limit
REAL_WAIT = 0.05
#: s of real time the loop waits for bytes on their way before it takes them for bytes
#: that will not move (a peer that does not read) and jumps regardless; it does not wait
#: for those again until their count changes
IN_FLIGHT_PATIENCE = 0.5
#: s of real time the driving thread waits for the loop to get where it was let go
#: (only a hung emulator takes that long: it is a guard, not a bound on the work)
PATIENCE = 300.0


class _AutojumpSelector(selectors.BaseSelector):
    """A selector whose waits are virtual: the real one is only ever polled, or waited
    on while the loop is frozen at its limit."""

    def __init__(self):
        self._real = selectors.DefaultSelector()
        self.loop: VirtualTimeLoop | None = None
        self._ends: dict[int, tuple] = {}        # fd -> (its address, its peer's)
        self._stuck: dict[tuple, tuple] = {}     # (fd, peer's fd) -> (written, received)
        self.stuck = 0                           # times bytes were taken for not moving

    def register(self, fileobj, events, data=None):
        key = self._real.register(fileobj, events, data)
        self._ends[key.fd] = _ends(key.fd)
        return key

    def unregister(self, fileobj):
        key = self._real.unregister(fileobj)
        self._ends.pop(key.fd, None)
        self._stuck = {k: v for k, v in self._stuck.items() if key.fd not in k}
        return key

    def in_flight(self) -> dict:
        """The connections of the loop (both ends its sockets) with bytes on their way:
        (fd, peer's fd) -> (bytes written, bytes received); empty if none."""
        by_ends = {ends: fd for fd, ends in self._ends.items() if ends}
        moving = {}
        for fd, ends in self._ends.items():
            peer = by_ends.get((ends[1], ends[0])) if ends else None
            if peer is None:
                continue
            counts = (_written(fd), _received(peer))
            if counts[0] > counts[1] and self._stuck.get((fd, peer)) != counts:
                moving[fd, peer] = counts
        return moving

    def _wait_in_flight(self):
        """Wait (in real time) for the bytes on their way to arrive; events if any came."""
        flying = self.in_flight()
        if not flying:
            return []
        patience = time.monotonic() + IN_FLIGHT_PATIENCE
        while time.monotonic() < patience:
            events = self._real.select(0.0005)
            if events:
                return events
            flying = self.in_flight()
            if not flying:
                return []
        self._stuck.update(flying)        # they do not move: not waited for again
        self.stuck += 1
        return []

    def modify(self, fileobj, events, data=None):
        return self._real.modify(fileobj, events, data)

    def get_map(self):
        return self._real.get_map()

    def close(self):
        self._real.close()

    def select(self, timeout=None):
        events = self._real.select(0)
        if events or timeout == 0:
            return events
        events = self._wait_in_flight()
        if events:
            return events
        return self.loop._idle(self._real, timeout)


class VirtualTimeLoop(asyncio.SelectorEventLoop):
    """An event loop on virtual time (seconds from ``start``) that jumps to its next
    timer whenever it is idle, up to ``limit`` (infinite: free running)."""

    def __init__(self, start: float = 0.0, limit: float = math.inf):
        selector = _AutojumpSelector()
        super().__init__(selector)
        selector.loop = self
        self._now = float(start)
        self.limit = limit
        self.jumps = 0
        self.cond = threading.Condition()
        self.idle = False                 # frozen at its limit with nothing to do
        self.waiting = None               # the queue a driving thread waits on

    def time(self) -> float:
        return self._now

    def charge(self, seconds: float) -> None:
        """Make the work being done cost ``seconds`` of virtual time."""
        if seconds > 0:
            self._now += seconds

    def _idle(self, real, timeout):
        with self.cond:
            target = self._now + (math.inf if timeout is None else timeout)
            if self.limit > self._now and math.isfinite(min(target, self.limit)):
                self._now = min(target, self.limit)
                self.jumps += 1
                self.idle = False
                return []
            self.idle = True
            self.cond.notify_all()
        # frozen (or nothing will ever be due): wait for input or a new limit in real time
        return real.select(REAL_WAIT if math.isfinite(self.limit) else None)

    def delivered(self, box) -> None:
        """Something was put in ``box`` (a queue) by a callback of this loop: if a driving
        thread waits on it, time stops here until that thread lets it go again."""
        with self.cond:
            if self.waiting is box:
                self.limit = self._now
            self.cond.notify_all()


class SimulatedClock:
    """A :class:`VirtualTimeLoop` running in a thread of its own, frozen until the
    thread that drives it (a test) lets its time run: ``advance``, ``sleep``, ``wait``."""

    def __init__(self, start: float = 0.0):
        self.loop = VirtualTimeLoop(start, limit=start)
        self.thread = threading.Thread(target=self.loop.run_forever, daemon=True,
                                       name="appell-virtual-clock")
        self.thread.start()

    def now(self) -> float:
        return self.loop.time()

    def run(self, coro, timeout: float = PATIENCE):
        """Run ``coro`` on the loop (it may not wait on virtual time) and return its result."""
        return asyncio.run_coroutine_threadsafe(coro, self.loop).result(timeout)

    def wait(self, until: float, box=None) -> bool:
        """Let virtual time run to ``until``; return when the loop is idle there (False),
        or as soon as ``box`` (a queue the loop fills) holds something (True), time
        stopped at that instant."""
        loop = self.loop
        with loop.cond:
            loop.waiting = box
            loop.limit = max(until, loop.time())
            loop.idle = False
        loop.call_soon_threadsafe(_nothing)          # wake a frozen loop
        with loop.cond:
            try:
                if not loop.cond.wait_for(
                        lambda: (box is not None and not box.empty())
                        or (loop.idle and loop.time() >= until), PATIENCE):
                    raise TimeoutError(f"the virtual clock did not get to t = {until} s "
                                       f"in {PATIENCE} s of real time (a hung loop?)")
                return box is not None and not box.empty()
            finally:
                loop.limit = loop.time()
                loop.waiting = None

    def advance(self, seconds: float) -> None:
        """Let ``seconds`` of virtual time pass (everything due meanwhile done)."""
        self.wait(self.now() + seconds)

    sleep = advance

    def attach(self, sock, on_readable) -> None:
        """Call ``on_readable()`` in the loop whenever ``sock`` has bytes to read (from now
        on: attached before this returns)."""
        self.run(_call(self.loop.add_reader, sock.fileno(), on_readable))

    def detach(self, sock) -> None:
        """No more calls for ``sock`` (before this returns: its number may be reused)."""
        fd = sock.fileno()
        if fd < 0:
            return
        if threading.current_thread() is self.thread:
            self.loop.remove_reader(fd)
        else:
            self.run(_call(self.loop.remove_reader, fd))

    def delivered(self, box) -> None:
        """(From the loop) something was put in ``box``: :meth:`VirtualTimeLoop.delivered`."""
        self.loop.delivered(box)

    def close(self) -> None:
        loop = self.loop
        with loop.cond:
            loop.limit = math.inf
        loop.call_soon_threadsafe(loop.stop)
        self.thread.join(10)
        if not self.thread.is_alive():
            loop.close()


def _nothing() -> None:
    pass


_TCP_INFO = struct.Struct("<B119xQQ")      # tcpi_state; tcpi_bytes_acked, _received
_ESTABLISHED = 1


def _tcp(fd: int):
    """(state, bytes acknowledged, bytes received) of the TCP socket ``fd``, or None."""
    sock = socket.socket(fileno=fd)
    try:
        return _TCP_INFO.unpack_from(sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_INFO,
                                                     _TCP_INFO.size))
    except OSError:
        return None
    finally:
        sock.detach()


def _ends(fd: int):
    """(address, peer's address) of a connected TCP socket ``fd``; None for another."""
    sock = socket.socket(fileno=fd)
    try:
        if sock.type != socket.SOCK_STREAM or sock.family not in (socket.AF_INET,
                                                                  socket.AF_INET6):
            return None
        return sock.getsockname(), sock.getpeername()
    except OSError:
        return None
    finally:
        sock.detach()


def _written(fd: int) -> int:
    """Bytes the program wrote into ``fd`` so far (acknowledged, or still queued); 0 once
    it is not established."""
    info = _tcp(fd)
    if info is None or info[0] != _ESTABLISHED:
        return 0
    queued = array.array("i", [0])
    try:
        fcntl.ioctl(fd, termios.TIOCOUTQ, queued)
    except OSError:
        return 0
    return info[1] - 1 + queued[0]              # bytes_acked counts the SYN


def _received(fd: int) -> int:
    info = _tcp(fd)
    return info[2] if info is not None else 1 << 62


async def _call(fn, *args):
    return fn(*args)


class ScaledTimeLoop(asyncio.SelectorEventLoop):
    """An event loop whose clock runs ``factor`` times the machine's monotonic clock
    (``appell emulate --speedup K``): the emulator's physics, SIPs and timeouts, all on
    the loop's clock, run K times faster than real time (or slower, below 1)."""

    def __init__(self, factor: float):
        super().__init__(_ScaledSelector(1.0))
        if not (math.isfinite(factor) and factor > 0):
            self.close()
            raise ValueError(f"the speed-up must be a positive number, not {factor}")
        self._selector.factor = self.factor = float(factor)
        self._origin = time.monotonic()

    def time(self) -> float:
        return self._origin + (time.monotonic() - self._origin) * self.factor


class _ScaledSelector(selectors.DefaultSelector):
    """The loop's timeouts are in its own time: the wait in real time is that / factor."""

    def __init__(self, factor: float):
        super().__init__()
        self.factor = factor

    def select(self, timeout=None):
        return super().select(None if timeout is None else timeout / self.factor)
