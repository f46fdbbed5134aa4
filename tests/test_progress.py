"""Stage lines: on standard error only, whole even when broken, silent when quiet."""
import re

import pytest

from appell import progress


@pytest.fixture(autouse=True)
def loud():
    was = progress.quiet()
    progress.set_quiet(False)
    yield
    progress.set_quiet(was)


def test_a_stage_writes_one_line_with_its_time_on_stderr(capsys):
    with progress.stage("deriving amigobot"):
        pass
    out, err = capsys.readouterr()
    assert out == ""
    assert re.fullmatch(r"appell: deriving amigobot… \d+\.\d s\n", err), err


def test_an_outcome_replaces_the_time(capsys):
    with progress.stage("compiling") as s:
        s.outcome = "cached"
    assert capsys.readouterr().err == "appell: compiling… cached\n"


def test_a_nested_stage_leaves_both_lines_whole(capsys):
    with progress.stage("outer") as outer:
        outer.outcome = "done"
        with progress.stage("inner") as inner:
            inner.outcome = "ok"
    assert capsys.readouterr().err.splitlines() == [
        "appell: outer…", "appell: inner… ok", "appell: outer… done"]


def test_a_warning_breaks_the_line_and_the_stage_writes_it_again(capsys):
    with progress.stage("verifying") as s:
        s.outcome = "ok"
        progress.break_line()
        print("appell: warning: something", file=__import__("sys").stderr)
    assert capsys.readouterr().err.splitlines() == [
        "appell: verifying…", "appell: warning: something", "appell: verifying… ok"]


def test_a_stage_that_raises_says_failed(capsys):
    with pytest.raises(ValueError):
        with progress.stage("deriving x"):
            raise ValueError
    assert capsys.readouterr().err == "appell: deriving x… failed\n"


def test_quiet_silences_stages_and_bars(capsys):
    progress.set_quiet(True)
    with progress.stage("a"):
        with progress.bar("b", 10) as b:
            for _ in range(10):
                b.advance()
    assert capsys.readouterr() == ("", "")


def test_a_bar_off_a_terminal_is_one_stage_line(capsys):
    with progress.bar("simulating", 1000) as b:
        for _ in range(1000):
            b.advance()
        assert b.done == 1000
    assert re.fullmatch(r"appell: simulating… \d+\.\d s\n", capsys.readouterr().err)


class _Terminal:
    def __init__(self):
        self.text = ""

    def write(self, s):
        self.text += s

    def flush(self):
        pass

    def isatty(self):
        return True


def test_a_bar_on_a_terminal_redraws_only_when_it_moves(monkeypatch):
    term = _Terminal()
    monkeypatch.setattr(progress.sys, "stderr", term)
    with progress.bar("simulating", 3000) as b:
        for _ in range(3000):
            b.advance()
    draws = term.text.count("\r") - 1                  # the last \r rewrites the stage line
    assert draws == progress.Bar.WIDTH + 1             # 0 filled, then each of 30 cells
    assert "[" + "#" * progress.Bar.WIDTH + "] 100%" in term.text
    assert re.search(r"\r\x1b\[Kappell: simulating… \d+\.\d s\n$", term.text)


def test_a_bar_reaches_a_fraction_and_never_goes_back(capsys):
    with progress.bar("simulating 2 s", 1000) as b:
        b.reach(0.25)
        assert b.done == 250
        b.reach(0.1)                    # an integrator's rejected step: earlier time
        assert b.done == 250
        b.reach(7.0)                    # past the end (the last step overshoots)
        assert b.done == 1000
    assert re.fullmatch(r"appell: simulating 2 s… \d+\.\d s\n", capsys.readouterr().err)
