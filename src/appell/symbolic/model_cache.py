"""Derived models kept between runs, in the private, checksummed cache of the compiled code.

``derive`` of a robot file stores the model it derived, and the next run on the same robot
loads it instead of deriving again (seconds to minutes saved on every command).  An entry
is keyed by the SHA-256 of everything that can change the derivation:

* the robot as loaded, canonically (every field of its spec, expressions as trees,
  numbers exactly; the file's name aside): the file's content and the options that
  change it (``--slope``, the emulator's payload slot);
* the derivation's options (``structured``), appell's version, SymPy's version, and a
  fingerprint of the code that derives (the sources of ``appell.symbolic`` and
  ``appell.robots``): an edited derivation never meets the models of the old one.

Entries live in :func:`appell.numeric.cache.cache_directory` (``$APPELL_CACHE_DIR``, else
``~/.cache/appell``) with the checks of :mod:`appell.numeric.cache`: a private
directory of the user's, files read through ``O_NOFOLLOW`` up to a bound, bytes that must
match their SHA-256 sidecar.  The file is then read as data, never as code: JSON whose
expressions :mod:`appell.symbolic.expression_json` rebuilds from a whitelist of node kinds.
An entry that fails any check, or was written for another key, format or version, is
derived again with a :class:`~appell.numeric.cache.CacheWarning` saying why, and replaced.

Kept the same way, so that a warm start neither parses, derives nor generates code:

* the generated C source of a cached model (:func:`generated_source`), keyed by the
  model's key and the fingerprint of all of appell's code;
* the matrices a model derives on demand (its Appell equations in all coordinates, which
  the contact forces of every run need: :func:`kept_matrices`);
* the spec a robot file parses to (:func:`cached_robot`: checking every number and
  expression of pioneer3dx's file takes a second), keyed by the file's text and name.

``APPELL_CACHE=off`` turns all of it off (every file parsed, every model derived, every
source generated).
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import re
import warnings
import weakref
from pathlib import Path

import sympy as sp

from ..numeric.cache import (CacheMiss, CacheWarning, NoCompiler, private_directory,
                             read_entry, write_entry)
from ..version import __version__
from .expression_json import Encoder, Unencodable, Unreadable, decode_nodes
from .structure import Intermediates

__all__ = ["ModelEntry", "cached_robot", "enabled", "generated_source", "kept_matrices",
           "model_entry"]

FORMAT = 1
MAX_MODEL_BYTES = 32 * 1024 * 1024      # pioneer3dx's model takes 3 kB, its spec 13 kB
MAX_SOURCE_BYTES = 64 * 1024 * 1024     # its C source 30 kB
#: DynamicModel's fields the cache holds, by kind; name, system and parameters come from
#: the robot's system, rebuilt on every load (cheap, and the same objects downstream).
SYMBOLS = ("q", "qd", "u", "u_dot", "inputs", "friction")
MATRICES = ("J", "gamma", "D", "M", "C", "F", "Q")
_OFF = {"off", "0", "no", "false"}
_PACKAGE = Path(__file__).resolve().parent.parent
_fingerprints: dict = {}
_keys: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()   # model -> its entry's key


def enabled() -> bool:
    """Whether models and generated sources are cached (``APPELL_CACHE`` not ``off``)."""
    return os.environ.get("APPELL_CACHE", "").strip().lower() not in _OFF


def model_entry(spec, **options) -> "ModelEntry | None":
    """The cache entry of ``spec``'s model derived with ``options``; None when caching is
    off or the spec holds something the canonical form does not cover."""
    if not enabled():
        return None
    try:
        robot = _canonical_spec(spec)
    except Unencodable:
        return None
    document = {"format": FORMAT, "appell": _version(), "sympy": sp.__version__,
                "code": _fingerprint(("symbolic", "robots")), "options": options,
                "robot": robot}
    key = hashlib.sha256(_dumps(document)).hexdigest()
    return ModelEntry(spec.name, key)


class ModelEntry:
    """Where one model is kept: :meth:`load` its fields, :meth:`store` a derived model."""

    def __init__(self, name: str, key: str):
        self.name, self.key = name, key
        self.refused = False        # the cache said no once: one warning, no second try
        self.file_name = f"appell_{_slug(name)}_{key}.model.json"

    def load(self, expected) -> dict | None:
        """The stored model's fields (those of SYMBOLS and MATRICES, ``timings`` and
        ``intermediates``), or None: no entry, or one not trusted (warned).  ``expected()``
        gives the symbol tuples the robot's system makes (asked only when an entry was
        read: a system that cannot name them fails in its derivation, with its message):
        an entry whose own differ is not this robot's model."""
        path = self._path()
        if path is None:
            return None
        try:
            fields = _read_model(read_entry(path, MAX_MODEL_BYTES), self.key)
            for name, value in expected().items():
                if fields[name] != tuple(value):
                    raise CacheMiss(f"its {name} are not those of the robot")
        except CacheMiss as miss:
            if str(miss):
                _warn(f"{miss}; deriving {self.name} again")
            return None
        except (Unreadable, ValueError, RecursionError, MemoryError) as e:
            _warn(f"the cached model {path} is not readable ({e}); deriving {self.name} "
                  "again")
            return None
        except NoCompiler as e:
            self.refused = True
            _warn(f"{e}; deriving {self.name} without the cache")
            return None
        return fields

    def store(self, model) -> None:
        """Keep a derived model (a warning, and nothing kept, where the cache refuses)."""
        path = None if self.refused else self._path()
        if path is None:
            return
        try:
            data = _write_model(model, self.key)
        except Unencodable as e:
            _warn(f"the model of {self.name} is not cached: {e}")
            return
        try:
            write_entry(path, data)
        except (OSError, NoCompiler) as e:
            _warn(f"the model of {self.name} is not cached: cannot write {path} "
                  f"({getattr(e, 'strerror', None) or e})")

    def remember(self, model) -> None:
        """Mark ``model`` as this entry's, so that its generated sources are cached too."""
        _keys[model] = self.key

    def _path(self) -> Path | None:
        try:
            return private_directory() / self.file_name
        except NoCompiler as e:
            self.refused = True
            _warn(f"{e}; deriving {self.name} without the cache")
            return None


