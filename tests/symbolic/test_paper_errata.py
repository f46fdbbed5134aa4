"""Where the paper's printed formulas differ from the derived model, and the check that decides.

Every ``*_printed`` function below is the paper's formula as printed, typed in
only to be tested; the model never uses them.  Each test does two things:

(a) it compares the printed formula with what appell derives, and
(b) it decides between them by an independent check: mechanics written out in
    this module from the bodies alone (the positions of eq. 6, the bodies'
    rotation matrices, their velocities and accelerations, Newton's law,
    kinetic energy, power), with nothing but SymPy.  No appell routine takes
    part in (b), so (b) would fail if the erratum were not one.

For the formulas the paper gets right (eqs. 5, 6, 7, 11, 13) the same kind of
check confirms the printed one.  See docs/paper.md, "Errata".

Conventions of the hand-written mechanics (those of eq. 6 and Fig. 2): A is the
axle midpoint, the chassis frame has x forward, y to the left, z up; wheel 1 is
at B on the right, wheel 2 at C on the left, the chassis centre of mass S lies
l2 behind A; a wheel's spin angle is a rotation about the axle (the chassis y
axis), positive when it rolls forward.
"""
import pytest
import sympy as sp

from appell.symbolic.simplify import is_zero

# --- the mechanics of the bodies, by hand ---------------------------------------------


@pytest.fixture(scope="module")
def p(amigobot):
    """The paper's symbols, bound to the model's, with q, q-dot, q-ddot."""
    s = dict(amigobot.symbols)
    s.update(cb=sp.cos(s["beta"]), sb=sp.sin(s["beta"]))
    coords = amigobot.system.coords          # symbols only
    s.update(q=list(coords.q), qd=list(coords.qd), qdd=list(coords.qdd))
    s["u"] = [s["alpha1_dot"], s["alpha2_dot"]]
    return s


def _dt(e, p):
    """d/dt by the chain rule: e_q q-dot + e_{q-dot} q-ddot (SymPy only)."""
    if isinstance(e, sp.MatrixBase):
        return e.applyfunc(lambda x: _dt(x, p))
    return sum(sp.diff(e, q) * qd for q, qd in zip(p["q"], p["qd"])) + \
        sum(sp.diff(e, qd) * qdd for qd, qdd in zip(p["qd"], p["qdd"]))


def _rot_z(a):
    return sp.Matrix([[sp.cos(a), -sp.sin(a), 0], [sp.sin(a), sp.cos(a), 0], [0, 0, 1]])


def _rot_y(a):
    return sp.Matrix([[sp.cos(a), 0, sp.sin(a)], [0, 1, 0], [-sp.sin(a), 0, sp.cos(a)]])


def _bodies(p):
    """(mass, centre of mass, rotation, second moment P = integral of rho rho^T dm).

    Centres from eq. (6) (heights are constant and do not matter).  P = tr(I)/2 - I:
    a wheel (spin inertia Iz1 about its axle y, diametral Ix1) has P = diag(Iz1/2,
    Ix1 - Iz1/2, Iz1/2); for the chassis in planar motion only P_xx + P_yy = Iz3
    enters, split here by an arbitrary symbol to show it.
    """
    x, y, b, a1, a2 = p["q"]
    l1, l2, r, cb, sb = p["l1"], p["l2"], p["r"], p["cb"], p["sb"]
    B = sp.Matrix([x + l1 * sb, y - l1 * cb, r])
    C = sp.Matrix([x - l1 * sb, y + l1 * cb, r])
    S = sp.Matrix([x - l2 * cb, y - l2 * sb, 0])
    Iz1, Ix1, Pxx = p["Iz1"], p["Ix1"], sp.Symbol("P_xx")
    P_wheel = sp.diag(Iz1 / 2, Ix1 - Iz1 / 2, Iz1 / 2)
    return [(p["m1"], B, _rot_z(b) * _rot_y(a1), P_wheel),
            (p["m1"], C, _rot_z(b) * _rot_y(a2), P_wheel),
            (p["m3"], S, _rot_z(b), sp.diag(Pxx, p["Iz3"] - Pxx, 0))]


