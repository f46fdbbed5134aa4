/* Hand-written C RK4 of the AmigoBot model: the floor for benchmarks/throughput.py.
 *
 * Written from the physics, not generated.  Differential drive, wheel 1 (right) at
 * y = -l1, wheel 2 (left) at y = +l1 on the axle through A, chassis centre of mass S a
 * distance l2 behind A, ideal rolling without slip:
 *
 *     v = r (w1 + w2) / 2            forward speed of A
 *     omega = r (w1 - w2) / (2 l1)   yaw rate beta-dot
 *
 * Kinetic energy T = m v^2 / 2 + I_A omega^2 / 2 + Iz1 (w1^2 + w2^2) / 2 with
 * m = m3 + 2 m1 and I_A = Iz3 + m3 l2^2 + 2 m1 l1^2 + 2 Ix1 (the speed of S is
 * |v e_x - l2 omega e_y|, no cross term), which gives the constant mass matrix
 *
 *     M11 = M22 = m r^2 / 4 + I_A r^2 / (4 l1^2) + Iz1
 *     M12 = M21 = m r^2 / 4 - I_A r^2 / (4 l1^2).
 *
 * The offset l2 adds the velocity-dependent (nonholonomic) terms: in the (v, omega)
 * equations m v-dot + m3 l2 omega^2 = F and I_A omega-dot - m3 l2 v omega = T; projected
 * on the wheel speeds,
 *
 *     h1 = -c (w1 - w2) w2,  h2 = c (w1 - w2) w1,  c = m3 l2 r^3 / (4 l1^2),
 *
 * plus rolling resistance Ni fi sign(wi) (sign(0) = 0).  Then M w-dot = tau - h, solved
 * by Cramer's rule with the inverse of the constant M computed once.
 *
 * State per robot (7 doubles, the layout of appell's (q, u)):
 *     x, y, beta, alpha1, alpha2, w1, w2
 * Torques per robot (2 doubles, held constant): M1, M2.
 * Parameters p[12]: r, l1, l2, m1, m3, Iz1, Ix1, Iz3, N1, N2, f1, f2.
 *
 * Build: cc -O2 -shared -fPIC -o floor_rk4.so floor_rk4.c -lm
 */
#include <math.h>

typedef struct {
    double half_r, r_over_2l1;     /* xdot = half_r cos(beta) (w1 + w2), betadot = r/(2 l1) (w1 - w2) */
    double i11, i12;               /* inverse of M: [[i11, i12], [i12, i11]] */
    double c;                      /* m3 l2 r^3 / (4 l1^2) */
    double rr1, rr2;               /* N1 f1, N2 f2 */
} floor_model;

static double sgn(double v) { return (double)((v > 0.0) - (v < 0.0)); }

/* d/dt of the 7-state s into d. */
static void rhs(const floor_model *m, const double *s, double t1, double t2, double *d)
{
    const double w1 = s[5], w2 = s[6];
    const double sum = w1 + w2, diff = w1 - w2;
    d[0] = m->half_r * cos(s[2]) * sum;
    d[1] = m->half_r * sin(s[2]) * sum;
    d[2] = m->r_over_2l1 * diff;
    d[3] = w1;
    d[4] = w2;
    const double b1 = t1 + m->c * diff * w2 - m->rr1 * sgn(w1);
    const double b2 = t2 - m->c * diff * w1 - m->rr2 * sgn(w2);
    d[5] = m->i11 * b1 + m->i12 * b2;
    d[6] = m->i12 * b1 + m->i11 * b2;
}

void floor_rk4_batch(int count, int steps, double dt, double *x, const double *tau,
                     const double *p)
{
    const double r = p[0], l1 = p[1], l2 = p[2], m1 = p[3], m3 = p[4];
    const double Iz1 = p[5], Ix1 = p[6], Iz3 = p[7];
    const double mass = m3 + 2.0 * m1;
    const double IA = Iz3 + m3 * l2 * l2 + 2.0 * m1 * l1 * l1 + 2.0 * Ix1;
    const double a = mass * r * r / 4.0, b = IA * r * r / (4.0 * l1 * l1);
    const double M11 = a + b + Iz1, M12 = a - b;
    const double det = M11 * M11 - M12 * M12;
    floor_model m;
    m.half_r = r / 2.0;
    m.r_over_2l1 = r / (2.0 * l1);
    m.i11 = M11 / det;
    m.i12 = -M12 / det;
    m.c = m3 * l2 * r * r * r / (4.0 * l1 * l1);
    m.rr1 = p[8] * p[10];
    m.rr2 = p[9] * p[11];

    const double half = dt / 2.0, sixth = dt / 6.0;
    for (int i = 0; i < count; ++i) {
        double s[7], k1[7], k2[7], k3[7], k4[7], y[7];
        double *xi = x + 7L * i;
        const double t1 = tau[2L * i], t2 = tau[2L * i + 1];
        for (int j = 0; j < 7; ++j) s[j] = xi[j];
        for (int step = 0; step < steps; ++step) {
            rhs(&m, s, t1, t2, k1);
            for (int j = 0; j < 7; ++j) y[j] = s[j] + half * k1[j];
            rhs(&m, y, t1, t2, k2);
            for (int j = 0; j < 7; ++j) y[j] = s[j] + half * k2[j];
            rhs(&m, y, t1, t2, k3);
            for (int j = 0; j < 7; ++j) y[j] = s[j] + dt * k3[j];
            rhs(&m, y, t1, t2, k4);
            for (int j = 0; j < 7; ++j)
                s[j] = s[j] + sixth * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
        for (int j = 0; j < 7; ++j) xi[j] = s[j];
    }
}
