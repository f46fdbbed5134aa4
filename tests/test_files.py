"""appell.files: outputs checked before a run, written together after it, never a special file."""
from __future__ import annotations

import io
import os
import sys

import pytest

from appell.cli import main
from appell.errors import AppellError
from appell.files import CSV, Outputs, check_target, replace_atomically, resolve_target, write_text


def _text(path):
    return open(path, encoding="utf-8").read()


def test_a_failing_writer_leaves_every_target_as_it_was(tmp_path):
    first, second = tmp_path / "a.csv", tmp_path / "b.csv"
    first.write_text("old a")
    targets = [check_target(str(p), "--x", CSV) for p in (first, second)]

    def broken(tmp):
        raise AppellError("the plot failed")
    with pytest.raises(AppellError, match="the plot failed"):
        with Outputs() as outputs:
            outputs.add_text(targets[0], "new a")
            outputs.add(targets[1], broken)
    assert _text(first) == "old a" and not second.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]      # no temporaries left


def test_an_exception_after_staging_replaces_nothing(tmp_path):
    out = tmp_path / "a.csv"
    out.write_text("old")
    with pytest.raises(RuntimeError):
        with Outputs() as outputs:
            outputs.add_text(check_target(str(out), "-o", CSV), "new")
            raise RuntimeError("the run failed after its outputs were staged")
    assert _text(out) == "old" and len(list(tmp_path.iterdir())) == 1


def test_commit_writes_all_with_the_permissions_of_an_ordinary_file(tmp_path):
    targets = [check_target(str(tmp_path / n), "-o", CSV) for n in ("a.csv", "b.csv")]
    with Outputs() as outputs:
        for t, text in zip(targets, ("1", "2")):
            outputs.add_text(t, text)
    assert [_text(tmp_path / n) for n in ("a.csv", "b.csv")] == ["1", "2"]
    umask = os.umask(0)
    os.umask(umask)
    assert (os.stat(tmp_path / "a.csv").st_mode & 0o777) == 0o666 & ~umask


@pytest.mark.parametrize("make, words", [
    (lambda p: os.mkfifo(p), "FIFO"),
    (lambda p: p.mkdir(), "directory"),
    (lambda p: os.symlink("/dev/null", p), "character device"),
    (lambda p: os.symlink(p.parent / "missing" / "x.csv", p), "does not exist"),
])
def test_special_targets_are_refused_and_kept(tmp_path, make, words):
    target = tmp_path / "out.csv"
    make(target)
    kind = os.lstat(target).st_mode
    for attempt in (lambda: check_target(str(target), "--output", CSV),
                    lambda: write_text("x", target),
                    lambda: replace_atomically(target, lambda tmp: open(tmp, "w").close())):
        with pytest.raises(AppellError, match=words):
            attempt()
    assert os.lstat(target).st_mode == kind


def test_a_link_to_a_regular_file_is_followed_and_kept(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    assert resolve_target(link) == real
    write_text("new", link)
    assert link.is_symlink() and _text(real) == "new"


def test_a_missing_directory_and_a_bad_extension_are_named(tmp_path):
    with pytest.raises(AppellError, match="--plot .*does not exist"):
        check_target(str(tmp_path / "no" / "p.png"), "--plot", (".png",))
    with pytest.raises(AppellError, match=r"--plot .*unknown extension '\.jpg'; use \.png"):
        check_target(str(tmp_path / "p.jpg"), "--plot", (".png",))
    with pytest.raises(AppellError, match="standard output"):
        check_target("-", "--plot", (".png",))
    assert check_target(None, "--plot", (".png",)) is None


def test_a_plot_that_fails_leaves_the_csv_alone(tmp_path, monkeypatch, capsys):
    """The README's promise: a failed run, even one failing at its last output, clobbers
    no existing file."""
    import appell.plotting

    def failing_plot(*args, **kwargs):
        raise AppellError("drawing failed")
    monkeypatch.setattr(appell.plotting, "plot_motion", failing_plot)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "run.csv").write_text("earlier run")
    status = main(["simulate", "--torques", "0.05,0.02", "--duration", "0.2", "-o", "run.csv",
                   "--contacts", "contacts.csv", "--plot", "run.png"])
    assert status == 2 and "drawing failed" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
    assert _text(tmp_path / "run.csv") == "earlier run"


def test_output_dash_is_standard_output_and_the_report_goes_to_stderr(tmp_path, monkeypatch):
    buffer = io.BytesIO()
    stdout = io.TextIOWrapper(buffer, encoding="utf-8")
    monkeypatch.setattr(sys, "stdout", stdout)
    err = io.StringIO()
    monkeypatch.setattr(sys, "stderr", err)
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", "--torques", "0.05,0.02", "--duration", "0.1", "-o", "-"]) == 0
    stdout.flush()
    lines = buffer.getvalue().decode().splitlines()
    assert lines[0] == "t,x_A,y_A,beta,alpha1,alpha2,alpha1_dot,alpha2_dot,M1,M2"
    assert len(lines) == 1 + 11 and all(len(r.split(",")) == 10 for r in lines)   # header, 11 samples
    assert "final pose" in err.getvalue() and "wrote standard output" in err.getvalue()
    assert list(tmp_path.iterdir()) == []