def _kinetic_energy(p):
    """T = sum 1/2 m v.v + 1/2 tr(R' P R'^T), i.e. 1/2 integral of v.v dm, body by body."""
    T = 0
    for m, c, R, P in _bodies(p):
        v, Rd = _dt(c, p), _dt(R, p)
        T += m * v.dot(v) / 2 + (Rd * P * Rd.T).trace() / 2
    return sp.expand(T)


def _acceleration_energy(p):
    """Gibbs-Appell S = 1/2 integral of a.a dm = sum 1/2 m a.a + 1/2 tr(R'' P R''^T)."""
    S = 0
    for m, c, R, P in _bodies(p):
        a, Rdd = _dt(_dt(c, p), p), _dt(_dt(R, p), p)
        S += m * a.dot(a) / 2 + (Rdd * P * Rdd.T).trace() / 2
    return sp.expand(S)


def _appell_equations(S, p):
    """M_q = d^2 S / d q-ddot^2, h_q = d S / d q-ddot at q-ddot = 0."""
    grad = sp.Matrix([sp.diff(S, a) for a in p["qdd"]])
    return grad.jacobian(p["qdd"]), grad.subs({a: 0 for a in p["qdd"]})


def _contact_velocities(p):
    """Material velocity of each wheel at its ground contact: c' + R' R^T (0, 0, -r)."""
    out = []
    for m, c, R, P in _bodies(p)[:2]:
        out.append(_dt(c, p) + _dt(R, p) * R.T * sp.Matrix([0, 0, -p["r"]]))
    return out


def _rolling_without_slip(p):
    """The true constraints: each contact point at rest along and across its wheel."""
    ex, ey = sp.Matrix([p["cb"], p["sb"], 0]), sp.Matrix([-p["sb"], p["cb"], 0])
    rows = [e.dot(v) for v in _contact_velocities(p) for e in (ex, ey)]
    return sp.Matrix([sp.simplify(r_) for r_ in rows]).jacobian(p["qd"])


def _on_constraints(e, p):
    """Substitute q-dot = D q-dot_M, the differential-drive kinematics (eq. 7)."""
    return e.xreplace(dict(zip(p["qd"], D_printed(p) * sp.Matrix(p["u"]))))


# --- the paper's formulas as printed (claims under test, never used by the model) -------


def J_printed(p):                                             # eq. (3)
    r, l1, cb, sb = p["r"], p["l1"], p["cb"], p["sb"]
    return sp.Matrix([[1, 0, l1 * cb, -r * cb, 0], [0, 1, -l1 * sb, 0, -r * sb]])


def gamma_printed(p):                                         # eq. (5)
    r, l1, cb, sb = p["r"], p["l1"], p["cb"], p["sb"]
    bd, a1d, a2d = p["beta_dot"], p["alpha1_dot"], p["alpha2_dot"]
    return sp.Matrix([(bd * a1d * r - bd**2 * l1) * sb, (-bd * a2d * r - bd**2 * l1) * cb])


def D_printed(p):                                             # eq. (13)
    r, l1, cb, sb = p["r"], p["l1"], p["cb"], p["sb"]
    return sp.Matrix([[r / 2 * cb, r / 2 * cb], [r / 2 * sb, r / 2 * sb],
                      [r / (2 * l1), -r / (2 * l1)], [1, 0], [0, 1]])


def S_printed(p):                                             # eq. (10), I_x3 as printed
    m1, m3, Iz1, Ix1, Ix3 = p["m1"], p["m3"], p["Iz1"], p["Ix1"], sp.Symbol("Ix3")
    bd, a1d, a2d = p["beta_dot"], p["alpha1_dot"], p["alpha2_dot"]
    aB, aC, aS = (_dt(_dt(c, p), p) for _, c, _, _ in _bodies(p))
    return (m1 * aB.dot(aB) / 2 + Iz1 * a1d**2 / 2 + Ix1 * bd**2 / 2
            + m1 * aC.dot(aC) / 2 + Iz1 * a2d**2 / 2 + Ix1 * bd**2 / 2
            + m3 * aS.dot(aS) / 2 + Ix3 * bd**2 / 2)


