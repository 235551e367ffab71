/* The camera model's core (see camera_model.h; derivation in docs/camera.md). Each function mirrors the
 * function of the same name in cosim/kinematics/camera.py, step for step, so that the two agree to
 * rounding. */
#include "camera_model.h"

#include <math.h>
#include <string.h>

/* -- small vector helpers ------------------------------------------------------------------------------ */
static double min2(double a, double b) { return a < b ? a : b; }
static double max2(double a, double b) { return a > b ? a : b; }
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

void cm_line_covariance_moments(const double t[2], const double m[2], const double lam[2], int n, double cov[9])
{
    double G = (lam[0] + lam[1]) / ((lam[1] - lam[0]) * (lam[1] - lam[0]));
    double v[3] = {t[0], t[1], -(t[0] * m[0] + t[1] * m[1])};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            cov[3 * i + j] = G * v[i] * v[j];
    cov[8] += 1.0 / n;
}

void cm_line_covariance(const double *pts, int n, double cov[9])
{
    double l[3], t[2], m[2], lam[2];
    cm_fit_line(pts, n, l, t, m, lam);
    cm_line_covariance_moments(t, m, lam, n, cov);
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

/* The squared distance between segments c + s d1 and A + t d2 (s, t in [0, 1]) from their dot products:
   a = d1.d1, b = d1.d2, cp = d1.(A - c), e = d2.d2, f = d2.(A - c), pp = |A - c|^2 (the clamped closest
   points, as numpy's occluded() computes them). */
static double segments_dist2(double a, double b, double cp, double e, double f, double pp)
{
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
    return s * s * a - 2 * s * t * b + t * t * e - 2 * s * cp + 2 * t * f + pp;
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
        if (segments_dist2(a, b, cp, e, f, pp) < occ[k].radius_m * occ[k].radius_m)
            return 1;
    }
    return 0;
}

/* -- edge points and hiding ---------------------------------------------------------------------------- */
void cm_capsule_images(const cm_camera *cam, const cm_capsule *occ, int n_occ, cm_capsule_image *out)
{
    for (int k = 0; k < n_occ; ++k) {
        cm_capsule_image *im = out + k;
        double Xa[3], Xb[3];
        to_camera(cam, occ[k].a, Xa);
        to_camera(cam, occ[k].b, Xb);
        double r = occ[k].radius_m, zmin = Xa[2] < Xb[2] ? Xa[2] : Xb[2];
        im->bounded = 0;
        /* a point within r of the axis has depth >= zmin - r; keep a margin so the bound stays small */
        if (!(zmin > 2.0 * r) || !(zmin > 1e-3))
            continue;
        double da = norm3(Xa), db = norm3(Xb), dmax = (da > db ? da : db) + r;
        for (int i = 0; i < 2; ++i) {
            im->qa[i] = cam->f_px * Xa[i] / Xa[2] + (i == 0 ? cam->cu_px : cam->cv_px);
            im->qb[i] = cam->f_px * Xb[i] / Xb[2] + (i == 0 ? cam->cu_px : cam->cv_px);
        }
        /* |proj(W + e) - proj(W)| <= f |e| |W + e| / (z (z + e_z)) for a point W of the axis, |e| <= r */
        im->radius_px = cam->f_px * r * dmax / (zmin * (zmin - r)) * (1.0 + 1e-9) + 1e-6;
        im->bounded = isfinite(im->radius_px) && isfinite(im->qa[0]) && isfinite(im->qa[1]) && isfinite(im->qb[0])
                      && isfinite(im->qb[1]);
        double R = im->radius_px + 1e-6;
        im->box[0] = min2(im->qa[0], im->qb[0]) - R;
        im->box[1] = min2(im->qa[1], im->qb[1]) - R;
        im->box[2] = max2(im->qa[0], im->qb[0]) + R;
        im->box[3] = max2(im->qa[1], im->qb[1]) + R;
    }
}

/* [lo, hi] (in place) intersected with {s : a s + b <= 0}; returns 0 when it becomes empty */
static int clip_linear(double a, double b, double *lo, double *hi)
{
    if (a == 0.0)
        return b <= 0.0;
    double s = -b / a;
    if (a > 0.0) { if (s < *hi) *hi = s; }
    else { if (s > *lo) *lo = s; }
    return *lo <= *hi;
}

