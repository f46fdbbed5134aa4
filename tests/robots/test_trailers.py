"""Trailers in robot files: the tractor-trailer against the textbook kinematics, its
statics and load transfer against hand balances, coasting, and hostile trailer tables."""
from __future__ import annotations

from importlib.resources import files

import numpy as np
import pytest
import sympy as sp

import appell
from appell.contact.loads import NormalLoads
from appell.numeric import compile_model
from appell.robots import build_system
from appell.robots.mobility import mobility
from appell.simulate import simulate

BUILTIN = files("appell.robots") / "data" / "tractor_trailer.toml"


def _values(spec):
    """Every parameter's value, the normal loads from the statics included."""
    return {p.name: p.value for p in build_system(spec).parameters}


def test_the_trailer_heading_follows_the_hitch_velocity(derived):
    """psi-dot = (v sin(beta - psi) - Lh w cos(beta - psi)) / Lt (the standard one-trailer
    kinematics, hitch off the axle): D's row for psi1, written out, simplified to zero."""
    model = derived("tractor_trailer").expanded()
    s = {n: sp.Symbol(n, positive=True) for n in ("r", "l1", "Lh", "Lt")}
    q = {c.name: c for c in model.q}
    a1, a2 = model.u
    v = s["r"] * (a1 + a2) / 2
    w = s["r"] * (a1 - a2) / (2 * s["l1"])          # wheel 1 on the right
    b, p = q["beta"], q["psi1"]
    expected = (v * sp.sin(b - p) - s["Lh"] * w * sp.cos(b - p)) / s["Lt"]
    row = [c.name for c in model.q].index("psi1")
    got = (model.D[row, :] * sp.Matrix(model.u))[0]
    assert sp.simplify(sp.expand_trig(got - expected)) == 0


def test_statics_give_the_hitch_its_share_of_the_cart():
    """The cart stands on its axle and the ball: its wheels carry W_c |x_G| / Lt between
    them, the hitch the rest, and the tractor carries the hitch's load at the ball."""
    spec = appell.load_robot("tractor_trailer")
    p = _values(spec)
    g = p["g"]
    Wc = (p["mt"] + 2 * p["mw"]) * g
    xg = (p["mt"] * p["Lg"] + 2 * p["mw"] * p["Lt"]) / (p["mt"] + 2 * p["mw"])
    wheels = Wc * xg / p["Lt"]
    assert p["Nc1"] == pytest.approx(wheels / 2, rel=1e-12)
    assert p["Nc2"] == pytest.approx(wheels / 2, rel=1e-12)
    H = Wc - wheels
    # tractor: moments about the drive axle (x = 0) give the castor's load
    Wt = (p["m3"] + 2 * p["m1"]) * g
    castor = (p["m3"] * g * p["l2"] + H * p["Lh"]) / -p["xc"]
    assert p["N3"] == pytest.approx(castor, rel=1e-12)
    assert p["N1"] + p["N2"] == pytest.approx(Wt + H - castor, rel=1e-12)


def test_load_transfer_balances_each_group(derived):
    """Along any motion on level ground the loads sum to the weight (the horizontal
    accelerations move load, not add it), at rest they are the statics, and braking the
    train moves load from the cart's wheels to the hitch (the cart's centre of mass is
    above the ground, ahead of the axle)."""
    model = derived("tractor_trailer")
    system = model.system
    spec = appell.load_robot("tractor_trailer")
    symbols = [p.symbol for p in model.parameters.values()]
    values = np.array([p.value for p in model.parameters.values()])
    loads = NormalLoads(system, symbols)
    n = len(model.q)
    zero = np.zeros((1, n))
    p = _values(spec)
    at_rest = loads(zero, zero, zero, values)[0]
    np.testing.assert_allclose(at_rest, [p[s.normal_load.name] for s in system.supports],
                               rtol=1e-12)
    rng = np.random.default_rng(3)
    q, qd, qdd = (rng.normal(size=(20, n)) for _ in range(3))
    total = sum(b.mass.xreplace(spec.values()) for b in system.bodies) * p["g"]
    np.testing.assert_allclose(loads(q, qd, qdd, values).sum(axis=1), float(total),
                               rtol=1e-12)
    # braking straight ahead: every body decelerates at a along the world x
    names = [c.name for c in model.q]
    brake = np.zeros((1, n))
    a = -2.0
    brake[0, names.index("x_A")] = a
    for k in ("alpha1", "alpha2"):
        brake[0, names.index(k)] = a / p["r"]
    for k in ("phi1", "phi2"):
        brake[0, names.index(k)] = a / p["rt"]
    braking = loads(zero, zero, brake, values)[0]
    cart = [i for i, s in enumerate(system.supports) if s.group == 1]
    # the cart's pitch balance about the ball, hand-written: the wheels' share changes by
    # (inertia force at the centres of mass' heights + the wheels' spin-up) / Lt
    m_t, m_w, ht, rt, Iws = (p[k] for k in ("mt", "mw", "ht", "rt", "Iws"))
    shift = (m_t * a * ht + 2 * m_w * a * rt + 2 * Iws * a / rt) / p["Lt"]
    assert braking[cart].sum() - at_rest[cart].sum() == pytest.approx(shift, rel=1e-10)


