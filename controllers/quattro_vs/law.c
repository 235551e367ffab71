/* law.c: one sample of the control law, step for step as cosim/control/law.py.
 *
 * Where the twin calls LAPACK's SVD, this file uses a one-sided (Hestenes)
 * Jacobi SVD of the m x 3 matrix: it needs no workspace, is backward
 * stable, and gives small singular values to high relative accuracy, which
 * is what the damping decision reads.
 */
#include "law.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "quattro_vs_variables.h"

#define MAX_ROWS (3 * QVS_LEGS)

static const double leg_cos[QVS_LEGS] = QVS_LEG_COS;
static const double leg_sin[QVS_LEGS] = QVS_LEG_SIN;

static int fail(char *msg, size_t msg_size, const char *fmt, ...)
{
    if (msg && msg_size) {
        va_list args;
        va_start(args, fmt);
        vsnprintf(msg, msg_size, fmt, args);
        va_end(args);
    }
    return QVS_STATUS_INVALID;
}

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static double dot_n(const double *a, const double *b, int n)
{
    double sum = 0.0;
    for (int i = 0; i < n; i++)
        sum += a[i] * b[i];
    return sum;
}

/* An m x 3 matrix held by columns (m <= 12). svd3() replaces the columns by
 * A V, whose k-th column is s_k times the k-th left singular vector, so that
 * U^T x never needs U itself: U_k . x = (A V)_k . x / s_k. */
typedef struct {
    int m;
    double a[3][MAX_ROWS];
    double v[3][3];      /* v[k]: k-th right singular vector */
    double s[3];         /* singular values, in column order (not sorted) */
} svd3;

/* Start from the right singular vectors w of a nearby matrix (the last sample's): made orthonormal
 * again (Gram-Schmidt, so that rounding cannot accumulate over a run), then A replaced by A W. The
 * sweeps below then rotate the columns of A W, which are almost orthogonal already: one or two sweeps
 * instead of four to six from the identity. */
static void svd3_warm_start(svd3 *d, const double w[3][3])
{
    double v[3][3];
    for (int k = 0; k < 3; k++) {
        memcpy(v[k], w[k], sizeof v[k]);
        for (int j = 0; j < k; j++) {
            double c = dot3(v[k], v[j]);
            for (int a = 0; a < 3; a++)
                v[k][a] -= c * v[j][a];
        }
        double n = sqrt(dot3(v[k], v[k]));
        if (!(n > 0.5)) {         /* not a rotation any more (it cannot happen from a valid start): go cold */
            memset(d->v, 0, sizeof d->v);
            for (int j = 0; j < 3; j++)
                d->v[j][j] = 1.0;
            return;
        }
        for (int a = 0; a < 3; a++)
            v[k][a] /= n;
    }
    double av[3][MAX_ROWS];
    for (int k = 0; k < 3; k++)
        for (int i = 0; i < d->m; i++)
            av[k][i] = d->a[0][i] * v[k][0] + d->a[1][i] * v[k][1] + d->a[2][i] * v[k][2];
    memcpy(d->a, av, sizeof av);
    memcpy(d->v, v, sizeof v);
}

/* The SVD of the columns in d->a, from the identity (warm NULL) or from a previous V. */
static void svd3_run(svd3 *d, const double (*warm)[3])
{
    static const int pairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
    /* below m eps the computed inner product is rounding noise: rotating on it
     * would not converge, and the columns are orthogonal to working precision */
    const double tol = (double)d->m * DBL_EPSILON;

    if (warm) {
        svd3_warm_start(d, warm);
    } else {
        memset(d->v, 0, sizeof d->v);
        for (int k = 0; k < 3; k++)
            d->v[k][k] = 1.0;
    }

    for (int sweep = 0; sweep < 64; sweep++) {
        bool rotated = false;
        for (int n = 0; n < 3; n++) {
            double *ap = d->a[pairs[n][0]], *aq = d->a[pairs[n][1]];
            double *vp = d->v[pairs[n][0]], *vq = d->v[pairs[n][1]];
            double alpha = dot_n(ap, ap, d->m), beta = dot_n(aq, aq, d->m), gamma = dot_n(ap, aq, d->m);
            if (!(fabs(gamma) > tol * sqrt(alpha * beta)))
                continue;
            rotated = true;
            /* the rotation that zeroes the inner product, taking the smaller angle (Rutishauser);
             * sqrt(1 + zeta^2) is written out because hypot costs a sixth of the whole law, and
             * beyond 1e150 it is |zeta| to working precision (and would overflow) */
            double zeta = (beta - alpha) / (2.0 * gamma), az = fabs(zeta);
            double t = (zeta >= 0.0 ? 1.0 : -1.0) / (az + (az < 1e150 ? sqrt(1.0 + az * az) : az));
            double c = 1.0 / sqrt(1.0 + t * t), s = c * t;
            for (int i = 0; i < d->m; i++) {
                double x = ap[i], y = aq[i];
                ap[i] = c * x - s * y;
                aq[i] = s * x + c * y;
            }
            for (int i = 0; i < 3; i++) {
                double x = vp[i], y = vq[i];
                vp[i] = c * x - s * y;
                vq[i] = s * x + c * y;
            }
        }
        if (!rotated)
            break;
    }
    for (int k = 0; k < 3; k++)
        d->s[k] = sqrt(dot_n(d->a[k], d->a[k], d->m));
}

