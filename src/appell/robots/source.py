"""A robot file's text: found (a path, or a built-in robot's name), bounded, decoded, and
read as TOML; every problem a :class:`~appell.errors.RobotFileError` naming the file.

A robot file comes from other people: it must be a regular file (a FIFO or a device is
refused before it is opened), of at most :data:`MAX_FILE_BYTES`, in UTF-8.
"""
from __future__ import annotations

import os
import stat
import tomllib
from importlib import resources
from pathlib import Path

from ..errors import RobotFileError
from ..tables import exists, kind_of

MAX_FILE_BYTES = 1 << 20    # a robot file is at most 1 MiB


def builtin_robots() -> list[str]:
    """Names of the robots shipped inside the package."""
    data = resources.files("appell.robots") / "data"
    return sorted(p.name[:-5] for p in data.iterdir() if p.name.endswith(".toml"))


def toml_document(text: str, label: str) -> dict:
    """The TOML document; its own errors (with line and column) as a RobotFileError."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(label, "", f"not valid TOML: {exc}") from None
    except RecursionError:
        raise RobotFileError(label, "", "not valid TOML: arrays or tables nested too "
                             "deeply") from None
    except ValueError as exc:         # an integer beyond Python's int-from-text limit
        raise RobotFileError(label, "", f"not valid TOML: a number has too many digits "
                             f"({type(exc).__name__})") from None


def read_robot_text(name_or_path: str | Path) -> tuple[str, str]:
    """The text of a robot file (a path) or a built-in robot (its name), and the label
    its messages name it by (the path, or ``<name>.toml``)."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or exists(path):
        return _read_file(path), str(path)
    name = str(name_or_path)
    if name not in builtin_robots():
        raise RobotFileError(name, "", "no such file and no built-in robot of that name "
                             f"(built-in: {', '.join(builtin_robots())})")
    res = resources.files("appell.robots") / "data" / f"{name}.toml"
    return res.read_text(encoding="utf-8"), f"{name}.toml"


def _read_file(path: Path) -> str:
    """The text of a regular file of at most MAX_FILE_BYTES, UTF-8.

    A FIFO or a device would block or never end: the file is checked with ``stat``
    before it is opened, opened without blocking, and checked again once open (it may
    have been swapped in between); at most one byte more than the limit is read.
    """
    label = str(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise RobotFileError(label, "", "no such file") from None
    except (OSError, ValueError) as exc:
        raise RobotFileError(label, "", f"cannot read: {getattr(exc, 'strerror', None) or exc}"
                             ) from None
    _check_regular(info, label)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
        with os.fdopen(fd, "rb") as f:
            _check_regular(os.fstat(f.fileno()), label)
            data = f.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise RobotFileError(label, "", f"cannot read: {exc.strerror or exc}") from None
    if len(data) > MAX_FILE_BYTES:
        raise RobotFileError(label, "", f"the file is larger than {MAX_FILE_BYTES} bytes "
                             "(1 MiB), the limit for a robot file")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise RobotFileError(label, "", f"cannot read: not UTF-8 text (byte "
                             f"{data[exc.start]:#04x} at line {line}, column {column})") from None


def _check_regular(info: os.stat_result, label: str) -> None:
    if stat.S_ISDIR(info.st_mode):
        raise RobotFileError(label, "", "no such file (it is a directory)")
    if not stat.S_ISREG(info.st_mode):
        raise RobotFileError(label, "", f"not a regular file ({kind_of(info.st_mode)})")
    if info.st_size > MAX_FILE_BYTES:
        raise RobotFileError(label, "", f"the file is {info.st_size} bytes, larger than "
                             f"{MAX_FILE_BYTES} bytes (1 MiB), the limit for a robot file")