def generated_source(model, kind: str, generate, cache_dir=None, shown=None) -> str:
    """``generate(model)`` (the model's C source, say), kept beside the model's entry in
    ``cache_dir``'s cache: a model loaded from the cache (or just stored there) gets
    the text its key was stored with, any other is generated as before.  ``shown``, the
    :func:`appell.progress.stage` of the step, says "cached" when the text was read."""
    key = _keys.get(model)
    if key is None or not enabled():
        return generate(model)
    digest = hashlib.sha256(_dumps({"model": key, "kind": kind,
                                    "code": _fingerprint(())})).hexdigest()
    try:
        path = private_directory(cache_dir) / f"appell_{_slug(model.name)}_{digest}.{kind}.txt"
    except NoCompiler:
        return generate(model)             # the compile step says why, in its own words
    try:
        text = read_entry(path, MAX_SOURCE_BYTES).decode("utf-8")
        if shown is not None:
            shown.outcome = "cached"
        return text
    except CacheMiss as miss:
        if str(miss):
            _warn(f"{miss}; generating it again")
    except UnicodeDecodeError:
        _warn(f"the cached source {path} is not UTF-8 text; generating it again")
    except NoCompiler as e:
        _warn(f"{e}; generating the source without the cache")
        return generate(model)
    text = generate(model)
    try:
        write_entry(path, text.encode("utf-8"))
    except (OSError, NoCompiler) as e:
        _warn(f"the generated source of {model.name} is not cached: cannot write {path} "
              f"({getattr(e, 'strerror', None) or e})")
    return text