static bool all_finite(const double *x, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(x[i]))
            return false;
    return true;
}

static int index_of_min(const double s[3])
{
    int k = 0;
    for (int j = 1; j < 3; j++)
        if (s[j] < s[k])
            k = j;
    return k;
}

/* Platform position from the four arm directions v_i: the lower intersection
 * of the spheres of radius l2 about D_i = B_i - PC_i, solved as in
 * cosim.kinematics.quattro.forward_kinematics (centred equations, the two
 * best-conditioned directions of d, the third from |x|^2 = l2^2 - m). */
/* v is not written; it is not const only because C99 cannot pass double[][3] as const double[][3] */
static int forward_kinematics(const qvs_params *p, const double q[QVS_LEGS], double v[QVS_LEGS][3],
                              qvs_warm *warm, double P[3], char *msg, size_t msg_size)
{
    double D[QVS_LEGS][3], c[3] = {0.0, 0.0, 0.0}, n2[QVS_LEGS], b[QVS_LEGS], m = 0.0;
    svd3 d;

    for (int i = 0; i < QVS_LEGS; i++) {
        const double e[3] = {leg_cos[i], leg_sin[i], 0.0};
        for (int a = 0; a < 3; a++) {
            D[i][a] = (p->r_A * e[a] + p->l1 * v[i][a]) - p->r_C * e[a];
            c[a] += D[i][a];
        }
    }
    for (int a = 0; a < 3; a++)
        c[a] /= QVS_LEGS;
    d.m = QVS_LEGS;
    for (int i = 0; i < QVS_LEGS; i++) {
        double di[3];
        for (int a = 0; a < 3; a++) {
            di[a] = D[i][a] - c[a];
            d.a[a][i] = di[a];
        }
        n2[i] = dot3(di, di);
        m += n2[i];
    }
    m /= QVS_LEGS;
    for (int i = 0; i < QVS_LEGS; i++)
        b[i] = 0.5 * (n2[i] - m);

    svd3_run(&d, warm && warm->valid[0] ? (const double (*)[3])warm->v[0] : NULL);
    if (warm) {
        memcpy(warm->v[0], d.v, sizeof d.v);
        warm->valid[0] = true;
    }
    int k_min = index_of_min(d.s);
    double x[3] = {0.0, 0.0, 0.0};
    for (int k = 0; k < 3; k++) {
        if (k == k_min)
            continue;
        if (!(d.s[k] > 0.0))
            return fail(msg, msg_size, "forward kinematics of q = (%.6g, %.6g, %.6g, %.6g) rad: the arm "
                                       "ends are collinear, the platform position is undetermined",
                        q[0], q[1], q[2], q[3]);
        double coef = dot_n(d.a[k], b, QVS_LEGS) / (d.s[k] * d.s[k]);
        for (int a = 0; a < 3; a++)
            x[a] += coef * d.v[k][a];
    }
    const double *n = d.v[k_min];
    double h2 = p->l2 * p->l2 - m - dot3(x, x);
    if (!(h2 >= 0.0))
        return fail(msg, msg_size, "forward kinematics of q = (%.6g, %.6g, %.6g, %.6g) rad has no solution: "
                                   "the rod spheres do not meet (clearance %.3g m^2)",
                    q[0], q[1], q[2], q[3], h2);
    double t = sqrt(h2) * (n[2] > 0.0 ? -1.0 : 1.0);   /* the root with the lower z */
    for (int a = 0; a < 3; a++)
        P[a] = c[a] + x[a] + t * n[a];
    return QVS_STATUS_OK;
}

