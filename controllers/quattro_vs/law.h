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

/* Check the parameters once, before the first sample.
 * Returns QVS_STATUS_OK, or QVS_STATUS_INVALID with a one-line reason in msg. */
int qvs_check_params(const qvs_params *p, char *msg, size_t msg_size);

/* One sample of the law.
 *   u, u_d : measured and desired leg directions, [leg][x, y, z] (unit vectors, base frame)
 *   q      : measured actuator angles (rad)
 * Returns the status written to out->status (ok or damped), or
 * QVS_STATUS_INVALID with a one-line reason in msg and *out untouched. */
int qvs_law(const qvs_params *p, const double u[QVS_LEGS][3], const double u_d[QVS_LEGS][3],
            const double q[QVS_LEGS], qvs_result *out, char *msg, size_t msg_size);

#endif
