"""From a robot file to a mechanical system: bodies, rolling contacts and loads.

Each wheel kind is one function yielding its bodies, contacts and loads
(Campion, Bastin and d'Andrea-Novel's classification; fixed and castor wheels
here).  The chassis frame has its origin at the reference point A on the
ground, x forward, y to the left, z up; its pose is (x_A, y_A, beta).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import sympy as sp

from ..errors import RobotFileError
from ..symbolic.kinematics import (Coordinates, Rotation, Translation, coordinates,
                                   orientation, position)
from ..symbolic.system import (APPLIED, INPUT, Body, Force, Hitch, MechanicalSystem,
                               Parameter, RollingContact, Support, Torque, gravity_vector)
from ..errors import ModelError
from ..symbolic.budget import what_swelled
from .parts import RobotSpec, Trailer, Wheel
from .statics import evaluate, support_loads

X, Y, Z = (sp.Matrix(v) for v in ([1, 0, 0], [0, 1, 0], [0, 0, 1]))


def _sym(coords: Coordinates, name: str) -> sp.Symbol:
    return coords.q[coords.index(name)]


def _speed(coords: Coordinates, name: str) -> sp.Symbol:
    return coords.qd[coords.index(name)]


def chassis_chain(spec: RobotSpec, coords: Coordinates):
    """T_A = Trans(x_A, y_A, 0) Rot_z(beta): the reference frame of the chassis."""
    x, y, beta = (_sym(coords, n) for n in spec.pose)
    return (Translation((x, y, 0)), Rotation("z", beta))


def wheel_parts(spec: RobotSpec, wheel: Wheel, coords: Coordinates, base):
    """Bodies, contact and loads of one wheel; the fork too for a castor or steered wheel
    (:func:`has_fork`).

    A fixed or castor wheel's contact point has no material velocity along the
    mounting x (rolling) and y (lateral): two constraints, two friction forces T, T0.
    A Swedish wheel's rollers turn freely, so only the velocity along the roller axis
    at the contact, e = sin(g) x + cos(g) y (g the rollers' angle to the axle y), is
    held: one constraint and one friction force T along e."""
    r, N = wheel.radius, sp.Symbol(wheel.normal_load, positive=True)
    if wheel.kind in ("fixed", "swedish"):
        px, py = wheel.position
        mount = (*base, Translation((px, py, r)), Rotation("z", wheel.orientation))
        trail, bodies = (), []
    else:
        px, py = wheel.position
        mount = (*base, Translation((px, py, r)), Rotation("z", _sym(coords, wheel.swivel)))
        trail = (Translation((-wheel.trail, 0, 0)),)
        bodies = []
        if has_fork(wheel):
            bodies.append(Body(f"fork_{wheel.name}", (*mount, Translation((-wheel.trail / 2, 0, 0))),
                               wheel.fork_mass, sp.diag(0, 0, wheel.fork_yaw_inertia)))
    hub = (*mount, *trail)
    chain = (*hub, Rotation("y", _sym(coords, wheel.angle)))
    Id, Is = wheel.diametral_inertia, wheel.spin_inertia
    bodies.append(Body(f"wheel_{wheel.name}", chain, wheel.mass, sp.diag(Id, Is, Id)))
    if wheel.motor is not None:
        bodies.append(rotor_body(wheel, hub, _sym(coords, wheel.angle)))
    R = orientation(hub)
    if wheel.kind == "swedish":
        g = wheel.roller_angle
        directions = (R * (sp.sin(g) * X + sp.cos(g) * Y),)
        forces = (sp.Symbol(f"T{wheel.name}", real=True),)
    else:
        directions = (R * X, R * Y)
        forces = (sp.Symbol(f"T{wheel.name}", real=True), sp.Symbol(f"T0{wheel.name}", real=True))
    contact = RollingContact(name=f"wheel_{wheel.name}", body=f"wheel_{wheel.name}",
                             point=position(hub, (0, 0, -r)), directions=directions,
                             forces=forces)
    axle = R * Y
    spin = _speed(coords, wheel.angle)  # the wheel's spin relative to the ground
    loads = []
    if wheel.rolling_resistance != 0:
        loads.append(Torque(f"rolling_resistance_{wheel.name}", f"wheel_{wheel.name}", axle,
                            -N * wheel.rolling_resistance * sp.sign(spin), APPLIED))
    if wheel.driven:
        loads.append(Torque(f"drive_{wheel.name}", f"wheel_{wheel.name}", axle,
                            sp.Symbol(wheel.torque, real=True), INPUT, reaction="chassis"))
    if wheel.steering_torque:       # about the vertical: the wheel turns with the steering
        loads.append(Torque(f"steer_{wheel.name}", f"wheel_{wheel.name}", Z,
                            sp.Symbol(wheel.steering_torque, real=True), INPUT,
                            reaction="chassis"))
    support = Support(contact.name, contact.point, N, contact.name, wheel.friction_coefficient)
    return bodies, contact, loads, support


def has_fork(wheel: Wheel) -> bool:
    """Whether a castor or steered wheel's fork is a body: when the file gives it a mass
    or a yaw inertia that is not the number 0.

    Not "a mass > 0": a steering knuckle given only its yaw inertia (the car) has one the
    steering feels (its moment about the steering axis), whose mass is counted in the
    chassis; and a figure written as a parameter keeps its body even at the value 0, so
    that a run-time change of the parameter (``with_parameters``, ``--vary``) reaches it."""
    return wheel.swivel is not None and (wheel.fork_mass != 0 or wheel.fork_yaw_inertia != 0)


def rotor_body(wheel: Wheel, hub, angle: sp.Symbol) -> Body:
    """The motor's rotor: on the wheel's axle, turning gear_ratio times the wheel's angle.

    Its mass is the chassis's (it moves with the hub); its spin inertia J_m enters M
    as n^2 J_m on the wheel's speed and its diametral inertia in the yaw, and the Appell
    function keeps its gyroscopic moment (which the normal loads feel).
    """
    m = wheel.motor
    chain = (*hub, Rotation("y", m.gear_ratio * angle))
    inertia = sp.diag(m.rotor_diametral_inertia, m.rotor_inertia, m.rotor_diametral_inertia)
    return Body(f"rotor_{wheel.name}", chain, sp.Integer(0), inertia)


def build_system(spec: RobotSpec) -> MechanicalSystem:
    """The mechanical system of a robot file (parameters include the normal loads)."""
    coords = coordinates(spec.coordinate_names)
    base = chassis_chain(spec, coords)
    ch = spec.chassis
    cx, cy = ch.center_of_mass
    bodies = [Body("chassis", (*base, Translation((cx, cy, ch.center_of_mass_height))),
                   ch.mass, sp.diag(0, 0, ch.yaw_inertia))]
    for load in spec.payloads:
        bodies.append(Body(f"payload_{load.name}", (*base, Translation(load.center_of_mass)),
                           load.mass, sp.diag(*load.inertia)))
    contacts, loads, supports = [], [], []
    for wheel in spec.wheels:
        b, c, l, s = wheel_parts(spec, wheel, coords, base)
        bodies += b
        contacts.append(c)
        loads += l
        supports.append(s)
    for castor in spec.passive_castors:
        supports.append(Support(f"castor_{castor.name}", position(base, (*castor.position, 0)),
                                sp.Symbol(castor.normal_load, positive=True)))
    hitches, front = [], base
    for group, trailer in enumerate(spec.trailers, start=1):
        frame = trailer_frame(trailer, front, coords)
        hitches.append(Hitch(f"hitch_{trailer.name}", position(frame), group - 1, group))
        cx, cy = trailer.center_of_mass
        bodies.append(Body(f"trailer_{trailer.name}",
                           (*frame, Translation((cx, cy, trailer.center_of_mass_height))),
                           trailer.mass, sp.diag(0, 0, trailer.yaw_inertia), group))
        for wheel in trailer.wheels:
            b, c, l, s = wheel_parts(spec, wheel, coords, frame)
            bodies += [replace(body, group=group) for body in b]
            contacts.append(c)
            loads += l
            supports.append(replace(s, group=group))
        front = frame
    g = spec.gravity
    weight = gravity_vector(g, spec.slope)
    for body in (b for b in bodies if b.mass != 0):
        loads.append(Force(f"gravity_{body.name}", body.name, position(body.chain),
                           body.mass * weight, APPLIED))
    inputs = tuple(sp.Symbol(name, real=True) for name in spec.input_names)
    parameters = (*spec.parameters.values(), *normal_load_parameters(spec))
    return MechanicalSystem(spec.name, coords, tuple(bodies), tuple(contacts), tuple(loads),
                            spec.independent_speeds, inputs, parameters, tuple(supports),
                            tuple(spec.pose), g, spec.slope, tuple(hitches))


def trailer_frame(trailer: Trailer, front, coords: Coordinates):
    """The trailer's frame: on the ground below its hitch, turned by its absolute heading
    (placed in the world, so no chain of angles builds up), or by its articulation angle
    relative to the body in front (``relative``)."""
    hitch, heading = trailer.hitch, _sym(coords, trailer.heading)
    if trailer.relative:
        return (*front, Translation((*hitch, 0)), Rotation("z", heading))
    return (Translation(tuple(position(front, (*hitch, 0)))), Rotation("z", heading))


def payload_values(spec: RobotSpec, mass: float, center_of_mass=(0.0, 0.0, 0.0),
                   inertia=(0.0, 0.0, 0.0)) -> dict[str, float]:
    """Parameter values that put a payload in a robot's slot (:func:`~appell.robots.spec.
    with_payload`): its figures and the normal loads the statics give with it, for
    ``CompiledModel.with_parameters``: a payload at run time, nothing derived again."""
    from .parts import broken_triangle, payload_slot_values
    values = payload_slot_values(mass, center_of_mass, inertia)
    if set(values) - set(spec.parameters):
        raise ModelError(f"{spec.name}: no payload slot (appell.robots.spec.with_payload)")
    if not all(np.isfinite(v) for v in values.values()) or mass < 0 or center_of_mass[2] < 0 \
            or min(inertia) < 0:
        raise ModelError("a payload needs a finite mass >= 0, a centre of mass at a height "
                         ">= 0 and moments >= 0")
    if broken_triangle(inertia) is not None:
        raise ModelError("a payload's moments break the triangle inequality of the inertia "
                         f"tensor: {tuple(inertia)} kg m^2")
    parameters = {k: (replace(p, value=float(values[k])) if k in values else p)
                  for k, p in spec.parameters.items()}
    loaded = replace(spec, parameters=parameters)
    try:
        normal = normal_load_parameters(loaded)
    except RobotFileError as exc:
        raise ModelError(f"{spec.name}: with that payload {exc.reason}") from None
    return {**values, **{p.name: p.value for p in normal}}


def normal_load_parameters(spec: RobotSpec) -> list[Parameter]:
    """Normal loads N_i from statics: the robot at rest, castors trailing straight back.

    Trailers first, from the last: each stands on its wheels and its hitch (a ball: no
    moment), and what its hitch carries weighs on the body in front at the ball."""
    values = spec.values()
    # On a slope the weight's normal component cos(a) m g is what the supports carry; how
    # its share between them shifts with the heading is the contact report's (load
    # transfer), not the rolling resistance's.
    tilt = np.cos(evaluate(spec.slope, values)) if spec.slope is not None else 1.0
    g = values[spec.gravity] * tilt
    out, carried = [], []                 # carried: (force, (x, y)) from the trailer behind
    for i in reversed(range(len(spec.trailers))):
        t = spec.trailers[i]
        parts = [(t.mass, t.center_of_mass)] + [(w.mass, w.position) for w in t.wheels]
        supports = [((0, 0), None, "")] + [(w.position, w.normal_load, f"wheel {w.name}")
                                           for w in t.wheels]
        N = _stand(spec, f"trailer[{i}]", f"trailer {t.name}", parts, carried, supports, g,
                   values, out)
        carried = [(N[0], t.hitch)]        # the hitch's load, down on the body in front
    parts = [(spec.chassis.mass, spec.chassis.center_of_mass)]
    parts += [(load.mass, load.center_of_mass[:2]) for load in spec.payloads]
    supports = []
    for w in spec.wheels:
        px, py = w.position
        contact = (px - w.trail, py) if w.kind == "castor" else (px, py)
        parts.append((w.mass, contact))          # the wheel's centre is above its contact
        if w.swivel is not None:               # castor or steered: its fork too
            parts.append((w.fork_mass, (px - w.trail / 2, py)))
        supports.append((contact, w.normal_load, f"wheel {w.name}"))
    supports += [(c.position, c.normal_load, f"passive castor {c.name}")
                 for c in spec.passive_castors]
    _stand(spec, "", "the robot", parts, carried, supports, g, values, out)
    order = [w.normal_load for w in spec.all_wheels] + [c.normal_load
                                                         for c in spec.passive_castors]
    return sorted(out, key=lambda p: order.index(p.name))


def _stand(spec, key, what, parts, carried, supports, g, values, out) -> np.ndarray:
    """One rigid group's statics: its ``parts`` (mass, (x, y)) and the ``carried`` forces
    on its ``supports`` ((x, y), load name, what); a support named None is a hitch, whose
    load may pull.  Appends the named loads' Parameters to ``out``; returns all loads."""
    masses = [evaluate(m, values) for m, _ in parts]
    forces = [m * g for m in masses] + [f for f, _ in carried]
    points = [p for _, p in parts] + [p for _, p in carried]
    weight = sum(forces)
    com = [sum(f * evaluate(p[k], values) for f, p in zip(forces, points)) / weight
           for k in range(2)]
    pts = [(evaluate(x, values), evaluate(y, values)) for (x, y), _, _ in supports]
    hitches = sum(name is None for _, name, _ in supports)
    try:
        N, indeterminate = support_loads(weight, com, pts, couplings=hitches)
    except ModelError as exc:
        # Supports too few or on one line: the wheels and castors are at fault;
        # otherwise they stand and the centre of mass lies outside their polygon.
        stands = len(pts) >= 3 and np.linalg.matrix_rank(
            np.array([[1.0, x, y] for x, y in pts])) == 3
        where = ", ".join(f"({x:.4g}, {y:.4g})" for x, y in pts)
        if stands:
            raise RobotFileError(spec.file, f"{key}.center_of_mass" if key else
                                 "chassis.center_of_mass",
                                 f"{exc}; {what}'s centre of mass ({com[0]:.4g}, "
                                 f"{com[1]:.4g}) m, supports at {where} m") from None
        kinds = "its hitch and wheels" if key else "wheels and passive castors"
        raise RobotFileError(spec.file, f"{key}.wheel" if key else "wheel",
                             f"{exc}; {len(pts)} support(s) ({kinds}) at {where} m") from None
    how = ("statically indeterminate: minimum-norm split" if indeterminate
           else f"statics of the three supports{' (hitch and wheels)' if key else ''}")
    how += ", cos(slope) of the weight" if spec.slope is not None else ""
    out += [Parameter(name, sp.Symbol(name, positive=True), float(n), "N",
                      f"normal load on {label}" + (f" of {what}" if key else ""),
                      f"{how}, {'load' if carried else 'weight'} {weight:.4g} N"
                      f"{' (its weight and the hitch load it carries)' if carried else ''} "
                      f"at centre of mass ({com[0]:.4g}, {com[1]:.4g}) m")
            for ((_, name, label), n) in zip(supports, N) if name is not None]
    return N


def expression_keys(spec: RobotSpec) -> list[tuple[str, sp.Expr]]:
    """(key, expression) for every expression of the robot file that enters the model."""
    out = []

    def add(key, value):
        if isinstance(value, (tuple, list)):
            for i, v in enumerate(value):
                add(f"{key}[{i}]", v)
        elif isinstance(value, sp.Basic):
            out.append((key, value))

    def wheels(prefix, group):
        for i, w in enumerate(group):
            key = f"{prefix}wheel[{i}]"
            position = "pivot" if w.kind == "castor" else "position"
            for name in ("radius", "mass", "spin_inertia", "diametral_inertia", "orientation",
                         "roller_angle", "trail", "fork_mass", "fork_yaw_inertia",
                         "rolling_resistance", "friction_coefficient"):
                add(f"{key}.{name}", getattr(w, name, None))
            add(f"{key}.{position}", w.position)
            if w.motor is not None:
                for name, value in vars(w.motor).items():
                    add(f"{key}.motor.{name}", value)

    ch = spec.chassis
    add("chassis.mass", ch.mass)
    add("chassis.yaw_inertia", ch.yaw_inertia)
    add("chassis.center_of_mass", ch.center_of_mass)
    add("chassis.center_of_mass_height", ch.center_of_mass_height)
    wheels("", spec.wheels)
    for i, t in enumerate(spec.trailers):
        key = f"trailer[{i}]"
        for name in ("mass", "yaw_inertia", "center_of_mass", "center_of_mass_height", "hitch"):
            add(f"{key}.{name}", getattr(t, name))
        wheels(f"{key}.", t.wheels)
    for i, load in enumerate(spec.payloads):
        for name in ("mass", "center_of_mass", "inertia"):
            add(f"payload[{i}].{name}", getattr(load, name))
    add("ground.slope", spec.slope)
    return out


def swelling_error(spec: RobotSpec, exc: BaseException) -> RobotFileError:
    """The one-line refusal of a derivation that outgrew its bounds (exc: a
    DerivationTooLarge, MemoryError or RecursionError), at the key whose expression holds
    the most irrational constants (what takes the derivation off its polynomial ring)."""
    from .expressions import irrational_nesting, irrationals
    # an angle's constants are those of its sine and cosine: sin(1/10**9) for 1e-9
    keys = [(k, sp.sin(e) + sp.cos(e) if k.endswith(("orientation", "roller_angle")) else e)
            for k, e in expression_keys(spec)]
    score = lambda item: (len(irrationals(item[1])), irrational_nesting(item[1]))
    key, e = max(keys, key=score)       # the first of the worst
    how = what_swelled(exc)
    if not irrationals(e):
        return RobotFileError(spec.file, "", f"the derivation outgrew its bounds ({how}): "
                              "the model is too large to derive")
    shown = ", ".join(sorted(str(a) for a in irrationals(e))[:3])
    return RobotFileError(spec.file, key, f"the derivation outgrew its bounds ({how}): "
                          f"the irrational constants of this key ({shown[:60]}) swell in "
                          "it; give them a name and a value in [parameters], so that the "
                          "derivation keeps them as symbols")
