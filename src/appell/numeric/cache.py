"""The compile cache: generated C built once into a private directory, checked before every load.

A library is built with ``cc`` (or ``$CC``) into ``<cache>/appell_<robot>_<sha256>.so``
(``<sha256>`` hashes the C source), beside its source and a sidecar ``<library>.sha256``
recording the SHA-256 of the source and of the library's bytes.  ``<cache>`` is
``cache_dir``, else ``$APPELL_CACHE_DIR``, else ``~/.cache/appell``, made absolute: the
compiler is handed absolute paths only, so no directory name (``-Bx``) can reach its
argument list as an option.

The cache holds code this process will run, so every entry is distrusted:

* the directory must be owned by the user and not writable by group or others, else it
  is refused (:class:`NoCompiler`);
* an entry that is a FIFO, a device, a socket or a directory is refused as well: it is
  never opened (a FIFO would block, a device read without end) and never replaced;
* a library or sidecar that is a symbolic link, larger than a cache file can be, not
  owned by the user, writable by others, or whose bytes do not match the sidecar is a
  miss: the library is built again (replacing the link, never what it points to), with
  a :class:`CacheWarning` saying why;
* a library that verifies but cannot be loaded (not a library, or one without appell's
  functions) is a miss too; one just built that cannot be loaded is refused.

Each file is read through a descriptor opened with ``O_NOFOLLOW | O_NONBLOCK`` after
``lstat`` found a regular file, up to a bound; the very file that was hashed is what
``dlopen`` opens (``/proc/self/fd`` where it exists).

An entry and its sidecar are two files, renamed into place one after the other; two
processes sharing the cache (two commands, a test suite's workers) could otherwise read
one's entry with the other's sidecar, a mismatch that is no tampering.  A lock on the
directory's ``appell.lock`` (``flock``: shared to read a pair, exclusive to rename one
into place) makes each pair appear at once.  Where ``flock`` does not exist, no lock.

The same directory and the same checks hold other entries (derived models, generated
sources: :mod:`appell.symbolic.model_cache`) through :func:`read_entry` and
:func:`write_entry`: bytes beside a sidecar of their SHA-256, a miss unless they match.
"""
from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shlex
import shutil
import stat
import subprocess
import sys
import warnings
from pathlib import Path

from ..progress import stage

try:
    import fcntl
except ImportError:                 # no flock (Windows): pairs are not locked
    fcntl = None

__all__ = ["CacheMiss", "CacheWarning", "NoCompiler", "cache_directory", "load_library",
           "private_directory", "read_entry", "write_entry"]

CFLAGS = ("-O2", "-shared", "-fPIC", "-std=c99")
OPENMP = ("-fopenmp",)     # tried first: rk4_batch then uses every core (OMP_NUM_THREADS)
LIBS = ("-lm",)
SUFFIX = ".dll" if sys.platform == "win32" else (".dylib" if sys.platform == "darwin" else ".so")
MAX_SIDECAR = 4096                  # bytes; appell writes about 160
MAX_LIBRARY = 512 * 1024 * 1024     # bytes; the largest generated model is far below
_READ = 1 << 20
LOCK_NAME = "appell.lock"

compiler_invocations = 0        # how many times this process ran the C compiler
_loaded: dict = {}              # (st_dev, st_ino) -> library loaded through /proc/self/fd
_OPEN_FLAGS = (os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0)
               | getattr(os, "O_CLOEXEC", 0))
_SPECIAL = ((stat.S_ISFIFO, "FIFO"), (stat.S_ISCHR, "character device"),
            (stat.S_ISBLK, "block device"), (stat.S_ISSOCK, "socket"),
            (stat.S_ISDIR, "directory"))


class NoCompiler(Exception):
    """The C backend cannot be had; the message says why."""


class CacheWarning(RuntimeWarning):
    """A cache entry (a library, a model, a source) was not used as it stood (the message
    says why): it is built, derived or generated again."""


class CacheMiss(Exception):
    """A cache entry that is not used; the message says why (empty: it is absent)."""


def cache_directory(cache_dir=None) -> Path:
    """Where compiled libraries live, as an absolute path: ``cache_dir``,
    ``$APPELL_CACHE_DIR`` or ``~/.cache/appell``."""
    if cache_dir is None:
        env = os.environ.get("APPELL_CACHE_DIR")
        cache_dir = env if env else Path.home() / ".cache" / "appell"
    return Path(os.path.abspath(os.fspath(cache_dir)))


def library_path(source: str, name: str, cache_dir=None) -> Path:
    """The cache's file for the library of C ``source`` of the model ``name``."""
    slug = re.sub(r"[^A-Za-z0-9_]+", "_", name)[:40] or "model"
    return cache_directory(cache_dir) / f"appell_{slug}_{_sha256(source.encode())}{SUFFIX}"


