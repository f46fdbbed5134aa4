"""The model cache: a model derived once is loaded after, the same model exactly, and an
entry that is damaged, linked, foreign or of another version is derived again, never
trusted."""
from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
import sympy as sp

import appell
from appell.numeric import cache as file_cache
from appell.numeric import c_emitter, codegen, compile_model
from appell.numeric.cache import CacheWarning
from appell.printing import FORMATS
from appell.robots.spec import with_payload, with_slope
from appell.symbolic import model as model_module
from appell.symbolic import model_cache
from appell.symbolic.expression_json import Encoder, Unreadable, decode_nodes

SYMBOLS = ("q", "qd", "u", "u_dot", "inputs", "friction")
MATRICES = ("J", "gamma", "D", "M", "C", "F", "Q")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty private cache of this test's own."""
    path = tmp_path / "cache"
    monkeypatch.setenv("APPELL_CACHE_DIR", str(path))
    monkeypatch.delenv("APPELL_CACHE", raising=False)
    return path


def uncached(call, monkeypatch):
    """``call()`` with the cache off: derived or parsed here, not loaded."""
    monkeypatch.setenv("APPELL_CACHE", "off")
    try:
        return call()
    finally:
        monkeypatch.delenv("APPELL_CACHE")


def fresh(spec, monkeypatch):
    """``spec``'s model derived here (not loaded)."""
    return uncached(lambda: appell.derive(spec), monkeypatch)


def loaded(spec, monkeypatch):
    """``spec``'s model, which must come from the cache: deriving fails the test."""
    def no_derivation(system, structured):
        raise AssertionError(f"{system.name} was derived, not loaded")
    with monkeypatch.context() as m:
        m.setattr(model_module, "_derive", no_derivation)
        return appell.derive(spec)


def entry_path(cache: Path, spec) -> Path:
    return cache / model_cache.model_entry(spec, structured=True).file_name


def assert_same_model(a, b, same_run=False):
    """Every field of two models equal, structurally (==), matrices of the same type;
    the timings too where ``b`` is ``a`` stored and loaded (``same_run``), else their
    stages (two derivations take their own time)."""
    assert a.name == b.name
    for name in SYMBOLS:
        assert getattr(a, name) == getattr(b, name), name
    for name in MATRICES:
        x, y = getattr(a, name), getattr(b, name)
        assert type(x) is type(y) and x.shape == y.shape, name
        assert x == y, name
        assert all(sp.srepr(e) == sp.srepr(f) for e, f in zip(x, y)), name
    assert a.parameters == b.parameters
    assert a.system == b.system
    assert a.timings == b.timings if same_run else a.timings.keys() == b.timings.keys()
    assert a.intermediates.definitions == b.intermediates.definitions
    assert a.intermediates.rates == b.intermediates.rates


@pytest.mark.parametrize("name", ["amigobot", "amigobot_castor", "car", "tricycle",
                                  "mecanum4", "tractor_trailer"])
@pytest.mark.slow
def test_a_stored_model_loads_as_the_derived_one(name, cache, monkeypatch):
    spec = appell.load_robot(name)
    derived = fresh(spec, monkeypatch)
    assert not list(cache.glob("*.model.json"))
    first = appell.derive(spec)                 # derives (the cache is empty) and stores
    assert entry_path(cache, spec).is_file()
    again = loaded(spec, monkeypatch)
    assert_same_model(derived, first)
    assert_same_model(first, again, same_run=True)
    assert_same_model(derived, again)
    if name == "tractor_trailer":
        assert again.intermediates                 # the chain's named subexpressions
    # downstream: the same generated code and printed model
    assert c_emitter.c_source(again) == c_emitter.c_source(derived)
    assert codegen.numpy_source(again) == codegen.numpy_source(derived)
    for fmt in ("text", "json", "latex"):
        assert FORMATS[fmt](again) == FORMATS[fmt](derived)


@pytest.mark.parametrize("name", ["amigobot_castor", "car"])
def test_the_appell_stage_is_kept_with_a_cached_model(name, cache, monkeypatch):
    spec = appell.load_robot(name)
    derived = fresh(spec, monkeypatch)
    appell.derive(spec)
    first = loaded(spec, monkeypatch)             # computes the Appell stage and keeps it
    parts = lambda m: (m.M_q, m.h_q, m.Pi, m.Pi_friction)
    assert parts(first) == parts(derived)
    assert list(cache.glob("*.appell.json")) and list(cache.glob("*.pi.json"))
    from appell.symbolic import model as symbolic_model
    monkeypatch.setattr(symbolic_model, "appell_equations",
                        lambda *a: pytest.fail("derived again"))
    again = loaded(spec, monkeypatch)
    assert parts(again) == parts(derived)
    assert all(sp.srepr(a) == sp.srepr(b) for x, y in zip(parts(again), parts(derived))
               for a, b in zip(x, y))


