/* The camera model's core (see camera_model.h; derivation in docs/camera.md). Each function mirrors the
 * function of the same name in cosim/kinematics/camera.py, step for step, so that the two agree to
 * rounding. */
#include "camera_model.h"

#include <math.h>
#include <string.h>

/* -- small vector helpers ------------------------------------------------------------------------------ */
static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
static double norm3(const double a[3]) { return sqrt(dot3(a, a)); }
static void cross3(const double a[3], const double b[3], double out[3])
{
    double x = a[1] * b[2] - a[2] * b[1], y = a[2] * b[0] - a[0] * b[2], z = a[0] * b[1] - a[1] * b[0];
    out[0] = x; out[1] = y; out[2] = z;
}
static void sub3(const double a[3], const double b[3], double out[3])
{
    out[0] = a[0] - b[0]; out[1] = a[1] - b[1]; out[2] = a[2] - b[2];
}
static void unit3(double a[3])
{
    double n = norm3(a);
    a[0] /= n; a[1] /= n; a[2] /= n;
}

/* X_cam = R^T (X - c) */
static void to_camera(const cm_camera *cam, const double X[3], double Xc[3])
{
    double d[3];
    const double *R = cam->R_base_cam;
    sub3(X, cam->position_m, d);
    for (int j = 0; j < 3; ++j)
        Xc[j] = d[0] * R[0 * 3 + j] + d[1] * R[1 * 3 + j] + d[2] * R[2 * 3 + j];
}

double cm_project(const cm_camera *cam, const double X[3], double uv[2])
{
    double Xc[3];
    to_camera(cam, X, Xc);
    uv[0] = cam->f_px * Xc[0] / Xc[2] + cam->cu_px;
    uv[1] = cam->f_px * Xc[1] / Xc[2] + cam->cv_px;
    return Xc[2];
}

void cm_ray(const cm_camera *cam, const double uv[2], double ray[3])
{
    const double *R = cam->R_base_cam;
    double x = (uv[0] - cam->cu_px) / cam->f_px, y = (uv[1] - cam->cv_px) / cam->f_px;
    for (int i = 0; i < 3; ++i)
        ray[i] = R[i * 3 + 0] * x + R[i * 3 + 1] * y + R[i * 3 + 2];
    unit3(ray);
}

/* -- planes, lines, directions ------------------------------------------------------------------------- */
double cm_tangent_planes(const double c[3], const double B[3], const double C[3], double radius_m, double n[2][3])
{
    double u[3], w[3], wp[3], e1[3], e2[3];
    sub3(C, B, u);
    unit3(u);
    sub3(B, c, w);
    double wu = dot3(w, u);
    for (int i = 0; i < 3; ++i)
        wp[i] = w[i] - wu * u[i];
    double d = norm3(wp);
    for (int i = 0; i < 3; ++i)
        e1[i] = wp[i] / d;
    cross3(u, e1, e2);
    double eps = radius_m / d, s = sqrt(1.0 - eps * eps);
    for (int i = 0; i < 3; ++i) {
        n[0][i] = eps * e1[i] + s * e2[i];
        n[1][i] = eps * e1[i] - s * e2[i];
    }
    return d;
}

void cm_plane_to_line(const cm_camera *cam, const double n[3], double l[3])
{
    const double *R = cam->R_base_cam;
    double nc[3];
    for (int j = 0; j < 3; ++j)
        nc[j] = n[0] * R[0 * 3 + j] + n[1] * R[1 * 3 + j] + n[2] * R[2 * 3 + j];
    l[0] = nc[0];
    l[1] = nc[1];
    l[2] = cam->f_px * nc[2] - cam->cu_px * nc[0] - cam->cv_px * nc[1];
    double s = sqrt(l[0] * l[0] + l[1] * l[1]);
    l[0] /= s; l[1] /= s; l[2] /= s;
}

