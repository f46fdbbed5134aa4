"""The README's and docs' code blocks, executed: the documentation cannot drift from the code.

Each step of a document (a command line of an ``sh`` block, a ``python`` block) is a test
of its own, run in a fresh working directory after the earlier steps that write a file it
reads (``appell derive ... -o amigobot.json`` before the block that opens
``amigobot.json``), in their order.  The directory starts with what a clone has beside the
documents: the ``examples/`` folder (the minimal robot of docs/robot-file.md, a waypoint
table), and nothing else, so a command that names a file the repository does not ship
fails here as it would for a newcomer.

* ``sh`` blocks: every line that starts with ``appell`` runs through ``appell.cli.main``
  and must exit 0 with no traceback or warning; a ``> FILE`` redirection is honoured.
  The install lines (``python3 -m venv ...``) are what CI itself runs, so they are not
  run again here.  Long documented sizes are made small (:data:`SMALLER`), and
  ``appell emulate`` gets ``--duration 1 --port 0`` (a free port, one second), as
  ``appell replay`` gets ``--duration 1 --view-port 0``.
* ``python`` blocks run as written.
"""
from __future__ import annotations

import re
import shlex
import shutil
from pathlib import Path

import pytest

from appell.cli import main

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))]
#: (pattern, replacement): the documented sizes that take minutes, made small.
SMALLER = [(r"--samples \d+", "--samples 2"), (r"--batch \d+", "--batch 10")]
_BLOCK = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)


def blocks(document: str) -> list[tuple[str, str]]:
    """(language, text) of every fenced code block of ``document``."""
    return [(m.group(1), m.group(2)) for m in _BLOCK.finditer((ROOT / document).read_text(
        encoding="utf-8"))]


def _minimal_robot() -> str:
    toml = [text for lang, text in blocks("docs/robot-file.md") if lang == "toml"]
    assert toml, "docs/robot-file.md lost its minimal example"
    return toml[0]


def _setup(directory: Path) -> None:
    shutil.copytree(ROOT / "examples", directory / "examples")


def shell_commands(text: str) -> list[str]:
    """The ``appell`` command lines of a sh block, comments dropped, sizes made small."""
    out = []
    for line in text.splitlines():
        line = re.split(r"\s#\s", line, maxsplit=1)[0].strip()
        if not line.startswith("appell"):
            continue
        for pattern, small in SMALLER:
            line = re.sub(pattern, small, line)
        if line.split()[:2] == ["appell", "emulate"]:
            line = re.sub(r"--port \d+", "", line) + " --duration 1 --port 0"
            if "--view" in line.split():
                line += " --view-port 0"
        if line.split()[:2] == ["appell", "replay"]:
            line += " --duration 1 --view-port 0"
        out.append(line)
    return out


def _run(line: str, directory: Path, capsys) -> None:
    words = shlex.split(line)
    target = None
    if ">" in words:
        target = directory / words[words.index(">") + 1]
        words = words[:words.index(">")]
    status = main(words[1:])
    out, err = capsys.readouterr()
    assert status == 0, f"{line}: exit {status}\n{err}"
    assert "Traceback" not in err and "Warning" not in err, f"{line}:\n{err}"
    if target is not None:
        target.write_text(out, encoding="utf-8")


def steps(document: str) -> list[tuple[str, str]]:
    """(language, text) of every step of ``document``: each ``appell`` line of its sh
    blocks (sizes made small), each python block whole."""
    out = []
    for lang, text in blocks(document):
        if lang == "sh":
            out += [("sh", line) for line in shell_commands(text)]
        elif lang == "python":
            out.append(("python", text))
    return out


def _reads_writes(lang: str, text: str, earlier: set[str]) -> tuple[list[str], list[str]]:
    """The files a step reads and writes; a python block reads the files an earlier step
    wrote whose names it quotes."""
    if lang == "sh":
        return _file_arguments(text)
    return [name for name in earlier if re.search(rf"[\"']{re.escape(name)}[\"']", text)], []


def prerequisites(document: str, k: int) -> list[int]:
    """The earlier steps that write what step ``k`` reads, and theirs, in order."""
    found, written = steps(document), {}
    for j, (lang, text) in enumerate(found[:k]):
        for name in _reads_writes(lang, text, set(written))[1]:
            written[name] = j
    need, todo = set(), [k]
    while todo:
        j = todo.pop()
        lang, text = found[j]
        for name in _reads_writes(lang, text, set(written))[0]:
            if name in written and written[name] < j and written[name] not in need:
                need.add(written[name])
                todo.append(written[name])
    return sorted(need)


