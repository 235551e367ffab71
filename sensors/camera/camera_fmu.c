/* camera_fmu.c: the camera rig as an fmucore model (the leg_camera FMU).
 *
 * Inputs: the plant's body poses (cosim/models/quattro_mjcf.py MOVING_BODIES: arms 1-4, rods 11, 12, ...
 * 42, the platform). Rod ij's body has its origin at the rod's arm end B_ij and its z axis along the rod,
 * so C_ij = B_ij + l2 z; arm i's body has its origin at A_i and its x axis towards B_i = A_i + l1 x.
 *
 * Every frame_period the rig takes a frame of the pose set at that instant: for each used camera and
 * each rod of each observed leg, the camera model's core (camera_model.c) gives the contour lines the
 * camera sees (the true camera: parameters camera_*, focal_length, ...), their edge points (image
 * border, the other rods and the arms hiding them), the noisy line fits, and the interpretation planes
 * through the camera the measurement believes in (the true one plus the calibration_* errors); a leg's
 * direction fuses every plane of its visible rods in every camera (cm_fuse_planes). The result is
 * output from latency after the exposure until the next result replaces it.
 *
 * Noise: pixel_noise (sigma per coordinate of each edge point). By default each line fit is drawn from
 * its exact distribution given its edge points' number and places (cm_fit_moments: five normals and two
 * chi-squares a line, whatever its length); with per_point, or with quantisation (rounding acts point by
 * point), every edge point gets its own two normals and the points are fitted. The draws are a
 * function of (seed, frame, camera, leg, rod, line, point) alone (fmucore/rng.h), so any importer
 * communicating at the frame times sees the same noise.
 *
 * An observed leg that no camera sees in a frame fails the FMU (an error naming the leg, the time and
 * what each camera saw), unless max_unseen_frames allows it: then its last direction is held and its
 * visible flag is 0.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "camera_model.h"
#include "fmucore.h"
#include "leg_camera_variables.h"
#include "rng.h"

#define MAXC CAM_MAX_CAMERAS
#define LEGS 4
#define RODS 2
#define QUEUE 16                 /* frames in flight: latency up to QUEUE - 1 frame periods */
#define MOMENTS_STREAM (UINT64_C(1) << 62)
#define DRAWS_PER_LINE 32        /* draws reserved for a line's fit in the moments sampler (4 polar pairs) */
#define POINT_BITS 22            /* per-point sampler: 2^21 points a line at most */
#define PI 3.14159265358979323846

static const char *const reasons[] = {"seen", "camera inside the rod", "seen end-on", "behind the camera",
                                      "outside the image", "too thin to resolve", "hidden by another part",
                                      "too few edge points in the image"};

typedef struct {
    double u[LEGS][3], angle_error[LEGS], predicted_error[LEGS];
    int32_t visible[LEGS];
    int32_t rod_status[MAXC][LEGS][RODS];
    double line[MAXC][LEGS][RODS][2][3];
    double frame_time;
} frame_result;

typedef struct {
    long long publish_ns;
    frame_result r;
} pending;

typedef struct {
    cm_camera seen[MAXC], assumed[MAXC];
    cm_edge_model edge;
    int n_cam, observe[LEGS], moments;
    double sigma_n;              /* noise per coordinate with the quantisation as uniform error (px) */
    long long frame_ns, latency_ns;
    uint64_t next_frame;         /* index of the next frame to expose */
    int head, count;             /* the queue of results not yet output */
    pending queue[QUEUE];
    frame_result shown;          /* what the outputs show */
    double last_u[LEGS][3];      /* the last direction measured of each leg */
    int unseen[LEGS];            /* consecutive frames each observed leg went unseen */
    int ready;                   /* shown holds a measurement */
    /* scratch of the per-point sampler (not state: saved states leave it out) */
    double *points;
    int max_points;
} rig;

#define VALUES(x) ((leg_camera_values *)(x)->values)
#define SELF(x) ((rig *)(x)->model)