int qvs_check_params(const qvs_params *p, char *msg, size_t msg_size)
{
    const struct { const char *name; double value; const char *unit; } positive[] = {
        {"l1", p->l1, "m"}, {"l2", p->l2, "m"}, {"r_A", p->r_A, "m"}, {"r_C", p->r_C, "m"},
        {"lambda", p->lambda, "1/s"}, {"sigma_threshold", p->sigma_threshold, "1/m"},
    };
    for (size_t n = 0; n < sizeof positive / sizeof positive[0]; n++)
        if (!(isfinite(positive[n].value) && positive[n].value > 0.0))
            return fail(msg, msg_size, "parameter %s = %g %s must be positive and finite",
                        positive[n].name, positive[n].value, positive[n].unit);
    int k = 0;
    for (int i = 0; i < QVS_LEGS; i++)
        k += p->observe[i] ? 1 : 0;
    if (k < 2)
        return fail(msg, msg_size, "%d leg(s) observed (observe = %d,%d,%d,%d); observe 2 to 4 legs", k,
                    p->observe[0], p->observe[1], p->observe[2], p->observe[3]);
    return QVS_STATUS_OK;
}

static int check_finite(const char *name, const double *x, int legs, int n, char *msg, size_t msg_size)
{
    for (int i = 0; i < legs; i++)
        for (int j = 0; j < n; j++)
            if (!isfinite(x[i * n + j])) {
                if (n > 1)
                    return fail(msg, msg_size, "input %s[%d,%d] = %g is not finite", name, i + 1, j + 1, x[i * n + j]);
                return fail(msg, msg_size, "input %s[%d] = %g is not finite", name, i + 1, x[i * n + j]);
            }
    return QVS_STATUS_OK;
}