@pytest.mark.slow
def test_a_loaded_model_verifies_and_emulates_as_the_derived_one(cache, monkeypatch):
    import numpy as np

    from appell.emulator.world import World
    from appell.verify.report import verify_model
    spec = appell.load_robot("amigobot_castor")
    derived = fresh(spec, monkeypatch)
    appell.derive(spec)
    again = loaded(spec, monkeypatch)
    verdicts = lambda m: [(c.name, c.ok, c.detail) for c in verify_model(m, spec).checks]
    assert verdicts(again) == verdicts(derived)
    assert all(ok for _, ok, _ in verdicts(again))
    worlds = []
    for model in (derived, again):
        world = World("amigobot_castor", model=model)
        torque = np.array([0.2, 0.15])              # the firmware replaced: torques held
        monkeypatch.setattr(world.robots[0].firmware, "step", lambda *a: torque)
        for _ in range(200):
            world.step()
        worlds.append(world)
    assert np.array_equal(worlds[0].x, worlds[1].x) and np.any(worlds[0].x != 0)


def test_a_payload_slot_and_a_slope_are_models_of_their_own(cache, monkeypatch):
    spec = appell.load_robot("amigobot")
    variants = [spec, with_payload(spec), with_slope(spec, 0.1)]
    keys = {model_cache.model_entry(s, structured=True).key for s in variants}
    assert len(keys) == 3
    assert model_cache.model_entry(spec, structured=False).key not in keys
    for s in variants:
        appell.derive(s)
    for s in variants:
        assert_same_model(loaded(s, monkeypatch), fresh(s, monkeypatch))


def test_the_key_is_the_content_not_the_file_name(tmp_path):
    text = (Path(appell.__file__).parent / "robots" / "data" / "amigobot.toml").read_text()
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text(text)
    b.write_text(text)
    key = lambda p: model_cache.model_entry(appell.load_robot(p), structured=True).key
    assert key(a) == key(b) == key("amigobot")
    b.write_text(text.replace("value = 3.4,", "value = 3.5,", 1))
    assert key(b) != key(a)


def test_a_cached_model_keeps_its_c_source(cache, monkeypatch):
    spec = appell.load_robot("amigobot")
    source = c_emitter.c_source(fresh(spec, monkeypatch))
    appell.derive(spec)
    compile_model(appell.derive(spec), backend="numpy")
    first = compile_model(loaded(spec, monkeypatch), backend="c", cache_dir=cache)
    assert first._functions.source == source
    monkeypatch.setattr(c_emitter, "c_source", lambda model: pytest.fail("generated again"))
    second = compile_model(loaded(spec, monkeypatch), backend="c", cache_dir=cache)
    assert second._functions.source == source


def test_off_derives_and_stores_nothing(cache, monkeypatch):
    monkeypatch.setenv("APPELL_CACHE", "off")
    calls = []
    real = model_module._derive
    monkeypatch.setattr(model_module, "_derive", lambda *a: calls.append(1) or real(*a))
    spec = appell.load_robot("amigobot")
    appell.derive(spec)
    appell.derive(spec)
    assert len(calls) == 2
    assert not cache.exists() or not list(cache.glob("*.model.json"))


# ----------------------------------------------------------------------------
# Entries not to be trusted: derived again, with a warning saying why


@pytest.fixture
def stored(cache, monkeypatch):
    """amigobot's model stored in ``cache``: (spec, its entry's path, the model)."""
    spec = appell.load_robot("amigobot")
    model = appell.derive(spec)
    path = entry_path(cache, spec)
    assert path.is_file()
    return spec, path, model


def rederived(spec, reason: str):
    """Derive ``spec`` expecting one CacheWarning matching ``reason``; the model."""
    with pytest.warns(CacheWarning, match=reason) as caught:
        model = appell.derive(spec)
    cache_warnings = [w for w in caught if issubclass(w.category, CacheWarning)]
    assert len(cache_warnings) == 1
    assert "\n" not in str(cache_warnings[0].message)
    return model


def rewrite(path: Path, change) -> None:
    """Rewrite an entry's JSON with ``change(doc)`` and a matching sidecar."""
    doc = json.loads(path.read_bytes())
    change(doc)
    file_cache.write_entry(path, json.dumps(doc).encode())


