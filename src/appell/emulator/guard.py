"""What the live view's web server lets in: who may ask, how many, for how long.

The view listens on a loopback address, but every web page the user's browser opens can
send it requests: a page elsewhere may fetch from 127.0.0.1 ("no-cors"), open a
WebSocket to it, or, after DNS rebinding, send requests whose ``Host`` is its own name.
So the view answers only requests whose ``Host`` names the address it listens on
(:func:`allowed_hosts`, :func:`host_allowed`), lets a WebSocket open only from its own
page's origin (:func:`origin_allowed`), and holds every connection to a budget
(:class:`Gate`): a few per client, a request begun within a deadline of connecting or of
the previous answer (a client that dribbles its headers is closed), each refusal one
line in the emulator's log, never a traceback.
"""
from __future__ import annotations

import asyncio
import ipaddress
import logging
import time

#: the names a browser on this machine uses for the loopback interface
LOOPBACK_NAMES = ("127.0.0.1", "localhost", "[::1]")
REQUEST_DEADLINE = 10.0      # s: from connecting (or the last answer) to a request's start
MAX_CONNECTIONS = 64         # open HTTP connections in all
MAX_PER_CLIENT = 24          # open HTTP connections from one address
MAX_JSON_DEPTH = 4           # nesting of a request's JSON body ([ and { together)

log = logging.getLogger("appell.emulator.view")


def allowed_hosts(host: str, port: int) -> frozenset[str]:
    """The ``Host`` values that name this server: the loopback names and the address it
    is bound to, each with its port (lower case)."""
    names = set(LOOPBACK_NAMES)
    try:
        address = ipaddress.ip_address(host)
        names.add(f"[{address}]" if address.version == 6 else str(address))
    except ValueError:
        names.add(host.lower())
    return frozenset(f"{name}:{port}" for name in names)


def host_allowed(header: str | None, allowed: frozenset[str]) -> bool:
    """Does a request's ``Host`` header name this server (DNS rebinding sends another)?"""
    return header is not None and header.strip().lower() in allowed


def origin_allowed(origin: str | None, host: str) -> bool:
    """A WebSocket or a POST may come from the view's own page only.  A request without
    ``Origin`` comes from a program, not a page (browsers always send it on these)."""
    return origin is None or origin.lower() == f"http://{host.lower()}"


def json_depth(text: str) -> int:
    """How deep ``[`` and ``{`` nest in a JSON text (outside strings): checked before
    ``json.loads``, whose recursion a body of a thousand ``[`` would exhaust."""
    depth = deepest = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
    return deepest


class OneLine(logging.Filter):
    """aiohttp's server log, one line a record: a malformed request (a URL over 8 KB, a
    bad header) is reported by its reason, without the traceback aiohttp attaches."""

    def filter(self, record: logging.LogRecord) -> bool:
        if record.exc_info and record.exc_info[1] is not None:
            # the kind of fault only: its text may quote the request, which anyone wrote
            record.msg, record.args = "view: refused a malformed request (%s)", (
                type(record.exc_info[1]).__name__,)
            record.exc_info = record.exc_text = None
            record.levelno, record.levelname = logging.INFO, "INFO"     # the client's fault
            return logging.getLogger(record.name).isEnabledFor(logging.INFO)
        return True


def quiet_server_logger() -> logging.Logger:
    """The logger handed to aiohttp's request handlers (see :class:`OneLine`)."""
    logger = logging.getLogger("appell.emulator.view.http")
    if not any(isinstance(f, OneLine) for f in logger.filters):
        logger.addFilter(OneLine())
    return logger


class Gate:
    """The budget of the view's connections: at most MAX_CONNECTIONS open, MAX_PER_CLIENT
    from one address, and each must begin a request within REQUEST_DEADLINE of opening
    or of its last answer (while a request, or a WebSocket, is being served, no deadline
    runs).  ``wrap(factory)`` puts it in front of aiohttp's protocol factory."""

    def __init__(self, deadline: float = REQUEST_DEADLINE, total: int = MAX_CONNECTIONS,
                 per_client: int = MAX_PER_CLIENT, clock=time.monotonic):
        self.deadline, self.total, self.per_client, self.clock = deadline, total, per_client, clock
        self.open: dict[asyncio.BaseTransport, str] = {}     # transport -> client address
        self.busy: dict[asyncio.BaseTransport, int] = {}     # requests being served
        self.idle_since: dict[asyncio.BaseTransport, float] = {}
        self.refused = 0
        self.timed_out = 0

    def wrap(self, factory):
        return lambda: _Guarded(factory(), self)

    def admit(self, transport) -> bool:
        peer = transport.get_extra_info("peername")
        client = peer[0] if peer else "?"
        mine = sum(1 for c in self.open.values() if c == client)
        if len(self.open) >= self.total or mine >= self.per_client:
            self.refused += 1
            log.info("view: refused a connection from %s (%d open, %d from it)", client,
                     len(self.open), mine)
            return False
        self.open[transport] = client
        self.idle_since[transport] = self.clock()
        return True

    def forget(self, transport) -> None:
        self.open.pop(transport, None)
        self.busy.pop(transport, None)
        self.idle_since.pop(transport, None)

    def begin(self, transport) -> None:
        """A request starts on ``transport`` (the view's middleware calls this)."""
        self.busy[transport] = self.busy.get(transport, 0) + 1
        self.idle_since.pop(transport, None)

    def end(self, transport) -> None:
        left = self.busy.get(transport, 1) - 1
        if left > 0:
            self.busy[transport] = left
        else:
            self.busy.pop(transport, None)
            if transport in self.open:
                self.idle_since[transport] = self.clock()

    def expired(self) -> list:
        """The connections idle (no request begun) past the deadline, now."""
        now = self.clock()
        return [t for t, since in self.idle_since.items() if now - since > self.deadline]

    def close_expired(self) -> int:
        late = self.expired()
        for transport in late:
            self.timed_out += 1
            self.idle_since.pop(transport, None)
            transport.abort()
        return len(late)

    async def watch(self, every: float = 1.0) -> None:
        """Close idle connections past the deadline, every ``every`` s (a task)."""
        while True:
            await asyncio.sleep(every)
            self.close_expired()


class _Guarded(asyncio.Protocol):
    """aiohttp's request handler behind the gate: admitted or closed on connecting, its
    connection forgotten when lost; every other event passed on unchanged."""

    def __init__(self, inner: asyncio.Protocol, gate: Gate):
        self.inner, self.gate, self.transport = inner, gate, None

    def connection_made(self, transport) -> None:
        self.transport = transport
        if not self.gate.admit(transport):
            transport.abort()
            return
        self.inner.connection_made(transport)

    def data_received(self, data: bytes) -> None:
        if self.transport in self.gate.open:
            self.inner.data_received(data)

    def eof_received(self):
        return self.inner.eof_received() if self.transport in self.gate.open else None

    def connection_lost(self, exc) -> None:
        admitted = self.transport in self.gate.open
        self.gate.forget(self.transport)
        if admitted:
            self.inner.connection_lost(exc)

    def pause_writing(self) -> None:
        self.inner.pause_writing()

    def resume_writing(self) -> None:
        self.inner.resume_writing()