int qvs_law(const qvs_params *p, const double u[QVS_LEGS][3], const double u_d[QVS_LEGS][3],
            const double q[QVS_LEGS], qvs_warm *warm, qvs_result *out, char *msg, size_t msg_size)
{
    int obs[QVS_LEGS], k = 0;
    for (int i = 0; i < QVS_LEGS; i++)
        if (p->observe[i])
            obs[k++] = i;
    if (k < 2)
        return fail(msg, msg_size, "%d leg(s) observed; observe 2 to 4 legs", k);

    /* every input, observed leg or not: a non-finite value means a broken measurement upstream */
    if (check_finite("u", &u[0][0], QVS_LEGS, 3, msg, msg_size) ||
        check_finite("u_d", &u_d[0][0], QVS_LEGS, 3, msg, msg_size) ||
        check_finite("q", q, QVS_LEGS, 1, msg, msg_size))
        return QVS_STATUS_INVALID;
    for (int n = 0; n < k; n++) {
        int i = obs[n];
        double nu = sqrt(dot3(u[i], u[i])), nd = sqrt(dot3(u_d[i], u_d[i]));
        if (fabs(nu - 1.0) > QVS_UNIT_TOL)
            return fail(msg, msg_size, "u of leg %d is not a unit vector: |u| = %.9g (allowed 1 +- %g)",
                        i + 1, nu, QVS_UNIT_TOL);
        if (fabs(nd - 1.0) > QVS_UNIT_TOL)
            return fail(msg, msg_size, "u_d of leg %d is not a unit vector: |u_d| = %.9g (allowed 1 +- %g)",
                        i + 1, nd, QVS_UNIT_TOL);
    }

    /* arm direction v_i (eq. 2) and its derivative v_perp_i (eq. 8), base frame */
    double v[QVS_LEGS][3], vp[QVS_LEGS][3];
    for (int i = 0; i < QVS_LEGS; i++) {
        double cq = cos(q[i]), sq = sin(q[i]);
        v[i][0] = cq * leg_cos[i];
        v[i][1] = cq * leg_sin[i];
        v[i][2] = sq;
        vp[i][0] = -sq * leg_cos[i];
        vp[i][1] = -sq * leg_sin[i];
        vp[i][2] = cq;
    }

    /* J_inv needs all four directions: measured where observed, from the kinematics of q elsewhere */
    double ua[QVS_LEGS][3];
    for (int n = 0; n < k; n++)
        memcpy(ua[obs[n]], u[obs[n]], sizeof ua[0]);
    if (k < QVS_LEGS) {
        double P[3];
        if (forward_kinematics(p, q, v, warm, P, msg, msg_size) != QVS_STATUS_OK)
            return QVS_STATUS_INVALID;
        for (int i = 0; i < QVS_LEGS; i++) {
            if (p->observe[i])
                continue;
            for (int a = 0; a < 3; a++) {
                double e = a < 2 ? (a == 0 ? leg_cos[i] : leg_sin[i]) : 0.0;
                double C = P[a] + p->r_C * e, B = p->r_A * e + p->l1 * v[i][a];
                ua[i][a] = (C - B) / p->l2;
            }
        }
    }

    double dot[QVS_LEGS];
    for (int i = 0; i < QVS_LEGS; i++) {
        dot[i] = dot3(ua[i], vp[i]);
        if (!(fabs(dot[i]) >= QVS_TYPE1_TOL))
            return fail(msg, msg_size, "leg %d is at a Type 1 singularity: |u . v_perp| = %.3g < %g "
                                       "(arm and rod aligned, J_inv does not exist)", i + 1, fabs(dot[i]),
                        QVS_TYPE1_TOL);
    }

    /* e_i (eq. 15) and the stacked N^T = -[u_di]x M_i^T (eq. 12 with the sign of the conventions) */
    qvs_result r;
    memset(&r, 0, sizeof r);
    svd3 d;
    double E[MAX_ROWS];
    d.m = 3 * k;
    for (int n = 0; n < k; n++) {
        int i = obs[n];
        const double *w = u_d[i];
        r.e[i][0] = u[i][1] * w[2] - u[i][2] * w[1];
        r.e[i][1] = u[i][2] * w[0] - u[i][0] * w[2];
        r.e[i][2] = u[i][0] * w[1] - u[i][1] * w[0];
        double MT[3][3], neg_skew[3][3] = {{0.0, w[2], -w[1]}, {-w[2], 0.0, w[0]}, {w[1], -w[0], 0.0}};
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++)
                MT[a][b] = ((a == b ? 1.0 : 0.0) - vp[i][a] * ua[i][b] / dot[i]) / p->l2;
        for (int a = 0; a < 3; a++) {
            for (int b = 0; b < 3; b++)
                d.a[b][3 * n + a] = neg_skew[a][0] * MT[0][b] + neg_skew[a][1] * MT[1][b]
                                    + neg_skew[a][2] * MT[2][b];
            E[3 * n + a] = r.e[i][a];
        }
    }

    /* tau_p = -lambda N^T+ E, damped least squares (eq. 17 and the twin's docstring) */
    svd3_run(&d, warm && warm->valid[1] ? (const double (*)[3])warm->v[1] : NULL);
    if (warm) {
        memcpy(warm->v[1], d.v, sizeof d.v);
        warm->valid[1] = true;
    }
    const double st = p->sigma_threshold, s_min = d.s[index_of_min(d.s)];
    double mu2 = 0.0;
    r.status = QVS_STATUS_OK;
    if (s_min < st) {
        mu2 = st * st * (1.0 - (s_min / st) * (s_min / st));
        r.status = QVS_STATUS_DAMPED;
    }
    double x[3] = {0.0, 0.0, 0.0};
    for (int j = 0; j < 3; j++) {
        /* s_j / (s_j^2 + mu^2) * (U_j . E), with U_j . E = (A V)_j . E / s_j */
        double coef = dot_n(d.a[j], E, d.m) / (d.s[j] * d.s[j] + mu2);
        for (int a = 0; a < 3; a++)
            x[a] += coef * d.v[j][a];
    }
    for (int a = 0; a < 3; a++)
        r.tau_p[a] = -p->lambda * x[a];

    /* qdot = J_inv tau_p, J_inv row i = u_i^T / (l1 u_i . v_perp_i) (eq. 9, sign of the conventions) */
    for (int i = 0; i < QVS_LEGS; i++) {
        double scale = p->l1 * dot[i];
        r.qdot_cmd[i] = ua[i][0] / scale * r.tau_p[0] + ua[i][1] / scale * r.tau_p[1]
                        + ua[i][2] / scale * r.tau_p[2];
        r.e_norm[i] = sqrt(dot3(r.e[i], r.e[i]));
    }
    r.sigma_min = s_min;

    /* finite inputs can still overflow (absurd parameters); never hand out a NaN */
    if (!(all_finite(r.qdot_cmd, QVS_LEGS) && all_finite(&r.e[0][0], 3 * QVS_LEGS) &&
          all_finite(r.e_norm, QVS_LEGS) && all_finite(r.tau_p, 3) && isfinite(r.sigma_min)))
        return fail(msg, msg_size, "the law produced a non-finite result from finite inputs");
    *out = r;
    return r.status;
}
