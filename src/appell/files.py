"""Writing output files safely: checked before a run, written whole, never a special file.

Two levels:

* :func:`replace_atomically` (the Python API's writers use it): one file, made by
  writing a temporary beside it and renaming it over the target, so a failure never
  leaves a half-written or emptied file.
* :class:`Outputs` (the commands use it): every output of a command checked with
  :func:`check_target` before the run starts, staged after the run has succeeded and
  renamed into place together, so a run that fails anywhere, even while drawing its
  last plot, leaves every existing file as it was.

A target that exists must be a regular file.  A symbolic link is followed to the
regular file it names, which is replaced and the link kept; a link to a missing file
or to anything other than a regular file is refused.  A directory, FIFO, device or
socket is never replaced.  ``-`` (where a command allows it) means standard output.
"""
from __future__ import annotations

import csv
import io
import os
import shutil
import stat
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from .errors import AppellError
from .tables import kind_of

STDOUT = "-"


@dataclass(frozen=True)
class Target:
    """Where one output goes: ``path`` is the regular file replaced (a symbolic link
    resolved), or None for standard output; ``name`` is what the user wrote."""
    name: str
    path: Path | None
    option: str = ""

    def __str__(self) -> str:
        return "standard output" if self.path is None else self.name


def _fail(option: str, name: str, reason: str):
    where = f"{option} {name}" if option else name
    raise AppellError(f"{where}: cannot write: {reason}")


def resolve_target(name: str | Path, option: str = "") -> Path:
    """The regular file that writing ``name`` replaces (or creates), after every check
    that can be made before writing: the directory exists and is writable, and an
    existing target is a regular file or a symbolic link to one."""
    name = str(name)
    if not name or "\0" in name:
        _fail(option, repr(name), "not a file name")
    path = Path(name)
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        st = None
    except OSError as exc:
        _fail(option, name, exc.strerror or str(exc))
    if st is not None and stat.S_ISLNK(st.st_mode):
        real = Path(os.path.realpath(path))
        try:
            target = os.stat(real)
        except OSError:
            _fail(option, name, f"a symbolic link to {real}, which does not exist "
                  "(appell follows links only to existing regular files)")
        if not stat.S_ISREG(target.st_mode):
            _fail(option, name, f"a symbolic link to {real}, which is {kind_of(target.st_mode)}")
        path = real
    elif st is not None and not stat.S_ISREG(st.st_mode):
        _fail(option, name, f"it is {kind_of(st.st_mode)}, not a regular file")
    directory = path.parent             # Path("x").parent is Path(".")
    if not directory.is_dir():
        _fail(option, name, f"the directory {directory} does not exist")
    if not os.access(directory, os.W_OK | os.X_OK):
        _fail(option, name, f"the directory {directory} is not writable")
    return path


def check_target(name, option: str, extensions: tuple[str, ...], stdout: bool = False
                 ) -> Target | None:
    """Check an output option before a run: None when not given; ``-`` for standard
    output where ``stdout`` allows it; else the extension must be one of ``extensions``."""
    if name is None:
        return None
    name = str(name)
    if name == STDOUT:
        if not stdout:
            raise AppellError(f"{option}: '-' (standard output) is not possible here; "
                              "give a file name")
        return Target(name, None, option)
    path = resolve_target(name, option)
    suffix = Path(name).suffix.lower()
    if extensions and suffix not in extensions:
        shown = ", ".join(extensions)
        raise AppellError(f"{option} {name}: unknown extension {suffix or '(none)'!r}; "
                          f"use {shown}")
    return Target(name, path, option)


def _default_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask              # as an ordinary open() would, not mkstemp's 0600


def _stage(path: Path | None, write) -> str:
    """Write a temporary with ``write(temporary_path)`` beside ``path`` (or in the temporary
    directory for standard output); its name ends in the target's extension."""
    directory = path.parent if path else None
    suffix = ".tmp" + (path.suffix if path else "")
    prefix = f".{path.name}." if path else "appell-stdout."
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=prefix, suffix=suffix)
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, _default_mode())
    except AppellError as exc:          # a writer's message names the temporary: the target
        discard(tmp)
        raise AppellError(str(exc).replace(tmp, str(path) if path else "standard output")
                          ) from None
    except BaseException:
        discard(tmp)
        raise
    return tmp