/* g = R K^T l (not normalised) */
static void line_to_plane_raw(const cm_camera *cam, const double l[3], double g[3])
{
    const double *R = cam->R_base_cam;
    double gc[3] = {cam->f_px * l[0], cam->f_px * l[1], cam->cu_px * l[0] + cam->cv_px * l[1] + l[2]};
    for (int i = 0; i < 3; ++i)
        g[i] = gc[0] * R[i * 3 + 0] + gc[1] * R[i * 3 + 1] + gc[2] * R[i * 3 + 2];
}

void cm_line_to_plane(const cm_camera *cam, const double l[3], double n[3])
{
    line_to_plane_raw(cam, l, n);
    unit3(n);
}

void cm_direction_from_planes(const double n1[3], const double n2[3], const double r0[3], const double r1[3],
                              double u[3])
{
    double a[3], b[3];
    cross3(n1, n2, u);
    unit3(u);
    cross3(r0, u, a);
    cross3(r0, r1, b);
    if (dot3(a, b) < 0) {
        u[0] = -u[0]; u[1] = -u[1]; u[2] = -u[2];
    }
}

/* -- the line fit -------------------------------------------------------------------------------------- */
void cm_fit_line(const double *pts, int n, double l[3], double t_out[2], double m_out[2], double lam_out[2])
{
    double mx = 0.0, my = 0.0;
    for (int k = 0; k < n; ++k) {
        mx += pts[2 * k];
        my += pts[2 * k + 1];
    }
    mx /= n;
    my /= n;
    double sxx = 0.0, syy = 0.0, sxy = 0.0;
    for (int k = 0; k < n; ++k) {
        double qx = pts[2 * k] - mx, qy = pts[2 * k + 1] - my;
        sxx += qx * qx;
        syy += qy * qy;
        sxy += qx * qy;
    }
    double phi = 0.5 * atan2(2.0 * sxy, sxx - syy);
    double t[2] = {cos(phi), sin(phi)};
    if (t[0] * (pts[2 * (n - 1)] - pts[0]) + t[1] * (pts[2 * (n - 1) + 1] - pts[1]) < 0) {
        t[0] = -t[0];
        t[1] = -t[1];
    }
    double a[2] = {-t[1], t[0]};
    l[0] = a[0];
    l[1] = a[1];
    l[2] = -(a[0] * mx + a[1] * my);
    if (t_out) { t_out[0] = t[0]; t_out[1] = t[1]; }
    if (m_out) { m_out[0] = mx; m_out[1] = my; }
    if (lam_out) {
        double mean = 0.5 * (sxx + syy), half = hypot(0.5 * (sxx - syy), sxy);
        lam_out[0] = mean - half;
        lam_out[1] = mean + half;
    }
}

void cm_line_covariance(const double *pts, int n, double cov[9])
{
    double l[3], t[2], m[2], lam[2];
    cm_fit_line(pts, n, l, t, m, lam);
    double G = (lam[0] + lam[1]) / ((lam[1] - lam[0]) * (lam[1] - lam[0]));
    double v[3] = {t[0], t[1], -(t[0] * m[0] + t[1] * m[1])};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            cov[3 * i + j] = G * v[i] * v[j];
    cov[8] += 1.0 / n;
}

/* -- one rod in one camera ------------------------------------------------------------------------------ */
static void clip_box(const double pa[2], const double pb[2], int w, int h, double *lo_out, double *hi_out)
{
    double lo = 0.0, hi = 1.0;
    for (int k = 0; k < 2; ++k) {
        double vmin = -0.5, vmax = (k == 0 ? w : h) - 0.5;
        double dk = pb[k] - pa[k], pk = pa[k], enter, leave;
        if (dk == 0.0) {
            int inside = pk >= vmin && pk <= vmax;
            enter = inside ? -INFINITY : INFINITY;
            leave = inside ? INFINITY : -INFINITY;
        } else {
            double t0 = (vmin - pk) / dk, t1 = (vmax - pk) / dk;
            enter = t0 < t1 ? t0 : t1;
            leave = t0 < t1 ? t1 : t0;
        }
        if (enter > lo) lo = enter;
        if (leave < hi) hi = leave;
    }
    *lo_out = lo;
    *hi_out = hi;
}

