"""Systems built with the Python API, for what robot files do not cover.

``tractor_with_trailers(n)`` is a differential-drive tractor (AmigoBot-like)
pulling ``n`` trailers in a chain, each hitched at a point behind the body in
front of it and rolling on an axle of two wheels.  It has two degrees of
freedom whatever ``n`` is, and grows by three coordinates and three independent
constraints per trailer: a family for measuring how derivation time grows.

Each trailer's heading is a coordinate: ``psi_i``, its absolute heading (the
default), or ``theta_i``, its articulation angle relative to the body in front
(``headings="relative"``).  Absolute headings keep every position a sum of one
term per body; articulation angles make the last trailer's a sine of a sum of
N angles, 2^N terms once multiplied out.
"""
from __future__ import annotations

import sympy as sp

from .robots import build_system, load_robot
from .symbolic.kinematics import Rotation, Translation, coordinates, orientation, position
from .symbolic.system import (APPLIED, Body, Force, MechanicalSystem, Parameter,
                              RollingContact, Torque)

_TRAILER_VALUES = {"mt": 1.0, "It": 0.02, "Lh": 0.15, "Lt": 0.3, "bt": 0.1, "rt": 0.04,
                   "mw": 0.05, "Iws": 4e-5, "Iwd": 2.2e-5, "ft": 0.0008}
_TRAILER_DESCRIPTIONS = {
    "mt": ("kg", "trailer mass"), "It": ("kg m^2", "trailer yaw inertia"),
    "Lh": ("m", "hitch behind the reference point of the body in front"),
    "Lt": ("m", "trailer axle behind its hitch"), "bt": ("m", "half the trailer track"),
    "rt": ("m", "trailer wheel radius"), "mw": ("kg", "trailer wheel mass"),
    "Iws": ("kg m^2", "trailer wheel spin inertia"),
    "Iwd": ("kg m^2", "trailer wheel diametral inertia"),
    "ft": ("m", "trailer wheel rolling-resistance lever arm"),
}


def tractor_with_trailers(n: int, tractor: str = "amigobot",
                          headings: str = "absolute") -> MechanicalSystem:
    """The tractor robot file's system with ``n`` trailers appended."""
    if headings not in ("absolute", "relative"):
        raise ValueError(f"headings must be 'absolute' or 'relative', not {headings!r}")
    base = build_system(load_robot(tractor))
    names = list(base.coords.names)
    angle = "psi" if headings == "absolute" else "theta"
    for i in range(1, n + 1):
        names += [f"{angle}{i}", f"phi{i}a", f"phi{i}b"]
    coords = coordinates(names)          # same names, same symbols as the tractor's
    P = {k: sp.Symbol(k, positive=True) for k in _TRAILER_VALUES}
    g = next(p.symbol for p in base.parameters if p.name == "g")
    q = dict(zip(names, coords.q))
    bodies, contacts, loads = list(base.bodies), list(base.contacts), list(base.loads)
    front = (Translation((q["x_A"], q["y_A"], 0)), Rotation("z", q["beta"]))
    heading = q["beta"]
    extra = []
    for i in range(1, n + 1):
        if headings == "relative":   # theta_i: trailer i relative to the body in front
            frame = (*front, Translation((-P["Lh"], 0, 0)), Rotation("z", q[f"theta{i}"]))
        else:                        # psi_i: the hitch placed in the world, then turned
            hitch = position(front, (-P["Lh"], 0, 0))
            heading = q[f"psi{i}"]
            frame = (Translation(tuple(hitch)), Rotation("z", heading))
        bodies.append(Body(f"trailer{i}", (*frame, Translation((-P["Lt"] / 2, 0, 0))),
                           P["mt"], sp.diag(0, 0, P["It"])))
        R = orientation(frame)
        for side, y in (("a", -P["bt"]), ("b", P["bt"])):
            hub = (*frame, Translation((-P["Lt"], y, P["rt"])))
            wheel = f"trailer{i}{side}"
            spin = q[f"phi{i}{side}"]
            bodies.append(Body(wheel, (*hub, Rotation("y", spin)), P["mw"],
                               sp.diag(P["Iwd"], P["Iws"], P["Iwd"])))
            contacts.append(RollingContact(
                wheel, wheel, position(hub, (0, 0, -P["rt"])), (R * sp.Matrix([1, 0, 0]),
                                                                R * sp.Matrix([0, 1, 0])),
                (sp.Symbol(f"T{i}{side}", real=True), sp.Symbol(f"T0{i}{side}", real=True))))
            N = sp.Symbol(f"Nt{i}{side}", positive=True)
            loads.append(Torque(f"rolling_resistance_{wheel}", wheel, R * sp.Matrix([0, 1, 0]),
                                -N * P["ft"] * sp.sign(coords.qd[names.index(spin.name)]),
                                APPLIED))
            # The trailer's centre of mass is midway between hitch and axle: the axle
            # carries half its weight, a quarter per wheel (the tractor's share is ignored).
            extra.append(Parameter(N.name, N, (_TRAILER_VALUES["mt"] / 4
                                               + _TRAILER_VALUES["mw"]) * 9.80665, "N",
                                   f"normal load on wheel {side} of trailer {i}",
                                   "statics: trailer centre of mass midway between hitch and "
                                   "axle, so the axle carries half its weight"))
        front = frame
    for b in bodies[len(base.bodies):]:
        loads.append(Force(f"gravity_{b.name}", b.name, position(b.chain),
                           sp.Matrix([0, 0, -b.mass * g]), APPLIED))
    params = (*base.parameters, *extra,
              *(Parameter(k, P[k], v, *_TRAILER_DESCRIPTIONS[k], "example value")
                for k, v in _TRAILER_VALUES.items()))
    return MechanicalSystem(f"{base.name}_with_{n}_trailers", coords, tuple(bodies),
                            tuple(contacts), tuple(loads), base.independent, base.inputs,
                            params)
