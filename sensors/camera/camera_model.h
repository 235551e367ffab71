/* The camera model's core in C99 + libm: pinhole projection of the Quattro's rods, edge points, line
 * fits, back-projection to interpretation planes, the direction, visibility, and the fusion of a leg's
 * planes. No FMI, no I/O, no allocation, no random generator: the pixel noise comes in as pre-drawn
 * standard normals, so the project's shared generator can supply them.
 *
 * It mirrors the numpy reference cosim/kinematics/camera.py function by function (the derivation is in
 * docs/camera.md); tests/camera/test_camera_model_c.py builds it as a shared library and compares them.
 *
 * Conventions: base frame, SI units (m, rad), pixels in px with pixel (i, j) centred on (i, j); the
 * camera frame is x right, y down, z along the optical axis; R_base_cam is row-major, its columns the
 * camera axes in the base frame. Arrays of points are row-major (point k at [2k], [2k + 1] or [3k..]).
 */
#ifndef CAMERA_MODEL_H
#define CAMERA_MODEL_H

#ifdef __cplusplus
extern "C" {
#endif

/* visibility codes, as cosim.kinematics.camera.VISIBILITY */
enum {
    CM_VISIBLE = 0, CM_INSIDE = 1, CM_END_ON = 2, CM_BEHIND = 3, CM_OUTSIDE = 4, CM_TOO_THIN = 5,
    CM_OCCLUDED = 6, CM_TOO_FEW = 7
};
/* cm_observe_rod's error returns (negative): bad arguments, too little work space */
enum { CM_ERR_ARGS = -1, CM_ERR_SPACE = -2 };

typedef struct {
    double position_m[3];    /* optical centre c */
    double R_base_cam[9];    /* row-major; X_cam = R^T (X - c) */
    double f_px;             /* focal length / pixel size */
    double cu_px, cv_px;     /* principal point */
    int width_px, height_px;
} cm_camera;

typedef struct {
    double sigma_px;           /* edge noise per coordinate */
    double quantisation_px;    /* 0: none */
    double spacing_px;         /* between edge points along a line */
    double end_margin_m;       /* left out at each rod end */
    int min_points;            /* per line */
    double min_width_px;
    double min_view_angle_rad;
    double near_m;
} cm_edge_model;

typedef struct {            /* a capsule that can hide edge points */
    double a[3], b[3];      /* axis ends (m) */
    double radius_m;
    int rod_index;          /* 2 i + j for rod j of leg i (0-based), -1 for anything else */
} cm_capsule;

typedef struct {            /* what a camera sees of one rod, before edge points (cm_rod_geometry) */
    int status;
    double planes[2][3];    /* unit normals of the interpretation planes, n_j . (B - c) = r */
    double lines[2][3];     /* their image lines, |l[0..1]| = 1 */
    double g0[2][3], g1[2][3];   /* imaged part of each generator (m) */
    double pa[2][2], pb[2][2];   /* its image (px) */
    double s_lo[2], s_hi[2];     /* fractions of pa -> pb inside the image */
    double length_px[2];
    double width_px;
    double distance_m;
} cm_rod_view;

typedef struct {            /* one rod measured by one camera (cm_observe_rod) */
    int status;
    int n_points[2];
    double lines[2][3];     /* fitted */
    double planes[2][3];    /* back-projected, unit */
    double u[3];            /* the direction, oriented from the B end */
    double plane_cov[2][9]; /* covariance of each plane normal per unit sigma_n^2, row-major */
} cm_rod_result;

/* X (3) -> uv (2) px; returns the depth z_cam (m), <= 0 behind the camera */
double cm_project(const cm_camera *cam, const double X[3], double uv[2]);
/* unit ray (base frame) through pixel uv */
void cm_ray(const cm_camera *cam, const double uv[2], double ray[3]);
/* the two tangent planes through c (2 x 3 normals); returns d, the distance from c to the axis */
double cm_tangent_planes(const double c[3], const double B[3], const double C[3], double radius_m, double n[2][3]);
void cm_plane_to_line(const cm_camera *cam, const double n[3], double l[3]);
void cm_line_to_plane(const cm_camera *cam, const double l[3], double n[3]);
/* total least squares through n >= 2 points (n x 2), oriented from the first to the last point;
   t, m, lam (ascending) may be NULL */
void cm_fit_line(const double *pts, int n, double l[3], double t[2], double m[2], double lam[2]);
/* covariance (3 x 3, row-major) of the fitted line per unit point noise (closed form, docs/camera.md (7)) */
void cm_line_covariance(const double *pts, int n, double cov[9]);
/* n1 x n2 normalised, with (r0 x u) . (r0 x r1) > 0 */
void cm_direction_from_planes(const double n1[3], const double n2[3], const double r0[3], const double r1[3],
                              double u[3]);
/* the true contour lines of rod B -> C and what of them is in the image; returns the status */
int cm_rod_geometry(const cm_camera *cam, const double B[3], const double C[3], double radius_m,
                    const cm_edge_model *edge, cm_rod_view *view);
/* 1 if the segment from c to X passes within a capsule's radius (other than rod rod_index) */
int cm_occluded(const double c[3], const double X[3], const cm_capsule *occ, int n_occ, int rod_index);
/* noise-free edge points of line j (0, 1): writes at most max_points (x 2) into pts, hidden ones dropped;
   returns their number, or CM_ERR_SPACE if max_points is too small */
int cm_edge_points(const cm_camera *cam, const cm_rod_view *view, const cm_edge_model *edge, int line,
                   const cm_capsule *occ, int n_occ, int rod_index, double *pts, int max_points);
/* -- hiding, without testing every edge point against every capsule ------------------------------------
 * An edge point X can only be hidden by a capsule if the capsule's image contains X's image (the part of
 * the segment c -> X inside the capsule is in front of the camera and projects where X does). For a
 * capsule wholly in front of the camera its image lies within radius_px of the image of its axis
 * (cm_capsule_images: radius_px = f r |W|max / (z_min (z_min - r)), a bound of how far a point within r
 * of the axis projects from the axis' image), so only the edge points within that distance of that
 * segment are tested, with cm_occluded on that capsule alone; the others cannot be hidden by it. The
 * hidden points of a line are kept as runs of point indices: the result is the same set of edge points
 * as testing every point against every capsule (tests/camera/test_camera_model_c.py). */
typedef struct {
    double qa[2], qb[2];    /* image of the axis ends (px) */
    double radius_px;       /* the capsule's image lies within this of segment qa-qb */
    double box[4];          /* its bounding box: u_min, v_min, u_max, v_max (px) */
    int bounded;            /* 0: partly behind or too near the camera, every point is tested */
} cm_capsule_image;

#define CM_MAX_RUNS 64
typedef struct {            /* the edge points of one contour line: an arithmetic progression, minus hidden runs */
    int n_all;              /* points on the visible part, before hiding (0: none) */
    double start, step;     /* point k is at fraction start + k step of pa -> pb */
    int n_runs;
    int runs[CM_MAX_RUNS][2];   /* hidden indices [first, last], sorted, disjoint, not adjacent */
    int n;                  /* points kept */
    int first, last;        /* first and last kept index (n > 0) */
    double sum_k, sum_k2;   /* over the kept indices */
} cm_edge_line;

void cm_capsule_images(const cm_camera *cam, const cm_capsule *occ, int n_occ, cm_capsule_image *out);
/* line j's edge points, hiding by the capsules (img from cm_capsule_images for this camera, or NULL to
   compute them here); returns the number kept, or CM_ERR_SPACE with more than CM_MAX_RUNS hidden runs */
int cm_edge_line_points(const cm_camera *cam, const cm_rod_view *view, const cm_edge_model *edge, int line,
                        const cm_capsule *occ, const cm_capsule_image *img, int n_occ, int rod_index,
                        cm_edge_line *out);
/* position (px) of point k of line j (kept or not) */
void cm_edge_point(const cm_rod_view *view, const cm_edge_line *e, int line, int k, double p[2]);
/* the kept points of a line, in order, into pts (n x 2); returns their number, CM_ERR_SPACE if > max_points */
int cm_kept_points(const cm_rod_view *view, const cm_edge_line *e, int line, double *pts, int max_points);

/* -- the line fit from the moments of the points (no points drawn) -------------------------------------
 * For n points on a line with independent N(0, sigma^2) noise on each coordinate, the total-least-squares
 * fit depends on the noisy points through their centroid and scatter matrix only. In the line's frame
 * (tangent t, normal a) with noise-free positions xi_k about their centroid (sum xi_k = 0,
 * S2 = sum xi_k^2), write each coordinate's noise in an orthonormal basis of R^n whose first two vectors
 * are (1, ..., 1)/sqrt(n) and xi/sqrt(S2): with independent standard normals alpha_0, beta_0 (the
 * centroid), alpha_1, beta_1 (along xi) and W = sum over the other n - 2 basis vectors of (alpha, beta)
 * (alpha, beta)^T, a 2 x 2 Wishart matrix with n - 2 degrees of freedom,
 *     m   = m0 + sigma (alpha_0 t + beta_0 a) / sqrt(n)
 *     Stt = (sqrt(S2) + sigma alpha_1)^2 + sigma^2 W_aa
 *     Sta = sigma sqrt(S2) beta_1 + sigma^2 (alpha_1 beta_1 + W_ab)
 *     Saa = sigma^2 (beta_1^2 + W_bb),
 * and by Bartlett's decomposition W_aa = c1^2, W_ab = c1 n21, W_bb = n21^2 + c2^2 with c1^2 ~ chi2(n - 2),
 * c2^2 ~ chi2(n - 3), n21 ~ N(0, 1). So the fit of n noisy points is drawn exactly from five standard
 * normals z = (alpha_0, beta_0, alpha_1, beta_1, n21) and the two chi-squares. The tangent is oriented
 * along the noise-free one (from the rod's B end). */
void cm_fit_moments(const cm_rod_view *view, const cm_edge_line *e, int line, double sigma_px, const double z[5],
                    double chi2_a, double chi2_b, double l[3], double t[2], double m[2], double lam[2]);
/* covariance of a fitted line per unit point noise from its tangent, centroid, scatter eigenvalues and n */
void cm_line_covariance_moments(const double t[2], const double m[2], const double lam[2], int n, double cov[9]);
/* what a line's first-order covariance needs of its fit (cm_line_covariance_moments) */
typedef struct {
    double t[2], m[2], lam[2];
    int n;
} cm_line_fit;
/* a rod from its two fitted image lines, measured with camera `cam` (the one the measurement assumes):
   planes, their covariances per unit noise (from the fits: the line's covariance G v v^T + e3 e3^T / n
   carried through the back-projection's Jacobian), and the direction with its sign from the rays through
   p_first and p_last (image points of line 0 near the B end and farther along) */
void cm_rod_from_lines(const cm_camera *cam, double lines[2][3], const cm_line_fit fits[2],
                       const double p_first[2], const double p_last[2], cm_rod_result *out);

/* the whole measurement of one rod: edge points, noise (sigma_px * std_normal, line j using
   std_normal[j * n_max * 2 ...], the first n_j points), quantisation, fits, planes, direction and the
   planes' covariances. work holds 2 * n_max * 2 doubles. Returns the status (CM_VISIBLE: out is set),
   or a negative error. */
int cm_observe_rod(const cm_camera *cam, const double B[3], const double C[3], double radius_m,
                   const cm_edge_model *edge, const cm_capsule *occ, int n_occ, int rod_index,
                   const double *std_normal, int n_max, double *work, cm_rod_result *out);
/* the same with an image formed by camera `seen` and measured with camera `assumed` (a calibration error) */
int cm_observe_rod_calibrated(const cm_camera *seen, const cm_camera *assumed, const double B[3], const double C[3],
                              double radius_m, const cm_edge_model *edge, const cm_capsule *occ, int n_occ,
                              int rod_index, const double *std_normal, int n_max, double *work, cm_rod_result *out);
/* the direction common to m planes (m x 3 normals, m x 9 covariances), weighted least squares on the
   sphere (docs/camera.md (5)); oriented to u . sign_ref > 0; cov (3 x 3) per the covariances' scale.
   Returns 0, or -1 with fewer than two planes or a degenerate system. */
int cm_fuse_planes(const double *planes, const double *plane_cov, int m, const double sign_ref[3], int iterations,
                   double u[3], double cov[9]);

#ifdef __cplusplus
}
#endif
#endif