int cm_rod_geometry(const cm_camera *cam, const double B[3], const double C[3], double radius_m,
                    const cm_edge_model *edge, cm_rod_view *v)
{
    double axis[3], u[3], mid[3], ray_mid[3], cr[3];
    memset(v, 0, sizeof(*v));
    sub3(C, B, axis);
    double length = norm3(axis);
    for (int i = 0; i < 3; ++i)
        u[i] = axis[i] / length;
    v->distance_m = cm_tangent_planes(cam->position_m, B, C, radius_m, v->planes);
    if (!(v->distance_m > radius_m * (1 + 1e-12)))
        return v->status = CM_INSIDE;
    for (int i = 0; i < 3; ++i)
        mid[i] = 0.5 * (B[i] + C[i]);
    sub3(mid, cam->position_m, ray_mid);
    unit3(ray_mid);
    cross3(ray_mid, u, cr);
    if (norm3(cr) < sin(edge->min_view_angle_rad))
        return v->status = CM_END_ON;
    double margin = edge->end_margin_m < 0.49 * length ? edge->end_margin_m : 0.49 * length;
    int behind = 0;
    for (int j = 0; j < 2; ++j) {
        double G0[3], G1[3], Xc[3];
        for (int i = 0; i < 3; ++i) {
            G0[i] = B[i] - radius_m * v->planes[j][i] + margin * u[i];
            G1[i] = C[i] - radius_m * v->planes[j][i] - margin * u[i];
        }
        to_camera(cam, G0, Xc);
        double za = Xc[2];
        to_camera(cam, G1, Xc);
        double zb = Xc[2], near = edge->near_m;
        double ta = za < near ? (near - za) / (zb - za) : 0.0;
        double tb = zb < near ? (near - za) / (zb - za) : 1.0;
        if (za < near && zb < near) {
            behind = 1;
            ta = 0.0;
            tb = 1.0;
        }
        for (int i = 0; i < 3; ++i) {
            v->g0[j][i] = G0[i] + ta * (G1[i] - G0[i]);
            v->g1[j][i] = G0[i] + tb * (G1[i] - G0[i]);
        }
    }
    if (behind)
        return v->status = CM_BEHIND;
    int outside = 0;
    for (int j = 0; j < 2; ++j) {
        cm_project(cam, v->g0[j], v->pa[j]);
        cm_project(cam, v->g1[j], v->pb[j]);
        clip_box(v->pa[j], v->pb[j], cam->width_px, cam->height_px, &v->s_lo[j], &v->s_hi[j]);
        double full = hypot(v->pb[j][0] - v->pa[j][0], v->pb[j][1] - v->pa[j][1]);
        double len = v->s_hi[j] > v->s_lo[j] ? (v->s_hi[j] - v->s_lo[j]) * full : 0.0;
        v->length_px[j] = isfinite(len) ? len : 0.0;
        if (v->length_px[j] <= 0)
            outside = 1;
    }
    if (outside)
        return v->status = CM_OUTSIDE;
    for (int j = 0; j < 2; ++j)
        cm_plane_to_line(cam, v->planes[j], v->lines[j]);
    double f = 0.5 * (v->s_lo[0] + v->s_hi[0]);
    double p[2] = {v->pa[0][0] + f * (v->pb[0][0] - v->pa[0][0]), v->pa[0][1] + f * (v->pb[0][1] - v->pa[0][1])};
    v->width_px = fabs(v->lines[1][0] * p[0] + v->lines[1][1] * p[1] + v->lines[1][2]);
    if (!(v->width_px >= edge->min_width_px))
        return v->status = CM_TOO_THIN;
    for (int j = 0; j < 2; ++j)
        if (floor(v->length_px[j] / edge->spacing_px + 1e-9) + 1 < edge->min_points)
            return v->status = CM_TOO_FEW;
    return v->status = CM_VISIBLE;
}