/* the fractions s of p(s) = p0 + s d (within [lo, hi]) at most R from segment q0-q1, as one interval
   (the distance to a convex set is convex along a line); returns 0 when there are none */
static int near_segment(const double p0[2], const double d[2], const double q0[2], const double q1[2], double R,
                        double *lo, double *hi)
{
    double best_lo = INFINITY, best_hi = -INFINITY;
    /* the disc about each end */
    for (int e = 0; e < 2; ++e) {
        const double *q = e ? q1 : q0;
        double w0 = p0[0] - q[0], w1 = p0[1] - q[1];
        double A = d[0] * d[0] + d[1] * d[1], B = 2.0 * (d[0] * w0 + d[1] * w1), C = w0 * w0 + w1 * w1 - R * R;
        if (A == 0.0) {
            if (C <= 0.0) { best_lo = -INFINITY; best_hi = INFINITY; }
            continue;
        }
        double disc = B * B - 4.0 * A * C;
        if (disc < 0.0)
            continue;
        double sq = sqrt(disc), s0 = (-B - sq) / (2.0 * A), s1 = (-B + sq) / (2.0 * A);
        if (s0 < best_lo) best_lo = s0;
        if (s1 > best_hi) best_hi = s1;
    }
    /* the band along the segment: 0 <= w <= 1 and |perpendicular distance| <= R */
    double e0 = q1[0] - q0[0], e1 = q1[1] - q0[1], L2 = e0 * e0 + e1 * e1;
    if (L2 > 0.0) {
        double L = sqrt(L2), blo = -INFINITY, bhi = INFINITY;
        double w0 = p0[0] - q0[0], w1 = p0[1] - q0[1];
        /* w(s) L2 = (w + s d) . e;  perp(s) L = cross(e, w + s d) */
        double wa = d[0] * e0 + d[1] * e1, wb = w0 * e0 + w1 * e1;
        double pa = e0 * d[1] - e1 * d[0], pb = e0 * w1 - e1 * w0;
        if (clip_linear(-wa, -wb, &blo, &bhi) && clip_linear(wa, wb - L2, &blo, &bhi) &&
            clip_linear(pa, pb - R * L, &blo, &bhi) && clip_linear(-pa, -pb - R * L, &blo, &bhi)) {
            if (blo < best_lo) best_lo = blo;
            if (bhi > best_hi) best_hi = bhi;
        }
    }
    if (best_lo > *lo) *lo = best_lo;
    if (best_hi < *hi) *hi = best_hi;
    return *lo <= *hi;
}

/* the squared distance from segment c -> X(tau) (X(tau) = G0 + tau (G1 - G0)) to a capsule's axis, with
   the dot products of cm_occluded written as polynomials in tau */
typedef struct {
    double A0, A1, A2, C0, C1, D0, D1, e, f, pp, r2;
} sweep;

static void sweep_setup(const double c[3], const double G0[3], const double G1[3], const cm_capsule *cap, sweep *w)
{
    double w0[3], g[3], p2[3], d2[3];
    sub3(G0, c, w0);
    sub3(G1, G0, g);
    sub3(cap->a, c, p2);
    sub3(cap->b, cap->a, d2);
    w->A0 = dot3(w0, w0), w->A1 = dot3(w0, g), w->A2 = dot3(g, g);
    w->C0 = dot3(w0, p2), w->C1 = dot3(g, p2);
    w->D0 = dot3(w0, d2), w->D1 = dot3(g, d2);
    w->e = dot3(d2, d2), w->f = dot3(d2, p2), w->pp = dot3(p2, p2);
    w->r2 = cap->radius_m * cap->radius_m;
}

static double sweep_dist2(const sweep *w, double tau)
{
    double a = w->A0 + tau * (2.0 * w->A1 + tau * w->A2), cp = w->C0 + tau * w->C1, b = w->D0 + tau * w->D1;
    return segments_dist2(a, b, cp, w->e, w->f, w->pp);
}

/* fraction along the 3D segment of edge point k: the image fraction s mapped by the Moebius map */
static double tau_of(const cm_edge_line *e, int k, double za, double zb)
{
    double s = e->start + k * e->step;
    return s * za / ((1.0 - s) * zb + s * za);
}

