"""Checks of a model against its robot file read afresh, not through the spec reader.

Lagrange's and Kane's sides of :mod:`appell.verify.report` are both built from the
same :class:`~appell.robots.spec.RobotSpec`, so a figure that reading drops (the car's
``fork_yaw_inertia`` without a ``fork_mass``, issue 23) or misplaces is missing from
both and they still agree.  The checks here read the TOML document with ``tomllib``
themselves and walk its tables with their own code:

* :func:`parameter_coverage`: every parameter the file defines reaches the built
  system (a body, a contact, a load, a support, gravity or the slope), unless only
  keys that are not mechanical use it ([limits], [emulator], a motor's electrical
  figures, which the actuator model reads);
* :func:`statics_balance`: the static normal loads carry the weight of every body the
  model builds and balance its moment (the tricycle's fork, issue 23);
* :func:`kinetic_energy_agrees`: 1/2 u^T M u equals the kinetic energy summed over the
  file's tables, written out here in planar kinematics, at random states.

Each returns (verdict, one line); a failing line names the robot file's key.
Expressions are parsed by :func:`appell.robots.expressions.parse_expression` (never
evaluated as code: a robot file is untrusted input), nothing else of the spec reader.
"""
from __future__ import annotations

import math
import re
import tomllib

import numpy as np
import sympy as sp

from ..robots.expressions import parse_expression
from ..symbolic.kinematics import orientation, position
from ..symbolic.system import Force, MechanicalSystem, Torque

#: Sections whose keys describe the mechanics (and must reach the built system).
MECHANICAL = ("chassis", "wheel", "passive_castor", "payload", "trailer", "ground")
#: A motor's figures that the actuator model reads, not the mechanical system.
ELECTRICAL = {"resistance", "inductance", "torque_constant", "back_emf_constant",
              "gear_efficiency", "max_voltage", "max_current"}
#: Keys whose strings are new names, not expressions of the parameters.
NAMES = {"name", "type", "angle", "normal_load", "torque", "steering", "swivel",
         "steering_torque", "heading", "driven"}
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def robot_document(source) -> dict:
    """The TOML document of a robot file (a path) or a built-in (its name), read with
    tomllib; a RobotFileError when there is none."""
    from ..robots.source import read_robot_text
    text, _ = read_robot_text(source)
    return tomllib.loads(text)


def document_of(spec, source=None) -> dict | None:
    """The document of the file ``spec`` was loaded from (``source``, a path or built-in
    name, or else its label: a built-in's is "<name>.toml"), or None when the spec is not
    what that file reads (made or changed in Python after loading: dataclasses.replace,
    ``with_payload``) or there is no file: the file checks have nothing to compare with."""
    from ..errors import RobotFileError
    from ..robots.spec import builtin_robots, parse_robot
    label = str(spec.file)
    stem = label[:-5] if label.endswith(".toml") else label
    candidates = [source] if source is not None else [label] + (
        [stem] if stem in builtin_robots() else [])
    for candidate in candidates:
        try:
            doc = robot_document(candidate)
            if parse_robot(doc, spec.file) == spec:
                return doc
        except (RobotFileError, tomllib.TOMLDecodeError):
            continue
    return None