def Pi_printed(p):                                            # eq. (11)
    cb, sb, l1, r = p["cb"], p["sb"], p["l1"], p["r"]
    T1, T2, T01, T02 = (p[n] for n in ("T1", "T2", "T01", "T02"))
    return sp.Matrix([
        (T1 + T2) * cb - (T01 + T02) * sb, (T1 + T2) * sb + (T01 + T02) * cb, (T1 - T2) * l1,
        p["M1"] - p["N1"] * p["f1"] - T1 * r, p["M2"] - p["N2"] * p["f2"] - T2 * r])


def Mq_hq_printed(p):                                         # eq. (12)
    m1, m3, l1, l2, cb, sb = p["m1"], p["m3"], p["l1"], p["l2"], p["cb"], p["sb"]
    k = 2 * m1 * l1**2 + m3 * l2**2 + p["Iz3"] + 2 * p["Ix1"]
    M = sp.Matrix([[2 * m1 + m3, 0, m3 * l2 * sb, 0, 0],
                   [0, 2 * m1 + m3, m3 * l2 * cb, 0, 0],
                   [m3 * l2 * sb, m3 * l2 * cb, k, 0, 0],
                   [0, 0, 0, p["Iz1"], 0],
                   [0, 0, 0, 0, p["Iz1"]]])                  # I_z2 = I_z1
    bd = p["beta_dot"]
    h = sp.Matrix([bd**2 * m3 * l2 * cb, bd**2 * m3 * l2 * sb, 0, 0, 0])
    return M, h


def h_M_printed(p, M_q, h_q):                                 # eq. (16), sign as printed
    gamma = sp.Matrix([*gamma_printed(p), 0, 0, 0])
    return D_printed(p).T * (M_q * gamma + h_q)


def M_printed(p):                                             # eq. (17)
    r, l1, m1, m3 = p["r"], p["l1"], p["m1"], p["m3"]
    K = 2 * p["Ix1"] + p["Iz3"] + m3 * p["l2"] ** 2
    m11 = (4 * m1 + m3) * (r / 2) ** 2 + p["Iz3"] + K * (r / (2 * l1)) ** 2
    m12 = 4 * m1 * (r / 2) ** 2 + K * (r / (2 * l1)) ** 2
    return sp.Matrix([[m11, m12], [m12, m11]])


def C_printed(p):                                             # eq. (17)
    r, l1, m3, l2 = p["r"], p["l1"], p["m3"], p["l2"]
    c = (r / (2 * l1)) ** 2 * m3 * r * l2 * (p["alpha1_dot"] - p["alpha2_dot"])
    return sp.Matrix([[0, c], [-c, 0]])


def F_printed(p):                                             # eq. (17)
    return sp.Matrix([p["N1"] * p["f1"], p["N2"] * p["f2"]])


# --- the tests, in the paper's order ---------------------------------------------------


def test_eq3_printed_jacobian_misses_a_constraint(amigobot, p):
    """Printed J has rank 2: 3 degrees of freedom, not the paper's 2, and a slipping turn."""
    J_p, J_true = J_printed(p), _rolling_without_slip(p)
    at = {p["beta"]: sp.Rational(7, 10)}
    # (b) the true constraints, from the contact velocities of the bodies, have rank 3
    # (4 rows: one axle, the two lateral rows coincide); each printed row is a
    # consequence of them (stacking adds no rank) ...
    assert J_true.subs(at).rank() == 3
    for row in range(2):
        assert sp.Matrix.vstack(J_true, J_p[row, :]).subs(at).rank() == 3
    # ... but together they have rank 2 and leave 3 degrees of freedom, not the paper's 2:
    assert J_p.rank() == 2 and len(J_p.nullspace()) == 3
    # With both wheels locked the printed J still allows one motion (its null space in
    # x_A', y_A', beta'): a turn at beta' = 1 with A moving at speed l1 ...
    locked, = J_p[:, :3].nullspace()
    locked = sp.simplify(locked / locked[2])
    qd = {**dict(zip(p["qd"], [*locked, 0, 0])), **{a: 0 for a in p["qdd"]}}
    assert is_zero(sp.Matrix(locked) - sp.Matrix([-p["l1"] * p["cb"], p["l1"] * p["sb"], 1]))
    # ... which slips: the locked wheels' contact points move over the ground.
    slip = [v.xreplace(qd) for v in _contact_velocities(p)]
    assert not is_zero(slip[0]) and not is_zero(slip[1])
    # Its instantaneous centre P = A + z x v_A / beta' lies l1 from A (not at A):
    # P = A - l1 (sin beta, cos beta), which at beta = 0 is B, wheel 1's centre.
    vA = sp.Matrix(locked[:2])
    A = sp.Matrix(p["q"][:2])
    P = A + sp.Matrix([-vA[1], vA[0]])
    assert is_zero(P - (A - p["l1"] * sp.Matrix([p["sb"], p["cb"]])))
    assert is_zero((P - A).dot(P - A) - p["l1"] ** 2)
    B = _bodies(p)[0][1][:2, 0]
    assert is_zero((P - B).subs(p["beta"], 0))
    assert not is_zero(P - B)
    # (a) appell's J is the true one: rank 3, the same rows, and it forbids that turn
    assert amigobot.J.subs(at).rank() == 3
    assert sp.Matrix.vstack(amigobot.J, J_true).subs(at).rank() == 3
    assert not is_zero(amigobot.J * sp.Matrix([*locked, 0, 0]))