static double dot3(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
/* the angle between directions u and v (rad), accurate at small angles: atan2(|u x v|, u . v) */
static double angle_between(const double u[3], const double v[3])
{
    double d[3] = {u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]};
    return atan2(sqrt(dot3(d, d)), dot3(u, v));
}

/* rotation matrix (row-major) of a quaternion w, x, y, z, normalised first */
static void quat_matrix(const double q_in[4], double R[9])
{
    double n = sqrt(q_in[0] * q_in[0] + q_in[1] * q_in[1] + q_in[2] * q_in[2] + q_in[3] * q_in[3]);
    double w = q_in[0] / n, x = q_in[1] / n, y = q_in[2] / n, z = q_in[3] / n;
    R[0] = 1 - 2 * (y * y + z * z), R[1] = 2 * (x * y - w * z), R[2] = 2 * (x * z + w * y);
    R[3] = 2 * (x * y + w * z), R[4] = 1 - 2 * (x * x + z * z), R[5] = 2 * (y * z - w * x);
    R[6] = 2 * (x * z - w * y), R[7] = 2 * (y * z + w * x), R[8] = 1 - 2 * (x * x + y * y);
}

/* out = A exp([w]x) (Rodrigues), all row-major 3 x 3 */
static void rotate_by(const double A[9], const double w[3], double out[9])
{
    double a = sqrt(dot3(w, w)), E[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    if (a > 0) {
        double k[3] = {w[0] / a, w[1] / a, w[2] / a}, s = sin(a), c = 1 - cos(a);
        double K[9] = {0, -k[2], k[1], k[2], 0, -k[0], -k[1], k[0], 0};
        for (int i = 0; i < 3; i++)
            for (int j = 0; j < 3; j++) {
                double kk = 0;
                for (int m = 0; m < 3; m++)
                    kk += K[3 * i + m] * K[3 * m + j];
                E[3 * i + j] += s * K[3 * i + j] + c * kk;
            }
    }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            out[3 * i + j] = A[3 * i] * E[j] + A[3 * i + 1] * E[3 + j] + A[3 * i + 2] * E[6 + j];
}

/* two standard normals from uniforms n and n + 1 (Box-Muller, both outputs) */
static void normal_pair(uint64_t seed, uint64_t n, double *a, double *b)
{
    double r = sqrt(-2.0 * log(1.0 - rng_uniform(seed, n))), phi = 2.0 * PI * rng_uniform(seed, n + 1);
    *a = r * cos(phi);
    *b = r * sin(phi);
}

/* two standard normals from the block of POLAR_TRIES draws at n: Marsaglia's polar method (no sine or
   cosine) on the first draw whose two 32-bit halves, as uniforms on (-1, 1), fall inside the unit disc; if
   none does (probability (1 - pi/4)^POLAR_TRIES, 5e-6), Box-Muller on the first two draws */
#define POLAR_TRIES 8
static void normal_pair_polar(uint64_t seed, uint64_t n, double *a, double *b)
{
    const double half32 = 0x1.0p-31;
    for (int k = 0; k < POLAR_TRIES; k++) {
        uint64_t bits = rng_bits(seed, n + (uint64_t)k);
        double x = ((double)(bits >> 32) + 0.5) * half32 - 1.0, y = ((double)(bits & 0xFFFFFFFFu) + 0.5) * half32 - 1.0;
        double s = x * x + y * y;
        if (s < 1.0) {
            double f = sqrt(-2.0 * log(s) / s);
            *a = x * f;
            *b = y * f;
            return;
        }
    }
    normal_pair(seed, n, a, b);
}

/* chi-square with k degrees of freedom from a standard normal (Wilson-Hilferty); it enters the fit at
   relative order sigma^2 / (line length)^2 only (cm_fit_moments) */
static double chi2_wh(double k, double z)
{
    double h = 2.0 / (9.0 * k), c = 1.0 - h + z * sqrt(h);
    return c > 0 ? k * c * c * c : 0.0;
}

static uint64_t line_id(uint64_t frame, int c, int i, int j, int k)
{
    return (((frame * MAXC + (uint64_t)c) * LEGS + (uint64_t)i) * RODS + (uint64_t)j) * 2 + (uint64_t)k;
}

static int check_parameters(fc_instance *x, const char *fn)
{
    const leg_camera_values *v = VALUES(x);
#define BAD(...) do { fc_error(x, fn, __VA_ARGS__); return 0; } while (0)
    if (v->n_cameras < 1 || v->n_cameras > MAXC)
        BAD("parameter n_cameras = %d must be 1 to %d", (int)v->n_cameras, MAXC);
    for (int c = 0; c < v->n_cameras; c++) {
        const double *q = v->camera_orientation[c];
        double qn = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        for (int a = 0; a < 3; a++)
            if (!isfinite(v->camera_position[c][a]) || !isfinite(v->calibration_position_error[c][a]) ||
                !isfinite(v->calibration_rotation_error[c][a]))
                BAD("camera %d: its position and calibration errors must be finite (m, rad)", c + 1);
        if (!(isfinite(qn) && qn > 1e-9))
            BAD("camera %d: camera_orientation = (%g, %g, %g, %g) is not a rotation quaternion", c + 1, q[0], q[1],
                q[2], q[3]);
        if (!(isfinite(v->focal_length[c]) && v->focal_length[c] > 0))
            BAD("camera %d: focal_length = %g m must be positive", c + 1, v->focal_length[c]);
        if (!(isfinite(v->pixel_size[c]) && v->pixel_size[c] > 0))
            BAD("camera %d: pixel_size = %g m must be positive", c + 1, v->pixel_size[c]);
        if (v->resolution[c][0] < 2 || v->resolution[c][1] < 2)
            BAD("camera %d: resolution = %d x %d px must be at least 2 x 2", c + 1, (int)v->resolution[c][0],
                (int)v->resolution[c][1]);
        if (!(isfinite(v->principal_point[c][0]) && isfinite(v->principal_point[c][1])))
            BAD("camera %d: principal_point must be finite (px)", c + 1);
        double f = v->focal_length[c] + v->calibration_focal_length_error[c];
        if (!(isfinite(f) && f > 0))
            BAD("camera %d: the focal length the measurement assumes, focal_length + "
                "calibration_focal_length_error = %g m, must be positive", c + 1, f);
        if (!(isfinite(v->calibration_principal_point_error[c][0]) &&
              isfinite(v->calibration_principal_point_error[c][1])))
            BAD("camera %d: calibration_principal_point_error must be finite (px)", c + 1);
    }
    int observed = 0;
    for (int i = 0; i < LEGS; i++)
        observed += v->observe[i] ? 1 : 0;
    if (!observed)
        BAD("no leg observed: set observe[i] for at least one leg");
    if (!(v->rod_radius > 0 && isfinite(v->rod_radius)))
        BAD("parameter rod_radius = %g m must be positive", v->rod_radius);
    if (!(v->arm_radius >= 0 && isfinite(v->arm_radius)))
        BAD("parameter arm_radius = %g m must be >= 0", v->arm_radius);
    if (!(v->l1 > 0 && isfinite(v->l1)) || !(v->l2 > 0 && isfinite(v->l2)))
        BAD("parameters l1 = %g m and l2 = %g m must be positive", v->l1, v->l2);
    if (!(v->pixel_noise >= 0 && isfinite(v->pixel_noise)))
        BAD("parameter pixel_noise = %g px must be >= 0", v->pixel_noise);
    if (!(v->quantisation >= 0 && isfinite(v->quantisation)))
        BAD("parameter quantisation = %g px must be >= 0", v->quantisation);
    if (!(v->edge_spacing > 0 && isfinite(v->edge_spacing)))
        BAD("parameter edge_spacing = %g px must be positive", v->edge_spacing);
    if (!(v->end_margin >= 0 && isfinite(v->end_margin)))
        BAD("parameter end_margin = %g m must be >= 0", v->end_margin);
    if (v->min_points < 4)
        BAD("parameter min_points = %d must be at least 4", (int)v->min_points);
    if (!(v->min_width >= 0 && isfinite(v->min_width)))
        BAD("parameter min_width = %g px must be >= 0", v->min_width);
    if (!(v->min_view_angle >= 0 && v->min_view_angle < 0.5 * PI))
        BAD("parameter min_view_angle = %g rad must be in [0, pi/2)", v->min_view_angle);
    if (!(v->near > 0 && isfinite(v->near)))
        BAD("parameter near = %g m must be positive", v->near);
    if (!(v->frame_period > 0 && isfinite(v->frame_period) && v->frame_period < 1e9))
        BAD("parameter frame_period = %g s must be positive", v->frame_period);
    if (fabs(llround(v->frame_period * 1e9) - v->frame_period * 1e9) > 1e-3 || llround(v->frame_period * 1e9) < 1)
        BAD("parameter frame_period = %.12g s is not a whole number of nanoseconds", v->frame_period);
    if (!(v->latency >= 0 && isfinite(v->latency)))
        BAD("parameter latency = %g s must be >= 0", v->latency);
    if (fabs(llround(v->latency * 1e9) - v->latency * 1e9) > 1e-3)
        BAD("parameter latency = %.12g s is not a whole number of nanoseconds", v->latency);
    if (llround(v->latency * 1e9) >= (QUEUE - 1) * llround(v->frame_period * 1e9))
        BAD("parameter latency = %g s must be below %d frame periods (%g s)", v->latency, QUEUE - 1,
            (QUEUE - 1) * v->frame_period);
    if (v->max_unseen_frames < 0)
        BAD("parameter max_unseen_frames = %d must be >= 0", (int)v->max_unseen_frames);
#undef BAD
    return 1;
}

/* the cameras and the edge model from the parameters; fn names the FMI function in messages */
static fc_status setup_rig(fc_instance *x, const char *fn)
{
    const leg_camera_values *v = VALUES(x);
    rig *s = SELF(x);
    if (!check_parameters(x, fn))
        return FC_ERROR;
    s->n_cam = v->n_cameras;
    for (int c = 0; c < s->n_cam; c++) {
        cm_camera *t = &s->seen[c], *a = &s->assumed[c];
        memcpy(t->position_m, v->camera_position[c], sizeof t->position_m);
        quat_matrix(v->camera_orientation[c], t->R_base_cam);
        t->f_px = v->focal_length[c] / v->pixel_size[c];
        t->cu_px = v->principal_point[c][0];
        t->cv_px = v->principal_point[c][1];
        t->width_px = v->resolution[c][0];
        t->height_px = v->resolution[c][1];
        *a = *t;
        for (int k = 0; k < 3; k++)
            a->position_m[k] += v->calibration_position_error[c][k];
        rotate_by(t->R_base_cam, v->calibration_rotation_error[c], a->R_base_cam);
        a->f_px = (v->focal_length[c] + v->calibration_focal_length_error[c]) / v->pixel_size[c];
        a->cu_px += v->calibration_principal_point_error[c][0];
        a->cv_px += v->calibration_principal_point_error[c][1];
    }
    cm_edge_model *e = &s->edge;
    e->sigma_px = v->pixel_noise;
    e->quantisation_px = v->quantisation;
    e->spacing_px = v->edge_spacing;
    e->end_margin_m = v->end_margin;
    e->min_points = v->min_points;
    e->min_width_px = v->min_width;
    e->min_view_angle_rad = v->min_view_angle;
    e->near_m = v->near;
    for (int i = 0; i < LEGS; i++)
        s->observe[i] = v->observe[i] ? 1 : 0;
    s->moments = !(v->per_point || v->quantisation > 0);
    s->sigma_n = sqrt(v->pixel_noise * v->pixel_noise + v->quantisation * v->quantisation / 12.0);
    s->frame_ns = llround(v->frame_period * 1e9);
    s->latency_ns = llround(v->latency * 1e9);
    s->next_frame = 0;
    s->head = s->count = 0;
    s->ready = 0;
    memset(s->unseen, 0, sizeof s->unseen);
    if (!s->moments) {
        double diag = 0;
        for (int c = 0; c < s->n_cam; c++) {
            double d = hypot(s->seen[c].width_px, s->seen[c].height_px);
            diag = d > diag ? d : diag;
        }
        double n = ceil(diag / v->edge_spacing) + 2;
        if (n > (double)(1 << (POINT_BITS - 1))) {
            fc_error(x, fn, "per-point sampling takes at most %d edge points a line; the images' diagonal over "
                     "edge_spacing gives %.0f", 1 << (POINT_BITS - 1), n);
            return FC_ERROR;
        }
        if ((int)n > s->max_points) {
            free(s->points);
            s->points = malloc(sizeof(double) * 2 * (size_t)n);
            s->max_points = s->points ? (int)n : 0;
            if (!s->points) {
                fc_error(x, fn, "out of memory");
                return FC_ERROR;
            }
        }
    }
    return FC_OK;
}

static fc_status exit_initialization(fc_instance *x)
{
    return setup_rig(x, x->fn);
}

/* one rod in one camera: its two fitted lines and planes (cm_rod_result), or its status */
static int observe_rod(rig *s, uint64_t seed, uint64_t frame, int c, int i, int j, const double B[3],
                       const double C[3], double radius, const cm_capsule *occ, const cm_capsule_image *img, int n_occ,
                       cm_rod_result *out)
{
    cm_rod_view view;
    const cm_camera *cam = &s->seen[c];
    const cm_edge_model *e = &s->edge;
    memset(out, 0, sizeof *out);
    int status = cm_rod_geometry(cam, B, C, radius, e, &view);
    if (status != CM_VISIBLE)
        return out->status = status;
    cm_edge_line el[2];
    for (int k = 0; k < 2; k++) {
        int n = cm_edge_line_points(cam, &view, e, k, occ, img, n_occ, 2 * i + j, &el[k]);
        if (n < 0)
            return out->status = CM_OCCLUDED;      /* more hidden runs than the core keeps: heavily hidden */
        out->n_points[k] = n;
    }
    if (out->n_points[0] < e->min_points || out->n_points[1] < e->min_points)
        return out->status = CM_OCCLUDED;
    double lines[2][3], p_first[2], p_last[2];
    cm_line_fit fits[2];
    for (int k = 0; k < 2; k++) {
        uint64_t id = line_id(frame, c, i, j, k);
        if (s->moments) {
            double z[8] = {0};
            double chi_a = 0.0, chi_b = 0.0;
            if (e->sigma_px > 0) {
                uint64_t n0 = MOMENTS_STREAM + id * DRAWS_PER_LINE;
                for (int p = 0; p < 4; p++)
                    normal_pair_polar(seed, n0 + POLAR_TRIES * (uint64_t)p, &z[2 * p], &z[2 * p + 1]);
                chi_a = chi2_wh(el[k].n - 2.0, z[5]);
                chi_b = chi2_wh(el[k].n - 3.0, z[6]);
            }
            cm_fit_moments(&view, &el[k], k, e->sigma_px, z, chi_a, chi_b, lines[k], fits[k].t, fits[k].m,
                           fits[k].lam);
        } else {
            double *pts = s->points;
            int n = cm_kept_points(&view, &el[k], k, pts, s->max_points);
            if (n < 0)
                return out->status = CM_TOO_FEW;
            /* point k of the line's progression (its index, not its rank among the kept) draws uniforms
               2k and 2k + 1 of the line's block */
            uint64_t n0 = id << POINT_BITS;
            int kept = 0, r = 0;
            for (int q = 0; q < el[k].n_all; q++) {
                if (r < el[k].n_runs && q >= el[k].runs[r][0]) {
                    q = el[k].runs[r][1];
                    r++;
                    continue;
                }
                double *p = pts + 2 * kept++;
                if (e->sigma_px > 0) {
                    double a, b;
                    normal_pair(seed, n0 + 2 * (uint64_t)q, &a, &b);
                    p[0] += e->sigma_px * a;
                    p[1] += e->sigma_px * b;
                }
                if (e->quantisation_px > 0) {
                    p[0] = e->quantisation_px * nearbyint(p[0] / e->quantisation_px);
                    p[1] = e->quantisation_px * nearbyint(p[1] / e->quantisation_px);
                }
            }
            cm_fit_line(pts, n, lines[k], fits[k].t, fits[k].m, fits[k].lam);
        }
        fits[k].n = el[k].n;
    }
    cm_edge_point(&view, &el[0], 0, el[0].first, p_first);
    cm_edge_point(&view, &el[0], 0, el[0].last, p_last);
    cm_rod_from_lines(&s->assumed[c], lines, fits, p_first, p_last, out);
    return out->status = CM_VISIBLE;
}

/* the frame exposed now, from the poses set: fills r; returns 0, or -1 (message set) when an observed leg
   is lost for longer than allowed */
static int expose(fc_instance *x, const char *fn, uint64_t frame, double t_s, frame_result *r)
{
    const leg_camera_values *v = VALUES(x);
    rig *s = SELF(x);
    const uint64_t seed = (uint64_t)(int64_t)v->seed;
    memset(r, 0, sizeof *r);
    r->frame_time = t_s;
    for (int i = 0; i < (LEGS + LEGS * RODS) * 7; i++)
        if (!isfinite((&v->body_pose[0][0])[i])) {
            fc_error(x, fn, "body_pose[%d,%d] = %g is not finite at t = %.6f s", i / 7 + 1, i % 7 + 1,
                     (&v->body_pose[0][0])[i], t_s);
            return -1;
        }
    for (int c = 0; c < MAXC; c++)
        for (int i = 0; i < LEGS; i++)
            for (int j = 0; j < RODS; j++)
                r->rod_status[c][i][j] = -1;
    /* the rods (B_ij, C_ij) and the arms (A_i, B_i) as capsules */
    cm_capsule occ[2 * LEGS + LEGS];
    int n_occ = 0;
    double B[LEGS][RODS][3], Cend[LEGS][RODS][3], u_true[LEGS][3];
    for (int i = 0; i < LEGS; i++) {
        memset(u_true[i], 0, sizeof u_true[i]);
        for (int j = 0; j < RODS; j++) {
            const double *pose = v->body_pose[LEGS + 2 * i + j];
            double R[9];
            quat_matrix(pose + 3, R);
            for (int a = 0; a < 3; a++) {
                B[i][j][a] = pose[a];
                Cend[i][j][a] = pose[a] + v->l2 * R[3 * a + 2];
                u_true[i][a] += R[3 * a + 2];
            }
            cm_capsule *cap = &occ[n_occ++];
            memcpy(cap->a, B[i][j], sizeof cap->a);
            memcpy(cap->b, Cend[i][j], sizeof cap->b);
            cap->radius_m = v->rod_radius;
            cap->rod_index = 2 * i + j;
        }
        double nu = sqrt(dot3(u_true[i], u_true[i]));
        for (int a = 0; a < 3; a++)
            u_true[i][a] /= nu;
    }
    if (v->arm_radius > 0)
        for (int i = 0; i < LEGS; i++) {
            const double *pose = v->body_pose[i];
            double R[9];
            quat_matrix(pose + 3, R);
            cm_capsule *cap = &occ[n_occ++];
            for (int a = 0; a < 3; a++) {
                cap->a[a] = pose[a];
                cap->b[a] = pose[a] + v->l1 * R[3 * a];
            }
            cap->radius_m = v->arm_radius;
            cap->rod_index = -1;
        }
    double planes[LEGS][MAXC * RODS * 2][3], covs[LEGS][MAXC * RODS * 2][9], sign_ref[LEGS][3];
    int n_planes[LEGS] = {0};
    memset(sign_ref, 0, sizeof sign_ref);
    for (int c = 0; c < s->n_cam; c++) {
        cm_capsule_image img[2 * LEGS + LEGS];
        cm_capsule_images(&s->seen[c], occ, n_occ, img);
        for (int i = 0; i < LEGS; i++) {
            if (!s->observe[i])
                continue;
            for (int j = 0; j < RODS; j++) {
                cm_rod_result res;
                int st = observe_rod(s, seed, frame, c, i, j, B[i][j], Cend[i][j], v->rod_radius, occ, img, n_occ,
                                     &res);
                r->rod_status[c][i][j] = st;
                if (st != CM_VISIBLE)
                    continue;
                memcpy(r->line[c][i][j], res.lines, sizeof res.lines);
                for (int k = 0; k < 2; k++) {
                    memcpy(planes[i][n_planes[i]], res.planes[k], sizeof res.planes[k]);
                    memcpy(covs[i][n_planes[i]], res.plane_cov[k], sizeof res.plane_cov[k]);
                    n_planes[i]++;
                }
                for (int a = 0; a < 3; a++)
                    sign_ref[i][a] += res.u[a];
            }
        }
    }
    for (int i = 0; i < LEGS; i++) {
        if (!s->observe[i])
            continue;
        double cov[9];
        int ok = n_planes[i] >= 2 &&
                 cm_fuse_planes(&planes[i][0][0], &covs[i][0][0], n_planes[i], sign_ref[i], 3, r->u[i], cov) == 0;
        if (ok) {
            r->angle_error[i] = angle_between(r->u[i], u_true[i]);
            double tr = cov[0] + cov[4] + cov[8];
            r->predicted_error[i] = s->sigma_n * sqrt(tr > 0 ? tr : 0.0);
            r->visible[i] = 1;
            memcpy(s->last_u[i], r->u[i], sizeof r->u[i]);
            s->unseen[i] = 0;
            continue;
        }
        s->unseen[i]++;
        if (s->ready && s->unseen[i] <= v->max_unseen_frames) {
            memcpy(r->u[i], s->last_u[i], sizeof r->u[i]);     /* held; visible stays 0 */
            r->angle_error[i] = angle_between(r->u[i], u_true[i]);
            continue;
        }
        char why[600];
        int at = snprintf(why, sizeof why, "observed leg %d is out of view at t = %.6f s:", i + 1, t_s);
        for (int c = 0; c < s->n_cam && at < (int)sizeof why; c++) {
            int a = r->rod_status[c][i][0], b = r->rod_status[c][i][1];
            at += snprintf(why + at, sizeof why - at, "%s camera %d: rod %d1 %s, rod %d2 %s", c ? ";" : "", c + 1,
                           i + 1, a >= 0 && a < 8 ? reasons[a] : "?", i + 1, b >= 0 && b < 8 ? reasons[b] : "?");
        }
        fc_error(x, fn, "%s", why);
        return -1;
    }
    s->ready = 1;
    return 0;
}

static void show(fc_instance *x, const frame_result *r)
{
    leg_camera_values *v = VALUES(x);
    memcpy(v->u, r->u, sizeof v->u);
    memcpy(v->angle_error, r->angle_error, sizeof v->angle_error);
    memcpy(v->visible, r->visible, sizeof v->visible);
    memcpy(v->predicted_error, r->predicted_error, sizeof v->predicted_error);
    memcpy(v->rod_status, r->rod_status, sizeof v->rod_status);
    memcpy(v->line, r->line, sizeof v->line);
    v->frame_time = r->frame_time;
}

static long long now_ns(const fc_instance *x) { return llround((x->time - x->start_time) * 1e9); }

/* what is due at the current time: the frame exposed now (queued), the results whose time has come */
static fc_status advance(fc_instance *x, const char *fn)
{
    rig *s = SELF(x);
    long long now = now_ns(x);
    if ((long long)s->next_frame * s->frame_ns <= now) {
        if ((long long)s->next_frame * s->frame_ns < now) {
            fc_error(x, fn, "frame %llu was due at t = %.9f s but the FMU is at %.9f s: the communication points "
                     "must include every frame time (multiples of frame_period = %.9g s)",
                     (unsigned long long)s->next_frame, x->start_time + s->next_frame * s->frame_ns * 1e-9, x->time,
                     s->frame_ns * 1e-9);
            fc_fail(x);
            return FC_ERROR;
        }
        int slot = (s->head + s->count) % QUEUE;
        pending *p = &s->queue[slot];
        if (expose(x, fn, s->next_frame, x->start_time + (double)s->next_frame * (double)s->frame_ns * 1e-9, &p->r) != 0) {
            fc_fail(x);
            return FC_ERROR;
        }
        p->publish_ns = now + s->latency_ns;
        s->count++;
        s->next_frame++;
    }
    while (s->count && s->queue[s->head].publish_ns <= now) {
        s->shown = s->queue[s->head].r;
        s->head = (s->head + 1) % QUEUE;
        s->count--;
    }
    show(x, &s->shown);
    return FC_OK;
}

static fc_status update(fc_instance *x, const char *fn)
{
    rig *s = SELF(x);
    if (x->mode == FC_MODE_INITIALIZATION || !s->ready) {
        /* before the first result: the robot rests at its start before t = 0, so the outputs are a frame
           of the poses set now (with frame 0's noise) */
        if (x->mode == FC_MODE_INITIALIZATION) {
            fc_status rc = setup_rig(x, fn);           /* the cameras of the parameters set so far */
            if (rc != FC_OK)
                return rc;
        }
        if (expose(x, fn, 0, x->start_time, &s->shown) != 0)
            return FC_ERROR;
        show(x, &s->shown);
        if (x->mode == FC_MODE_INITIALIZATION) {
            s->ready = 0;                              /* exit_initialization starts afresh */
            return FC_OK;
        }
    }
    return advance(x, fn);
}

static fc_status do_step(fc_instance *x, double t, double h, fc_step_result *result)
{
    (void)t, (void)result;
    const char *fn = x->fn;
    rig *s = SELF(x);
    if (x->changed || !s->ready) {                     /* outputs not read at this point: catch up */
        fc_status rc = update(x, fn);
        if (rc != FC_OK)
            return rc;
        x->changed = false;
    }
    long long now = now_ns(x), end = now + llround(h * 1e9);
    long long next = (long long)s->next_frame * s->frame_ns;
    if (s->count && s->queue[s->head].publish_ns < next)
        next = s->queue[s->head].publish_ns;
    if (next < end) {
        fc_error(x, fn, "the step from %.9f s to %.9f s passes over the camera's event at %.9f s (a frame or a "
                 "result's output): step on the grid of gcd(frame_period, latency)", x->time, x->time + h,
                 x->start_time + next * 1e-9);
        return FC_ERROR;
    }
    return FC_OK;
}

static void release(fc_instance *x)
{
    rig *s = SELF(x);
    free(s->points);
    s->points = NULL;
    s->max_points = 0;
}

/* FMU states: the rig without its scratch */
static size_t state_size(fc_instance *x)
{
    (void)x;
    return sizeof(rig);
}

static fc_status save_state(fc_instance *x, unsigned char *bytes)
{
    rig copy = *SELF(x);
    copy.points = NULL;
    copy.max_points = 0;
    memcpy(bytes, &copy, sizeof copy);
    return FC_OK;
}

static fc_status load_state(fc_instance *x, const unsigned char *bytes)
{
    rig *s = SELF(x);
    double *points = s->points;
    int max_points = s->max_points;
    memcpy(s, bytes, sizeof *s);
    s->points = points;
    s->max_points = max_points;
    if (!s->moments && s->max_points == 0) {
        fc_error(x, x->fn, "the state needs per-point sampling, which this instance was not set up for");
        return FC_ERROR;
    }
    return FC_OK;
}

const fc_model FC_MODEL = {
    .identifier = CAM_IDENTIFIER,
    .token = CAM_TOKEN,
    .variables = CAM_VARIABLES,
    .n_variables = CAM_N_VARIABLES,
    .values_size = sizeof(leg_camera_values),
    .start_values = &CAM_START,
    .log_categories = CAM_LOG_CATEGORIES,
    .private_size = sizeof(rig),
    .can_save_state = true,
    .exit_initialization = exit_initialization,
    .update = update,
    .do_step = do_step,
    .release = release,
    .state_size = state_size,
    .save_state = save_state,
    .load_state = load_state,
};