def kept_matrices(model, name: str, compute) -> tuple:
    """``compute()``, a tuple of matrices derived from a model on demand (its Appell
    equations in all coordinates, say), kept with a cached model's entry under ``name``
    so that a warm start does not derive them again; computed as before for a model that
    is not a cached one."""
    key = _keys.get(model)
    if key is None or not enabled():
        return tuple(compute())
    digest = hashlib.sha256(_dumps({"model": key, "part": name})).hexdigest()
    try:
        path = private_directory() / f"appell_{_slug(model.name)}_{digest}.{name}.json"
    except NoCompiler:
        return tuple(compute())            # the model's own load said why
    try:
        doc = _document(read_entry(path, MAX_MODEL_BYTES), digest, f"{name} of {model.name}")
        exprs = decode_nodes(doc.get("nodes"))
        return tuple(_matrix(m, exprs, name) for m in _list(doc.get("matrices"), name))
    except CacheMiss as miss:
        if str(miss):
            _warn(f"{miss}; deriving it again")
    except (Unreadable, ValueError, RecursionError, MemoryError) as e:
        _warn(f"the cached {name} of {model.name} {path} is not readable ({e}); deriving "
              "it again")
    except NoCompiler as e:
        _warn(f"{e}; deriving the {name} of {model.name} without the cache")
        return tuple(compute())
    out = tuple(compute())
    try:
        enc = Encoder()
        matrices = [enc.matrix(m) for m in out]
        write_entry(path, _dumps({"format": FORMAT, "appell": _version(), "key": digest,
                                  "nodes": enc.nodes, "matrices": matrices}))
    except Unencodable:
        pass
    except (OSError, NoCompiler) as e:
        _warn(f"the {name} of {model.name} is not cached: cannot write {path} "
              f"({getattr(e, 'strerror', None) or e})")
    return out


def cached_robot(text: str, label: str, parse):
    """``parse()``, the spec of the robot file ``text`` read as ``label``, kept in the cache
    (parsing checks and converts every number and expression, a second or so for a
    robot with an emulator section): the same spec, ``==``, is read back next time.
    Only a file that parsed is kept; a file's errors are found by parsing it again."""
    if not enabled():
        return parse()
    key = hashlib.sha256(_dumps({"format": FORMAT, "appell": _version(),
                                 "sympy": sp.__version__,
                                 "code": _fingerprint(("symbolic", "robots")),
                                 "label": label, "text": text})).hexdigest()
    try:
        path = private_directory() / f"appell_{_slug(Path(label).stem)}_{key}.robot.json"
    except NoCompiler as e:
        _warn(f"{e}; reading {label} without the cache")
        return parse()
    try:
        return _read_robot(read_entry(path, MAX_MODEL_BYTES), key)
    except CacheMiss as miss:
        if str(miss):
            _warn(f"{miss}; reading {label} again")
    except (Unreadable, ValueError, TypeError, RecursionError, MemoryError) as e:
        _warn(f"the cached robot {path} is not readable ({' '.join(str(e).split())[:200]}); "
              f"reading {label} again")
    except NoCompiler as e:
        _warn(f"{e}; reading {label} without the cache")
        return parse()
    spec = parse()
    try:
        tree, nodes = _canonical_spec(spec, skip=())
        write_entry(path, _dumps({"format": FORMAT, "appell": _version(), "key": key,
                                  "robot": tree, "nodes": nodes}))
    except Unencodable:
        pass                                      # read from its file each time
    except (OSError, NoCompiler) as e:
        _warn(f"the robot {label} is not cached: cannot write {path} "
              f"({getattr(e, 'strerror', None) or e})")
    return spec


def _read_robot(data: bytes, key: str):
    doc = _document(data, key, "robot")
    return _rebuild(doc.get("robot"), decode_nodes(doc.get("nodes")))


# ----------------------------------------------------------------------------
# The entry's file


def _write_model(model, key: str) -> bytes:
    enc = Encoder()
    fields = {name: [enc.add(s) for s in getattr(model, name)] for name in SYMBOLS}
    fields.update({name: enc.matrix(getattr(model, name)) for name in MATRICES})
    inter = model.intermediates
    fields["definitions"] = [[enc.add(z), enc.add(e)] for z, e in inter.definitions]
    fields["rates"] = [[enc.add(z), [enc.add(w) for w in ws]] for z, ws in inter.rates.items()]
    timings = {str(k): float(v) for k, v in model.timings.items()}
    if not all(math.isfinite(v) for v in timings.values()):
        raise Unencodable("a timing is not finite")
    fields["timings"] = timings
    return _dumps({"format": FORMAT, "appell": _version(), "key": key, "robot": model.name,
                   "nodes": enc.nodes, "fields": fields})