def test_eq5_gamma_is_consistent_with_the_printed_jacobian(p):
    """gamma* of eq. (5) is J' q-dot for the printed J: d/dt (J q-dot) = J q-ddot + gamma*."""
    J_p, qd, qdd = J_printed(p), sp.Matrix(p["qd"]), sp.Matrix(p["qdd"])
    # (b) the time derivative by the chain rule
    assert is_zero(_dt(J_p * qd, p) - J_p * qdd - gamma_printed(p))
    assert not is_zero(_dt(J_p * qd, p) - J_p * qdd + gamma_printed(p))


def test_eq6_eq7_eq13_kinematics_as_printed(amigobot, p):
    """Eq. (6) positions, eq. (7)/(13) speeds: right as printed."""
    from appell.symbolic.kinematics import position
    x, y = p["q"][:2]
    l1, l2, cb, sb = p["l1"], p["l2"], p["cb"], p["sb"]
    eq6 = {"wheel_1": (x + l1 * sb, y - l1 * cb), "wheel_2": (x - l1 * sb, y + l1 * cb),
           "chassis": (x - l2 * cb, y - l2 * sb)}
    # (a) appell's bodies sit where eq. (6) puts them; appell's D is eq. (13)
    for body in amigobot.system.bodies:
        assert is_zero(position(body.chain)[:2, 0] - sp.Matrix(eq6[body.name]))
    assert is_zero(amigobot.D - D_printed(p))
    # (b) eq. (13) satisfies the true constraints (each wheel rolls, none slips), which
    # built from the bodies of eq. (6) leave exactly two independent speeds; so
    # alpha1' > alpha2' turns left, wheel 1 being on the right of the heading.
    J_true = _rolling_without_slip(p)
    assert is_zero(J_true * D_printed(p))
    assert len(J_true.subs(p["beta"], sp.Rational(7, 10)).nullspace()) == 2
    assert D_printed(p).rank() == 2
    heading, AB = sp.Matrix([cb, sb]), sp.Matrix(eq6["wheel_1"]) - sp.Matrix([x, y])
    assert is_zero(heading[0] * AB[1] - heading[1] * AB[0] + l1)   # z of heading x AB = -l1


def test_eq8_appell_equations_take_the_acceleration_gradient(amigobot, p):
    """(dS/dq-ddot)^T = Pi, printed (dS/dq-dot)^T = Pi."""
    S = _acceleration_energy(p)
    x_dot, x_ddot = p["qd"][0], p["qdd"][0]
    # (b) Newton for the whole robot along x: sum m a_x = the x force Pi_1 (friction only;
    # gravity and the normal loads are vertical).  The q-ddot-gradient gives it, the
    # q-dot-gradient is identically zero (S does not depend on x_A'): "0 = Pi_1".
    momentum_rate = sum(m * _dt(_dt(c, p), p)[0] for m, c, _, _ in _bodies(p))
    assert is_zero(sp.diff(S, x_ddot) - momentum_rate)
    assert sp.diff(S, x_dot) == 0 and not is_zero(momentum_rate)
    # (a) the model's x equation is that one
    lhs = amigobot.M_q * sp.Matrix(p["qdd"]) + amigobot.h_q
    assert is_zero(lhs[0] - momentum_rate)


