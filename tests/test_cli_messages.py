"""What a newcomer's first mistakes are told: in words, naming the way out."""
from __future__ import annotations

from test_cli import appell, assert_clean_error


def test_an_unknown_map_lists_the_shipped_ones(tmp_path):
    assert_clean_error(appell("emulate", "--map", "nosuch", "--duration", "1", "--port", "0",
                              cwd=tmp_path), "--map nosuch", "corridor", "office", "obstacles")


def test_facing_on_a_differential_drive_needs_a_holonomic_base(tmp_path):
    for command in ("track", "inverse"):
        assert_clean_error(appell(command, "amigobot", "--facing", "0.5", cwd=tmp_path),
                           "--facing needs a holonomic base", "amigobot")
    ok = appell("inverse", "mecanum4", "--trajectory", "circle", "--facing", "0.5",
                "--duration", "2", cwd=tmp_path)
    assert ok.returncode == 0, ok.stderr


def test_aria_params_says_what_it_wrote(tmp_path):
    # the emulator's model derived and compiled first, into the session's cache: its start
    # is then a warm one, well within --duration and the stop's grace however loaded the
    # machine (the suite's cache starts empty, as the user's does not)
    import appell as api
    from appell.numeric import compile_model
    from appell.robots.spec import with_payload
    compile_model(api.derive(with_payload(api.load_robot("mecanum4"))))
    out = appell("emulate", "mecanum4", "--aria-params", "mecanum4.p", "--duration", "0.5",
                 "--port", "0", cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    assert "wrote mecanum4.p, ARIA's parameter file for subtype mecanum4" in out.stderr
    assert out.stdout.startswith("appell emulate: mecanum4 x 1 listening")   # ready first
    assert (tmp_path / "mecanum4.p").read_text().strip()