@pytest.mark.parametrize("damage, reason", [
    (lambda b: b[: len(b) // 2], "does not match the checksum"),              # truncated
    (lambda b: b.replace(b'"I","2"', b'"I","3"', 1), "does not match the checksum"),
    (lambda b: b"", "does not match the checksum"),
])
def test_a_damaged_entry_is_derived_again(stored, damage, reason, monkeypatch):
    spec, path, model = stored
    path.write_bytes(damage(path.read_bytes()))
    assert_same_model(rederived(spec, reason), model)
    assert_same_model(loaded(spec, monkeypatch), model)         # and replaced


def test_an_entry_without_its_sidecar_is_derived_again(stored):
    spec, path, model = stored
    path.with_name(path.name + ".sha256").unlink()
    assert_same_model(rederived(spec, "no sidecar"), model)


@pytest.mark.parametrize("change, reason", [
    (lambda d: d.update(appell="0.0.1"), "another version"),
    (lambda d: d.update(format=0), "another version"),
    (lambda d: d.update(key="0" * 64), "key"),
    (lambda d: d["nodes"].append(["X", 1]), "not readable.*kind"),
    (lambda d: d["nodes"].append(["f", "__import__", 0]), "not readable"),
    (lambda d: d["nodes"].append(["+", 0, len(d["nodes"]) + 5]), "not readable.*earlier"),
    (lambda d: d["fields"].update(q=[0]), "q are not those of the robot"),
    (lambda d: d["fields"]["M"].__setitem__(0, 3), "not readable"),
    (lambda d: d.update(nodes="os.system('x')"), "not readable"),
])
def test_a_checksummed_entry_that_is_wrong_is_derived_again(stored, change, reason,
                                                            monkeypatch):
    spec, path, model = stored
    rewrite(path, change)
    assert_same_model(rederived(spec, reason), model)
    assert_same_model(loaded(spec, monkeypatch), model)


def test_an_entry_that_is_not_json_is_derived_again(stored):
    spec, path, model = stored
    import pickle
    file_cache.write_entry(path, pickle.dumps(model.M))
    assert_same_model(rederived(spec, "not readable"), model)


def test_a_symbolic_link_is_not_followed(stored, tmp_path):
    spec, path, model = stored
    target = tmp_path / "elsewhere.json"
    original = path.read_bytes()
    target.write_bytes(original)
    path.unlink()
    path.symlink_to(target)
    assert_same_model(rederived(spec, "symbolic link"), model)
    assert not path.is_symlink()                    # replaced, the target left alone
    assert target.read_bytes() == original


def test_an_entry_others_can_write_is_derived_again(stored):
    spec, path, model = stored
    os.chmod(path, 0o666)
    assert_same_model(rederived(spec, "writable by group or others"), model)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0,
                    reason="giving a file away takes root")
def test_an_entry_of_another_user_is_derived_again(stored):
    spec, path, model = stored
    os.chown(path, 12345, -1)
    assert_same_model(rederived(spec, "owned by another user"), model)


def test_a_cache_directory_of_another_user_is_not_used(stored, monkeypatch):
    spec, path, model = stored
    owner = os.stat(path.parent).st_uid
    monkeypatch.setattr(os, "geteuid", lambda: owner + 1)
    before = path.read_bytes()
    assert_same_model(rederived(spec, "owned by another user.*without the cache"), model)
    assert path.read_bytes() == before


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_in_place_of_an_entry_is_never_opened(stored):
    spec, path, model = stored
    path.unlink()
    os.mkfifo(path)
    assert_same_model(rederived(spec, "FIFO"), model)
    assert stat.S_ISFIFO(os.lstat(path).st_mode)            # neither read nor replaced


# ----------------------------------------------------------------------------
# The expression format itself


x, t = sp.Symbol("x", real=True), sp.Symbol("t")


@pytest.mark.parametrize("expr", [
    sp.factor(2 * x + 2), sp.sin(x) ** 2 + sp.Rational(3, 7) * sp.cos(x),
    sp.Float("0.1", 30) * x, sp.Float(2.5), sp.pi / 2 + sp.sqrt(3) * sp.E,
    sp.Function("f")(t).diff(t, 2) + sp.Function("f")(t), sp.atan2(x, 2) + sp.tanh(x),
    sp.sign(x) * sp.Abs(x), sp.Integer(-10) ** 50, sp.Symbol("m", positive=True) / x,
    sp.Mul(2, x + 1, evaluate=False), sp.Float(0),
])
def test_expressions_round_trip_exactly(expr):
    enc = Encoder()
    i = enc.add(expr)
    out = decode_nodes(json.loads(json.dumps(enc.nodes)))[i]
    assert out == expr and sp.srepr(out) == sp.srepr(expr)


def test_a_shared_subexpression_is_stored_once():
    e = (sp.sin(x) + sp.cos(x)) ** 2
    enc = Encoder()
    enc.add(e * e.diff(x))
    assert [n for n in enc.nodes if n[0] == "f" and n[1] == "sin"] == [["f", "sin", 0]]


@pytest.mark.parametrize("nodes, reason", [
    ([["S", "x; import os", {}]], "symbol"),
    ([["S", "x", {"real": "yes"}]], "assumptions"),
    ([["S", "x", {"__class__": True}]], "assumptions"),
    ([["I", "1" * 5000]], "digits"),
    ([["I", "0x10"]], "digits"),
    ([["Q", "1", "0"]], "denominator"),
    ([["S", "x", {}], ["+", 0]], "operands"),
    ([["S", "x", {}], ["+", 0, 1]], "earlier"),
    ([["S", "x", {}], ["+", 0, True]], "earlier"),
    ([["S", "x", {}], ["f", "eval", 0]], "kind"),
    ([["S", "x", {}], ["f", "atan2", 0]], "argument"),
    ([["S", "x", {}], ["d", 0, 0, 10**6]], "order"),
    ([["F", 0, "zz", 0, 1, 53]], "float"),
    ([["lambda"]], "kind"),
    ([[]], "list"),
    ("nodes", "not a list"),
])
def test_a_table_that_is_not_ours_is_refused(nodes, reason):
    with pytest.raises(Unreadable, match=reason):
        decode_nodes(nodes)


def test_sizes_are_bounded_before_anything_is_built(monkeypatch):
    from appell.symbolic import expression_json
    monkeypatch.setattr(expression_json, "MAX_NODES", 10)
    with pytest.raises(Unreadable, match="more than 10"):
        decode_nodes([["I", "1"]] * 11)
    monkeypatch.setattr(expression_json, "MAX_DEPTH", 3)
    chain = [["S", "x", {}]] + [["f", "sin", i] for i in range(5)]
    with pytest.raises(Unreadable, match="nested"):
        decode_nodes(chain)


def test_the_suite_does_not_use_the_users_cache():
    user = Path.home() / ".cache" / "appell"
    assert Path(os.environ["APPELL_CACHE_DIR"]).resolve() != user.resolve()



# ----------------------------------------------------------------------------
# Robot files: parsed once per content


def parsed(name, monkeypatch):
    return uncached(lambda: appell.load_robot(name), monkeypatch)


@pytest.mark.parametrize("name", appell.builtin_robots())
def test_a_cached_robot_is_the_parsed_one(name, cache, monkeypatch):
    spec = parsed(name, monkeypatch)
    first = appell.load_robot(name)
    assert list(cache.glob("*.robot.json"))
    monkeypatch.setattr("appell.robots.spec.parse_robot",
                        lambda *a: pytest.fail("parsed again"))
    again = appell.load_robot(name)
    assert spec == first == again and repr(spec) == repr(again)
    assert list(spec.parameters) == list(again.parameters)       # the vector's order


def robot_entry(cache: Path) -> Path:
    (path,) = cache.glob("*.robot.json")
    return path


def test_a_bad_robot_entry_is_parsed_again(cache, monkeypatch):
    spec = appell.load_robot("amigobot")
    path = robot_entry(cache)
    path.write_bytes(path.read_bytes()[:100])
    with pytest.warns(CacheWarning, match="does not match the checksum"):
        assert appell.load_robot("amigobot") == spec
    for change, reason in [
            (lambda d: d["robot"].__setitem__(0, "os:system"), "not a part of a robot"),
            (lambda d: d["robot"][1].update(name=["expr", 10**6]), "not the index"),
            (lambda d: d["robot"][1].pop("wheels"), "with the fields"),
            (lambda d: d.update(appell="9.9"), "another version")]:
        rewrite(path, change)
        with pytest.warns(CacheWarning, match=reason):
            assert appell.load_robot("amigobot") == spec


def test_a_robot_file_error_is_found_whether_or_not_the_file_was_cached(cache, tmp_path):
    good = tmp_path / "robot.toml"
    text = (Path(appell.__file__).parent / "robots" / "data" / "amigobot.toml").read_text()
    good.write_text(text)
    appell.load_robot(good)
    good.write_text(text.replace('radius = "r"', 'radius = "-r"', 1))
    with pytest.raises(appell.RobotFileError, match="radius"):
        appell.load_robot(good)