def test_eq10_printed_gibbs_function_loses_the_inertia_terms(amigobot, p):
    """Eq. (10) prints velocities (alpha1', beta') and I_x3 where accelerations and I_z3 belong."""
    S_bodies = _acceleration_energy(p)
    M_b, h_b = _appell_equations(S_bodies, p)
    M_p, h_p = _appell_equations(S_printed(p), p)
    # (b) against S = 1/2 integral of a.a dm from the bodies' accelerations (3D, all terms):
    # the printed S loses I_z1 (the wheel rows read 0 = Pi_4, against the paper's own
    # eq. 12) and the yaw inertias 2 I_x1 + I_z3; nothing else differs.
    assert M_p[3, 3] == 0 and M_p[4, 4] == 0
    assert is_zero(M_b - M_p - sp.diag(0, 0, 2 * p["Ix1"] + p["Iz3"], p["Iz1"], p["Iz1"]))
    assert is_zero(h_b - h_p)
    # Read with accelerations and I_z3, the planar eq. (10) is exact for fixed wheels on
    # level ground: the gyroscopic terms of the 3D bodies change nothing in dS/dq-ddot.
    _, _, bdd, a1dd, a2dd = p["qdd"]
    S_read = S_printed(p).subs(sp.Symbol("Ix3"), 0) + (
        p["Iz1"] * (a1dd**2 + a2dd**2) + (2 * p["Ix1"] + p["Iz3"]) * bdd**2) / 2
    M_r, h_r = _appell_equations(S_read, p)
    assert is_zero(M_b - M_r) and is_zero(h_b - h_r)
    # (a) appell's Appell equations are those of the bodies
    assert is_zero(amigobot.M_q - M_b) and is_zero(amigobot.h_q - h_b)


def test_eq11_generalized_forces_as_printed(amigobot, p):
    """Pi of eq. (11) is right for forward rolling; T along the heading, T0 (T01, T02) across."""
    T1, T2, T01, T02 = (p[n] for n in ("T1", "T2", "T01", "T02"))
    ex, ey = sp.Matrix([p["cb"], p["sb"], 0]), sp.Matrix([-p["sb"], p["cb"], 0])
    sign1, sign2 = sp.symbols("sigma1 sigma2")      # sign(alpha_i'), fixed in the variation
    # (b) virtual power by hand: friction on each wheel at its contact point, drive torque
    # M_i on the wheel (reaction on the chassis: relative spin alpha_i'), rolling
    # resistance -N_i f_i sign(alpha_i') on the wheel.  Pi_k = d(power)/d q_k'.
    vB, vC = _contact_velocities(p)
    power = ((T1 * ex + T01 * ey).dot(vB) + (T2 * ex + T02 * ey).dot(vC)
             + (p["M1"] - p["N1"] * p["f1"] * sign1) * p["alpha1_dot"]
             + (p["M2"] - p["N2"] * p["f2"] * sign2) * p["alpha2_dot"])
    Pi_hand = sp.Matrix([sp.diff(power, v) for v in p["qd"]])
    assert is_zero(Pi_printed(p) - Pi_hand.subs({sign1: 1, sign2: 1}))
    assert not is_zero(Pi_printed(p) - Pi_hand.subs({sign1: -1, sign2: -1}))
    # (a) appell's Pi is the virtual power with the signs, and names the lateral forces
    # T01, T02 as eq. (11)'s formula does (the text after it says T10, T20)
    sgn = {sign1: sp.sign(p["alpha1_dot"]), sign2: sp.sign(p["alpha2_dot"])}
    assert is_zero(amigobot.Pi - Pi_hand.subs(sgn))
    assert [T.name for T in amigobot.friction] == ["T1", "T01", "T2", "T02"]


