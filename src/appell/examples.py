"""Systems built with the Python API, for what robot files do not cover.

``tractor_with_trailers(n)`` is a differential-drive tractor (AmigoBot-like)
pulling ``n`` trailers in a chain, each hitched at a point behind the body in
front of it and rolling on an axle of two wheels.  It has two degrees of
freedom whatever ``n`` is, and grows by three coordinates and three independent
constraints per trailer: a family for measuring how derivation time grows.

Its normal loads come from the statics of each trailer on its axle and hitch (a
ball), as for a robot file's ``[[trailer]]`` tables; this builds the same tables.

Each trailer's heading is a coordinate: ``psi_i``, its absolute heading (the
default), or ``theta_i``, its articulation angle relative to the body in front
(``headings="relative"``).  Absolute headings keep every position a sum of one
term per body; articulation angles make the last trailer's a sine of a sum of
N angles, 2^N terms once multiplied out.
"""
from __future__ import annotations

from dataclasses import replace

import sympy as sp

from .robots import build_system, load_robot
from .robots.parts import Trailer, Wheel
from .symbolic.system import MechanicalSystem, Parameter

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
    """The tractor robot file's system with ``n`` trailers appended (as ``[[trailer]]``
    tables would: :func:`appell.robots.build.build_system` builds them)."""
    if headings not in ("absolute", "relative"):
        raise ValueError(f"headings must be 'absolute' or 'relative', not {headings!r}")
    base = load_robot(tractor)
    P = {k: sp.Symbol(k, positive=True) for k in _TRAILER_VALUES}
    parameters = dict(base.parameters)
    parameters.update({k: Parameter(k, P[k], v, *_TRAILER_DESCRIPTIONS[k], "example value")
                       for k, v in _TRAILER_VALUES.items()})
    angle = "psi" if headings == "absolute" else "theta"
    trailers = []
    for i in range(1, n + 1):
        wheels = tuple(Wheel(f"{i}{side}", "fixed", (-P["Lt"], y), sp.Integer(0), P["rt"],
                             P["mw"], P["Iws"], P["Iwd"], False, f"phi{i}{side}", None,
                             f"Nt{i}{side}", P["ft"])
                       for side, y in (("a", -P["bt"]), ("b", P["bt"])))
        # the hitch is Lh behind the tractor's reference point or the trailer's hitch
        trailers.append(Trailer(f"t{i}", f"{angle}{i}", (-P["Lh"], sp.Integer(0)), P["mt"],
                                P["It"], (-P["Lt"] / 2, sp.Integer(0)), sp.Integer(0),
                                wheels, relative=headings == "relative"))
    spec = replace(base, name=f"{base.name}_with_{n}_trailers", parameters=parameters,
                   trailers=tuple(trailers))
    return build_system(spec)