def discard(tmp: str) -> None:
    """Remove a staged temporary (gone already is fine)."""
    try:
        os.unlink(tmp)
    except OSError:
        pass


def _install(tmp: str, target: Target) -> None:
    if target.path is None:
        sys.stdout.flush()
        with open(tmp, "rb") as f:
            shutil.copyfileobj(f, sys.stdout.buffer)
        sys.stdout.buffer.flush()
        discard(tmp)
        return
    resolve_target(target.path, target.option)     # still a regular file (or absent)?
    os.replace(tmp, target.path)


def open_staged(target: Target):
    """(file, temporary path) of a text file to write bit by bit (a run log) and then
    :func:`install`: the target is replaced only when the writing is done."""
    try:
        tmp = _stage(target.path, lambda tmp: None)
    except OSError as exc:
        _fail(target.option, target.name, exc.strerror or str(exc))
    try:
        return open(tmp, "w", newline="", encoding="utf-8"), tmp
    except OSError as exc:
        discard(tmp)
        _fail(target.option, target.name, exc.strerror or str(exc))


def install(tmp: str, target: Target) -> None:
    """Put a staged temporary in place of its target."""
    try:
        _install(tmp, target)
    except OSError as exc:
        discard(tmp)
        _fail(target.option, target.name, exc.strerror or str(exc))


class Outputs:
    """The outputs of one command, written together once the run has succeeded.

        outputs = Outputs()
        outputs.add(target, lambda tmp: figure.savefig(tmp))   # staged, nothing replaced
        outputs.commit()                                       # all renamed into place

    :meth:`add` writes a temporary at once (so a failing writer fails before any file
    is replaced); :meth:`commit` renames them all; :meth:`abort` (also on leaving a
    ``with`` block by an exception) removes them.
    """

    def __init__(self):
        self._staged: list[tuple[str, Target]] = []

    def add(self, target: Target | None, write) -> None:
        if target is None:
            return
        try:
            self._staged.append((_stage(target.path, write), target))
        except OSError as exc:
            self.abort()
            _fail(target.option, target.name, exc.strerror or str(exc))
        except BaseException:
            self.abort()
            raise

    def add_text(self, target: Target | None, text: str) -> None:
        def write(tmp):
            with open(tmp, "w", encoding="utf-8", newline="") as f:
                f.write(text)
        self.add(target, write)

    def commit(self) -> list[Target]:
        done = []
        try:
            while self._staged:
                tmp, target = self._staged.pop(0)
                install(tmp, target)
                done.append(target)
        finally:
            self.abort()
        return done

    def abort(self) -> None:
        for tmp, _ in self._staged:
            discard(tmp)
        self._staged.clear()

    def __enter__(self):
        return self

    def __exit__(self, kind, value, tb):
        if kind is None:
            self.commit()
        else:
            self.abort()
        return False


def distinct(*targets: Target | None) -> None:
    """Two options must not name the same file."""
    seen: dict[Path, Target] = {}
    for t in targets:
        if t is None or t.path is None:
            continue
        key = t.path.resolve()
        if key in seen:
            raise AppellError(f"{seen[key].option} and {t.option} both write {t.name}")
        seen[key] = t


def replace_atomically(path: Path | str, write) -> None:
    """Make ``path`` by ``write(temporary_path)`` then a rename: never half-written.

    A failure leaves no temporary behind and raises AppellError naming the path; a
    target that is not a regular file (or a link to one) is refused.
    """
    with Outputs() as outputs:
        outputs.add(Target(str(path), resolve_target(path)), write)


def write_text(text: str, path: Path | str | None) -> None:
    """Write ``text`` to ``path`` (standard output when None or '-'), atomically."""
    if path is None or str(path) == STDOUT:
        sys.stdout.write(text)
        return
    with Outputs() as outputs:
        outputs.add_text(Target(str(path), resolve_target(path)), text)