def _strings(node, key=""):
    """(dotted key, string) for every string under ``node``, as the file's keys read."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _strings(v, f"{key}.{k}" if key else str(k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _strings(v, f"{key}[{i}]")
    elif isinstance(node, str):
        yield key, node


def _last(key: str) -> str:
    return re.sub(r"\[\d+\]$", "", key.rsplit(".", 1)[-1])


def referencing_keys(doc: dict) -> tuple[dict, dict]:
    """(mechanical, elsewhere): parameter name -> the keys whose expressions name it."""
    names = set(doc.get("parameters", {}))
    mechanical, elsewhere = {}, {}
    for section, node in doc.items():
        if section in ("robot", "parameters"):
            continue
        for key, text in _strings(node, section):
            last = _last(key)
            if last in NAMES:
                continue
            into = elsewhere if (section not in MECHANICAL or
                                 (".motor." in key and last in ELECTRICAL)) else mechanical
            for name in set(_IDENTIFIER.findall(text)) & names:
                into.setdefault(name, []).append(key)
    return mechanical, elsewhere


def system_symbols(system: MechanicalSystem) -> set[str]:
    """The names of every symbol in the built system: its bodies (placement, mass,
    inertia), contacts, loads and supports, gravity and slope."""
    exprs = [system.gravity, system.slope]
    for b in system.bodies:
        exprs += [position(b.chain), orientation(b.chain), b.mass, b.inertia]
    for c in system.contacts:
        exprs += [c.point, *c.directions]
    for load in system.loads:
        if isinstance(load, Torque):
            exprs += [load.axis, load.magnitude]
        elif isinstance(load, Force):
            exprs += [load.point, load.vector]
    for s in system.supports:
        exprs += [s.point, s.friction_coefficient]
    found = set()
    for e in exprs:
        if e is not None:
            found |= {str(s) for s in sp.sympify(e).free_symbols}
    return found


def parameter_coverage(system: MechanicalSystem, doc: dict) -> tuple[bool, str]:
    """Every parameter of the file is in the built system, or used only by keys that are
    not mechanical; one that a mechanical key names and the system lacks, or that no
    key uses at all, is named with the key."""
    mechanical, elsewhere = referencing_keys(doc)
    present = system_symbols(system)
    missing, unused = [], []
    for name in doc.get("parameters", {}):
        if name in present:
            continue
        if name in mechanical:
            missing += [f"{key} = {_value_text(doc, key)} names {name}" for key in
                        mechanical[name]]
        elif name not in elsewhere:
            unused.append(f"parameters.{name}")
    if missing:
        return False, "; ".join(missing) + ", which is not in the model (the build drops it)"
    if unused:
        return False, f"{', '.join(unused)}: defined, but no key of the file uses it"
    return True, f"{len(doc.get('parameters', {}))} parameters, read with tomllib"


def _value_text(doc: dict, key: str) -> str:
    node = doc
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", key):
        node = node[int(part[1:-1])] if part.startswith("[") else node[part]
    return repr(node)


def _body_keys(doc: dict) -> dict[str, str]:
    """Body name (as appell.robots.build names them) -> the file key of its mass."""
    out = {"chassis": "chassis.mass"}
    for i, w in enumerate(doc.get("wheel", [])):
        out[f"wheel_{w.get('name')}"] = f"wheel[{i}].mass"
        out[f"fork_{w.get('name')}"] = f"wheel[{i}].fork_mass"
    for i, p in enumerate(doc.get("payload", [])):
        out[f"payload_{p.get('name')}"] = f"payload[{i}].mass"
    for i, t in enumerate(doc.get("trailer", [])):
        out[f"trailer_{t.get('name')}"] = f"trailer[{i}].mass"
        for j, w in enumerate(t.get("wheel", [])):
            out[f"wheel_{w.get('name')}"] = f"trailer[{i}].wheel[{j}].mass"
    return out


def statics_balance(system: MechanicalSystem, doc: dict | None = None,
                    tol: float = 1e-9) -> tuple[bool, str]:
    """The normal loads (the model's parameters) against the bodies the model builds, at
    rest with every coordinate 0: sum N = sum m g cos(slope), and sum N (x, y) = sum m g
    cos(slope) (x, y) of their centres of mass.  Hitch forces are internal to the whole
    train, so they drop out.  On a failure the body whose weight is the gap is named."""
    values = system.values
    rest = {q: sp.Integer(0) for q in system.coords.q}
    at = lambda e: float(sp.sympify(e).xreplace(rest).xreplace(values))
    g = at(system.gravity) * (math.cos(at(system.slope)) if system.slope is not None else 1)
    bodies = [(b.name, at(b.mass) * g, at(position(b.chain)[0]), at(position(b.chain)[1]))
              for b in system.bodies if b.mass != 0]
    loads = [(values[s.normal_load], at(s.point[0]), at(s.point[1])) for s in system.supports]
    W = sum(w for _, w, _, _ in bodies)
    sums = np.array([sum(n for n, _, _ in loads), sum(n * x for n, x, _ in loads),
                     sum(n * y for n, _, y in loads)])
    want = np.array([W, sum(w * x for _, w, x, _ in bodies), sum(w * y for _, w, _, y in bodies)])
    scale = W * max(1.0, max(math.hypot(x, y) for _, x, y in loads))
    if np.all(np.abs(sums - want) <= tol * scale):
        return True, f"{len(loads)} loads carry {W:.6g} N of {len(bodies)} bodies"
    gap = want[0] - sums[0]
    keys = _body_keys(doc or {})
    culprit = next((name for name, w, _, _ in bodies if abs(w - gap) <= 1e-6 * W), None)
    which = (f"{keys.get(culprit, culprit)}: the statics leave out the weight of body "
             f"{culprit}, {gap:.6g} N; ") if culprit else ""
    return False, (f"{which}the normal loads sum to {sums[0]:.6g} N with moment "
                   f"({sums[1]:.6g}, {sums[2]:.6g}) N m, the bodies weigh {W:.6g} N with "
                   f"moment ({want[1]:.6g}, {want[2]:.6g}) N m")


# ----------------------------------------------------------------------------
# The kinetic energy from the file's tables

class _Frame:
    """A planar frame: origin (x, y), its velocity, heading th and turn rate w."""

    def __init__(self, x, y, vx, vy, th, w):
        self.x, self.y, self.vx, self.vy, self.th, self.w = x, y, vx, vy, th, w

    def point(self, dx, dy):
        """Position and velocity of the point (dx, dy) of this frame: v_O + w z x (R d)."""
        c, s = math.cos(self.th), math.sin(self.th)
        rx, ry = c * dx - s * dy, s * dx + c * dy
        return self.x + rx, self.y + ry, self.vx - self.w * ry, self.vy + self.w * rx

    def turned(self, dx, dy, angle, rate):
        """The frame at (dx, dy) of this one, turned by ``angle`` relative to it."""
        x, y, vx, vy = self.point(dx, dy)
        return _Frame(x, y, vx, vy, self.th + angle, self.w + rate)


def file_kinetic_energy(doc: dict, values: dict[str, float], q: dict[str, float],
                        qd: dict[str, float]) -> list[tuple[str, float]]:
    """(file key, its term of T) for every inertia the file gives, at coordinates ``q``
    and their rates ``qd`` (by name), the parameters at ``values`` (by name).

    Planar motion: a body moving with velocity v and turning about the vertical at w has
    1/2 m v^2 + 1/2 I_z w^2; a wheel (or rotor) turning also at s about its horizontal
    axle adds 1/2 I_s s^2 and its vertical turn meets a diametral moment (robot-file.md:
    principal moments (I_d, I_s, I_d) about the wheel's axes)."""
    symbols = {name: sp.Symbol(name) for name in doc["parameters"]}
    numbers = {symbols[k]: v for k, v in values.items() if k in symbols}

    def ev(raw) -> float:
        if isinstance(raw, (int, float)):
            return float(raw)
        return float(parse_expression(raw, symbols).xreplace(numbers))

    terms: list[tuple[str, float]] = []

    def body(key, table, frame, mass_key, com, inertia_key):
        _, _, vx, vy = frame.point(*com)
        terms.append((f"{key}.{mass_key}", ev(table[mass_key]) * (vx * vx + vy * vy) / 2))
        terms.append((f"{key}.{inertia_key}", ev(table[inertia_key]) * frame.w ** 2 / 2))

    def wheels(prefix, tables, F: _Frame):
        for i, w in enumerate(tables):
            key, kind = f"{prefix}wheel[{i}]", w.get("type", "fixed")
            spin = qd[w["angle"]]
            if kind in ("castor", "steered"):
                steer = w["swivel"] if kind == "castor" else w["steering"]
                where = w["pivot"] if kind == "castor" else w["position"]
                fork = F.turned(ev(where[0]), ev(where[1]), q[steer], qd[steer])
                trail = ev(w.get("trail", 0))
                hub = fork.turned(-trail, 0, 0, 0)
                _, _, vx, vy = fork.point(-trail / 2, 0)
                terms.append((f"{key}.fork_mass", ev(w.get("fork_mass", 0)) * (vx * vx + vy * vy) / 2))
                terms.append((f"{key}.fork_yaw_inertia",
                              ev(w.get("fork_yaw_inertia", 0)) * fork.w ** 2 / 2))
            else:
                hub = F.turned(ev(w["position"][0]), ev(w["position"][1]),
                               ev(w.get("orientation", 0)), 0)
            _, _, vx, vy = hub.point(0, 0)
            terms.append((f"{key}.mass", ev(w["mass"]) * (vx * vx + vy * vy) / 2))
            terms.append((f"{key}.spin_inertia", ev(w["spin_inertia"]) * spin ** 2 / 2))
            terms.append((f"{key}.diametral_inertia", ev(w["diametral_inertia"]) * hub.w ** 2 / 2))
            m = w.get("motor")
            if m is not None:     # its rotor turns gear_ratio times the wheel, on its axle
                n, Js = ev(m["gear_ratio"]), ev(m["rotor_inertia"])
                Jd = ev(m["rotor_diametral_inertia"]) if "rotor_diametral_inertia" in m \
                    else Js / 2
                terms.append((f"{key}.motor.rotor_inertia", Js * (n * spin) ** 2 / 2))
                terms.append((f"{key}.motor.rotor_diametral_inertia", Jd * hub.w ** 2 / 2))

    x, y, beta = doc["robot"].get("pose", ["x_A", "y_A", "beta"])
    A = _Frame(q[x], q[y], qd[x], qd[y], q[beta], qd[beta])
    ch = doc["chassis"]
    body("chassis", ch, A, "mass", [ev(c) for c in ch["center_of_mass"]], "yaw_inertia")
    for i, p in enumerate(doc.get("payload", [])):
        px, py, _ = (ev(c) for c in p["center_of_mass"])
        _, _, vx, vy = A.point(px, py)
        terms.append((f"payload[{i}].mass", ev(p["mass"]) * (vx * vx + vy * vy) / 2))
        izz = ev(p.get("inertia", [0, 0, 0])[2])
        terms.append((f"payload[{i}].inertia[2]", izz * A.w ** 2 / 2))
    wheels("", doc["wheel"], A)
    front = A
    for i, t in enumerate(doc.get("trailer", [])):
        hx, hy = (ev(c) for c in t["hitch"])
        hitch_x, hitch_y, hvx, hvy = front.point(hx, hy)
        T = _Frame(hitch_x, hitch_y, hvx, hvy, q[t["heading"]], qd[t["heading"]])
        body(f"trailer[{i}]", t, T, "mass", [ev(c) for c in t["center_of_mass"]],
             "yaw_inertia")
        wheels(f"trailer[{i}].", t["wheel"], T)
        front = T
    return terms


def kinetic_energy_agrees(model, doc: dict, points: int = 5, seed: int = 3,
                          tol: float = 1e-9) -> tuple[bool, str]:
    """1/2 u^T M u against :func:`file_kinetic_energy` at random states (q, u and the
    parameters drawn by :func:`~appell.verify.compare.model_points`, q-dot = D u).  On a
    failure the file key whose term equals the gap is named."""
    from .compare import model_points
    names = [str(s) for s in model.system.coords.q]
    worst, detail = 0.0, ""
    for point in model_points(model, points, 30, seed):
        u = sp.Matrix(model.u)
        qd = [float(v) for v in sp.N((model.D * u).xreplace(point), 30)]
        appell = float(sp.N((u.T * model.M * u)[0, 0].xreplace(point), 30)) / 2
        values = {str(k): float(v) for k, v in point.items() if k not in model.u}
        q = {n: values[n] for n in names}
        terms = file_kinetic_energy(doc, values, q, dict(zip(names, qd)))
        T = sum(v for _, v in terms)
        err = abs(appell - T) / max(abs(T), 1e-300)
        if err > worst:
            worst = err
            gap = T - appell
            key = next((k for k, v in terms if v and abs(v - gap) <= 1e-6 * abs(T)), None)
            detail = ((f"{key}: its term of the kinetic energy ({gap:.4g} J) is not in M; "
                       if key else "") + f"1/2 u^T M u = {appell:.10g} J where the file's "
                      f"bodies give {T:.10g} J (a random state)")
    if worst <= tol:
        return True, f"{points} random states, largest relative difference {worst:.1e}"
    return False, detail
