/* law.h: one sample of the leg-observation visual servo of the Quattro (paper, eq. 18).
 *
 * Pure C99, no FMI and no notion of time: the sampler calls it at sample
 * instants. The steps and signs are those of the Python twin,
 * cosim/control/law.py; the tests compare the two to 1e-12 relative.
 *
 * Units: SI (m, rad, s). Leg i is 0-based here (leg 1 of the paper is row 0);
 * messages name legs 1-based, as every user-facing text does.
 */
#ifndef QVS_LAW_H
#define QVS_LAW_H

#include <stdbool.h>
#include <stddef.h>

#define QVS_LEGS 4

typedef struct {
    double l1;               /* proximal arm length (m) */
    double l2;               /* parallelogram rod length (m) */
    double r_A;              /* radius of the motor points A_i (m) */
    double r_C;              /* radius of the platform points, P->C_i (m) */
    double lambda;           /* gain (1/s) */
    double sigma_threshold;  /* damping threshold sigma_t on the smallest singular value of N^T (1/m) */
    bool observe[QVS_LEGS];  /* observed legs, 2 to 4 of them */
} qvs_params;

typedef struct {
    double qdot_cmd[QVS_LEGS];   /* rad/s */
    double e[QVS_LEGS][3];       /* u_i x u_di, zero for unobserved legs */
    double e_norm[QVS_LEGS];
    double tau_p[3];             /* m/s */
    double sigma_min;            /* 1/m */
    int status;                  /* QVS_STATUS_OK or QVS_STATUS_DAMPED */
} qvs_result;

/* The right singular vectors of the last sample's two SVDs (the forward kinematics' and N^T's). The
 * next sample starts its Jacobi sweeps from them: the matrices move little between samples, so the
 * sweeps start nearly converged. Plain data (an FMU state stays a byte copy); all zero (valid false)
 * starts from the identity. The result does not depend on it beyond rounding. */
typedef struct {
    bool valid[2];
    double v[2][3][3];
} qvs_warm;

/* Check the parameters once, before the first sample.
 * Returns QVS_STATUS_OK, or QVS_STATUS_INVALID with a one-line reason in msg. */
int qvs_check_params(const qvs_params *p, char *msg, size_t msg_size);

/* One sample of the law.
 *   u, u_d : measured and desired leg directions, [leg][x, y, z] (unit vectors, base frame)
 *   q      : measured actuator angles (rad)
 *   warm   : where the SVDs start and what they leave for the next sample (NULL: a cold start)
 * Returns the status written to out->status (ok or damped), or
 * QVS_STATUS_INVALID with a one-line reason in msg and *out untouched. */
int qvs_law(const qvs_params *p, const double u[QVS_LEGS][3], const double u_d[QVS_LEGS][3],
            const double q[QVS_LEGS], qvs_warm *warm, qvs_result *out, char *msg, size_t msg_size);

#endif
