"""An emulator that cannot start (its port or its view's port taken) leaves nothing behind:
no temporary of its run log, the file it would have replaced untouched, one line said."""
from __future__ import annotations

import socket
import subprocess
import sys

import pytest


def _busy_port() -> socket.socket:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    return s


@pytest.mark.parametrize("which", ["--port", "--view-port"])
def test_a_failed_start_leaves_no_temporary_and_keeps_the_old_log(tmp_path, which):
    old = tmp_path / "run.csv"
    old.write_text("the previous run\n")
    with _busy_port() as busy:
        port = busy.getsockname()[1]
        args = [sys.executable, "-m", "appell.cli", "emulate", "--log", str(old), "--quiet",
                "--duration", "5"]
        args += (["--port", str(port)] if which == "--port"
                 else ["--port", "0", "--view", "--view-port", str(port)])
        done = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("appell: error: cannot"), done.stderr
    assert str(port) in lines[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
    assert old.read_text() == "the previous run\n"
