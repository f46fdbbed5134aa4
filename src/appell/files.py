"""Writing output files atomically: a failed run never leaves a half-written or emptied file."""
from __future__ import annotations

import csv
import io
import os
import sys
import tempfile
from pathlib import Path

from .errors import AppellError


def replace_atomically(path: Path | str, write, suffix: str = ".tmp") -> None:
    """Make ``path`` by ``write(temporary_path)`` then a rename: never half-written.

    A failure leaves no temporary behind and raises AppellError naming the path.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=suffix)
        os.close(fd)
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)    # as an ordinary open() would, not mkstemp's 0600
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise AppellError(f"cannot write {path}: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:              # e.g. FILE is a directory: leave no temporary behind
            try:
                os.unlink(tmp)
            except OSError:
                pass


def write_text(text: str, path: Path | str | None) -> None:
    """Write ``text`` to ``path`` (standard output when None), atomically."""
    if path is None:
        sys.stdout.write(text)
        return

    def write(tmp):
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
    replace_atomically(path, write)


def csv_text(columns, rows) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    w.writerows(rows.tolist() if hasattr(rows, "tolist") else rows)
    return buf.getvalue()


def write_csv(columns, rows, path) -> None:
    write_text(csv_text(columns, rows), path)
