"""The batch loops of the generated code: classical RK4 over many robots at once, in
Python and in C (OpenMP across rows where available), and in C the stick-slip RK4 of
:mod:`appell.simulate.stick_slip` step for step (the friction modes, their switches and
the regularized solve of the stuck terms).  Texts only: the emitters
(:mod:`appell.numeric.codegen`, :mod:`appell.numeric.c_emitter`) place them after the
forward dynamics they call.
"""
from __future__ import annotations

_PY_RK4 = '''\
def _rk4(steps, dt, x, tau, p):
    """RK4 of x = (q, u) in place, tau held; 1 when M is singular or x not finite."""
    half, sixth, S = dt / 2, dt / 6, {n} + {m}
    k = [[0.0] * S for _ in range(4)]
    for _ in range(steps):
        y = x
        for stage, c in enumerate((half, half, dt, None)):
            ks = k[stage]
            qd, ud = [0.0] * {n}, [0.0] * {m}
            if appell_forward(y[:{n}], y[{n}:], tau, p, qd, ud):
                return 1
            ks[:{n}], ks[{n}:] = qd, ud
            if c is not None:
                y = [x[j] + c * ks[j] for j in range(S)]
        nxt = [x[j] + sixth * (k[0][j] + 2 * k[1][j] + 2 * k[2][j] + k[3][j]) for j in range(S)]
        if not all(math.isfinite(v) for v in nxt):
            return 1
        x[:] = nxt
    return 0


def appell_rk4_batch(count, steps, dt, x, tau, p, p_stride, status):
    """RK4 of count states (rows of x, n + m each) in place, skipping rows whose status is
    set; sets it for rows that fail; the number of failed rows."""
    S = {n} + {m}
    for i in range(count):
        if status[i]:
            continue
        row = x[i * S:(i + 1) * S]
        status[i] = _rk4(steps, dt, row, tau[i * {k}:(i + 1) * {k}],
                         p[i * p_stride:i * p_stride + NP] if p_stride else p)
        x[i * S:(i + 1) * S] = row
    return sum(1 for v in status if v)
'''


def python_rk4(n: int, m: int, k: int) -> str:
    """The generated Python's ``_rk4`` and ``appell_rk4_batch`` for these sizes."""
    return _PY_RK4.format(n=n, m=m, k=k)


_C_RK4 = r'''
/* Classical RK4 of x = (q, u) with tau held, the same operations in the same order as
   appell.simulate.integrators.rk4_step. 1 (x left at the last finite state) when M is
   singular or the state stops being finite. */
static int appell_rk4_(int steps, double dt, double *x, const double *tau, const double *p)
{
    enum { S = APPELL_N + APPELL_M };
    double k1[S], k2[S], k3[S], k4[S], y[S], next[S], k[APPELL_NK];
    const double half = dt / 2, sixth = dt / 6;
    appell_constants_(p, k);
    for (int step = 0; step < steps; ++step) {
        int bad = appell_forward_k_(x, x + APPELL_N, tau, p, k, k1, k1 + APPELL_N);
        for (int j = 0; j < S; ++j) y[j] = x[j] + half * k1[j];
        bad |= appell_forward_k_(y, y + APPELL_N, tau, p, k, k2, k2 + APPELL_N);
        for (int j = 0; j < S; ++j) y[j] = x[j] + half * k2[j];
        bad |= appell_forward_k_(y, y + APPELL_N, tau, p, k, k3, k3 + APPELL_N);
        for (int j = 0; j < S; ++j) y[j] = x[j] + dt * k3[j];
        bad |= appell_forward_k_(y, y + APPELL_N, tau, p, k, k4, k4 + APPELL_N);
        for (int j = 0; j < S; ++j) {
            next[j] = x[j] + sixth * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
            if (!isfinite(next[j])) bad = 1;
        }
        if (bad) return 1;
        for (int j = 0; j < S; ++j) x[j] = next[j];
    }
    return 0;
}

/* Threads for appell_rk4_batch: set to n when n > 0; returns the number in use
   (1 without OpenMP). */
int appell_threads(int n)
{
#ifdef _OPENMP
    if (n > 0) omp_set_num_threads(n);
    return omp_get_max_threads();
#else
    (void)n;
    return 1;
#endif
}

int appell_rk4_batch(int count, int steps, double dt, double *x, const double *tau,
                     const double *p, int p_stride, int *status)
{
    int failed = 0;
#ifdef _OPENMP
    /* rows are independent: each is stepped alone, so results do not depend on threads */
#pragma omp parallel for schedule(static) reduction(+:failed) if(count >= 64)
#endif
    for (int i = 0; i < count; ++i) {
        if (!status[i])
            status[i] = appell_rk4_(steps, dt, x + (long)i * (APPELL_N + APPELL_M),
                                    tau + (long)i * APPELL_K, p + (long)i * p_stride);
        failed += status[i] != 0;
    }
    return failed;
}
'''