def load_library(ffi, source: str, name: str, cache_dir=None):
    """(lib, path): the library of C ``source`` loaded with ``ffi`` (every function its
    ``cdef`` declares found), from the cache, or built there first.

    Raises :class:`NoCompiler` when it can be neither loaded nor built.
    """
    path = library_path(source, name, cache_dir)
    _private_directory(path.parent)
    for entry in _entries(path):
        _refuse_special(entry)
    with stage(f"compiling {name}") as shown:
        try:
            lib = _load_verified(ffi, path, source)
            shown.outcome = "cached"
            return lib, path
        except CacheMiss as miss:
            if str(miss):
                warnings.warn(f"appell.numeric: {miss}; building it again", CacheWarning,
                              stacklevel=4)
        _build(source, path)
        try:
            return _load_verified(ffi, path, source), path
        except CacheMiss as miss:
            raise NoCompiler(f"the library just built: {miss or 'missing'}") from None


def private_directory(cache_dir=None) -> Path:
    """The cache directory (:func:`cache_directory`), made private if it is new; raises
    :class:`NoCompiler` when it cannot be trusted (see :func:`load_library`)."""
    return _private_directory(cache_directory(cache_dir))


def read_entry(path: Path, limit: int) -> bytes:
    """The bytes of the cache entry ``path`` (at most ``limit``) if they match the SHA-256
    of its sidecar, else :class:`CacheMiss` (empty when there is no entry).

    ``path`` lies in a directory :func:`private_directory` accepted.  An entry or sidecar
    that is a FIFO, device, socket or directory raises :class:`NoCompiler`: it is never
    opened nor replaced.
    """
    sidecar = _sidecar(path)
    for entry in (path, sidecar):
        _refuse_special(entry)
    with _pair_lock(path.parent, exclusive=False):
        fd = _open_regular(path, limit)
        try:
            data = _read_bounded(fd, limit)
        finally:
            os.close(fd)
        try:
            fd = _open_regular(sidecar, MAX_SIDECAR)
        except CacheMiss as miss:
            raise CacheMiss(str(miss) or f"the cache entry {path} has no sidecar of "
                            "checksums") from None
        try:
            recorded = _read_bounded(fd, MAX_SIDECAR)
        finally:
            os.close(fd)
    if recorded != _entry_sidecar_text(data).encode():
        raise CacheMiss(f"the cache entry {path} does not match the checksum written with it")
    return data


def write_entry(path: Path, data: bytes) -> None:
    """Store ``data`` as the cache entry ``path`` with its sidecar: new private files
    renamed into place (never written through an existing file or link).  Raises
    OSError when the directory refuses, :class:`NoCompiler` for a special file there."""
    sidecar = _sidecar(path)
    for entry in (path, sidecar):
        _refuse_special(entry)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    sum_tmp = path.with_name(f"{path.name}.{os.getpid()}.sha256.tmp")
    try:
        _write_private(tmp, data, 0o600)
        _write_private(sum_tmp, _entry_sidecar_text(data).encode(), 0o600)
        with _pair_lock(path.parent, exclusive=True):
            os.replace(tmp, path)
            os.replace(sum_tmp, sidecar)
    finally:
        for leftover in (tmp, sum_tmp):
            try:
                leftover.unlink()
            except FileNotFoundError:
                pass


# ----------------------------------------------------------------------------
# Trust


def _private_directory(path: Path) -> Path:
    """The cache directory, made with mode 0700 if it is new.

    An existing one must be a directory owned by this user and not writable by group or
    others: whoever can write there can replace a library this process will load.
    """
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.mkdir(path, 0o700)
            os.chmod(path, 0o700)          # exactly 0700, whatever the umask
        except FileExistsError:
            pass
        info = os.stat(path)
    except (OSError, ValueError) as e:
        raise NoCompiler(f"cannot create the cache directory {path} ({e})") from None
    problem = _unsafe(info, "directory")
    if problem:
        raise NoCompiler(f"the cache directory {path} {problem}; appell does not load or "
                         "build compiled code there (use a private directory: cache_dir or "
                         "APPELL_CACHE_DIR)")
    return path


def _unsafe(info: os.stat_result, kind: str) -> str | None:
    """Why a cache entry (directory or file) cannot be trusted, or None."""
    if kind == "directory" and not stat.S_ISDIR(info.st_mode):
        return "is not a directory"
    if kind == "file" and not stat.S_ISREG(info.st_mode):
        return "is not a regular file"
    if hasattr(os, "geteuid") and info.st_uid != os.geteuid():
        return f"is owned by another user (uid {info.st_uid})"
    if os.name != "nt" and info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"is writable by group or others (mode {stat.S_IMODE(info.st_mode):04o})"
    return None


def _entries(lib_path: Path) -> tuple[Path, Path, Path]:
    """The library, its sidecar and its source."""
    return lib_path, _sidecar(lib_path), lib_path.with_suffix(".c")