def _cases():
    for document in DOCUMENTS:
        for k, (lang, text) in enumerate(steps(document)):
            label = text.split("\n", 1)[0] if lang == "sh" else f"python block {k}"
            yield pytest.param(document, k, id=f"{document}#{k}: {label[:60]}")


@pytest.mark.slow
@pytest.mark.parametrize("document, k", list(_cases()))
def test_every_code_block_runs(document, k, tmp_path, monkeypatch, capsys):
    _setup(tmp_path)
    monkeypatch.chdir(tmp_path)
    found = steps(document)
    for j in [*prerequisites(document, k), k]:
        lang, text = found[j]
        if lang == "sh":
            _run(text, tmp_path, capsys)
        else:
            exec(compile(text, f"{document} step {j}", "exec"), {"__name__": "__docs__"})
            capsys.readouterr()


def test_a_step_runs_after_the_steps_that_write_what_it_reads():
    """The README's block reading amigobot.json comes after the derive that writes it, and
    the replay after the emulator's log: each is run with its prerequisite, nothing else."""
    found = steps("README.md")
    python = [k for k, (lang, text) in enumerate(found) if "amigobot.json" in text
              and lang == "python"]
    replay = [k for k, (lang, text) in enumerate(found) if text.startswith("appell replay")]
    assert python and replay
    for k, writes in ((python[0], "-o amigobot.json"), (replay[0], "--log emulated.csv")):
        need = prerequisites("README.md", k)
        assert [writes in found[j][1] for j in need] == [True], (k, need)


def test_the_readme_commands_are_all_found():
    """The command-line block of the README is what the test above runs: every line."""
    lines = [c for lang, t in blocks("README.md") if lang == "sh" for c in shell_commands(t)]
    assert len(lines) >= 15 and all(c.startswith("appell ") for c in lines)
    assert any(c.startswith("appell emulate") and c.endswith("--duration 1 --port 0")
               for c in lines)
    assert not any(re.search(r"--samples (?!2\b)\d", c) for c in lines)


def test_the_minimal_example_is_the_shipped_one():
    assert (ROOT / "examples" / "mini.toml").read_text(encoding="utf-8") == _minimal_robot()


#: The options whose value is a file a command writes.
_WRITES = {"--output", "-o", "--plot", "--contacts", "--animate", "--log", "--aria-params", ">"}


def _file_arguments(line: str) -> tuple[list[str], list[str]]:
    """(read, written): the file names of one command line (.toml, .csv, .map, ...)."""
    words = shlex.split(line)
    read, written = [], []
    for k, word in enumerate(words[1:], 1):
        if words[k - 1] in _WRITES:
            written.append(word)
        elif re.search(r"\.(toml|csv|map)$", word) and not word.startswith("-"):
            read.append(word)
    return read, written


@pytest.mark.parametrize("document", DOCUMENTS)
def test_every_file_a_command_reads_is_shipped_or_written_before(document):
    """A newcomer runs the commands from the clone's top: a file they read is in the
    repository or an earlier command wrote it, and no two commands write one file (a
    simulation's run.csv is not then overwritten by an emulator log and replayed)."""
    written: dict[str, str] = {}
    for lang, text in blocks(document):
        if lang != "sh":
            continue
        for line in shell_commands(text):
            read, outputs = _file_arguments(line)
            for name in read:
                assert name in written or (ROOT / name).is_file(), \
                    f"{document}: {line!r} reads {name}, which is neither shipped nor written"
            for name in outputs:
                assert name not in written, \
                    f"{document}: {name} is written by {written[name]!r} and by {line!r}"
                written[name] = line


def test_the_emulators_coroutines_are_documented_as_awaited():
    """Emulator.start() and stop() are coroutines: api.md says to await them."""
    import inspect

    from appell.emulator.server import Emulator
    api = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
    coroutines = [n for n, f in vars(Emulator).items()
                  if not n.startswith("_") and inspect.iscoroutinefunction(f)]
    assert {"start", "stop"} <= set(coroutines)
    for name in ("start", "stop"):
        assert re.search(rf"await\s+emulator\.{name}\(", api), f"api.md: await {name}()"


def test_the_robot_file_reference_says_what_the_emulator_drives(derived):
    """The emulator drives holonomic bases too: the reference does not say otherwise."""
    import appell
    from appell.emulator.drive import drive_of
    from appell.numeric import compile_model
    text = (ROOT / "docs" / "robot-file.md").read_text(encoding="utf-8")
    spec = appell.load_robot("mecanum4")
    assert drive_of(spec, compile_model(derived("mecanum4"))).holonomic
    assert "differential drives only" not in re.sub(r"\s+", " ", text)
    assert "holonomic base" in text and "LATVEL" in text