void cm_edge_point(const cm_rod_view *v, const cm_edge_line *e, int j, int k, double p[2])
{
    double s = e->start + k * e->step;
    p[0] = v->pa[j][0] + s * (v->pb[j][0] - v->pa[j][0]);
    p[1] = v->pa[j][1] + s * (v->pb[j][1] - v->pa[j][1]);
}

static double sum_k(int a, int b) { return 0.5 * ((double)a + b) * ((double)b - a + 1); }
static double sum_k2(int a, int b)
{
    /* sum_{k=0}^{n} k^2 = n (n + 1) (2n + 1) / 6 */
    double hi = (double)b * (b + 1) * (2.0 * b + 1) / 6.0, lo = a > 0 ? (double)(a - 1) * a * (2.0 * a - 1) / 6.0 : 0.0;
    return hi - lo;
}

int cm_edge_line_points(const cm_camera *cam, const cm_rod_view *v, const cm_edge_model *edge, int j,
                        const cm_capsule *occ, const cm_capsule_image *img, int n_occ, int rod_index,
                        cm_edge_line *out)
{
    out->n_all = out->n_runs = out->n = out->first = out->last = 0;
    out->start = out->step = out->sum_k = out->sum_k2 = 0.0;
    double length = v->length_px[j];
    if (!(length > 0))
        return 0;
    double du = v->pb[j][0] - v->pa[j][0], dv = v->pb[j][1] - v->pa[j][1];
    double full = sqrt(du * du + dv * dv);     /* as hypot: lengths of a few thousand px cannot overflow */
    int n = (int)floor(length / edge->spacing_px + 1e-9) + 1;
    out->n_all = n;
    out->start = v->s_lo[j] + 0.5 * (length - (n - 1) * edge->spacing_px) / full;
    out->step = edge->spacing_px / full;
    if (occ && n_occ > 0) {
        double Xc[3];
        to_camera(cam, v->g0[j], Xc);
        double za = Xc[2];
        to_camera(cam, v->g1[j], Xc);
        double zb = Xc[2];
        double d[2] = {v->pb[j][0] - v->pa[j][0], v->pb[j][1] - v->pa[j][1]}, g[3];
        sub3(v->g1[j], v->g0[j], g);
        /* 3D distance between consecutive edge points, at most: |G1 - G0| step max(d tau / d s) */
        double spacing = norm3(g) * out->step * (za > zb ? za / zb : zb / za);
        /* the bounding box (u_min, v_min, u_max, v_max) of the line's edge points */
        double box[4];
        for (int i = 0; i < 2; ++i) {
            double e0 = v->pa[j][i] + out->start * d[i], e1 = v->pa[j][i] + (out->start + (n - 1) * out->step) * d[i];
            box[i] = min2(e0, e1) - 1e-6;
            box[2 + i] = max2(e0, e1) + 1e-6;
        }
        const double plane_c = dot3(v->planes[j], cam->position_m);
        for (int m = 0; m < n_occ; ++m) {
            if (occ[m].rod_index == rod_index && rod_index >= 0)
                continue;
            /* the rays to the line's points lie in its interpretation plane: a capsule that does not reach
               that plane hides none of them */
            double da = dot3(v->planes[j], occ[m].a) - plane_c, db = dot3(v->planes[j], occ[m].b) - plane_c;
            double reach = occ[m].radius_m * (1.0 + 1e-9) + 1e-12;
            if ((da > reach && db > reach) || (da < -reach && db < -reach))
                continue;
            cm_capsule_image here;
            const cm_capsule_image *im = img ? img + m : (cm_capsule_images(cam, occ + m, 1, &here), &here);
            int k0 = 0, k1 = n - 1;
            if (im->bounded) {
                /* the boxes first: the line's visible part against the capsule's image, grown by its radius */
                if (im->box[0] > box[2] || im->box[2] < box[0] || im->box[1] > box[3] || im->box[3] < box[1])
                    continue;
                double lo = -INFINITY, hi = INFINITY;
                if (!near_segment(v->pa[j], d, im->qa, im->qb, im->radius_px + 1e-6, &lo, &hi))
                    continue;
                double a = (lo - out->start) / out->step, b = (hi - out->start) / out->step;
                if (!(b >= -1.0) || !(a <= n))
                    continue;
                k0 = a > 0 ? (int)floor(a) - 1 : 0;
                k1 = b < n - 1 ? (int)ceil(b) + 1 : n - 1;
                if (k0 < 0) k0 = 0;
                if (k1 > n - 1) k1 = n - 1;
            }
            /* the points k0..k1 against this capsule. What a convex body hides of a line seen from c is an
               interval (the set of X for which segment c -> X meets it is convex), so the points between two
               hidden ones are hidden. And the distance from segment c -> X to the axis is 1-Lipschitz in X,
               with consecutive points at most `spacing` apart in 3D, so two tested points ka < kb at
               distances da, db keep every point between them at least (da + db - (kb - ka) spacing) / 2
               from the axis. A gap that either proves hidden or clear is decided whole; any other is split at
               its middle point, which is tested. */
            sweep w;
            sweep_setup(cam->position_m, v->g0[j], v->g1[j], occ + m, &w);
            double r = occ[m].radius_m, margin = 1e-9 * r + 1e-12;
            int run = -1;
            struct { int ka, kb; double da, db, d2b; } stack[64];
            int top = 0;
#define MARK_RANGE(first, last, hid) do { int f_ = (first), l_ = (last), h_ = (hid); \
                if (f_ > l_) break; \
                if (h_ && run < 0) run = f_; \
                else if (!h_ && run >= 0) { \
                    if (out->n_runs == CM_MAX_RUNS) return CM_ERR_SPACE; \
                    out->runs[out->n_runs][0] = run; out->runs[out->n_runs][1] = f_ - 1; out->n_runs++; run = -1; \
                } } while (0)
            /* a tested point is hidden when its dist2 < r^2, as in cm_occluded */
            double d2_0 = sweep_dist2(&w, tau_of(out, k0, za, zb));
            MARK_RANGE(k0, k0, d2_0 < w.r2);
            if (k1 > k0) {
                double d2_1 = sweep_dist2(&w, tau_of(out, k1, za, zb));
                stack[top].ka = k0, stack[top].kb = k1, stack[top].da = sqrt(max2(0.0, d2_0));
                stack[top].db = sqrt(max2(0.0, d2_1)), stack[top].d2b = d2_1;
                top++;
            }
            while (top > 0) {
                --top;
                int ka = stack[top].ka, kb = stack[top].kb;
                double da = stack[top].da, db = stack[top].db, span = (kb - ka) * spacing;
                int hb = stack[top].d2b < w.r2;
                if (kb - ka > 1) {
                    if (0.5 * (da + db - span) > r + margin) {
                        MARK_RANGE(ka + 1, kb - 1, 0);
                    } else if (da < r - margin && db < r - margin) {
                        /* both ends hidden: so is every point between (what one capsule hides of a line is an
                           interval: the shadow of a convex body from c is convex) */
                        MARK_RANGE(ka + 1, kb - 1, 1);
                    } else {
                        /* split: the right half goes on the stack first, so the left one is done first */
                        int mid = ka + (kb - ka) / 2;
                        double d2m = sweep_dist2(&w, tau_of(out, mid, za, zb)), dm = sqrt(max2(0.0, d2m));
                        if (top + 2 > 64)
                            return CM_ERR_SPACE;
                        stack[top].ka = mid, stack[top].kb = kb, stack[top].da = dm, stack[top].db = db;
                        /* (the slot popped: its d2b stays kb's) */
                        top++;
                        stack[top].ka = ka, stack[top].kb = mid, stack[top].da = da, stack[top].db = dm;
                        stack[top].d2b = d2m;
                        top++;
                        continue;
                    }
                }
                MARK_RANGE(kb, kb, hb);
            }
            MARK_RANGE(k1 + 1, k1 + 1, 0);
#undef MARK_RANGE
        }
        /* sort by first index (few runs: insertion), then merge overlapping and adjacent ones */
        for (int a = 1; a < out->n_runs; ++a)
            for (int b = a; b > 0 && out->runs[b][0] < out->runs[b - 1][0]; --b) {
                int r0 = out->runs[b][0], r1 = out->runs[b][1];
                out->runs[b][0] = out->runs[b - 1][0];
                out->runs[b][1] = out->runs[b - 1][1];
                out->runs[b - 1][0] = r0;
                out->runs[b - 1][1] = r1;
            }
        int w = 0;
        for (int a = 0; a < out->n_runs; ++a) {
            if (w > 0 && out->runs[a][0] <= out->runs[w - 1][1] + 1) {
                if (out->runs[a][1] > out->runs[w - 1][1])
                    out->runs[w - 1][1] = out->runs[a][1];
            } else {
                out->runs[w][0] = out->runs[a][0];
                out->runs[w][1] = out->runs[a][1];
                ++w;
            }
        }
        out->n_runs = w;
    }
    out->n = n;
    out->sum_k = sum_k(0, n - 1);
    out->sum_k2 = sum_k2(0, n - 1);
    out->first = 0;
    out->last = n - 1;
    for (int a = 0; a < out->n_runs; ++a) {
        int r0 = out->runs[a][0], r1 = out->runs[a][1];
        out->n -= r1 - r0 + 1;
        out->sum_k -= sum_k(r0, r1);
        out->sum_k2 -= sum_k2(r0, r1);
        if (r0 == out->first)
            out->first = r1 + 1;
    }
    for (int a = out->n_runs - 1; a >= 0; --a)
        if (out->runs[a][1] == out->last)
            out->last = out->runs[a][0] - 1;
    return out->n;
}

