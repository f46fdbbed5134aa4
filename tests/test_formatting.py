"""Zero printed as zero: float noise does not reach the reports."""
from appell.formatting import number

from test_cli import appell


def test_noise_is_zero_and_real_small_numbers_are_not():
    assert number(-2.44929e-16) == "0" and number(2.84e-14, 7.5) == "0"
    assert number(0.0) == "0" and number(-0.0) == "0"
    assert number(3.2e-7) == "3.2e-07"               # a small length that is not noise
    assert number(1e-14, 1e-12) == "1e-14"            # small beside a small scale: kept
    assert number(1.234567, digits=3) == "1.23"


def test_a_full_circle_ends_at_zero_not_at_noise(tmp_path):
    """The circle's end, its side force and a lossless robot: 0, not 1e-16."""
    out = appell("inverse", "amigobot", "--trajectory", "circle", "--duration", "15.7",
                 cwd=tmp_path).stdout
    assert "e-1" not in out.split("Contact forces")[0], out
    out = appell("simulate", "amigobot", "--torques", "0.02,0.02", "--duration", "1",
                 cwd=tmp_path).stdout
    assert "y_A = 0," in out and "beta = 0 " in out and "T0 = 0 N" in out, out