_C_MODES = r'''
/* ---- Dry friction by modes (appell.simulate.stick_slip in C): +1 / -1 sliding, 0 stuck.
   APPELL_NC terms; appell_friction's output f holds s, G (m x nc), A (nc x m), b, h0, w0. */
#define APPELL_FS (APPELL_NC + 2 * APPELL_M * APPELL_NC + APPELL_NC + APPELL_M + 1)
#define APPELL_NC1 (APPELL_NC > 0 ? APPELL_NC : 1)
#define APPELL_KKT (APPELL_M + APPELL_NC)

/* Solve A x = b (n x n, in place); when A is singular, again with reg times 1e-13 of
   its largest entry added to the diagonal from row first on.  Stuck terms that say the
   same (a castor's spin when both drive wheels are held) leave their sigma split
   indeterminate: this gives the least-norm split, as numpy's lstsq does. */
static int appell_solve_reg_(int n, int first, double reg, double *A, double *b)
{
    double A0[APPELL_KKT * APPELL_KKT], b0[APPELL_KKT], scale = 0.0;
    for (int i = 0; i < n * n; ++i) {
        A0[i] = A[i];
        if (fabs(A[i]) > scale) scale = fabs(A[i]);
    }
    for (int i = 0; i < n; ++i) b0[i] = b[i];
    if (!appell_solve_(n, A, b)) return 0;
    for (int i = first; i < n; ++i) A0[i * n + i] += reg * 1e-13 * scale;
    if (appell_solve_(n, A0, b0)) return 1;
    for (int i = 0; i < n; ++i) b[i] = b0[i];
    return 0;
}

/* the speed a term's slip speed is (its row of A a unit vector), or -1 */
static int appell_unit_row_(const double *A, int j)
{
    int at = -1;
    for (int c = 0; c < APPELL_M; ++c) {
        double a = A[j * APPELL_M + c];
        if (a != 0.0) {
            if (at >= 0 || a != 1.0) return -1;
            at = c;
        }
    }
    return at;
}

/* q-dot, u-dot and sigma (stuck terms' holding fraction) with the terms in mode[] */
static int appell_accel_modes_(const double *q, const double *u, const double *tau,
                               const double *p, const int *mode, double *qdot, double *udot,
                               double *sigma)
{
    double f[APPELL_FS], K[APPELL_KKT * APPELL_KKT], r[APPELL_KKT], Q[APPELL_M], M[APPELL_M * APPELL_M];
    int stuck[APPELL_NC1], ns = 0;
    const double *G = f + APPELL_NC, *A = G + APPELL_M * APPELL_NC, *b = A + APPELL_NC * APPELL_M;
    const double *h0 = b + APPELL_NC;
    appell_qdot(q, u, p, qdot);
    appell_mass(q, p, M);
    appell_inputs(q, tau, p, Q);
    appell_friction(q, u, p, f);
    for (int j = 0; j < APPELL_NC; ++j) {
        sigma[j] = 0.0;
        if (mode[j] == 0) stuck[ns++] = j;
    }
    int n = APPELL_M + ns;
    for (int i = 0; i < APPELL_M; ++i) {
        double v = Q[i] - h0[i];
        for (int j = 0; j < APPELL_NC; ++j)
            if (mode[j] != 0) v -= G[i * APPELL_NC + j] * mode[j];
        r[i] = v;
        for (int c = 0; c < APPELL_M; ++c) K[i * n + c] = M[i * APPELL_M + c];
        for (int s = 0; s < ns; ++s) K[i * n + APPELL_M + s] = G[i * APPELL_NC + stuck[s]];
    }
    for (int s = 0; s < ns; ++s) {
        int j = stuck[s], row = APPELL_M + s;
        for (int c = 0; c < APPELL_M; ++c) K[row * n + c] = A[j * APPELL_M + c];
        for (int c = 0; c < ns; ++c) K[row * n + APPELL_M + c] = 0.0;
        r[row] = -b[j];
    }
    if (appell_solve_reg_(n, APPELL_M, -1.0, K, r)) return 1;
    for (int i = 0; i < n; ++i) if (!isfinite(r[i])) return 1;   /* a torque that is not */
    for (int i = 0; i < APPELL_M; ++i) udot[i] = r[i];
    for (int s = 0; s < ns; ++s) {
        sigma[stuck[s]] = r[APPELL_M + s];
        int k = appell_unit_row_(A, stuck[s]);
        if (k >= 0) udot[k] = 0.0;
    }
    return 0;
}

/* u moved, in M's metric, onto s_j = 0 for the stuck terms (exactly 0.0 for a unit row) */
static int appell_project_(const double *q, double *u, const double *p, const int *mode)
{
    double f[APPELL_FS], M[APPELL_M * APPELL_M], Y[APPELL_NC1 * APPELL_M];
    double S[APPELL_NC1 * APPELL_NC1], lam[APPELL_NC1], col[APPELL_M], Mc[APPELL_M * APPELL_M];
    int stuck[APPELL_NC1], ns = 0;
    const double *A = f + APPELL_NC + APPELL_M * APPELL_NC;
    appell_friction(q, u, p, f);
    for (int j = 0; j < APPELL_NC; ++j)
        if (mode[j] == 0) stuck[ns++] = j;
    if (!ns) return 0;
    appell_mass(q, p, M);
    for (int s = 0; s < ns; ++s) {              /* Y_s = M^-1 A_s^T */
        for (int i = 0; i < APPELL_M * APPELL_M; ++i) Mc[i] = M[i];
        for (int c = 0; c < APPELL_M; ++c) col[c] = A[stuck[s] * APPELL_M + c];
        if (appell_solve_(APPELL_M, Mc, col)) return 1;
        for (int c = 0; c < APPELL_M; ++c) Y[s * APPELL_M + c] = col[c];
    }
    for (int a = 0; a < ns; ++a) {              /* (A Y) lambda = A u */
        double au = 0.0;
        for (int c = 0; c < APPELL_M; ++c) au += A[stuck[a] * APPELL_M + c] * u[c];
        lam[a] = au;
        for (int s = 0; s < ns; ++s) {
            double v = 0.0;
            for (int c = 0; c < APPELL_M; ++c) v += A[stuck[a] * APPELL_M + c] * Y[s * APPELL_M + c];
            S[a * ns + s] = v;
        }
    }
    if (appell_solve_reg_(ns, 0, 1.0, S, lam)) return 1;
    for (int s = 0; s < ns; ++s)
        for (int c = 0; c < APPELL_M; ++c) u[c] -= Y[s * APPELL_M + c] * lam[s];
    for (int s = 0; s < ns; ++s) {
        int k = appell_unit_row_(A, stuck[s]);
        if (k >= 0) u[k] = 0.0;
    }
    return 0;
}

/* the modes after a switch: hold[j] terms tried stuck, then the stuck ones that cannot be
   held released one at a time, the one needing most first (as stick_slip.decide) */
static int appell_decide_(const double *x, const double *tau, const double *p, int *mode,
                          const int *hold)
{
    double f[APPELL_FS], qd[APPELL_N], ud[APPELL_M], sigma[APPELL_NC1];
    const double *G = f + APPELL_NC;
    appell_friction(x, x + APPELL_N, p, f);
    for (int j = 0; j < APPELL_NC; ++j) {
        int idle = 1;
        for (int i = 0; i < APPELL_M; ++i) if (G[i * APPELL_NC + j] != 0.0) idle = 0;
        if (hold[j] && !idle) mode[j] = 0;
        if (idle && mode[j] == 0) mode[j] = 1;
    }
    for (int round = 0; round < APPELL_NC; ++round) {
        if (appell_accel_modes_(x, x + APPELL_N, tau, p, mode, qd, ud, sigma)) return 1;
        int worst = -1;
        double most = 1.0;
        for (int j = 0; j < APPELL_NC; ++j)
            if (mode[j] == 0 && fabs(sigma[j]) > most) { most = fabs(sigma[j]); worst = j; }
        if (worst < 0) break;
        mode[worst] = sigma[worst] > 0 ? 1 : -1;
    }
    return 0;
}

int appell_forward_modes(const double *q, const double *u, const double *tau,
                         const double *p, const int *mode, double *qdot, double *udot,
                         double *sigma)
{
    return appell_accel_modes_(q, u, tau, p, mode, qdot, udot, sigma);
}

static int appell_stage_modes_(const double *y, const double *tau, const double *p,
                               const int *mode, double *k)
{
    double sigma[APPELL_NC1];
    return appell_accel_modes_(y, y + APPELL_N, tau, p, mode, k, k + APPELL_N, sigma);
}

static int appell_rk4_modes_step_(double h, const double *x, const double *tau,
                                  const double *p, const int *mode, double *out)
{
    enum { S = APPELL_N + APPELL_M };
    double k1[S], k2[S], k3[S], k4[S], y[S];
    int bad = appell_stage_modes_(x, tau, p, mode, k1);
    for (int j = 0; j < S; ++j) y[j] = x[j] + h / 2 * k1[j];
    bad |= appell_stage_modes_(y, tau, p, mode, k2);
    for (int j = 0; j < S; ++j) y[j] = x[j] + h / 2 * k2[j];
    bad |= appell_stage_modes_(y, tau, p, mode, k3);
    for (int j = 0; j < S; ++j) y[j] = x[j] + h * k3[j];
    bad |= appell_stage_modes_(y, tau, p, mode, k4);
    for (int j = 0; j < S; ++j) {
        out[j] = x[j] + h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
        if (!isfinite(out[j])) bad = 1;
    }
    return bad;
}

static void appell_slips_(const double *x, const double *p, double *s)
{
    double f[APPELL_FS];
    appell_friction(x, x + APPELL_N, p, f);
    for (int j = 0; j < APPELL_NC; ++j) s[j] = f[j];
}

/* decide and project, again while holding moved a sliding term to rest or against its
   mode (M couples the wheels), never holding again a term released here; as
   stick_slip.ModeMachine.start */
static int appell_switch_(double *x, const double *tau, const double *p, int *mode, int *hold)
{
    double s[APPELL_NC1];
    int fresh[APPELL_NC1], before[APPELL_NC1];
    for (int j = 0; j < APPELL_NC; ++j) fresh[j] = 0;
    for (int round = 0; round <= APPELL_NC; ++round) {
        for (int j = 0; j < APPELL_NC; ++j) before[j] = mode[j];
        if (appell_decide_(x, tau, p, mode, hold)) return 1;
        for (int j = 0; j < APPELL_NC; ++j)
            if ((before[j] == 0 || hold[j]) && mode[j] != 0) fresh[j] = 1;
        if (appell_project_(x, x + APPELL_N, p, mode)) return 1;
        appell_slips_(x, p, s);
        int again = 0;
        for (int j = 0; j < APPELL_NC; ++j) {
            hold[j] = mode[j] != 0 && mode[j] * s[j] <= %(rest)r && !fresh[j];
            again |= hold[j];
        }
        if (!again) break;
    }
    return 0;
}

/* steps of dt with the stick-slip law (as stick_slip.integrate_rk4); mode: the terms'
   modes, in and out (2 on entry: decide from the state, as at a run's start);
   switches counts the switches. 1 on a singular system or a non-finite state. */
static int appell_rk4_modes_(int steps, double dt, double *x, int *mode, const double *tau,
                             const double *p, long long *switches)
{
    enum { S = APPELL_N + APPELL_M };
    double next[S], s0[APPELL_NC1], s1[APPELL_NC1];
    int hold[APPELL_NC1];
    int start = 0;
    for (int j = 0; j < APPELL_NC; ++j) if (mode[j] == 2) start = 1;
    if (start) {                       /* at rest: tried stuck; moving: slides its way */
        appell_slips_(x, p, s0);
        for (int j = 0; j < APPELL_NC; ++j) {
            hold[j] = s0[j] == 0.0;
            mode[j] = s0[j] > 0 ? 1 : (s0[j] < 0 ? -1 : 0);
        }
        if (appell_switch_(x, tau, p, mode, hold)) return 1;
    }
    for (int step = 0; step < steps; ++step) {
        double left = dt;
        for (int split = 0; split < 8; ++split) {
            if (appell_rk4_modes_step_(left, x, tau, p, mode, next)) return 1;
            appell_slips_(x, p, s0);
            appell_slips_(next, p, s1);
            int first = -1;
            double theta = 2.0;
            for (int j = 0; j < APPELL_NC; ++j)
                if (mode[j] != 0 && mode[j] * s1[j] < 0) {
                    double th = s0[j] / (s0[j] - s1[j]);
                    if (th < theta) { theta = th; first = j; }
                }
            if (first < 0) break;
            double part = (theta < 0 ? 0 : (theta > 1 ? 1 : theta)) * left;
            if (part > 0) {
                if (appell_rk4_modes_step_(part, x, tau, p, mode, next)) return 1;
                for (int j = 0; j < S; ++j) x[j] = next[j];
            }
            left -= part;
            for (int j = 0; j < APPELL_NC; ++j) hold[j] = j == first;
            ++*switches;
            if (appell_switch_(x, tau, p, mode, hold)) return 1;
            if (left <= 0) {
                for (int j = 0; j < S; ++j) next[j] = x[j];
                break;
            }
        }
        for (int j = 0; j < S; ++j) x[j] = next[j];
        appell_slips_(x, p, s1);       /* a term as slow as REST_SPEED comes to rest */
        int resting = 0;
        for (int j = 0; j < APPELL_NC; ++j) {
            hold[j] = mode[j] != 0 && fabs(s1[j]) < %(rest)r;
            resting |= hold[j];
        }
        if (resting) {
            ++*switches;
            if (appell_switch_(x, tau, p, mode, hold)) return 1;
        }
        int any = 0;                   /* stuck terms break away at the step's end */
        for (int j = 0; j < APPELL_NC; ++j) if (mode[j] == 0) any = 1;
        if (any) {
            double qd[APPELL_N], ud[APPELL_M], sigma[APPELL_NC1];
            if (appell_accel_modes_(x, x + APPELL_N, tau, p, mode, qd, ud, sigma)) return 1;
            int over = 0;
            for (int j = 0; j < APPELL_NC; ++j) if (mode[j] == 0 && fabs(sigma[j]) > 1.0) over = 1;
            if (over) {
                for (int j = 0; j < APPELL_NC; ++j) hold[j] = 0;
                ++*switches;
                if (appell_switch_(x, tau, p, mode, hold)) return 1;
            }
        }
    }
    return 0;
}

int appell_rk4_modes_batch(int count, int steps, double dt, double *x, int *mode,
                           const double *tau, const double *p, int p_stride, int *status,
                           long long *switches)
{
    int failed = 0;
#ifdef _OPENMP
#pragma omp parallel for schedule(static) reduction(+:failed) if(count >= 64)
#endif
    for (int i = 0; i < count; ++i) {
        if (!status[i])
            status[i] = appell_rk4_modes_(steps, dt, x + (long)i * (APPELL_N + APPELL_M),
                                          mode + (long)i * APPELL_NC1,
                                          tau + (long)i * APPELL_K, p + (long)i * p_stride,
                                          switches + i);
        failed += status[i] != 0;
    }
    return failed;
}
'''


def c_rk4() -> str:
    """The generated C's ``appell_rk4_``, ``appell_threads`` and ``appell_rk4_batch``."""
    return _C_RK4


def c_modes() -> str:
    """The generated C's stick-slip dynamics and ``appell_rk4_modes_batch``."""
    from ..simulate.stick_slip import REST_SPEED
    return _C_MODES.replace("%(rest)r", repr(REST_SPEED))