int cm_occluded(const double c[3], const double X[3], const cm_capsule *occ, int n_occ, int rod_index)
{
    /* the closest points of segments [c, X] and [A, B], written as numpy's occluded() does */
    double d1[3];
    sub3(X, c, d1);
    double a = dot3(d1, d1);
    for (int k = 0; k < n_occ; ++k) {
        if (occ[k].rod_index == rod_index && rod_index >= 0)
            continue;
        double p2[3], d2[3];
        sub3(occ[k].a, c, p2);
        sub3(occ[k].b, occ[k].a, d2);
        double e = dot3(d2, d2), f = dot3(d2, p2), pp = dot3(p2, p2);
        double cp = dot3(d1, p2), b = dot3(d1, d2);
        double denom = a * e - b * b, s, t;
        if (denom > 1e-12 * a * e) {
            s = (cp * e - b * f) / denom;
            s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
        } else {
            s = 0.0;
        }
        t = (b * s - f) / e;
        if (t < 0) {
            s = cp / a;
            s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
        } else if (t > 1) {
            s = (b + cp) / a;
            s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
        }
        t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
        double dist2 = s * s * a - 2 * s * t * b + t * t * e - 2 * s * cp + 2 * t * f + pp;
        if (dist2 < occ[k].radius_m * occ[k].radius_m)
            return 1;
    }
    return 0;
}

int cm_edge_points(const cm_camera *cam, const cm_rod_view *v, const cm_edge_model *edge, int j,
                   const cm_capsule *occ, int n_occ, int rod_index, double *pts, int max_points)
{
    double length = v->length_px[j];
    if (!(length > 0))
        return 0;
    double full = hypot(v->pb[j][0] - v->pa[j][0], v->pb[j][1] - v->pa[j][1]);
    int n = (int)floor(length / edge->spacing_px + 1e-9) + 1;
    if (n > max_points)
        return CM_ERR_SPACE;
    double start = v->s_lo[j] + 0.5 * (length - (n - 1) * edge->spacing_px) / full;
    double Xc[3];
    to_camera(cam, v->g0[j], Xc);
    double za = Xc[2];
    to_camera(cam, v->g1[j], Xc);
    double zb = Xc[2];
    int kept = 0;
    for (int k = 0; k < n; ++k) {
        double s = start + k * edge->spacing_px / full;
        double p0 = v->pa[j][0] + s * (v->pb[j][0] - v->pa[j][0]);
        double p1 = v->pa[j][1] + s * (v->pb[j][1] - v->pa[j][1]);
        if (occ && n_occ > 0) {
            /* image fraction s -> fraction tau along the 3D segment (a Moebius map) */
            double tau = s * za / ((1.0 - s) * zb + s * za), X[3];
            for (int i = 0; i < 3; ++i)
                X[i] = v->g0[j][i] + tau * (v->g1[j][i] - v->g0[j][i]);
            if (cm_occluded(cam->position_m, X, occ, n_occ, rod_index))
                continue;
        }
        pts[2 * kept] = p0;
        pts[2 * kept + 1] = p1;
        ++kept;
    }
    return kept;
}

/* dn/dl = (I - n n^T) / |g| R K^T (row-major 3 x 3) */
static void line_to_plane_jacobian(const cm_camera *cam, const double l[3], double J[9])
{
    double g[3], n[3], P[9], RK[9];
    line_to_plane_raw(cam, l, g);
    double ng = norm3(g);
    for (int i = 0; i < 3; ++i)
        n[i] = g[i] / ng;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            P[3 * i + j] = ((i == j ? 1.0 : 0.0) - n[i] * n[j]) / ng;
    /* R K^T: K^T = [[f, 0, 0], [0, f, 0], [cu, cv, 1]] */
    const double *R = cam->R_base_cam;
    for (int i = 0; i < 3; ++i) {
        RK[3 * i + 0] = R[3 * i + 0] * cam->f_px + R[3 * i + 2] * cam->cu_px;
        RK[3 * i + 1] = R[3 * i + 1] * cam->f_px + R[3 * i + 2] * cam->cv_px;
        RK[3 * i + 2] = R[3 * i + 2];
    }
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            J[3 * i + j] = P[3 * i + 0] * RK[0 + j] + P[3 * i + 1] * RK[3 + j] + P[3 * i + 2] * RK[6 + j];
}

