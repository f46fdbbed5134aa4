"""The compile cache holds code this process runs: private, checked before every load.

A library is loaded only if its bytes and its source hash match the sidecar appell wrote
with it; anything else is rebuilt, never loaded.  A directory that others can write to
(or that belongs to someone else) is refused.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import shlex
import shutil
import signal
import stat
import subprocess
import warnings

import numpy as np
import pytest

import appell
from appell.numeric import CacheWarning, CompilerWarning, c_emitter, compile_model, compiled
from appell.numeric import cache as compile_cache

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
    source = c_emitter.c_source(model)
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
    before = compile_cache.compiler_invocations
    with pytest.warns(CacheWarning, match="does not match the checksums"):
        cm = compile_model(model, backend="c", cache_dir=cache)
    assert compile_cache.compiler_invocations > before          # built again ...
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
    with pytest.warns(CacheWarning, match="does not match the checksums"):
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
    before = compile_cache.compiler_invocations
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cm = compile_model(model, backend="c", cache_dir=cache)
    said = [str(w.message) for w in caught if w.category is CacheWarning]
    assert said == ([] if damage == "missing" else [f"appell.numeric: the cached library {lib} "
                    "does not match the checksums written with it; building it again"])
    assert compile_cache.compiler_invocations > before
    assert sidecar.read_text() == text                    # written again, as it should be
    assert np.all(np.isfinite(udot(cm)))


@requires_cc
def test_a_library_that_is_a_symlink_is_not_followed(built, model, tmp_path):
    cache, lib = built
    elsewhere = tmp_path / "elsewhere.so"
    shutil.copy(lib, elsewhere)
    lib.unlink()
    lib.symlink_to(elsewhere)
    before = compile_cache.compiler_invocations
    with pytest.warns(CacheWarning, match="is a symbolic link, not a file appell wrote"):
        compile_model(model, backend="c", cache_dir=cache)
    assert compile_cache.compiler_invocations > before
    assert not lib.is_symlink() and lib.is_file()
    assert elsewhere.read_bytes() != b"" and not elsewhere.is_symlink()    # the target kept


@requires_cc
def test_a_library_others_can_write_is_rebuilt(built, model):
    cache, lib = built
    os.chmod(lib, 0o722)
    before = compile_cache.compiler_invocations
    with pytest.warns(CacheWarning, match=r"is writable by group or others \(mode 0722\)"):
        compile_model(model, backend="c", cache_dir=cache)
    assert compile_cache.compiler_invocations > before and mode(lib) == 0o700


@requires_cc
def test_a_verified_library_loads_without_the_compiler(built, model, monkeypatch):
    cache, lib = built

    def no_compiler(cmd):
        raise AssertionError("the compiler ran for a cached, verified library")
    monkeypatch.setattr(compile_cache, "_run_compiler", no_compiler)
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


# ----------------------------------------------------------------------------
# Entries that are not small regular files, and the compiler's argv


@contextlib.contextmanager
def alarm(seconds: int = 60):
    """Fail instead of hanging: a blocking open() or read() is interrupted by SIGALRM."""
    def expired(signum, frame):
        raise AssertionError(f"blocked for {seconds} s (a FIFO opened, a device read?)")
    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


@requires_cc
def test_a_sidecar_linked_to_dev_zero_is_a_miss_not_read(built, model, monkeypatch):
    cache, lib = built
    sidecar = lib.with_name(lib.name + ".sha256")
    text = sidecar.read_text()
    sidecar.unlink()
    sidecar.symlink_to("/dev/zero")
    read = []
    real_read = os.read
    monkeypatch.setattr(compile_cache.os, "read",
                        lambda fd, n: read.append(n) or real_read(fd, n))
    before = compile_cache.compiler_invocations
    with alarm(), pytest.warns(CacheWarning, match="sha256 is a symbolic link.*building it "
                               "again"):
        cm = compile_model(model, backend="c", cache_dir=cache)
    assert compile_cache.compiler_invocations > before
    assert not sidecar.is_symlink() and sidecar.read_text() == text   # the link replaced
    assert sum(read) <= compile_cache.MAX_LIBRARY + compile_cache.MAX_SIDECAR + 2
    assert cm.backend == "c" and np.all(np.isfinite(udot(cm)))


@requires_cc
def test_a_huge_sidecar_is_not_read(built, model, monkeypatch):
    """A sparse file of 64 GiB: only its size is looked at."""
    cache, lib = built
    sidecar = lib.with_name(lib.name + ".sha256")
    try:
        os.truncate(sidecar, 64 << 30)
    except OSError as e:
        pytest.skip(f"no sparse file here ({e})")
    before = compile_cache.compiler_invocations
    with alarm(), pytest.warns(CacheWarning, match=r"has 68719476736 bytes, more than a cache "
                               r"file can \(4096\)"):
        compile_model(model, backend="c", cache_dir=cache)
    assert compile_cache.compiler_invocations > before
    assert sidecar.stat().st_size < compile_cache.MAX_SIDECAR


@pytest.mark.parametrize("entry", ["library", "sidecar", "source"])
@requires_cc
def test_a_fifo_in_the_cache_is_refused_never_opened_or_replaced(built, model, monkeypatch,
                                                                  entry):
    cache, lib = built
    path = {"library": lib, "sidecar": lib.with_name(lib.name + ".sha256"),
            "source": lib.with_suffix(".c")}[entry]
    path.unlink()
    os.mkfifo(path, 0o600)
    before = compile_cache.compiler_invocations
    with alarm():                   # by construction no open(); the alarm guards a hang
        with pytest.raises(appell.AppellError, match=f"{path.name} is a FIFO, not a regular "
                           "file; appell neither reads nor replaces it"):
            compile_model(model, backend="c", cache_dir=cache)
        monkeypatch.setattr(compiled, "_warned", set())
        with pytest.warns(CompilerWarning, match="is a FIFO.*falling back"):
            cm = compile_model(model, cache_dir=cache)
    assert cm.backend == "numpy"
    assert stat.S_ISFIFO(os.lstat(path).st_mode)                # still there, untouched
    assert compile_cache.compiler_invocations == before


@requires_cc
def test_a_library_that_verifies_but_does_not_load_is_rebuilt(built, model):
    """Corrupt bytes with a sidecar that matches them: dlopen fails, a miss with a warning."""
    cache, lib = built
    garbage = b"\x7fELF" + bytes(range(256)) * 64
    lib.write_bytes(garbage)
    source = c_emitter.c_source(model)
    lib.with_name(lib.name + ".sha256").write_text(
        f"appell-cache 1\nsource {hashlib.sha256(source.encode()).hexdigest()}\n"
        f"library {hashlib.sha256(garbage).hexdigest()}\n")
    before = compile_cache.compiler_invocations
    with pytest.warns(CacheWarning, match="cannot be loaded.*building it again"):
        cm = compile_model(model, backend="c", cache_dir=cache)
    assert compile_cache.compiler_invocations > before and lib.read_bytes() != garbage
    assert cm.backend == "c" and np.all(np.isfinite(udot(cm)))


@requires_cc
def test_a_library_without_appells_functions_is_rebuilt(built, model, tmp_path):
    """A real shared library with a matching sidecar but none of the generated functions
    (what a compiler that never saw the source makes): a miss, not an AttributeError."""
    cache, lib = built
    empty = tmp_path / "empty.c"
    empty.write_text("int appell_unrelated(void) { return 1; }\n")
    subprocess.run([*_cc, "-shared", "-fPIC", "-o", str(lib), str(empty)], check=True)
    os.chmod(lib, 0o700)
    source = c_emitter.c_source(model)
    lib.with_name(lib.name + ".sha256").write_text(
        f"appell-cache 1\nsource {hashlib.sha256(source.encode()).hexdigest()}\n"
        f"library {sha256(lib)}\n")
    with pytest.warns(CacheWarning, match="cannot be loaded.*undefined symbol"):
        cm = compile_model(model, backend="c", cache_dir=cache)
    assert cm.backend == "c" and np.all(np.isfinite(udot(cm)))


@requires_cc
def test_a_dash_cache_directory_reaches_the_compiler_as_absolute_paths(model, tmp_path,
                                                                        monkeypatch):
    """APPELL_CACHE_DIR=-Bx would be gcc's -B option (where it finds its own programs)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("APPELL_CACHE_DIR", "-Bx")
    argvs = []
    real = compile_cache._run_compiler
    monkeypatch.setattr(compile_cache, "_run_compiler", lambda cmd: argvs.append(cmd) or real(cmd))
    cm = compile_model(model, backend="c")
    assert argvs
    own = {*compile_cache.CFLAGS, *compile_cache.OPENMP, *compile_cache.LIBS, "-o"}
    for cmd in argvs:
        words = cmd[len(_cc):]
        paths = [w for w in words if w not in own]
        assert len(paths) == 2 and all(os.path.isabs(p) for p in paths), cmd
        assert words[words.index("-o") + 1] in paths
    assert cm.library_path.parent == tmp_path / "-Bx"
    assert cm.backend == "c" and np.all(np.isfinite(udot(cm)))