def _refuse_special(path: Path) -> None:
    """Refuse an entry that is a FIFO, device, socket or directory: appell neither reads
    nor replaces it.  Absent entries, regular files and symbolic links pass."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as e:
        raise NoCompiler(f"cannot inspect the cache entry {path} ({e})") from None
    for test, kind in _SPECIAL:
        if test(mode):
            raise NoCompiler(f"the cache entry {path} is a {kind}, not a regular file; appell "
                             "neither reads nor replaces it (remove it, or use another cache "
                             "directory: cache_dir or APPELL_CACHE_DIR)")


def _open_regular(path: Path, limit: int) -> int:
    """A descriptor of ``path``, a regular file of the user's of at most ``limit`` bytes
    that others cannot write, else :class:`CacheMiss` (empty when the file is absent)."""
    try:
        if stat.S_ISLNK(os.lstat(path).st_mode):
            raise CacheMiss(f"the cache entry {path} is a symbolic link, not a file appell wrote")
        fd = os.open(path, _OPEN_FLAGS)
    except FileNotFoundError:
        raise CacheMiss("") from None
    except OSError as e:
        raise CacheMiss(f"the cache entry {path} cannot be opened ({e})") from None
    info = os.fstat(fd)
    problem = _unsafe(info, "file") or (f"has {info.st_size} bytes, more than a cache file "
                                        f"can ({limit})" if info.st_size > limit else None)
    if problem:
        os.close(fd)
        raise CacheMiss(f"the cache entry {path} {problem}")
    return fd


def _read_bounded(fd: int, limit: int, digest=None) -> bytes:
    """At most ``limit`` bytes from ``fd`` (fed to ``digest`` when given, else returned)."""
    chunks, total = [], 0
    while total <= limit:
        chunk = os.read(fd, min(_READ, limit + 1 - total))
        if not chunk:
            break
        total += len(chunk)
        if digest is None:
            chunks.append(chunk)
        else:
            digest.update(chunk)
    if total > limit:
        raise CacheMiss(f"a cache file grew past {limit} bytes while it was read")
    return b"".join(chunks)


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


@contextlib.contextmanager
def _pair_lock(directory: Path, exclusive: bool):
    """Hold the cache directory's lock (shared, or ``exclusive``) for the block: the
    renames of a pair, or the reading of one, happen whole.  The lock file is a regular
    file of the user's, opened without following a link; anything else is refused."""
    if fcntl is None:
        yield
        return
    path = directory / LOCK_NAME
    _refuse_special(path)
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
                     | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0), 0o600)
    except OSError as e:
        raise NoCompiler(f"cannot open the cache's lock {path} ({e}); remove it, or use "
                         "another cache directory (APPELL_CACHE_DIR)") from None
    try:
        problem = _unsafe(os.fstat(fd), "file")
        if problem:
            raise NoCompiler(f"the cache's lock {path} {problem}; remove it")
        fcntl.flock(fd, fcntl.LOCK_EX if exclusive else fcntl.LOCK_SH)
        yield
    finally:
        os.close(fd)            # releases the lock


def _sidecar(lib_path: Path) -> Path:
    return lib_path.with_name(lib_path.name + ".sha256")


def _sidecar_text(source: str, library_digest: str) -> str:
    return f"appell-cache 1\nsource {_sha256(source.encode())}\nlibrary {library_digest}\n"


def _entry_sidecar_text(data: bytes) -> str:
    return f"appell-cache 1\ndata {_sha256(data)}\n"


def _open_verified(lib_path: Path, source: str) -> int:
    """A descriptor of the cached library if its bytes and source are what appell wrote
    (the sidecar's SHA-256 of both), else :class:`CacheMiss`.  The caller closes it."""
    with _pair_lock(lib_path.parent, exclusive=False):
        return _open_pair(lib_path, source)


def _open_pair(lib_path: Path, source: str) -> int:
    fd = _open_regular(_sidecar(lib_path), MAX_SIDECAR)
    try:
        recorded = _read_bounded(fd, MAX_SIDECAR)
    finally:
        os.close(fd)
    fd = _open_regular(lib_path, MAX_LIBRARY)
    try:
        digest = hashlib.sha256()
        _read_bounded(fd, MAX_LIBRARY, digest)
        if recorded != _sidecar_text(source, digest.hexdigest()).encode():
            raise CacheMiss(f"the cached library {lib_path} does not match the checksums "
                        "written with it")
    except BaseException:
        os.close(fd)
        raise
    return fd


