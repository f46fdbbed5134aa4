"""Stopping a served loop whatever it is doing: SIGTERM, Ctrl-C and ``--duration``.

asyncio's own signal handling runs a handler only when the loop gets back to its
selector; a loop held by a long computation (a map, a robot file or a client that asks
too much) would never stop.  So the first signal cancels the main task, as asyncio does,
and if the loop has not finished within ``grace`` seconds the signal comes again (from
a timer thread, into the main thread) and raises :class:`KeyboardInterrupt` wherever the
main thread is: asyncio then cancels every task, whose ``finally`` blocks (the run log
put in place, the clients closed) run as on a clean stop.  A second signal from the user
does the same at once.  ``--duration`` arms the same timer at the duration's end.
"""
from __future__ import annotations

import _thread
import asyncio
import signal
import threading

GRACE = 5.0                  # s a stop may take before it is forced


class Stopper:
    """Installed in the running loop's main task: ``Stopper(grace).install(duration)``."""

    def __init__(self, grace: float = GRACE):
        self.grace = grace
        self.loop = asyncio.get_running_loop()
        self.task = asyncio.current_task()
        self.requests = 0
        self.timers: list[threading.Timer] = []

    def install(self, duration: float | None = None) -> "Stopper":
        for signum in (signal.SIGTERM, signal.SIGINT):
            signal.signal(signum, self._signal)
        self.loop.set_exception_handler(_quiet_when_forced)
        if duration is not None:          # the loop's own sleep ends it; this if it cannot
            self._arm(duration + self.grace)
        return self

    def _arm(self, delay: float) -> None:
        timer = threading.Timer(delay, _thread.interrupt_main, (signal.SIGTERM,))
        timer.daemon = True
        timer.start()
        self.timers.append(timer)

    def _signal(self, signum, frame) -> None:
        self.requests += 1
        if self.requests == 1:
            self.loop.call_soon_threadsafe(self.task.cancel)
            self._arm(self.grace)
            return
        raise KeyboardInterrupt          # the loop did not stop: unwind it where it is

    def uninstall(self) -> None:
        for timer in self.timers:
            timer.cancel()
        for signum in (signal.SIGTERM, signal.SIGINT):
            signal.signal(signum, signal.default_int_handler if signum == signal.SIGINT
                          else signal.SIG_DFL)


def _quiet_when_forced(loop, context) -> None:
    """The task a forced stop interrupted ends with KeyboardInterrupt: that is the stop,
    not an error to report with a traceback; anything else is reported as usual."""
    if not isinstance(context.get("exception"), KeyboardInterrupt):
        loop.default_exception_handler(context)
