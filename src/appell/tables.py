"""Reading numeric CSV tables that come from users: bounded, checked, every error located.

One reader serves every table appell takes (torque tables, waypoints, wheel-angle
trajectories).  The file must be a regular file of at most :data:`MAX_BYTES`,
in UTF-8, with a header line naming the columns and then rows of finite numbers;
blank lines are skipped and whitespace around names and values is ignored.  Every
problem is an :class:`~appell.errors.AppellError` naming the file, the line and,
where it is one cell, the column.
"""
from __future__ import annotations

import csv
import io
import math
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import AppellError
from .escaping import plain_text

MAX_BYTES = 64 * 2**20         # 64 MiB: about two million rows of a few columns
MAX_ROWS = 2_000_000
MAX_COLUMNS = 256
MAX_LINE = 64 * 1024         # characters of one line
#: A number as a table writes it: ASCII digits, a point, an exponent (no "1_0", no "１").
NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


@dataclass(frozen=True)
class Table:
    """Columns read from a CSV file: ``data[:, j]`` is column ``columns[j]``; ``header``
    names every column of the file; ``lines[i]`` is the line that row i came from."""
    file: str
    columns: tuple[str, ...]
    header: tuple[str, ...]
    data: np.ndarray
    lines: tuple[int, ...]

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def fail(self, row: int | None, message: str):
        where = f"{self.file}: line {self.lines[row]}" if row is not None else self.file
        raise AppellError(f"{where}: {message}")


def kind_of(mode: int) -> str:
    """Words for a file that is not a regular file."""
    for test, words in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"),
                        (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                        (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return words
    return "not a file"


def exists(path) -> bool:
    """Whether ``path`` names something; False for a name the system refuses (too long,
    a NUL) instead of an OSError or ValueError."""
    try:
        return os.path.lexists(path)
    except (OSError, ValueError):
        return False


def read_bounded(path: Path | str, max_bytes: int, what: str) -> bytes:
    """The bytes of a regular file of at most ``max_bytes``; never reads a FIFO or a device
    (which could block or never end): checked with ``stat`` before it is opened, opened
    without blocking, and checked again once open (it may have been swapped in between)."""
    path = str(path)

    def check(st: os.stat_result) -> None:
        if not stat.S_ISREG(st.st_mode):
            raise AppellError(f"{path}: the {what} is {kind_of(st.st_mode)}, not a regular "
                              "file")
        if st.st_size > max_bytes:
            raise AppellError(f"{path}: the {what} has {st.st_size} bytes, more than the limit "
                              f"of {max_bytes} bytes")
    try:
        check(os.stat(path))
        flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
        with os.fdopen(os.open(path, flags), "rb") as f:
            check(os.fstat(f.fileno()))
            data = f.read(max_bytes + 1)
    except (OSError, ValueError) as exc:
        raise AppellError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    if len(data) > max_bytes:            # grew since the stat
        raise AppellError(f"{path}: the {what} is larger than the limit of {max_bytes} bytes")
    return data


def decode_utf8(data: bytes, file: str) -> str:
    """UTF-8 text; a bad byte is named by its line and column."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise AppellError(f"{file}: line {line}, column {column}: not UTF-8 text "
                          f"(byte 0x{data[exc.start]:02x})") from None


def _number(text: str, file: str, line: int, column: str) -> float:
    s = text.strip()
    value = math.nan                    # too long: refused as not finite
    if len(s) <= 64:
        try:
            value = float(s)
        except ValueError:
            value = None
    if value is None or (math.isfinite(value) and not NUMBER.fullmatch(s)):
        raise AppellError(f"{file}: line {line}, column {column!r}: {s[:40]!r} is not a "
                          "number")
    if not math.isfinite(value):
        raise AppellError(f"{file}: line {line}, column {column!r}: {s[:40]!r} is not a "
                          "finite number (NaN, infinity or too long)")
    return value


def read_table(path: Path | str, columns, what: str = "table", min_rows: int = 1) -> Table:
    """The columns ``columns`` of a CSV file, as numbers; other columns are not read.
    ``what`` names the table in messages.  ``Table.header`` has every column's name."""
    file = str(path)
    text = decode_utf8(read_bounded(path, MAX_BYTES, what), file)
    text = text.removeprefix("\ufeff")           # a byte-order mark is not a column name
    if "\0" in text:
        line = text.count("\n", 0, text.index("\0")) + 1
        raise AppellError(f"{file}: line {line}: a NUL character; the {what} must be CSV text")
    lines = io.StringIO(text, newline="").readlines()   # \n, \r\n or \r ends a line
    if len(lines) > MAX_ROWS + 1:
        raise AppellError(f"{file}: {len(lines)} lines, more than the limit of {MAX_ROWS} rows")
    long = next((i for i, line in enumerate(lines) if len(line) > MAX_LINE), None)
    if long is not None:
        raise AppellError(f"{file}: line {long + 1}: {len(lines[long])} characters, more than "
                          f"the limit of {MAX_LINE}")
    reader = csv.reader(lines)
    rows = []
    try:
        for row in reader:
            if any(c.strip() for c in row):
                rows.append((reader.line_num, row))
    except csv.Error as exc:
        raise AppellError(f"{file}: line {reader.line_num}: not CSV ({exc})") from None
    if not rows:
        raise AppellError(f"{file}: empty file; the {what} needs a header line with the "
                          f"columns {', '.join(columns)}")
    head_line, header = rows[0]
    names = tuple(h.strip() for h in header)
    if len(names) > MAX_COLUMNS:
        raise AppellError(f"{file}: line {head_line} (header): {len(names)} columns, more "
                          f"than {MAX_COLUMNS}")
    missing = [c for c in columns if c not in names]
    if missing:
        raise AppellError(f"{file}: line {head_line} (header): missing column(s) "
                          f"{', '.join(missing)} (found: {', '.join(plain_text(n[:40]) for n in names)})")
    twice = sorted({n for n in columns if names.count(n) > 1})
    if twice:
        raise AppellError(f"{file}: line {head_line} (header): column {twice[0]!r} "
                          "appears twice")
    index = [names.index(c) for c in columns]
    data, lines = [], []
    for line, row in rows[1:]:
        for c, j in zip(columns, index):
            if j >= len(row):
                raise AppellError(f"{file}: line {line}: column {c!r} is missing (the row "
                                  f"has {len(row)} fields)")
        data.append([_number(row[j], file, line, c) for c, j in zip(columns, index)])
        lines.append(line)
    if len(data) < min_rows:
        raise AppellError(f"{file}: {len(data)} data row(s); the {what} needs at least "
                          f"{min_rows}")
    return Table(file, tuple(columns), names,
                 np.array(data, dtype=float).reshape(len(data), len(columns)), tuple(lines))


def check_increasing(table: Table, column: str = "t") -> None:
    """Column ``column`` must increase strictly from row to row."""
    values = table.column(column)
    bad = np.flatnonzero(np.diff(values) <= 0)
    if bad.size:
        i = int(bad[0]) + 1
        table.fail(i, f"column {column!r}: {values[i]:g} does not increase from the line "
                      f"before ({values[i - 1]:g}); it must increase strictly")