int cm_observe_rod(const cm_camera *cam, const double B[3], const double C[3], double radius_m,
                   const cm_edge_model *edge, const cm_capsule *occ, int n_occ, int rod_index,
                   const double *std_normal, int n_max, double *work, cm_rod_result *out)
{
    cm_rod_view v;
    if (!cam || !edge || !out || !work || n_max < 2 || (edge->sigma_px > 0 && !std_normal))
        return CM_ERR_ARGS;
    memset(out, 0, sizeof(*out));
    int status = cm_rod_geometry(cam, B, C, radius_m, edge, &v);
    if (status != CM_VISIBLE)
        return out->status = status;
    for (int j = 0; j < 2; ++j) {
        int n = cm_edge_points(cam, &v, edge, j, occ, n_occ, rod_index, work + j * n_max * 2, n_max);
        if (n < 0)
            return n;
        out->n_points[j] = n;
    }
    if (out->n_points[0] < edge->min_points || out->n_points[1] < edge->min_points)
        return out->status = CM_OCCLUDED;
    for (int j = 0; j < 2; ++j) {
        double *p = work + j * n_max * 2;
        const double *z = std_normal ? std_normal + j * n_max * 2 : 0;
        for (int k = 0; k < 2 * out->n_points[j]; ++k) {
            if (edge->sigma_px > 0)
                p[k] = p[k] + edge->sigma_px * z[k];
            if (edge->quantisation_px > 0)   /* nearbyint rounds half to even, as numpy.round */
                p[k] = edge->quantisation_px * nearbyint(p[k] / edge->quantisation_px);
        }
        cm_fit_line(p, out->n_points[j], out->lines[j], 0, 0, 0);
        cm_line_to_plane(cam, out->lines[j], out->planes[j]);
        double Cl[9], Jn[9], T[9];
        cm_line_covariance(p, out->n_points[j], Cl);
        line_to_plane_jacobian(cam, out->lines[j], Jn);
        for (int a = 0; a < 3; ++a)          /* Jn Cl Jn^T */
            for (int b = 0; b < 3; ++b)
                T[3 * a + b] = Jn[3 * a + 0] * Cl[0 + b] + Jn[3 * a + 1] * Cl[3 + b] + Jn[3 * a + 2] * Cl[6 + b];
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b)
                out->plane_cov[j][3 * a + b] = T[3 * a + 0] * Jn[3 * b + 0] + T[3 * a + 1] * Jn[3 * b + 1]
                                               + T[3 * a + 2] * Jn[3 * b + 2];
    }
    double r0[3], r1[3];
    const double *p0 = work;
    cm_ray(cam, p0, r0);
    cm_ray(cam, p0 + 2 * (out->n_points[0] - 1), r1);
    cm_direction_from_planes(out->planes[0], out->planes[1], r0, r1, out->u);
    return out->status = CM_VISIBLE;
}