def _document(data: bytes, key: str, what: str) -> dict:
    """The JSON object of an entry; :class:`CacheMiss` for another key, format or version,
    :class:`Unreadable` for what is not JSON."""
    try:
        doc = json.loads(data.decode("utf-8"), parse_constant=_no_constant)
    except UnicodeDecodeError:
        raise Unreadable("not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise Unreadable(f"not JSON: {e}") from None
    if not isinstance(doc, dict):
        raise Unreadable("not a JSON object")
    if doc.get("format") != FORMAT or doc.get("appell") != _version():
        raise CacheMiss(f"the cached {what} was written by another version (format "
                        f"{str(doc.get('format'))[:20]}, appell {str(doc.get('appell'))[:20]}; "
                        f"this is format {FORMAT}, appell {_version()})")
    if doc.get("key") != key:
        raise CacheMiss(f"the cached {what}'s key is not the one its file is named for")
    return doc


def _read_model(data: bytes, key: str) -> dict:
    """The fields of a model file, checked; :class:`CacheMiss` for another key, format
    or version, :class:`Unreadable` for anything not as :func:`_write_model` writes it."""
    doc = _document(data, key, "model")
    exprs, raw = decode_nodes(doc.get("nodes")), doc.get("fields")
    if not isinstance(raw, dict):
        raise Unreadable("no fields")
    at = lambda x: exprs[_index(x, len(exprs))]
    out = {name: tuple(at(x) for x in _list(raw.get(name), name)) for name in SYMBOLS}
    for name in MATRICES:
        out[name] = _matrix(raw.get(name), exprs, name)
    pairs = lambda name: [_list(p, name) for p in _list(raw.get(name), name)]
    definitions = tuple((at(p[0]), at(p[1])) for p in pairs("definitions") if len(p) == 2)
    rates = {at(p[0]): tuple(at(w) for w in _list(p[1], "rates")) for p in pairs("rates")
             if len(p) == 2}
    if len(definitions) != len(raw["definitions"]) or len(rates) != len(raw["rates"]):
        raise Unreadable("the intermediates are not pairs")
    out["intermediates"] = Intermediates(definitions, rates)
    timings = raw.get("timings")
    if not isinstance(timings, dict) or not all(
            type(v) in (int, float) and math.isfinite(v) for v in timings.values()):
        raise Unreadable("the timings are not numbers")
    out["timings"] = {str(k): float(v) for k, v in timings.items()}
    return out


def _matrix(shape, exprs: list, name: str) -> sp.Matrix:
    """A matrix [rows, cols, entries] (:meth:`Encoder.matrix`) of ``exprs``."""
    shape = _list(shape, name)
    if len(shape) != 3 or not all(type(n) is int and 0 <= n <= 10_000 for n in shape[:2]) \
            or len(_list(shape[2], name)) != shape[0] * shape[1]:
        raise Unreadable(f"{name} is not [rows, cols, entries]")
    return sp.Matrix(shape[0], shape[1], [exprs[_index(x, len(exprs))] for x in shape[2]])


def _list(x, what: str) -> list:
    if not isinstance(x, list):
        raise Unreadable(f"{what} is not a list")
    return x


def _index(x, size: int) -> int:
    if type(x) is not int or not 0 <= x < size:
        raise Unreadable(f"{str(x)[:20]} is not the index of an expression")
    return x


def _no_constant(name: str):
    raise Unreadable(f"{name} is not a JSON number")


def _dumps(doc) -> bytes:
    return json.dumps(doc, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


# ----------------------------------------------------------------------------
# The key


def _canonical_spec(spec, skip=("file",)) -> list:
    """The spec as JSON, every field but the file's name (``skip``); its expressions in
    one table."""
    enc = Encoder()
    tree = _canonical(spec, enc, skip=skip)
    return [tree, enc.nodes]


def _canonical(obj, enc: Encoder, skip=()):
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, int):
        return ["int", str(obj)]
    if isinstance(obj, float):
        return ["float", obj.hex()]         # exact, and the same text on every machine
    if isinstance(obj, sp.MatrixBase):
        return ["matrix", enc.matrix(obj)]
    if isinstance(obj, sp.Basic):
        return ["expr", enc.add(obj)]
    if isinstance(obj, (tuple, list)):
        return [type(obj).__name__, [_canonical(x, enc) for x in obj]]
    if isinstance(obj, dict):
        # in order: the parameters' order is the order of the generated code's vector
        return ["dict", [[_canonical(k, enc), _canonical(v, enc)] for k, v in obj.items()]]
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        cls = type(obj)
        if not all(f.init for f in dataclasses.fields(obj)):
            raise Unencodable(f"a {cls.__name__} has fields its constructor does not take")
        return [f"{cls.__module__}:{cls.__qualname__}",
                {f.name: _canonical(getattr(obj, f.name), enc)
                 for f in dataclasses.fields(obj) if f.name not in skip}]
    raise Unencodable(f"a {type(obj).__name__} in the robot")


def _rebuild(node, exprs: list, depth: int = 0):
    """What :func:`_canonical` wrote, rebuilt: plain values, expressions from ``exprs``,
    and the dataclasses of the robot files' modules (:func:`_robot_classes`), by their
    constructors; :class:`Unreadable` for anything else."""
    if depth > 40:
        raise Unreadable("the robot is nested too deeply")
    if node is None or isinstance(node, (bool, str)):
        return node
    if not (isinstance(node, list) and len(node) == 2 and isinstance(node[0], str)):
        raise Unreadable(f"{str(node)[:40]} is not a [kind, value] pair")
    kind, body = node
    if kind == "int" and isinstance(body, str) and re.fullmatch(r"-?[0-9]{1,400}", body):
        return int(body)
    if kind == "float" and isinstance(body, str) and len(body) < 40:
        return float.fromhex(body)
    if kind == "expr":
        return exprs[_index(body, len(exprs))]
    if kind in ("tuple", "list"):
        items = [_rebuild(x, exprs, depth + 1) for x in _list(body, kind)]
        return tuple(items) if kind == "tuple" else items
    if kind == "dict":
        pairs = [_list(p, "dict") for p in _list(body, "dict")]
        if not all(len(p) == 2 for p in pairs):
            raise Unreadable("a dict's items are not pairs")
        out = {_rebuild(k, exprs, depth + 1): _rebuild(v, exprs, depth + 1) for k, v in pairs}
        if len(out) != len(pairs):
            raise Unreadable("a dict repeats a key")
        return out
    cls = _robot_classes().get(kind)
    if cls is None or not isinstance(body, dict):
        raise Unreadable(f"{kind[:60]!r} is not a part of a robot")
    names = {f.name for f in dataclasses.fields(cls)}
    if set(body) != names:
        raise Unreadable(f"a {cls.__name__} with the fields {sorted(body)[:12]}")
    return cls(**{k: _rebuild(v, exprs, depth + 1) for k, v in body.items()})


def _robot_classes() -> dict:
    """The dataclasses a robot spec is made of, by ``module:name``: those of the robot
    files' modules already imported (nothing is imported for a name read from a file)."""
    import sys
    out = {}
    for name, module in list(sys.modules.items()):
        if module is None or not (name.startswith("appell.robots.")
                                  or name == "appell.symbolic.system"):
            continue
        for value in vars(module).values():
            if isinstance(value, type) and dataclasses.is_dataclass(value) \
                    and value.__module__ == name:
                out[f"{name}:{value.__qualname__}"] = value
    return out


def _fingerprint(packages: tuple[str, ...]) -> str:
    """SHA-256 of the sources of appell's ``packages`` (all of appell when empty)."""
    if packages not in _fingerprints:
        digest = hashlib.sha256()
        roots = [_PACKAGE / p for p in packages] or [_PACKAGE]
        for root in roots:
            for path in sorted(root.rglob("*.py")):
                digest.update(str(path.relative_to(_PACKAGE)).encode() + b"\0")
                digest.update(path.read_bytes())
        _fingerprints[packages] = digest.hexdigest()
    return _fingerprints[packages]


def _version() -> str:
    return __version__


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_]+", "_", name)[:40] or "model"


def _warn(message: str) -> None:
    warnings.warn(message, CacheWarning, stacklevel=4)
