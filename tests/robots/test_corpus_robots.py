"""The corpus of hostile and malformed robot files, each refused by ``load_robot``.

Every file in ``tests/corpus/robots/`` starts with ``# expect: TEXT`` (a fragment the
one-line error must contain) and ``# key: KEY`` (the dotted key it must name; empty for
errors of the whole file).  Each must raise a RobotFileError, nothing else, quickly,
without creating a file (several try to run ``touch CORPUS_PWNED``).  The CLI harness
(tests/test_corpus.py) runs the same files through ``appell``.

Below the corpus: files that cannot live in a repository (a FIFO, a device, a file over
the size limit), made on the fly.
"""
from __future__ import annotations

import os
import signal
import time
from pathlib import Path

import pytest

import appell
from appell.robots.spec import MAX_FILE_BYTES

CORPUS = Path(__file__).resolve().parents[1] / "corpus" / "robots"
FILES = sorted(CORPUS.glob("*.toml"))
TIME_LIMIT = 10.0        # seconds; every file takes well under one on any machine


def header(path: Path) -> tuple[str, str | None]:
    """(expect, key) from the first two lines; the lines are ASCII even in a non-UTF-8 file."""
    lines = path.read_bytes().split(b"\n", 2)
    first = lines[0].decode("ascii")
    assert first.startswith("# expect: "), f"{path.name}: no '# expect:' first line"
    key = None
    if len(lines) > 1 and lines[1].startswith(b"# key:"):
        key = lines[1].decode("utf-8")[len("# key:"):].strip()
    return first[len("# expect: "):], key


@pytest.fixture
def no_hang():
    """Fail, instead of hanging, if loading blocks (a FIFO opened for reading)."""
    if not hasattr(signal, "SIGALRM"):
        yield
        return

    def alarm(signum, frame):
        raise TimeoutError("load_robot blocked")
    old = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(int(TIME_LIMIT) * 3)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def refuse(path, key: str | None, expect: str) -> appell.RobotFileError:
    start = time.perf_counter()
    with pytest.raises(appell.RobotFileError) as info:
        appell.load_robot(path)
    elapsed = time.perf_counter() - start
    err, message = info.value, str(info.value)
    assert expect in message, f"{expect!r} not in {message!r}"
    assert "\n" not in message and "\r" not in message and "\x00" not in message
    assert message.startswith(f"{path}: ") and err.file == str(path)
    if key is not None:
        assert err.key == key, message
    assert len(message) < 1200, f"{len(message)} characters"
    assert elapsed < TIME_LIMIT, f"{elapsed:.1f} s"
    return err


def test_the_corpus_is_there():
    assert len(FILES) >= 40
    kinds = {p.name.split("_")[0] for p in FILES}
    assert {"expr", "hang", "name", "text", "number", "type", "file", "too"} <= kinds


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_corpus_file_is_refused(path, tmp_path, monkeypatch, no_hang):
    expect, key = header(path)
    monkeypatch.chdir(tmp_path)
    refuse(path, key, expect)
    assert list(tmp_path.iterdir()) == []                     # nothing created in the cwd
    assert not (CORPUS / "CORPUS_PWNED").exists()


# ----------------------------------------------------------------------------
# Files that are not regular files, or too large: made on the fly

def test_a_fifo_is_refused_without_blocking(tmp_path, no_hang):
    fifo = tmp_path / "robot.toml"
    os.mkfifo(fifo)
    refuse(fifo, "", "not a regular file (a FIFO)")


def test_a_symlink_to_a_fifo_is_refused(tmp_path, no_hang):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    link = tmp_path / "robot.toml"
    link.symlink_to(fifo)
    refuse(link, "", "not a regular file (a FIFO)")


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_a_device_is_refused(no_hang):
    refuse(Path("/dev/zero"), "", "not a regular file (a character device)")


def test_a_directory_is_refused(tmp_path):
    (tmp_path / "robot.toml").mkdir()
    refuse(tmp_path / "robot.toml", "", "it is a directory")


def test_a_symlink_to_a_robot_file_is_followed(tmp_path):
    real = tmp_path / "real.toml"
    real.write_text(Path(appell.robots.spec.__file__).with_name("data").joinpath(
        "amigobot.toml").read_text(encoding="utf-8"), encoding="utf-8")
    link = tmp_path / "robot.toml"
    link.symlink_to(real)
    assert appell.load_robot(link).name == "amigobot"


def test_a_file_over_the_size_limit_is_refused(tmp_path):
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.write(b"# padding\n" * (MAX_FILE_BYTES // 10 + 1))
    refuse(big, "", "larger than")


def test_the_decode_error_names_the_line(tmp_path):
    path = tmp_path / "robot.toml"
    path.write_bytes(b"# a comment\n[robot]\nname = \"x\xffy\"\n")
    refuse(path, "", "line 3, column 10")
