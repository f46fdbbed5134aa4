"""The emulator's listening sockets, opened before its world is built.

Deriving and compiling a robot's model can take a minute; a port already taken must be
said at once, not after that.  So ``appell emulate`` opens every listening socket first
(robot i on port + i, all or none; port 0: successive free ports where the OS puts the
first) and hands them to the :class:`~appell.emulator.server.Emulator`, which serves
them once its world is ready (connections that come meanwhile wait in the backlog).
"""
from __future__ import annotations

import socket

BACKLOG = 100


def _open(host: str, port: int) -> socket.socket:
    family, _, _, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM,
                                                  flags=socket.AI_PASSIVE)[0]
    return socket.create_server(address[:2], family=family, backlog=BACKLOG)


def listen(host: str, first: int, count: int) -> list[socket.socket]:
    """Listening sockets on ``first`` .. ``first + count - 1`` (OSError: none is left open)."""
    sockets = []
    try:
        for i in range(count):
            sockets.append(_open(host, first + i))
    except BaseException:
        close(sockets)
        raise
    return sockets


def listen_anywhere(host: str, count: int, attempts: int = 20) -> list[socket.socket]:
    """``count`` successive free ports, starting where the OS puts the first."""
    for _ in range(attempts):
        probe = _open(host, 0)
        first = probe.getsockname()[1]
        probe.close()
        if first + count - 1 > 65535:
            continue
        try:
            return listen(host, first, count)
        except OSError:
            continue
    raise OSError(f"no {count} successive free ports found")


def open_listeners(host: str, port: int, count: int) -> list[socket.socket]:
    """Robot i's listening socket on ``port`` + i (``port`` 0: anywhere)."""
    return listen_anywhere(host, count) if port == 0 else listen(host, port, count)


def close(sockets) -> None:
    for s in sockets:
        s.close()
