/* drive.h: the Quattro's leg kinematics the drives need, and their consistent reference.
 *
 * Pure C99 on doubles, no MuJoCo and no FMI. cosim/kinematics (numpy) is the
 * reference the tests check this against: the same inverse kinematics
 * (elbow-out root, eq. 4 solved for cos q and sin q), leg directions (eq. 10)
 * and inverse Jacobian J_inv (eqs. 6-9, with b_i's sign derived from the
 * geometry, see quattro-conventions.md).
 *
 * Why a reference re-sync (actuation redundancy): four drives move three
 * translational dof. Each drive integrates its command into a reference angle;
 * four references integrated independently leave the set of angles one
 * platform position produces, and stiff integral action then squeezes the legs
 * against each other until the torque limits saturate. So the drives follow
 * the command's consistent part, Pi qdot_cmd with Pi = J_inv J_inv^+ (rank 3),
 * and every `drive_resync` the references are reset exactly to IK(P_ref),
 * with P_ref moved on by J_inv^+ times what the references integrated since
 * (exact, since J_inv^+ Pi = J_inv^+). Between re-syncs the references drift
 * from IK(P_ref) by about |dJ_inv/dP| |v|^2 T^2 / 2 (3e-6 rad at 0.1 m/s and
 * 10 ms), which the next re-sync removes before it can load the legs.
 */
#ifndef QMJ_DRIVE_H
#define QMJ_DRIVE_H

#define QMJ_LEGS 4

/* Leg i (0-based) with the platform at P (m, base frame): the elbow-out motor angle q (rad), the
 * leg direction u (eq. 10, base frame) and row i of J_inv (qdot_i = J[.] . Pdot). 0 if reachable, -1 if not. */
int qmj_leg(const double P[3], int i, double *q, double u[3], double J[3]);

/* J^+ = (J^T J)^-1 J^T of a 4 x 3 J (rows J_inv_i), by the cofactors of the symmetric 3 x 3 J^T J.
 * Returns 0, or -1 when J^T J is singular (a Type 1 singularity of every leg at once). */
int qmj_pinv(double J[QMJ_LEGS][3], double Jp[3][QMJ_LEGS]);

typedef struct {
    double P[3];                 /* P_ref at the last re-sync (m) */
    double act[QMJ_LEGS];        /* the references set then, minus the start angles (rad) */
    double Jp[3][QMJ_LEGS];      /* J_inv^+ then (m/rad) */
    double Pi[QMJ_LEGS][QMJ_LEGS];   /* J_inv J_inv^+ then: the projection of commands */
} qmj_reference;

/* Start at P0 with the references at IK(P0) = q0: act 0, and Pi, J^+ at P0. Returns 0, or -1 if P0 is out of reach. */
int qmj_reference_start(qmj_reference *r, const double P0[3]);

/* Re-project: `act` holds what the references integrated (reference - q0, rad); on return it holds
 * IK(P_ref) - q0. Returns 0, or -1 when P_ref left the workspace (the command drove it out of reach). */
int qmj_reference_resync(qmj_reference *r, const double q0[QMJ_LEGS], double act[QMJ_LEGS]);

#endif
