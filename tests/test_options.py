"""appell.options: numbers from the command line, checked at the edge."""
from __future__ import annotations

import argparse

import pytest

from appell import options
from appell.errors import AppellError


@pytest.mark.parametrize("parse, good, bad", [
    (options.finite, ["0", "-1.5", "1e300", " 2 "], ["nan", "inf", "-inf", "1e999", "x", "",
                                                     "1" * 80, "1_0", "\uff11", "0x10"]),
    (options.positive_at_most(100, "m/s"), ["100", "1e-3"], ["100.1", "1e300", "0"]),
    (options.positive, ["1e-300", "2"], ["0", "-0", "-1", "nan", "inf"]),
    (options.nonnegative, ["0", "3"], ["-1e-300", "nan"]),
    (options.fraction, ["0", "0.999"], ["1", "-0.1", "nan"]),
    (options.integer(1, 10), ["1", "10"], ["0", "11", "1.5", "1e3", "nan", "9" * 100, "1_0",
                                           "\uff11"]),
])
def test_option_types_accept_and_refuse(parse, good, bad):
    for text in good:
        parse(text)
    for text in bad:
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)


def test_number_lists_name_the_entry():
    assert options.number_list("0.5, -1", "--torques", 2) == [0.5, -1.0]
    with pytest.raises(AppellError, match="--torques: M2: must be a finite number"):
        options.number_list("0,nan", "--torques", 2, names=["M1", "M2"])
    with pytest.raises(AppellError, match=r"expected 2 values \(M1, M2\), got 3"):
        options.number_list("1,2,3", "--torques", 2, names=["M1", "M2"])
    with pytest.raises(AppellError, match="out of range"):
        options.number_list("1,-2", "--kp-grid", check=lambda v: v > 0)
    with pytest.raises(AppellError, match="more than 1000 values"):
        options.number_list(",".join(["1"] * 1001), "--kp-grid")


def test_whole_steps():
    assert options.whole_steps(10, 0.01, "--duration", "--dt") == 1000
    assert options.whole_steps(0.3, 0.1, "--duration", "--dt") == 3     # 0.3 / 0.1 = 2.9999...
    with pytest.raises(AppellError, match="--dt 20 is longer than --duration 10"):
        options.whole_steps(10, 20, "--duration", "--dt")
    with pytest.raises(AppellError, match=r"not a whole number .* use for instance --dt (\S+)") as e:
        options.whole_steps(10, 0.003, "--duration", "--dt")
    suggested = float(str(e.value).rsplit(" ", 1)[1])
    assert options.whole_steps(10, suggested, "--duration", "--dt") == 3333   # the advice works


def test_memory_and_samples_are_bounded():
    options.check_memory(options.MEMORY_LIMIT, "a run", "")
    with pytest.raises(AppellError, match=r"about 8 GiB .* lower --batch"):
        options.check_memory(8 * 2**30, "--batch 1", "lower --batch")
    with pytest.raises(AppellError, match="samples"):
        options.check_samples(options.MAX_SAMPLES + 1, "--duration", "raise --dt")