def test_the_cache_directory_is_absolute(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("APPELL_CACHE_DIR", "-Bx")
    assert compile_cache.cache_directory() == tmp_path / "-Bx"
    assert compile_cache.cache_directory("rel/../-o") == tmp_path / "-o"
    monkeypatch.delenv("APPELL_CACHE_DIR")
    assert compile_cache.cache_directory().is_absolute()


# ----------------------------------------------------------------------------
# Two processes, one cache

def _race(cache, rounds: int) -> list[str]:
    """One thread renames pairs of two different contents into place while this one
    reads them: the misses the reader saw (each pair appears whole, so none)."""
    import threading
    path = compile_cache.private_directory(cache) / "appell_race.model.json"
    compile_cache.write_entry(path, b"a" * 4000)
    done, misses = threading.Event(), []

    def write():
        for k in range(rounds):
            compile_cache.write_entry(path, (b"a" if k % 2 else b"b") * (4000 + k % 7))
        done.set()

    writer = threading.Thread(target=write)
    writer.start()
    while not done.is_set():
        try:
            data = compile_cache.read_entry(path, 1 << 20)
            assert set(data) <= {ord("a"), ord("b")} and len(set(data)) == 1
        except compile_cache.CacheMiss as miss:
            misses.append(str(miss))
    writer.join()
    return misses


def test_an_entry_rewritten_beside_a_reader_is_never_read_against_the_other_sidecar(
        tmp_path, monkeypatch):
    """Two commands (or a suite's workers) store the same model with different timings:
    a reader between one's two renames must not see its entry with the other's sidecar.
    Without the lock, the same race shows mismatches (the check that this test can fail)."""
    monkeypatch.setattr(compile_cache.os, "replace", _slow_replace(os.replace))
    assert _race(tmp_path / "locked", 400) == []
    monkeypatch.setattr(compile_cache, "fcntl", None)
    assert any("does not match the checksum" in m for m in _race(tmp_path / "unlocked", 400))


def _slow_replace(replace):
    """os.replace that yields to other threads after a rename: the window between the
    two renames of a pair, widened so the unlocked race shows on any machine."""
    import time

    def slow(src, dst):
        replace(src, dst)
        time.sleep(0.0005)
    return slow


@pytest.mark.parametrize("kind", ["fifo", "symlink", "directory"])
def test_a_lock_file_that_is_not_a_regular_file_is_refused(tmp_path, kind):
    cache = compile_cache.private_directory(tmp_path / "cache")
    lock = cache / compile_cache.LOCK_NAME
    {"fifo": lambda: os.mkfifo(lock, 0o600),
     "symlink": lambda: os.symlink(tmp_path / "elsewhere", lock),
     "directory": lambda: lock.mkdir()}[kind]()
    with alarm(), pytest.raises(compile_cache.NoCompiler, match="appell.lock"):
        compile_cache.write_entry(cache / "appell_x.model.json", b"x")
    assert not (tmp_path / "elsewhere").exists()
    assert not (cache / "appell_x.model.json").exists()
