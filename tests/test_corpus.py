"""The corpus of hostile and malformed inputs (tests/corpus), each through the command line.

Every case must be refused the way the README promises: exit status 2, exactly one
``appell: error:`` line naming the file, key or option, no traceback, nothing new in
the working directory (no file written outside the intended outputs, which a refused
run does not write either), every file already there unchanged (an existing output,
a FIFO, a directory, a link), and within a time bound that only a hang can break.

The cases run in this process through ``appell.cli.main`` (fast); a watchdog ends the
whole test run with every thread's stack if one case hangs, even inside C code.  A
sample of them also runs as a real ``appell`` process, to see the real stderr.
"""
from __future__ import annotations

import faulthandler
import hashlib
import os
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from appell.cli import main
from test_cli import without_stages

CORPUS = Path(__file__).parent / "corpus"
CASES = tomllib.loads((CORPUS / "cases.toml").read_text(encoding="utf-8"))["case"]
ROBOTS = sorted((CORPUS / "robots").glob("*.toml")) if (CORPUS / "robots").is_dir() else []
HANG_SECONDS = 300          # far beyond any case's time on a loaded machine: a hang, not a timing
SENTINEL = "an earlier run's output, which no failed run may touch\n"


def _expect_of(robot_file: Path) -> str:
    first = robot_file.read_bytes().split(b"\n", 1)[0].decode("ascii")
    assert first.startswith("# expect: "), f"{robot_file.name}: first line must be '# expect: ...'"
    return first[len("# expect: "):].strip()


def _setup(directory: Path, items) -> None:
    (directory / "keep.csv").write_text(SENTINEL, encoding="utf-8")
    for item in items:
        kind, _, spec = item.partition(":")
        if kind == "dir":
            (directory / spec).mkdir()
        elif kind == "fifo":
            os.mkfifo(directory / spec)
        elif kind == "link":
            name, _, target = spec.partition("->")
            os.symlink(target, directory / name)
        elif kind == "sparse":
            name, _, size = spec.partition("=")
            with open(directory / name, "wb") as f:
                f.truncate(int(size))
        else:
            raise ValueError(f"unknown setup {item!r}")


def _snapshot(directory: Path) -> dict:
    """Every entry under ``directory``: its type, and a regular file's size and hash."""
    out = {}
    for root, dirs, files in os.walk(directory, followlinks=False):
        for name in dirs + files:
            path = Path(root) / name
            st = os.lstat(path)
            entry = [stat.S_IFMT(st.st_mode)]
            if stat.S_ISLNK(st.st_mode):
                entry.append(os.readlink(path))
            elif stat.S_ISREG(st.st_mode) and st.st_size < 2**20:
                entry.append(hashlib.sha256(path.read_bytes()).hexdigest())
            elif stat.S_ISREG(st.st_mode):
                entry.append(st.st_size)
            out[str(path.relative_to(directory))] = tuple(entry)
    return out


def _args(case) -> list[str]:
    return [a.replace("{tables}", str(CORPUS / "tables")).replace("{robots}", str(CORPUS / "robots"))
            for a in case["args"]]


def _run_in_process(argv, capsys):
    faulthandler.dump_traceback_later(HANG_SECONDS, exit=True, file=sys.__stderr__)
    try:
        try:
            status = main(argv)
        except SystemExit as exc:       # argparse's errors
            status = exc.code
    finally:
        faulthandler.cancel_dump_traceback_later()
    out, err = capsys.readouterr()
    return status, out, err


def _assert_refused(status, out, err, expect, before, after):
    assert status == 2, f"exit status {status}; stderr: {err}"
    assert "Traceback" not in err
    err = without_stages(err)       # the stages it went through, the last one "failed"
    assert err.startswith("appell: error: "), err
    assert err.count("\n") == 1 and err.endswith("\n"), f"not one line: {err!r}"
    assert expect in err, f"{expect!r} not in {err!r}"
    assert out == "", f"stdout: {out[:200]!r}"
    assert after == before, "the working directory changed"


def _case_id(case) -> str:
    return " ".join(case["args"])[:70]


@pytest.mark.parametrize("case", CASES, ids=_case_id)
def test_hostile_command_line_is_refused(case, tmp_path, monkeypatch, capsys):
    _setup(tmp_path, case.get("setup", []))
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    status, out, err = _run_in_process(_args(case), capsys)
    _assert_refused(status, out, err, case["expect"], before, _snapshot(tmp_path))
    assert (tmp_path / "keep.csv").read_text(encoding="utf-8") == SENTINEL


@pytest.mark.parametrize("robot", ROBOTS, ids=lambda p: p.name)
@pytest.mark.parametrize("command", [["derive"], ["verify"], ["simulate", "--torques", "0,0"]],
                         ids=lambda c: c[0])
def test_hostile_robot_file_is_refused(robot, command, tmp_path, monkeypatch, capsys):
    _setup(tmp_path, [])
    monkeypatch.chdir(tmp_path)
    before = _snapshot(tmp_path)
    status, out, err = _run_in_process([command[0], str(robot), *command[1:]], capsys)
    _assert_refused(status, out, err, _expect_of(robot), before, _snapshot(tmp_path))
    assert robot.name in err


def test_the_corpus_is_there():
    """The corpus is what this module tests: it must not go missing unnoticed."""
    assert len(CASES) >= 100
    assert len(ROBOTS) >= 40


#: One case of each kind, also as a real process (the real stderr, the real exit status).
_PROCESS_SAMPLE = [c for c in CASES if c["args"][-1] == "keep.csv" or c.get("setup")][:8]


@pytest.mark.parametrize("case", _PROCESS_SAMPLE, ids=_case_id)
def test_hostile_input_as_a_real_process(case, tmp_path):
    _setup(tmp_path, case.get("setup", []))
    before = _snapshot(tmp_path)
    result = subprocess.run([sys.executable, "-m", "appell.cli", *_args(case)], cwd=tmp_path,
                            capture_output=True, text=True, timeout=HANG_SECONDS,
                            stdin=subprocess.DEVNULL)
    _assert_refused(result.returncode, result.stdout, result.stderr, case["expect"], before,
                    _snapshot(tmp_path))