def _load_verified(ffi, lib_path: Path, source: str):
    """The verified library loaded, every declared function looked up, else :class:`CacheMiss`."""
    fd = _open_verified(lib_path, source)
    try:
        lib = _dlopen(ffi, fd, lib_path)
        for symbol in dir(lib):            # the cdef's functions: a missing one fails here
            getattr(lib, symbol)
    except (OSError, AttributeError) as e:
        raise CacheMiss(f"the cached library {lib_path} cannot be loaded "
                    f"({' '.join(str(e).split())[:300]})") from None
    return lib


def _dlopen(ffi, fd: int, lib_path: Path):
    """dlopen the very file behind ``fd`` (the one that was hashed) where the OS allows.

    Takes ``fd``.  The dynamic loader knows a library by the name it was opened with
    (``/proc/self/fd/N``), so the descriptor of each library loaded that way stays open
    for the life of the process: no other library can get its number.  A file already
    loaded (same device and inode) is not opened again.
    """
    info = os.fstat(fd)
    key = (info.st_dev, info.st_ino)
    if key in _loaded:
        os.close(fd)
        return _loaded[key]
    proc = f"/proc/self/fd/{fd}"
    if not os.path.exists(proc):          # no /proc: the path, checked just before
        try:
            return ffi.dlopen(str(lib_path))
        finally:
            os.close(fd)
    try:
        lib = ffi.dlopen(proc)
    except OSError:
        os.close(fd)
        raise
    _loaded[key] = lib
    return lib


# ----------------------------------------------------------------------------
# Building


def _compiler() -> list[str]:
    argv = shlex.split(os.environ.get("CC") or "cc")
    if not argv or shutil.which(argv[0]) is None:
        name = argv[0] if argv else ""
        raise NoCompiler(f"no C compiler found (CC={name!r} is not an executable "
                         "program; install one, e.g. gcc, or set CC)")
    return argv


def _run_compiler(cmd: list[str]) -> subprocess.CompletedProcess:
    global compiler_invocations
    compiler_invocations += 1
    return subprocess.run(cmd, check=False, capture_output=True, text=True,
                          timeout=900)


def _write_private(path: Path, data: bytes, mode: int) -> None:
    """Write a new file with ``mode`` (never through an existing file or link)."""
    try:
        path.unlink()
    except FileNotFoundError:
        pass
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0),
                 mode)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(path, mode)


def _compile_command(cc: list[str], library: Path, c_file: Path, openmp: bool) -> list[str]:
    """The compiler's argv: its own flags, then absolute paths only (never an option)."""
    if not (library.is_absolute() and c_file.is_absolute()):
        raise NoCompiler(f"the cache paths {library}, {c_file} are not absolute")
    return [*cc, *CFLAGS, *(OPENMP if openmp else ()), "-o", str(library), str(c_file), *LIBS]


def _build(source: str, lib_path: Path) -> None:
    """Compile ``source`` into ``lib_path`` (atomically: a temporary file, then a rename),
    mode 0700, with its sidecar of checksums."""
    cc = _compiler()
    try:
        stem = f"{lib_path.stem}.{os.getpid()}.tmp"
        c_tmp = lib_path.with_name(stem + ".c")
        so_tmp = lib_path.with_name(stem + SUFFIX)
        sum_tmp = lib_path.with_name(stem + ".sha256")
        _write_private(c_tmp, source.encode(), 0o600)
    except OSError as e:
        raise NoCompiler(f"cannot write to the cache directory {lib_path.parent} ({e})") from None
    try:
        cmd = _compile_command(cc, so_tmp, c_tmp, openmp=True)
        try:
            proc = _run_compiler(cmd)
            if proc.returncode != 0:                  # no OpenMP here: one thread
                cmd = _compile_command(cc, so_tmp, c_tmp, openmp=False)
                proc = _run_compiler(cmd)
        except (OSError, subprocess.SubprocessError) as e:
            raise NoCompiler(f"the C compiler could not be run ({shlex.join(cmd)}: {e})") from None
        if proc.returncode != 0 or not so_tmp.exists():
            detail = "\n".join((proc.stderr or proc.stdout or "").strip().splitlines()[-8:])
            raise NoCompiler(f"the C compiler failed (exit {proc.returncode}: "
                             f"{shlex.join(cmd)}){': ' + detail if detail else ''}")
        try:
            os.chmod(so_tmp, 0o700)
            library = so_tmp.read_bytes()
            _write_private(sum_tmp, _sidecar_text(source, _sha256(library)).encode(), 0o600)
            with _pair_lock(lib_path.parent, exclusive=True):
                os.replace(c_tmp, lib_path.with_suffix(".c"))
                os.replace(so_tmp, lib_path)
                os.replace(sum_tmp, _sidecar(lib_path))
        except OSError as e:
            raise NoCompiler(f"cannot write to the cache directory {lib_path.parent} "
                             f"({e})") from None
    finally:
        for leftover in (c_tmp, so_tmp, sum_tmp):
            try:
                leftover.unlink()
            except FileNotFoundError:
                pass
