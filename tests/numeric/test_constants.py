"""Every constant and function a robot file can write compiles in C, with the NumPy values.

Strict C99 (``-std=c99``) has no ``M_PI``: a slope of ``pi/16`` once made generated C that
did not compile, and the model fell back to the generated Python.  The samples below
cover the robot-file grammar (:mod:`appell.robots.expressions`) name by name; a name
added to the grammar fails :func:`test_the_samples_cover_the_grammar` until it has one.
"""
from __future__ import annotations

import math
import os
import shlex
import shutil
import subprocess
import warnings

import numpy as np
import pytest

import appell
from appell.numeric import CacheWarning, CompilerWarning, c_emitter, compile_model
from appell.robots.data import __path__ as ROBOT_DATA
from appell.robots.expressions import RESERVED_NAMES, parse_expression

_cc = shlex.split(os.environ.get("CC") or "cc")
requires_cc = pytest.mark.skipif(not _cc or shutil.which(_cc[0]) is None,
                                 reason="no C compiler on this machine")

#: One slope (rad, below the 80 degree limit) per name of the grammar.
SAMPLES = {
    "pi": "pi/16", "sqrt": "sqrt(2)/20", "sin": "sin(1)/10", "cos": "cos(1)/10",
    "tan": "tan(1)/10", "atan": "atan(1)/4", "exp": "exp(1)/30", "atan2": "atan2(1, 2)/5",
    "Rational": "Rational(1, 7)*pi",
}
#: Values SymPy gives a C macro of its own (M_PI_4, M_SQRT1_2, M_2_SQRTPI, ...): none
#: of them is in strict C99 either.
MACRO_CONSTANTS = ["pi", "exp(1)", "pi/2", "pi/4", "1/pi", "2/pi", "2/sqrt(pi)", "sqrt(2)",
                   "sqrt(2)/2", "1/sqrt(2)", "atan(1)", "atan2(1, 1)", "-pi", "sqrt(pi)",
                   "exp(2)", "pi**2", "Rational(1, 3)*pi"]


def test_the_samples_cover_the_grammar():
    assert set(SAMPLES) == set(RESERVED_NAMES)
    for name, text in SAMPLES.items():
        assert name in text
        assert 0 < float(parse_expression(text, {})) < math.radians(80)


@requires_cc
def test_every_constant_prints_as_strict_c99(tmp_path):
    """All of them in one C file compiled -std=c99 -pedantic-errors: each value is the
    double nearest the exact one."""
    texts = [*SAMPLES.values(), *MACRO_CONSTANTS]
    exprs = [parse_expression(t, {}) for t in texts]
    printed = [c_emitter.c_expression(e) for e in exprs]
    assert not [p for p in printed if "M_" in p]
    body = "".join(f"    v[{i}] = {p};\n" for i, p in enumerate(printed))
    program = tmp_path / "constants.c"
    program.write_text("#include <math.h>\n#include <stdio.h>\nint main(void) {\n"
                       f"    double v[{len(printed)}];\n{body}"
                       f"    for (int i = 0; i < {len(printed)}; i++) printf(\"%.17g\\n\", v[i]);\n"
                       "    return 0;\n}\n")
    exe = tmp_path / "constants"
    build = subprocess.run([*_cc, "-std=c99", "-pedantic-errors", "-o", str(exe), str(program),
                            "-lm"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    values = [float(line) for line in
              subprocess.run([str(exe)], capture_output=True, text=True, check=True)
              .stdout.split()]
    exact = [float(e.evalf(30)) for e in exprs]
    np.testing.assert_allclose(values, exact, rtol=1e-15, atol=0)


def robot_with_slope(tmp_path, text: str):
    source = os.path.join(ROBOT_DATA[0], "amigobot.toml")
    path = tmp_path / "sloped.toml"
    with open(source, encoding="utf-8") as f:
        path.write_text(f.read() + f'\n[ground]\nslope = "{text}"\n', encoding="utf-8")
    return appell.derive(appell.load_robot(str(path)))


@requires_cc
@pytest.mark.parametrize("name", sorted(SAMPLES))
def test_a_slope_with_each_grammar_name_compiles_in_c(tmp_path, name):
    model = robot_with_slope(tmp_path, SAMPLES[name])
    source = c_emitter.c_source(model)
    assert "M_" not in source.replace("APPELL_M", "")
    with warnings.catch_warnings():
        warnings.simplefilter("error", CompilerWarning)
        warnings.simplefilter("error", CacheWarning)
        c = compile_model(model, cache_dir=tmp_path / "cache")
    assert c.backend == "c"
    py = compile_model(model, backend="numpy")
    rng = np.random.default_rng(16)
    for _ in range(5):
        q, u, tau = rng.normal(size=c.n), rng.normal(size=c.m), rng.normal(size=len(c.input_names))
        for a, b in zip(c.forward_dynamics(q, u, tau), py.forward_dynamics(q, u, tau)):
            np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.inverse_dynamics_generalized(q, u, tau),
                                   py.inverse_dynamics_generalized(q, u, tau),
                                   rtol=1e-12, atol=1e-12)
