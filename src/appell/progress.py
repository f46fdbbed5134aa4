"""Stage lines on standard error: what a long command is doing now, and how long it took.

    with stage("deriving pioneer3dx") as s:      # appell: deriving pioneer3dx… 4.1 s
        ...
    with stage("compiling") as s:                # appell: compiling… cached
        s.outcome = "cached"
    with bar("simulating", steps) as b:          # a bar on a terminal, one line elsewhere
        for k in range(steps):
            b.advance()

A stage's line is begun when the stage starts, so that a silent command says what it is
waiting for, and finished with its time (or its outcome). A line broken by other output (a
nested stage, a warning) is written whole again when its stage ends. Nothing goes to
standard output: a command's data there stays as it was. A library call is quiet; the
``appell`` command calls ``set_quiet(False)`` unless given ``--quiet``. Standard library
only: importing this costs nothing.
"""
from __future__ import annotations

import sys
import time
from contextlib import contextmanager

PREFIX = "appell: "
# Quiet until a command says otherwise: a program calling appell.derive() gets no lines on
# its standard error; the ``appell`` command turns them on (and ``--quiet`` off again).
_state = {"quiet": True, "open": None}     # open: the stage whose line is begun, unended


def set_quiet(quiet: bool) -> None:
    """Silence (or restore) every stage line and bar."""
    _state["quiet"] = bool(quiet)


def quiet() -> bool:
    return _state["quiet"]


def _stream():
    return sys.stderr


def break_line() -> None:
    """End a begun stage line before other output goes to standard error (a warning)."""
    if _state["open"] is not None:
        _stream().write("\n")
        _stream().flush()
        _state["open"].broken = True
        _state["open"] = None


class Stage:
    """One stage in progress: ``outcome`` replaces its time on the line when set."""

    def __init__(self, what: str):
        self.what = what
        self.outcome: str | None = None
        self.broken = False
        self.start = time.perf_counter()

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def ending(self) -> str:
        return self.outcome if self.outcome is not None else f"{self.elapsed:.1f} s"


@contextmanager
def stage(what: str):
    """A stage of a long command: ``appell: WHAT… TIME`` on standard error."""
    s = Stage(what)
    if quiet():
        yield s
        return
    break_line()                                  # an outer stage's line is ended first
    out = _stream()
    out.write(f"{PREFIX}{what}…")
    out.flush()
    _state["open"] = s
    failed = True
    try:
        yield s
        failed = False
    finally:
        ending = "failed" if failed and s.outcome is None else s.ending()
        if _state["open"] is s:
            out.write(f" {ending}\n")
            _state["open"] = None
        else:
            out.write(f"{PREFIX}{what}… {ending}\n")
        out.flush()


class Bar:
    """A stage of known length: a bar redrawn in place on a terminal; elsewhere (a log, a
    pipe) only the stage's one line, so that logs do not fill with redraws."""

    WIDTH = 30

    def __init__(self, what: str, total: int, terminal: bool):
        self.what, self.total, self.done = what, max(int(total), 1), 0
        self.terminal = terminal
        self._shown = -1

    def reach(self, fraction: float) -> None:
        """Advance to ``fraction`` of the total (a simulation's time over its duration);
        never back."""
        n = int(self.total * min(max(float(fraction), 0.0), 1.0)) - self.done
        if n > 0:
            self.advance(n)

    def advance(self, n: int = 1) -> None:
        self.done = min(self.done + n, self.total)
        if not self.terminal or quiet():
            return
        filled = self.WIDTH * self.done // self.total
        if filled == self._shown:
            return                                # redraw only when the bar moves
        self._shown = filled
        out = _stream()
        out.write(f"\r{PREFIX}{self.what} [{'#' * filled}{'.' * (self.WIDTH - filled)}] "
                  f"{100 * self.done // self.total:3d}%")
        out.flush()


@contextmanager
def bar(what: str, total: int):
    """A stage of ``total`` steps, with a progress bar on a terminal."""
    terminal = bool(getattr(_stream(), "isatty", lambda: False)())
    b = Bar(what, total, terminal and not quiet())
    if b.terminal:
        break_line()
        with stage_line_replaced(b):
            yield b
    else:
        with stage(what):
            yield b


@contextmanager
def stage_line_replaced(b: Bar):
    """The bar's line, rewritten as the plain stage line when the bar ends."""
    start = time.perf_counter()
    failed = True
    try:
        b.advance(0)
        yield b
        failed = False
    finally:
        out = _stream()
        ending = "failed" if failed else f"{time.perf_counter() - start:.1f} s"
        out.write(f"\r\x1b[K{PREFIX}{b.what}… {ending}\n")
        out.flush()
