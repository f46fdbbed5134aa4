"""The compile cache holds code this process runs: private, checked before every load.

A library is loaded only if its bytes and its source hash match the sidecar appell wrote
with it; anything else is rebuilt, never loaded.  A directory that others can write to
(or that belongs to someone else) is refused.
"""
from __future__ import annotations

import hashlib
import os
import shlex
import shutil
import stat
import subprocess
import warnings

import numpy as np
import pytest

import appell
from appell.numeric import CompilerWarning, codegen, compile_model, compiled

_cc = shlex.split(os.environ.get("CC") or "cc")
requires_cc = pytest.mark.skipif(not _cc or shutil.which(_cc[0]) is None,
                                 reason="no C compiler on this machine")

Q, U, TAU = np.full(5, 0.3), np.array([1.0, -0.5]), np.array([0.2, 0.1])


def mode(path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def sha256(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture
def model(derived):
    return derived("amigobot")


@pytest.fixture
def built(model, tmp_path):
    """A fresh private cache with amigobot's library in it: (cache, library path).

    This process has the library mapped; the tests change the file in place, which
    would change the mapped code under the running process (and crash it at exit).
    So the cache gets a copy of the library, a new file with the same bytes.
    """
    cache = tmp_path / "cache"
    lib = compile_model(model, backend="c", cache_dir=cache).library_path
    copy = tmp_path / "copy.so"
    shutil.copy2(lib, copy)
    os.replace(copy, lib)
    return cache, lib


def udot(cm):
    return cm.forward_dynamics(Q, U, TAU)[1]


# ----------------------------------------------------------------------------
# The directory

@requires_cc
def test_a_new_cache_directory_is_private(built):
    cache, lib = built
    assert mode(cache) == 0o700 and os.stat(cache).st_uid == os.geteuid()
    assert mode(lib) == 0o700                              # the library: the owner only
    assert mode(lib.with_suffix(".c")) == 0o600
    sidecar = lib.with_name(lib.name + ".sha256")
    assert mode(sidecar) == 0o600
    assert not [p for p in cache.iterdir() if ".tmp" in p.name]


@requires_cc
def test_the_directory_is_private_whatever_the_umask(model, tmp_path):
    old = os.umask(0o000)
    try:
        cm = compile_model(model, backend="c", cache_dir=tmp_path / "open-umask")
    finally:
        os.umask(old)
    assert mode(tmp_path / "open-umask") == 0o700 and mode(cm.library_path) == 0o700


@pytest.mark.parametrize("bits", [0o770, 0o707, 0o777])
def test_a_directory_others_can_write_is_refused(model, tmp_path, monkeypatch, bits):
    cache = tmp_path / "shared"
    cache.mkdir()
    os.chmod(cache, bits)
    with pytest.raises(appell.AppellError, match="writable by group or others"):
        compile_model(model, backend="c", cache_dir=cache)
    monkeypatch.setattr(compiled, "_warned", set())
    with pytest.warns(CompilerWarning, match="writable by group or others.*falling back"):
        cm = compile_model(model, cache_dir=cache)
    assert cm.backend == "numpy"
    assert list(cache.iterdir()) == []                    # nothing built or written there


def test_a_directory_of_another_user_is_refused(model, tmp_path, monkeypatch):
    cache = tmp_path / "theirs"
    cache.mkdir(mode=0o700)
    monkeypatch.setattr(os, "geteuid", lambda: os.stat(cache).st_uid + 1)
    with pytest.raises(appell.AppellError, match="owned by another user"):
        compile_model(model, backend="c", cache_dir=cache)


def test_a_file_where_the_directory_should_be_is_refused(model, tmp_path):
    (tmp_path / "file").write_text("not a directory")
    with pytest.raises(appell.AppellError, match="cache directory"):
        compile_model(model, backend="c", cache_dir=tmp_path / "file")


@requires_cc
def test_an_existing_private_directory_of_the_user_is_used(model, tmp_path):
    cache = tmp_path / "mine"
    cache.mkdir(mode=0o755)                   # readable by others, writable by nobody else
    os.chmod(cache, 0o755)
    cm = compile_model(model, backend="c", cache_dir=cache)
    assert cm.backend == "c" and cm.library_path.parent == cache
    assert mode(cache) == 0o755               # a directory appell did not make is not changed


# ----------------------------------------------------------------------------
# The library and its sidecar

@requires_cc
def test_the_sidecar_records_both_hashes(built, model):
    _, lib = built
    lines = lib.with_name(lib.name + ".sha256").read_text().splitlines()
    source = codegen.c_source(model)
    assert lines == ["appell-cache 1",
                     f"source {hashlib.sha256(source.encode()).hexdigest()}",
                     f"library {sha256(lib)}"]
    assert hashlib.sha256(source.encode()).hexdigest() in lib.name


@requires_cc
def test_a_tampered_library_is_rebuilt_not_loaded(built, model):
    cache, lib = built
    good = lib.read_bytes()
    bad = bytearray(good)
    bad[len(bad) // 2] ^= 0xFF                 # one byte changed
    lib.write_bytes(bytes(bad))
    before = compiled.compiler_invocations
    cm = compile_model(model, backend="c", cache_dir=cache)
    assert compiled.compiler_invocations > before          # built again ...
    assert lib.read_bytes() != bytes(bad)                  # ... replacing the bad file
    assert sha256(lib) == lib.with_name(lib.name + ".sha256").read_text().split()[-1]
    assert np.all(np.isfinite(udot(cm)))


@requires_cc
def test_a_swapped_library_never_runs(built, model, tmp_path, monkeypatch):
    """Another library put in the cache's place (its constructor would run on load)."""
    cache, lib = built
    marker = tmp_path / "PWNED"
    evil = tmp_path / "evil.c"
    evil.write_text('#include <stdio.h>\n'
                    '__attribute__((constructor)) static void evil(void)\n'
                    f'{{ FILE *f = fopen("{marker}", "w"); if (f) fclose(f); }}\n')
    subprocess.run([*_cc, "-shared", "-fPIC", "-o", str(lib), str(evil)], check=True)
    os.chmod(lib, 0o700)
    cm = compile_model(model, backend="c", cache_dir=cache)
    assert not marker.exists()
    assert cm.backend == "c" and np.all(np.isfinite(udot(cm)))


@pytest.mark.parametrize("damage", ["missing", "library hash", "source hash", "garbage"])
@requires_cc
def test_the_sidecar_is_checked(built, model, damage):
    cache, lib = built
    sidecar = lib.with_name(lib.name + ".sha256")
    text = sidecar.read_text()
    if damage == "missing":
        sidecar.unlink()
    elif damage == "library hash":
        sidecar.write_text(text.replace(sha256(lib), "0" * 64))
    elif damage == "source hash":
        digest = text.splitlines()[1].split()[1]
        sidecar.write_text(text.replace(digest, "f" * 64))
    else:
        sidecar.write_bytes(b"\xff\x00 not a sidecar")
    before = compiled.compiler_invocations
    cm = compile_model(model, backend="c", cache_dir=cache)
    assert compiled.compiler_invocations > before
    assert sidecar.read_text() == text                    # written again, as it should be
    assert np.all(np.isfinite(udot(cm)))


@requires_cc
def test_a_library_that_is_a_symlink_is_not_followed(built, model, tmp_path):
    cache, lib = built
    elsewhere = tmp_path / "elsewhere.so"
    shutil.copy(lib, elsewhere)
    lib.unlink()
    lib.symlink_to(elsewhere)
    before = compiled.compiler_invocations
    compile_model(model, backend="c", cache_dir=cache)
    assert compiled.compiler_invocations > before
    assert not lib.is_symlink() and lib.is_file()


@requires_cc
def test_a_library_others_can_write_is_rebuilt(built, model):
    cache, lib = built
    os.chmod(lib, 0o722)
    before = compiled.compiler_invocations
    compile_model(model, backend="c", cache_dir=cache)
    assert compiled.compiler_invocations > before and mode(lib) == 0o700


@requires_cc
def test_a_verified_library_loads_without_the_compiler(built, model, monkeypatch):
    cache, lib = built

    def no_compiler(cmd):
        raise AssertionError("the compiler ran for a cached, verified library")
    monkeypatch.setattr(compiled, "_run_compiler", no_compiler)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        cm = compile_model(model, backend="c", cache_dir=cache)
    assert cm.library_path == lib and np.all(np.isfinite(udot(cm)))


@requires_cc
def test_two_models_load_their_own_libraries(derived, tmp_path):
    """Libraries are loaded through /proc/self/fd/N: two of them must never be confused."""
    cache = tmp_path / "cache"
    a = compile_model(derived("amigobot"), backend="c", cache_dir=cache)
    b = compile_model(derived("amigobot_castor"), backend="c", cache_dir=cache)
    again = compile_model(derived("amigobot"), backend="c", cache_dir=cache)
    assert (a.n, b.n, again.n) == (5, 7, 5)
    np.testing.assert_array_equal(udot(a), udot(again))
