"""Numbers from the command line, checked at the edge: finite, in range, consistent.

Each ``argparse`` type here turns the text of an option into a number or refuses it
with a message that argparse prefixes with the option's name.  The checks that
involve several options (a whole number of steps, the memory and work a run will
need) are functions called before any work starts.
"""
from __future__ import annotations

import argparse
import math
import re

from .errors import AppellError

#: The memory a single command may plan to hold, bytes (the machine may have less free).
MEMORY_LIMIT = 4 * 2**30
#: The most samples of one run (a motion, a tracking run) that a command records.
MAX_SAMPLES = 2_000_000
#: The most control periods of one closed-loop run (``track``, each run of ``study``): the
#: loop runs in Python, about a millisecond a period.
MAX_CONTROL_STEPS = 200_000
#: The most robot-steps of one ``simulate --batch`` (about an hour at 40 ns each).
MAX_ROBOT_STEPS = 10**11
MAX_SEED = 2**63 - 1
_MAX_TEXT = 64          # characters of one number


def _convert(text: str, kind, words: str):
    """``kind(text)`` for text of at most _MAX_TEXT characters, else ArgumentTypeError."""
    if len(text) > _MAX_TEXT:
        raise argparse.ArgumentTypeError(f"{text[:20]!r}... is too long for a number")
    try:
        return kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not {words}") from None


#: A number as a person types it: ASCII digits, a point, an exponent (no "1_0", no "１").
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_INTEGER = re.compile(r"[+-]?[0-9]+")


def _float(text: str) -> float:
    value = _convert(text, float, "a number")
    if math.isfinite(value) and not _NUMBER.fullmatch(text.strip()):
        raise argparse.ArgumentTypeError(f"{text!r} is not a number (write it as 0.25 or 1e-3)")
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def finite(text: str) -> float:
    """Any finite number."""
    return _float(text)


def positive(text: str) -> float:
    """A finite number > 0."""
    value = _float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value


def positive_at_most(high: float, unit: str):
    """An argparse type: a finite number in (0, high] (a physical bound, e.g. a speed)."""
    def parse(text: str) -> float:
        value = positive(text)
        if value > high:
            raise argparse.ArgumentTypeError(f"must be at most {high:g} {unit}, got {text!r}")
        return value
    parse.__name__ = "positive"
    return parse


def nonnegative(text: str) -> float:
    """A finite number >= 0."""
    value = _float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text!r}")
    return value


def fraction(text: str) -> float:
    """A number in [0, 1)."""
    value = _float(text)
    if not 0 <= value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 0 and below 1, got {text!r}")
    return value


def integer(low: int, high: int):
    """An argparse type: a whole number in [low, high]."""
    def parse(text: str) -> int:
        value = _convert(text, int, "a whole number")
        if not _INTEGER.fullmatch(text.strip()):
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number")
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"must be from {low} to {high}, got {value}")
        return value
    parse.__name__ = "integer"
    return parse


def number_list(text: str, option: str, count: int | None = None, *, names=None,
                check=None, max_count: int = 1000) -> list[float]:
    """'0.05,0.02' -> [0.05, 0.02]; every entry finite (and ``check(value)`` true).

    ``names`` label the entries in messages (e.g. the inputs M1, M2)."""
    items = text.split(",")
    if len(items) > max_count:
        raise AppellError(f"{option}: more than {max_count} values")
    values = []
    for i, item in enumerate(items):
        label = names[i] if names and i < len(names) else f"value {i + 1}"
        try:
            values.append(_float(item.strip()))
        except argparse.ArgumentTypeError as exc:
            raise AppellError(f"{option}: {label}: {exc}") from None
        if check is not None and not check(values[-1]):
            raise AppellError(f"{option}: {label} = {item.strip()} is out of range")
    if count is not None and len(values) != count:
        shown = f" ({', '.join(names)})" if names else ""
        raise AppellError(f"{option}: expected {count} values{shown}, got {len(values)}")
    return values


def whole_steps(duration: float, step: float, duration_option: str, step_option: str) -> int:
    """The number of steps of ``step`` in ``duration``, which must be whole (to 1e-9)."""
    ratio = duration / step
    if ratio < 1 - 1e-9:
        raise AppellError(f"{step_option} {step:g} is longer than {duration_option} "
                          f"{duration:g}")
    if ratio > MAX_SAMPLES * 1000:
        raise AppellError(f"{duration_option} {duration:g} / {step_option} {step:g} is "
                          f"{ratio:.3g} steps, far too many; raise {step_option}")
    steps = round(ratio)
    if abs(steps * step - duration) > 1e-9 * max(1.0, duration):
        raise AppellError(f"{duration_option} {duration:g} is not a whole number of "
                          f"{step_option} {step:g} steps ({ratio:.6g}); use for instance "
                          f"{step_option} {duration / steps:.9g}")
    return steps


def steps_within(duration: float, step: float) -> int:
    """The whole steps of ``step`` that fit in ``duration`` (a path's own length, which
    need not be a multiple of the step): the run ends on the last whole step at or before
    the path's end, never past it (to 1e-9, so 10 s at 0.01 s is 1000 steps)."""
    return max(1, math.floor(duration / step * (1 + 1e-12) + 1e-9))


def check_samples(samples: float, what: str, advice: str, limit: int = MAX_SAMPLES) -> None:
    """At most ``limit`` (:data:`MAX_SAMPLES`) recorded samples."""
    if samples > limit:
        raise AppellError(f"{what} would record {samples:.3g} samples, more than the limit of "
                          f"{limit}; {advice}")


def check_memory(nbytes: float, what: str, advice: str) -> None:
    """Refuse a run that would need more than :data:`MEMORY_LIMIT` bytes."""
    if nbytes > MEMORY_LIMIT:
        raise AppellError(f"{what} would need about {nbytes / 2**30:.3g} GiB of memory, "
                          f"more than the limit of {MEMORY_LIMIT / 2**30:g} GiB; {advice}")
