/* drive.c: see drive.h. */
#include "drive.h"

#include <math.h>
#include <string.h>

#include "quattro_mujoco_variables.h"

static const double leg_cos[QMJ_LEGS] = QMJ_LEG_COS;
static const double leg_sin[QMJ_LEGS] = QMJ_LEG_SIN;

int qmj_leg(const double P[3], int i, double *q, double u[3], double J[3])
{
    const double l1 = QMJ_L1, l2 = QMJ_L2;
    const double ce = leg_cos[i], se = leg_sin[i];
    /* leg frame i: x radial, y = z cross x, z up; A_i at the origin */
    const double x = P[0] * ce + P[1] * se + QMJ_DR;
    const double y = P[1] * ce - P[0] * se;
    const double z = P[2];
    /* |C_i - B_i| = l2 with B_i = l1 (cos q, 0, sin q): alpha cos q + beta sin q + gamma = 0 */
    const double alpha = -2.0 * l1 * x, beta = -2.0 * l1 * z;
    const double gamma = x * x + y * y + z * z + l1 * l1 - l2 * l2;
    const double r2 = alpha * alpha + beta * beta;
    const double disc = r2 - gamma * gamma;
    if (!(disc >= 0.0) || !(r2 > 0.0))
        return -1;
    /* the root with the larger cos q: the arm points outward (elbow-out) */
    double root = sqrt(disc);
    if (beta < 0.0)
        root = -root;
    const double cq = (beta * root - gamma * alpha) / r2;
    const double sq = (-gamma * beta - alpha * root) / r2;
    *q = atan2(sq, cq);
    /* u_i = (C_i - B_i) / l2 in the leg frame, then the base frame */
    const double ux = (x - l1 * cq) / l2, uy = y / l2, uz = (z - l1 * sq) / l2;
    u[0] = ux * ce - uy * se;
    u[1] = ux * se + uy * ce;
    u[2] = uz;
    /* J_inv row i = u_i^T / (l1 u_i . v_perp_i), v_perp_i = (-sin q, 0, cos q) in the leg frame */
    const double dinv = 1.0 / (l1 * (uz * cq - ux * sq));
    const double jx = ux * dinv, jy = uy * dinv;
    J[0] = jx * ce - jy * se;
    J[1] = jx * se + jy * ce;
    J[2] = uz * dinv;
    return 0;
}

int qmj_pinv(double J[QMJ_LEGS][3], double Jp[3][QMJ_LEGS])
{
    double a = 0.0, b = 0.0, c = 0.0, d = 0.0, e = 0.0, f = 0.0;
    for (int i = 0; i < QMJ_LEGS; i++) {
        const double jx = J[i][0], jy = J[i][1], jz = J[i][2];
        a += jx * jx, b += jx * jy, c += jx * jz;
        d += jy * jy, e += jy * jz, f += jz * jz;
    }
    const double c00 = d * f - e * e, c01 = c * e - b * f, c02 = b * e - c * d;
    const double c11 = a * f - c * c, c12 = b * c - a * e, c22 = a * d - b * b;
    const double det = a * c00 + b * c01 + c * c02;
    if (!(fabs(det) > 0.0) || !isfinite(det))
        return -1;
    for (int i = 0; i < QMJ_LEGS; i++) {
        const double jx = J[i][0], jy = J[i][1], jz = J[i][2];
        Jp[0][i] = (c00 * jx + c01 * jy + c02 * jz) / det;
        Jp[1][i] = (c01 * jx + c11 * jy + c12 * jz) / det;
        Jp[2][i] = (c02 * jx + c12 * jy + c22 * jz) / det;
    }
    return 0;
}

/* IK, J_inv, J_inv^+ and Pi at r->P; the references IK - q0 into act */
static int project(qmj_reference *r, const double q0[QMJ_LEGS], double act[QMJ_LEGS])
{
    double J[QMJ_LEGS][3], q[QMJ_LEGS], u[3];
    for (int i = 0; i < QMJ_LEGS; i++) {
        if (qmj_leg(r->P, i, &q[i], u, J[i]) != 0)
            return -1;
    }
    if (qmj_pinv(J, r->Jp) != 0)
        return -1;
    for (int i = 0; i < QMJ_LEGS; i++) {
        for (int k = 0; k < QMJ_LEGS; k++)
            r->Pi[i][k] = J[i][0] * r->Jp[0][k] + J[i][1] * r->Jp[1][k] + J[i][2] * r->Jp[2][k];
        act[i] = q0 ? q[i] - q0[i] : 0.0;
        r->act[i] = act[i];
    }
    return 0;
}

int qmj_reference_start(qmj_reference *r, const double P0[3])
{
    double act[QMJ_LEGS];
    memcpy(r->P, P0, sizeof r->P);
    return project(r, NULL, act);
}

int qmj_reference_resync(qmj_reference *r, const double q0[QMJ_LEGS], double act[QMJ_LEGS])
{
    /* P_ref moves on by J^+ times what the references integrated since the last re-sync */
    double d[QMJ_LEGS];
    for (int i = 0; i < QMJ_LEGS; i++)
        d[i] = act[i] - r->act[i];
    double P[3];
    for (int k = 0; k < 3; k++)
        P[k] = r->P[k] + r->Jp[k][0] * d[0] + r->Jp[k][1] * d[1] + r->Jp[k][2] * d[2] + r->Jp[k][3] * d[3];
    qmj_reference moved = *r;
    memcpy(moved.P, P, sizeof P);
    double out[QMJ_LEGS];
    if (project(&moved, q0, out) != 0) {
        memcpy(r->P, P, sizeof P);   /* kept for the message */
        return -1;
    }
    *r = moved;
    memcpy(act, out, sizeof out);
    return 0;
}