int cm_kept_points(const cm_rod_view *v, const cm_edge_line *e, int j, double *pts, int max_points)
{
    if (e->n > max_points)
        return CM_ERR_SPACE;
    int kept = 0, r = 0;
    for (int k = 0; k < e->n_all; ++k) {
        if (r < e->n_runs && k >= e->runs[r][0]) {
            k = e->runs[r][1];
            ++r;
            continue;
        }
        cm_edge_point(v, e, j, k, pts + 2 * kept);
        ++kept;
    }
    return kept;
}

int cm_edge_points(const cm_camera *cam, const cm_rod_view *v, const cm_edge_model *edge, int j,
                   const cm_capsule *occ, int n_occ, int rod_index, double *pts, int max_points)
{
    cm_edge_line e;
    if (!(v->length_px[j] > 0))
        return 0;
    if ((int)floor(v->length_px[j] / edge->spacing_px + 1e-9) + 1 > max_points)
        return CM_ERR_SPACE;
    int n = cm_edge_line_points(cam, v, edge, j, occ, NULL, n_occ, rod_index, &e);
    if (n < 0)
        return n;
    return cm_kept_points(v, &e, j, pts, max_points);
}

/* -- the fit from moments -------------------------------------------------------------------------------- */
void cm_fit_moments(const cm_rod_view *v, const cm_edge_line *e, int j, double sigma, const double z[5],
                    double chi2_a, double chi2_b, double l[3], double t_out[2], double m_out[2], double lam_out[2])
{
    double d[2] = {v->pb[j][0] - v->pa[j][0], v->pb[j][1] - v->pa[j][1]};
    double full = sqrt(d[0] * d[0] + d[1] * d[1]);
    double t[2] = {d[0] / full, d[1] / full}, a[2] = {-t[1], t[0]};
    double n = e->n, kbar = e->sum_k / n;
    double var_k = e->sum_k2 - n * kbar * kbar;         /* sum of (k - kbar)^2 */
    if (var_k < 0.0)
        var_k = 0.0;
    double S2 = full * full * e->step * e->step * var_k, sq = sqrt(S2);
    double s_bar = e->start + e->step * kbar;
    double m[2], rn = sigma / sqrt(n);
    for (int i = 0; i < 2; ++i)
        m[i] = v->pa[j][i] + s_bar * d[i] + rn * (z[0] * t[i] + z[1] * a[i]);
    /* Bartlett: W_aa = c1^2, W_ab = c1 n21, W_bb = n21^2 + c2^2 */
    double c1 = sqrt(chi2_a > 0.0 ? chi2_a : 0.0), s2 = sigma * sigma;
    double Stt = (sq + sigma * z[2]) * (sq + sigma * z[2]) + s2 * chi2_a;
    double Sta = sigma * sq * z[3] + s2 * (z[2] * z[3] + c1 * z[4]);
    double Saa = s2 * (z[3] * z[3] + z[4] * z[4] + chi2_b);
    /* the principal axis at angle psi from t, psi = atan2(2 Sta, Stt - Saa) / 2, by the half-angle formulas
       (Stt > Saa: |psi| < pi/4, cos psi > 0.7) */
    double dS = 0.5 * (Stt - Saa), h = sqrt(dS * dS + Sta * Sta);
    double cos2 = h > 0 ? dS / h : 1.0, sin2 = h > 0 ? Sta / h : 0.0;
    double c = sqrt(0.5 * (1.0 + cos2)), s = 0.5 * sin2 / c;
    double tf[2] = {c * t[0] + s * a[0], c * t[1] + s * a[1]};
    if (tf[0] * t[0] + tf[1] * t[1] < 0) {
        tf[0] = -tf[0];
        tf[1] = -tf[1];
    }
    double af[2] = {-tf[1], tf[0]};
    l[0] = af[0];
    l[1] = af[1];
    l[2] = -(af[0] * m[0] + af[1] * m[1]);
    if (t_out) { t_out[0] = tf[0]; t_out[1] = tf[1]; }
    if (m_out) { m_out[0] = m[0]; m_out[1] = m[1]; }
    if (lam_out) {
        double mean = 0.5 * (Stt + Saa);
        lam_out[0] = mean - h;
        lam_out[1] = mean + h;
    }
}