def test_coasting_keeps_the_energy_and_the_trailer_rolls(derived):
    """No torque, no rolling resistance: the kinetic energy stays to 1e-12 over 10 s and
    the cart's axle never moves sideways."""
    c = compile_model(derived("tractor_trailer")).with_parameters(f1=0.0, f2=0.0, ft=0.0)
    q0 = np.zeros(c.n)
    names = list(c.coordinate_names)
    q0[names.index("psi1")] = 0.6                       # articulated at the start
    run = simulate(c, q0, np.array([6.0, 3.0]), np.zeros(c.k), 10.0, friction="sign",
                   rtol=1e-13, atol=1e-14)
    T = np.array([0.5 * u @ c.mass_matrix(q) @ u for q, u in zip(run.q, run.u)])
    np.testing.assert_allclose(T, T[0], rtol=1e-12)
    p = c.parameters
    ix, iy, ib, ip = (names.index(k) for k in ("x_A", "y_A", "beta", "psi1"))
    for q, u in zip(run.q[::50], run.u[::50]):
        qd = c.qdot(q, u)
        b, psi = q[ib], q[ip]
        hitch = np.array([qd[ix], qd[iy]]) - p["Lh"] * qd[ib] * np.array([-np.sin(b),
                                                                         np.cos(b)])
        axle = hitch - p["Lt"] * qd[ip] * np.array([-np.sin(psi), np.cos(psi)])
        assert abs(axle @ [-np.sin(psi), np.cos(psi)]) < 1e-12
    assert np.ptp(run.q[:, ip]) > 0.5                    # the cart really swung


def test_the_type_is_the_tractors():
    """A trailer's wheels fix its own heading's rate, not the chassis's motion."""
    assert mobility(appell.load_robot("tractor_trailer")).type == (2, 0)


@pytest.mark.slow
def test_a_train_of_trailers_in_a_file(tmp_path):
    """Two carts in a chain: the second is hitched to the first and gets its heading."""
    text = BUILTIN.read_text()
    start = text.index("[[trailer]]")
    end = text.index("# What references")
    block = text[start:end]
    second = (block.replace('name = "cart"', 'name = "cart2"').replace('"psi1"', '"psi2"')
              .replace('"c1"', '"d1"').replace('"c2"', '"d2"').replace('"phi1"', '"phi3"')
              .replace('"phi2"', '"phi4"').replace('"Nc1"', '"Nd1"')
              .replace('"Nc2"', '"Nd2"').replace('hitch = ["-Lh", 0]', 'hitch = ["-Lt", 0]'))
    path = tmp_path / "two.toml"
    path.write_text(text[:end] + second + text[end:])
    spec = appell.load_robot(path)
    assert spec.coordinate_names[-6:] == ("psi1", "phi1", "phi2", "psi2", "phi3", "phi4")
    p, q = _values(spec), _values(appell.load_robot("tractor_trailer"))
    # the second cart, the same as the first, hangs on the first's axle line: the first
    # cart's wheels take its hitch load, the tractor's loads stay as they were
    hitch = (q["mt"] + 2 * q["mw"]) * q["g"] - q["Nc1"] - q["Nc2"]
    assert p["Nd1"] == pytest.approx(q["Nc1"], rel=1e-12)
    assert p["Nc1"] + p["Nc2"] - q["Nc1"] - q["Nc2"] == pytest.approx(hitch, rel=1e-12)
    assert p["N3"] == pytest.approx(q["N3"], rel=1e-12)
    model = appell.derive(spec)
    assert model.intermediates                   # the chain is solved block by block
    # the second cart's axle rolls without sliding, hitched on the first cart's axle
    c = compile_model(model)
    names = list(c.coordinate_names)
    rng = np.random.default_rng(5)
    L = c.parameters["Lt"]
    for _ in range(5):
        q = rng.uniform(-1, 1, c.n)
        qd = c.qdot(q, rng.normal(size=2))
        p1, p2 = q[names.index("psi1")], q[names.index("psi2")]
        w1, w2 = qd[names.index("psi1")], qd[names.index("psi2")]
        b, wb = q[names.index("beta")], qd[names.index("beta")]
        left = lambda a: np.array([-np.sin(a), np.cos(a)])
        hitch1 = qd[[names.index("x_A"), names.index("y_A")]] - c.parameters["Lh"] * wb * left(b)
        axle1 = hitch1 - L * w1 * left(p1)                  # = hitch of cart 2
        assert abs(axle1 @ left(p1)) < 1e-12
        assert abs((axle1 - L * w2 * left(p2)) @ left(p2)) < 1e-12