def test_eq12_printed_signs_of_the_l2_cos_beta_terms(amigobot, p):
    """M_q[2,3] = M_q[3,2] = -m3 l2 cos(beta), printed with +; the rest of eq. (12) is right."""
    M_p, h_p = Mq_hq_printed(p)
    # (b) the mass matrix of the kinetic energy from the bodies' velocities, and the
    # velocity terms of their acceleration energy
    M_b = sp.hessian(_kinetic_energy(p), p["qd"])
    _, h_b = _appell_equations(_acceleration_energy(p), p)
    wrong = sp.zeros(5, 5)
    wrong[1, 2] = wrong[2, 1] = 2 * p["m3"] * p["l2"] * p["cb"]
    assert is_zero(M_p - M_b - wrong) and not is_zero(wrong)
    assert is_zero(h_p - h_b)
    # the motion y_A' = v, beta' = w shows it: T_printed - T = 2 m3 l2 cos(beta) v w
    v, w = sp.symbols("v w")
    qd = sp.Matrix([0, v, w, 0, 0])
    T = lambda M: (qd.T * M * qd)[0] / 2
    assert is_zero(T(M_p) - T(M_b) - 2 * p["m3"] * p["l2"] * p["cb"] * v * w)
    # (a) appell's M_q and h_q are the bodies'
    assert is_zero(amigobot.M_q - M_b) and is_zero(amigobot.h_q - h_b)


def test_eq16_sign_of_the_gamma_term(amigobot, p):
    """h_M = D^T (h_q - M_q gamma) since J q-ddot + gamma* = 0; printed with +.

    Decided by power: for constraints free of time and M = D^T M_q D, the velocity
    terms do no work beyond d/dt(1/2 u^T M u) - u^T M u' = 1/2 u^T M' u, so
    u^T (h_M - 1/2 M' u) = 0 (and M is constant here: u^T h_M = 0).  M_q and h_q are
    the bodies' (eq. 12 with its two signs corrected, so that only eq. 16 is tested),
    D and gamma are eqs. (13) and (5) as printed.
    """
    M_q, h_q = _appell_equations(_acceleration_energy(p), p)
    u, D = sp.Matrix(p["u"]), D_printed(p)
    h_plus = _on_constraints(h_M_printed(p, M_q, h_q), p)
    h_minus = _on_constraints(D.T * (h_q - M_q * sp.Matrix([*gamma_printed(p), 0, 0, 0])), p)
    M = D.T * M_q * D
    M_dot = _on_constraints(_dt(M, p), p)
    power = lambda h: (u.T * (h - M_dot * u / 2))[0]
    # (b) the minus sign does no work; the printed plus sign feeds the robot
    # 2 m3 l2 beta'^2 v (v = r (alpha1' + alpha2') / 2, beta' = r (alpha1' - alpha2') / 2 l1)
    assert is_zero(M_dot)
    assert is_zero(power(h_minus))
    r, l1, a1, a2 = p["r"], p["l1"], *p["u"]
    v, bd = r * (a1 + a2) / 2, r * (a1 - a2) / (2 * l1)
    assert is_zero(power(h_plus) - 2 * p["m3"] * p["l2"] * bd**2 * v)
    # the particular acceleration: q-ddot = D u' + D' u with D' u = -gamma on the constraints
    assert is_zero(_on_constraints(_dt(D, p) * u + sp.Matrix([*gamma_printed(p), 0, 0, 0]), p))
    # (a) appell's h_M = C u is the minus sign's
    assert is_zero(amigobot.h_M - h_minus) and not is_zero(amigobot.h_M - h_plus)


def _mass_matrix_from_bodies(p):
    """M of T = 1/2 u^T M u: the bodies' kinetic energy along q-dot = D u (eq. 13)."""
    return sp.simplify(D_printed(p).T * sp.hessian(_kinetic_energy(p), p["qd"]) * D_printed(p))


def test_eq17_mass_matrix_entries(amigobot, p):
    """m11 has I_z1 (printed I_z3); m12 = m3 (r/2)^2 - K (r/2l1)^2 (printed 4 m1 (r/2)^2 + K ...)."""
    r, l1, m1, m3 = p["r"], p["l1"], p["m1"], p["m3"]
    K = 2 * p["Ix1"] + p["Iz3"] + m3 * p["l2"] ** 2
    m11 = (4 * m1 + m3) * (r / 2) ** 2 + p["Iz1"] + K * (r / (2 * l1)) ** 2
    m12 = m3 * (r / 2) ** 2 - K * (r / (2 * l1)) ** 2
    M_b = _mass_matrix_from_bodies(p)
    # (b) the kinetic energy of the bodies, driving straight and turning in place
    w = sp.Symbol("w")
    for U in (sp.Matrix([w, w]), sp.Matrix([w, -w])):
        T = lambda M: (U.T * M * U)[0] / 2
        T_bodies = _kinetic_energy(p).xreplace(dict(zip(p["qd"], D_printed(p) * U)))
        assert is_zero(T(M_b) - T_bodies)
        assert not is_zero(T(M_printed(p)) - T_bodies)
    assert is_zero(M_b - sp.Matrix([[m11, m12], [m12, m11]]))
    # (a) appell's M is that one
    assert is_zero(amigobot.M - M_b)


