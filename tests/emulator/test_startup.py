"""``appell emulate``'s start-up: the ports first, then the map, then the world (the
long derivation), each stage a line on stderr; a port taken or a bad map is said before
any derivation; ``--quiet`` silences the stages; the ready line stays first on stdout."""
from __future__ import annotations

import re
import socket
import subprocess
import sys

import pytest

STAGE = re.compile(r"appell: (.+)… (\d+\.\d s|cached|failed)")


def _emulate(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "appell.cli", "emulate", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def _stages(stderr: str) -> list[tuple[str, str]]:
    return [m.groups() for m in map(STAGE.fullmatch, stderr.splitlines()) if m]


def test_the_stages_in_order_each_with_its_time():
    done = _emulate("--port", "0", "--robots", "2", "--map", "office", "--duration", "0.3")
    assert done.returncode == 0, done.stderr[-2000:]
    stages = _stages(done.stderr)
    # the model's own stages (deriving, generating C, compiling) end inside the world's
    world = "building the world: 2 robots, their model and placement"
    assert [what for what, _ in stages] == [
        "opening 2 successive free ports on 127.0.0.1", "loading map office",
        "deriving amigobot", "generating C for amigobot", "compiling amigobot",
        world], done.stderr
    assert f"appell: {world}…\n" in done.stderr       # begun before the model's stages
    # the model's stages may be served by the suite's model cache; the rest take time
    assert all(took.endswith(" s") or (took == "cached" and "amigobot" in what)
               for what, took in stages), stages
    assert re.fullmatch(r"appell emulate: amigobot x 2 listening on 127\.0\.0\.1:\d+-\d+",
                        done.stdout.splitlines()[0]), done.stdout


def test_quiet_silences_the_stages():
    done = _emulate("--port", "0", "--map", "office", "--duration", "0.3", "--quiet")
    assert done.returncode == 0, done.stderr[-2000:]
    assert not _stages(done.stderr) and "…" not in done.stderr, done.stderr
    assert done.stdout.splitlines()[0].startswith("appell emulate: amigobot x 1 listening")


@pytest.mark.parametrize("robot", ["pioneer3dx"])
def test_a_port_taken_is_said_before_the_world_is_built(robot):
    """The issue's case: a Pioneer, whose model takes longest, on a port in use."""
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen(1)
        port = busy.getsockname()[1]
        done = _emulate(robot, "--port", port, "--duration", "5")
    assert done.returncode == 2
    assert _stages(done.stderr) == [(f"opening port 127.0.0.1:{port}", "failed")], done.stderr
    assert not any("building" in line for line in done.stderr.splitlines())
    assert done.stderr.splitlines()[-1].startswith(f"appell: error: cannot listen on "
                                                  f"127.0.0.1:{port}")
    assert done.stdout == ""


def test_a_bad_map_is_said_before_the_world_is_built(tmp_path):
    bad = tmp_path / "bad.map"
    bad.write_text("not a map\n")
    done = _emulate("pioneer3dx", "--port", "0", "--map", bad, "--duration", "5")
    assert done.returncode == 2
    stages = [what for what, _ in _stages(done.stderr)]
    assert stages[-1] == f"loading map {bad}" and not any("building" in s for s in stages), \
        done.stderr
    assert _stages(done.stderr)[-1][1] == "failed"
    assert done.stderr.splitlines()[-1].startswith("appell: error:"), done.stderr
    assert done.stdout == ""