/* -- fusion -------------------------------------------------------------------------------------------- */
/* the unit eigenvector of the smallest eigenvalue of a symmetric 3 x 3 matrix (cyclic Jacobi) */
static void smallest_eigenvector(const double A_in[9], double u[3])
{
    double A[9], V[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    memcpy(A, A_in, sizeof(A));
    for (int sweep = 0; sweep < 50; ++sweep) {
        double off = A[1] * A[1] + A[2] * A[2] + A[5] * A[5];
        double diag = A[0] * A[0] + A[4] * A[4] + A[8] * A[8];
        if (off <= 1e-32 * diag || off == 0.0)
            break;
        for (int p = 0; p < 2; ++p)
            for (int q = p + 1; q < 3; ++q) {
                double apq = A[3 * p + q];
                if (apq == 0.0)
                    continue;
                double theta = (A[3 * q + q] - A[3 * p + p]) / (2.0 * apq);
                double t = (theta >= 0 ? 1.0 : -1.0) / (fabs(theta) + sqrt(theta * theta + 1.0));
                double c = 1.0 / sqrt(t * t + 1.0), s = t * c;
                for (int k = 0; k < 3; ++k) {          /* A <- A J */
                    double akp = A[3 * k + p], akq = A[3 * k + q];
                    A[3 * k + p] = c * akp - s * akq;
                    A[3 * k + q] = s * akp + c * akq;
                }
                for (int k = 0; k < 3; ++k) {          /* A <- J^T A */
                    double apk = A[3 * p + k], aqk = A[3 * q + k];
                    A[3 * p + k] = c * apk - s * aqk;
                    A[3 * q + k] = s * apk + c * aqk;
                }
                for (int k = 0; k < 3; ++k) {          /* V <- V J */
                    double vkp = V[3 * k + p], vkq = V[3 * k + q];
                    V[3 * k + p] = c * vkp - s * vkq;
                    V[3 * k + q] = s * vkp + c * vkq;
                }
            }
    }
    int m = 0;
    if (A[4] < A[3 * m + m]) m = 1;
    if (A[8] < A[3 * m + m]) m = 2;
    for (int i = 0; i < 3; ++i)
        u[i] = V[3 * i + m];
    unit3(u);
}

int cm_fuse_planes(const double *planes, const double *plane_cov, int m, const double sign_ref[3], int iterations,
                   double u[3], double cov[9])
{
    if (m < 2)
        return -1;
    double A[9] = {0};
    for (int j = 0; j < m; ++j)
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b)
                A[3 * a + b] += planes[3 * j + a] * planes[3 * j + b];
    smallest_eigenvector(A, u);
    for (int it = 0; it < iterations; ++it) {
        memset(A, 0, sizeof(A));
        for (int j = 0; j < m; ++j) {
            const double *Cn = plane_cov + 9 * j;
            double var = 0.0;
            for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b)
                    var += u[a] * Cn[3 * a + b] * u[b];
            double w = var > 0 ? 1.0 / var : 0.0;
            for (int a = 0; a < 3; ++a)
                for (int b = 0; b < 3; ++b)
                    A[3 * a + b] += w * planes[3 * j + a] * planes[3 * j + b];
        }
        smallest_eigenvector(A, u);
    }
    if (dot3(u, sign_ref) < 0) {
        u[0] = -u[0]; u[1] = -u[1]; u[2] = -u[2];
    }
    /* T: the tangent basis of cosim.kinematics.camera.tangent_basis */
    double t1[3], t2[3], e[3] = {1.0, 0.0, 0.0};
    if (fabs(u[0]) > 0.9) { e[0] = 0.0; e[1] = 1.0; }
    double eu = dot3(e, u);
    for (int i = 0; i < 3; ++i)
        t1[i] = e[i] - eu * u[i];
    unit3(t1);
    cross3(u, t1, t2);
    const double *T[2] = {t1, t2};
    double H[4];
    for (int a = 0; a < 2; ++a)
        for (int b = 0; b < 2; ++b) {
            double s = 0.0;
            for (int i = 0; i < 3; ++i)
                for (int k = 0; k < 3; ++k)
                    s += T[a][i] * A[3 * i + k] * T[b][k];
            H[2 * a + b] = s;
        }
    double det = H[0] * H[3] - H[1] * H[2];
    if (!(det > 0))
        return -1;
    double inv[4] = {H[3] / det, -H[1] / det, -H[2] / det, H[0] / det};
    for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) {
            double s = 0.0;
            for (int a = 0; a < 2; ++a)
                for (int b = 0; b < 2; ++b)
                    s += T[a][i] * inv[2 * a + b] * T[b][k];
            cov[3 * i + k] = s;
        }
    return 0;
}