def csv_text(columns, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    w.writerows(rows.tolist() if hasattr(rows, "tolist") else rows)
    return buf.getvalue()


def write_csv(columns, rows, path) -> None:
    write_text(csv_text(columns, rows), path)


CSV = (".csv",)
PLOT = (".png", ".pdf", ".svg")
GIF = (".gif",)


def check_targets(args, kinds: dict[str, tuple[str, ...]]) -> dict[str, Target | None]:
    """Check every output option of a command before its run: ``kinds`` maps an
    attribute of ``args`` (``output`` for ``--output``) to its extensions.  Only
    ``--output`` may be ``-`` (standard output)."""
    targets = {attr: check_target(getattr(args, attr, None), "--" + attr.replace("_", "-"),
                                  extensions, stdout=attr == "output")
               for attr, extensions in kinds.items()}
    distinct(*targets.values())
    return targets


def _check_readable(path: str, st: os.stat_result, max_bytes: int, what: str) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise AppellError(f"{path}: the {what} is {kind_of(st.st_mode)}, not a regular file")
    if st.st_size > max_bytes:
        raise AppellError(f"{path}: the {what} has {st.st_size} bytes, more than the limit "
                          f"of {max_bytes} bytes")


def _utf8(data: bytes, path: str, first: int) -> str:
    """``data``, lines ``first``... of a file, as UTF-8 text; a bad byte named by its line
    and column."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = first + data.count(b"\n", 0, exc.start)
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise AppellError(f"{path}: line {line}, column {column}: not UTF-8 text "
                          f"(byte 0x{data[exc.start]:02x})") from None


CHUNK = 1 << 20         # bytes read at a time by bounded_line_blocks


def bounded_line_blocks(path: Path | str, max_bytes: int, what: str, max_line: int):
    """The lines of a regular file of at most ``max_bytes``, a block at a time: pairs (the
    number of the block's first line, its lines without their ends), about CHUNK bytes
    each, so that what is kept is the caller's, never the whole text.  The checks of
    :func:`appell.tables.read_bounded` (never a FIFO or a device, the size bound also if
    the file grows), UTF-8, and a line of more than ``max_line`` characters refused, each
    naming the file and the line."""
    path = str(path)
    try:
        st = os.stat(path)
        _check_readable(path, st, max_bytes, what)
        flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
        f = os.fdopen(os.open(path, flags), "rb")
    except (OSError, ValueError) as exc:
        raise AppellError(f"{path}: cannot read the {what}: {exc.strerror or exc}") from None
    with f:
        _check_readable(path, os.fstat(f.fileno()), max_bytes, what)
        limit = 4 * max_line + 2        # bytes: UTF-8 takes at most 4 a character, and \r\n
        total, number, rest = 0, 1, b""
        while True:
            try:
                chunk = f.read(CHUNK)
            except OSError as exc:
                raise AppellError(f"{path}: cannot read the {what}: "
                                  f"{exc.strerror or exc}") from None
            total += len(chunk)
            if total > max_bytes:                        # grew since the stat
                raise AppellError(f"{path}: the {what} is larger than the limit of "
                                  f"{max_bytes} bytes")
            data = rest + chunk
            cut = data.rfind(b"\n") + 1 if chunk else len(data)
            data, rest = data[:cut], data[cut:]
            if len(rest) > limit:
                line = number + data.count(b"\n")
                raise AppellError(f"{path}: line {line}: longer than {max_line} characters")
            if data:
                lines = _utf8(data, path, number).split("\n")
                if not lines[-1]:
                    lines.pop()                         # after the last line's end
                if b"\r" in data:
                    lines = [line.removesuffix("\r") for line in lines]
                long = next((k for k, line in enumerate(lines) if len(line) > max_line),
                            None) if max(map(len, lines)) > max_line else None
                if long is not None:
                    raise AppellError(f"{path}: line {number + long}: longer than {max_line} "
                                      "characters")
                yield number, lines
                number += len(lines)
            if not chunk:
                return


def bounded_lines(path: Path | str, max_bytes: int, what: str, max_line: int):
    """The lines of the file (see :func:`bounded_line_blocks`) one at a time: pairs (line
    number, text without its end)."""
    for first, lines in bounded_line_blocks(path, max_bytes, what, max_line):
        yield from enumerate(lines, start=first)