@pytest.mark.parametrize("edit, key, message", [
    (('driven = true', None), "trailer[0].wheel[0]", "fixed and passive"),
    (('name = "c1"', 'name = "1"'), "trailer[0].wheel[0].name", "already used"),
    (('hitch = ["-Lh", 0]', 'hitch = "-Lh"'), "trailer[0].hitch", "list of two"),
    (('center_of_mass = ["-Lg", 0]', 'center_of_mass = ["Lg", 0]'),
     "trailer[0].center_of_mass", "outside the support polygon"),
    (('heading = "psi1"', 'heading = "beta"'), "trailer[0].heading", "already used"),
    (('name = "cart"', 'name = "cart"\ncolour = "red"'), "trailer[0].colour", "unknown key"),
])
def test_hostile_trailers_are_refused_by_key(tmp_path, edit, key, message):
    text = BUILTIN.read_text()
    old, new = edit
    if new is None:             # a driven wheel on the cart
        text = text.replace('angle = "phi1"', 'angle = "phi1"\ndriven = true\ntorque = "M9"')
    else:
        assert old in text
        text = text.replace(old, new, 1) if old != 'name = "c1"' else text.replace(old, new)
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(appell.RobotFileError) as err:
        appell.load_robot(path)
    assert err.value.key == key and message in err.value.reason


def test_too_many_trailers_are_refused_before_building(tmp_path):
    text = BUILTIN.read_text()
    block = text[text.index("[[trailer]]"):text.index("# What references")]
    path = tmp_path / "long.toml"
    path.write_text(text + "\n" + block * 11)
    with pytest.raises(appell.RobotFileError) as err:
        appell.load_robot(path)
    assert err.value.key == "trailer" and "at most 10" in err.value.reason


def test_the_emulator_refuses_a_robot_with_trailers():
    from appell.emulator.world import World
    with pytest.raises(appell.AppellError, match="does not pull trailers"):
        World("tractor_trailer")


@pytest.mark.parametrize("edit, key, message", [
    # both wheels turned: their axles are parallel, not one line, and the cart would lock
    (lambda t: t.replace('angle = "phi1"', 'angle = "phi1"\norientation = "pi/6"')
     .replace('angle = "phi2"', 'angle = "phi2"\norientation = "pi/6"'),
     "trailer[0].wheel", "axles do not lie on one line"),
    (lambda t: t.replace('position = ["-Lt", "-bt"]', 'position = [0, "-bt"]')
     .replace('position = ["-Lt", "bt"]', 'position = [0, "bt"]'),
     "trailer[0].wheel", "passes through its hitch"),
    (lambda t: t.replace('angle = "phi1"', 'angle = "phi1"\ntorque = "M9"'),
     "trailer[0].wheel[0]", "no torque or motor"),
    (lambda t: t.replace('center_of_mass = ["-Lg", 0]', 'centre_of_mass = ["-Lg", 0]'),
     "trailer[0].center_of_mass", "'centre_of_mass': misspelt?"),
])
def test_trailers_that_could_not_follow_or_are_misspelt_are_refused(tmp_path, edit, key,
                                                                     message):
    path = tmp_path / "bad.toml"
    path.write_text(edit(BUILTIN.read_text()))
    with pytest.raises(appell.RobotFileError) as err:
        appell.load_robot(path)
    assert err.value.key == key and message in err.value.reason


def test_a_folding_trailer_is_reported():
    """Past 90 degrees against the tractor the cart has jackknifed: inverse and track say
    so; the angle is the heading difference, wrapped (a turn of 2 pi is no fold)."""
    from appell.robots.spec import articulation_angles, jackknife_notes
    spec = appell.load_robot("tractor_trailer")
    names = spec.coordinate_names
    q = np.zeros((3, len(names)))
    q[:, names.index("beta")] = [0.0, 1.0, 7.0]
    q[:, names.index("psi1")] = [0.5, 3.0, 7.2 + 2 * np.pi]
    np.testing.assert_allclose(articulation_angles(spec, names, q)[:, 0], [0.5, 2.0, 0.2])
    notes = jackknife_notes(spec, names, np.array([0.0, 1.0, 2.0]), q)
    assert len(notes) == 1 and "cart folds to 115 degrees" in notes[0] and "t = 1 s" in notes[0]
    assert jackknife_notes(spec, names, np.zeros(1), q[:1]) == []