def test_eq17_printed_mass_matrix_overstates_the_kinetic_energy(amigobot, p):
    """Built-in AmigoBot figures: the printed M gives 6.54 times the true kinetic energy
    turning in place (an excess of 5.54 times it) and 13.7 times driving straight."""
    values = {q.symbol: q.value for q in amigobot.parameters.values()}
    M_b = _mass_matrix_from_bodies(p).xreplace(values)
    M_p = M_printed(p).xreplace(values)
    T = lambda M, U: float((sp.Matrix(U).T * M * sp.Matrix(U))[0] / 2)
    turn, straight = (1, -1), (1, 1)
    # the bodies' energy at 1 rad/s of wheel speed, in J
    assert T(M_b, turn) == pytest.approx(0.0084110, rel=1e-4)
    assert T(M_b, straight) == pytest.approx(0.0046250, rel=1e-4)
    assert T(M_b, turn) == pytest.approx(T(amigobot.M.xreplace(values), turn), rel=1e-12)
    assert T(M_p, turn) / T(M_b, turn) == pytest.approx(6.543, rel=1e-3)
    assert T(M_p, straight) / T(M_b, straight) == pytest.approx(13.745, rel=1e-3)


def test_eq17_sign_of_C(amigobot, p):
    """Printed C12 = +(r/2l1)^2 m3 r l2 (a1' - a2'); derived is minus, decided by Newton."""
    a1d, a2d = p["alpha1_dot"], p["alpha2_dot"]
    r, l1, l2, m3 = p["r"], p["l1"], p["l2"], p["m3"]
    # (b) turning in place at wheel rate w (no acceleration): S circles A at radius l2
    # and turn rate r w / l1, so the ground must push the chassis forward with
    # m3 l2 omega^2, half at each wheel (no yaw moment about A), i.e. a drive torque
    # r/2 m3 l2 omega^2 on each wheel.  Q = C u must give it.
    w = sp.Symbol("w")
    needed = r / 2 * m3 * l2 * (r * w / l1) ** 2
    at = {a1d: w, a2d: -w}
    h = lambda C: C.xreplace(at) * sp.Matrix([w, -w])
    assert is_zero(h(C_printed(p)) + sp.Matrix([needed, needed]))       # pulls it backward
    # (a) appell's C is minus the printed one, and gives the needed torques
    assert is_zero(amigobot.C + C_printed(p))
    assert is_zero(h(amigobot.C) - sp.Matrix([needed, needed]))


def test_eq17_rolling_resistance_needs_the_sign(amigobot, p):
    """Printed F = (N1 f1, N2 f2) holds for forward rolling only; F = N_i f_i sign(alpha_i')."""
    u = sp.Matrix(p["u"])
    backward = {p["alpha1_dot"]: -1, p["alpha2_dot"]: -1}
    positive = {p[n]: 1 for n in ("N1", "N2", "f1", "f2")}
    # (b) rolling resistance dissipates: its power -F.u is never positive.  The printed F
    # rolling backward feeds the robot N1 f1 + N2 f2.
    assert (-(F_printed(p).T * u)[0]).xreplace(backward).xreplace(positive) == 2
    # (a) appell's F dissipates in every direction of rolling
    for a1, a2 in ((1, 1), (-1, -1), (1, -1), (-1, 2)):
        rates = {p["alpha1_dot"]: a1, p["alpha2_dot"]: a2}
        assert (-(amigobot.F.T * u)[0]).xreplace(rates).xreplace(positive) < 0
    forward = {p["alpha1_dot"]: 1, p["alpha2_dot"]: 1}
    assert is_zero(amigobot.F.xreplace(forward) - F_printed(p))