/* dn/dl = (I - n n^T) / |g| R K^T (row-major 3 x 3) */
/* J = d n / d l of cm_line_to_plane, and n itself (the same numbers cm_line_to_plane gives) */
static void line_to_plane_jacobian(const cm_camera *cam, const double l[3], double J[9], double n[3])
{
    double g[3], P[9], RK[9];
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

void cm_rod_from_lines(const cm_camera *cam, double lines[2][3], const cm_line_fit fits[2],
                       const double p_first[2], const double p_last[2], cm_rod_result *out)
{
    for (int j = 0; j < 2; ++j) {
        const cm_line_fit *f = &fits[j];
        double Jn[9];
        memcpy(out->lines[j], lines[j], sizeof(out->lines[j]));
        line_to_plane_jacobian(cam, lines[j], Jn, out->planes[j]);
        /* Jn Cl Jn^T with Cl = G v v^T + e3 e3^T / n (cm_line_covariance_moments): two rank-one terms */
        double G = (f->lam[0] + f->lam[1]) / ((f->lam[1] - f->lam[0]) * (f->lam[1] - f->lam[0]));
        double v[3] = {f->t[0], f->t[1], -(f->t[0] * f->m[0] + f->t[1] * f->m[1])}, a[3], b[3];
        for (int i = 0; i < 3; ++i) {
            a[i] = Jn[3 * i] * v[0] + Jn[3 * i + 1] * v[1] + Jn[3 * i + 2] * v[2];
            b[i] = Jn[3 * i + 2];
        }
        for (int i = 0; i < 3; ++i)
            for (int k = 0; k < 3; ++k)
                out->plane_cov[j][3 * i + k] = G * a[i] * a[k] + b[i] * b[k] / f->n;
    }
    double r0[3], r1[3];
    cm_ray(cam, p_first, r0);
    cm_ray(cam, p_last, r1);
    cm_direction_from_planes(out->planes[0], out->planes[1], r0, r1, out->u);
}

int cm_observe_rod_calibrated(const cm_camera *seen, const cm_camera *assumed, const double B[3], const double C[3],
                              double radius_m, const cm_edge_model *edge, const cm_capsule *occ, int n_occ,
                              int rod_index, const double *std_normal, int n_max, double *work, cm_rod_result *out)
{
    cm_rod_view v;
    if (!seen || !assumed || !edge || !out || !work || n_max < 2 || (edge->sigma_px > 0 && !std_normal))
        return CM_ERR_ARGS;
    memset(out, 0, sizeof(*out));
    int status = cm_rod_geometry(seen, B, C, radius_m, edge, &v);
    if (status != CM_VISIBLE)
        return out->status = status;
    for (int j = 0; j < 2; ++j) {
        int n = cm_edge_points(seen, &v, edge, j, occ, n_occ, rod_index, work + j * n_max * 2, n_max);
        if (n < 0)
            return n;
        out->n_points[j] = n;
    }
    if (out->n_points[0] < edge->min_points || out->n_points[1] < edge->min_points)
        return out->status = CM_OCCLUDED;
    double lines[2][3];
    cm_line_fit fits[2];
    for (int j = 0; j < 2; ++j) {
        double *p = work + j * n_max * 2;
        const double *z = std_normal ? std_normal + j * n_max * 2 : 0;
        for (int k = 0; k < 2 * out->n_points[j]; ++k) {
            if (edge->sigma_px > 0)
                p[k] = p[k] + edge->sigma_px * z[k];
            if (edge->quantisation_px > 0)   /* nearbyint rounds half to even, as numpy.round */
                p[k] = edge->quantisation_px * nearbyint(p[k] / edge->quantisation_px);
        }
        cm_fit_line(p, out->n_points[j], lines[j], fits[j].t, fits[j].m, fits[j].lam);
        fits[j].n = out->n_points[j];
    }
    cm_rod_from_lines(assumed, lines, fits, work, work + 2 * (out->n_points[0] - 1), out);
    return out->status = CM_VISIBLE;
}

int cm_observe_rod(const cm_camera *cam, const double B[3], const double C[3], double radius_m,
                   const cm_edge_model *edge, const cm_capsule *occ, int n_occ, int rod_index,
                   const double *std_normal, int n_max, double *work, cm_rod_result *out)
{
    return cm_observe_rod_calibrated(cam, cam, B, C, radius_m, edge, occ, n_occ, rod_index, std_normal, n_max, work,
                                     out);
}

/* -- fusion -------------------------------------------------------------------------------------------- */
/* the unit eigenvector of the smallest eigenvalue of a symmetric 3 x 3 matrix (cyclic Jacobi) */
static void jacobi_smallest_eigenvector(const double A_in[9], double u[3]);

/* The same from a guess near it: power iteration with the adjugate, whose eigenvalues are the products of
   A's other two (its largest belongs to A's smallest: the iteration contracts the error by lambda_1 /
   lambda_2 per step). It stops when the residual says the error is below 1e-15 rad; an ill-separated
   spectrum (or a guess orthogonal to the answer) goes to the Jacobi solver. */
static void smallest_eigenvector_near(const double A[9], const double guess[3], double u[3])
{
    double C[9] = {A[4] * A[8] - A[5] * A[7], A[2] * A[7] - A[1] * A[8], A[1] * A[5] - A[2] * A[4],
                   A[5] * A[6] - A[3] * A[8], A[0] * A[8] - A[2] * A[6], A[2] * A[3] - A[0] * A[5],
                   A[3] * A[7] - A[4] * A[6], A[1] * A[6] - A[0] * A[7], A[0] * A[4] - A[1] * A[3]};
    double x[3] = {guess[0], guess[1], guess[2]};
    double tr = A[0] + A[4] + A[8], minors = C[0] + C[4] + C[8];
    for (int it = 0; it < 8; ++it) {
        double y[3];
        for (int i = 0; i < 3; ++i)
            y[i] = C[3 * i] * x[0] + C[3 * i + 1] * x[1] + C[3 * i + 2] * x[2];
        double ny = norm3(y);
        if (!(ny > 0) || !isfinite(ny))
            break;
        for (int i = 0; i < 3; ++i)
            x[i] = y[i] / ny;
        /* lambda_1 = x^T A x; lambda_2 from the other two's sum and product; the error is |residual| / lambda_2 */
        double Ax[3];
        for (int i = 0; i < 3; ++i)
            Ax[i] = A[3 * i] * x[0] + A[3 * i + 1] * x[1] + A[3 * i + 2] * x[2];
        double l1 = dot3(x, Ax), sum = tr - l1, prod = minors - l1 * sum;
        double disc = sum * sum - 4.0 * prod, l2 = 0.5 * (sum - sqrt(disc > 0 ? disc : 0.0));
        double r[3] = {Ax[0] - l1 * x[0], Ax[1] - l1 * x[1], Ax[2] - l1 * x[2]};
        if (l2 > 4.0 * (l1 > 0 ? l1 : 0.0) && norm3(r) <= 1e-15 * l2) {
            memcpy(u, x, sizeof x);
            return;
        }
    }
    jacobi_smallest_eigenvector(A, u);
}

static void jacobi_smallest_eigenvector(const double A_in[9], double u[3])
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
    if (norm3(sign_ref) > 0)
        smallest_eigenvector_near(A, sign_ref, u);
    else
        jacobi_smallest_eigenvector(A, u);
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
        double guess[3] = {u[0], u[1], u[2]};
        smallest_eigenvector_near(A, guess, u);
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
