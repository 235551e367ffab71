/* plant.c: the MuJoCo Quattro as an fmucore model.
 *
 * Setting the robot up (leaving Initialization Mode, or reading outputs in it)
 * loads the model of `rod_model` from resources/ (the MjSpec models of
 * cosim/models/quattro_mjcf.py), finds its joints, actuators, sensors and
 * bodies by name, writes the parameters into it (physics options, drive gains,
 * torque limit, closure softness), assembles the robot at `start` (arms from
 * the elbow-out inverse kinematics, platform at `start`, rods closed on it by
 * Gauss-Newton on MuJoCo's own constraint rows, for either model), and sets
 * the drives' feed-forward to the static torques that hold it there without
 * internal force. A doStep runs whole physics steps; before
 * each, the drives' reference is re-synced when due (drive.h) and the command
 * projected; after each, MuJoCo's warning counters are checked.
 *
 * Timing: MuJoCo computes positions and sensors at the start of mj_step, so
 * after mj_step they describe the previous instant. Each physics step is
 * therefore mj_step2 then mj_step1 (mj_step's arithmetic, with the positions
 * and sensors of the new state computed at once): the outputs at a
 * communication point are those of that instant, and `tau` is the torque
 * applied over the step that ended there.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "mujoco_api.h"

#include "drive.h"
#include "fmucore.h"
#include "guard.h"
#include "quattro_mujoco_variables.h"

#define LEGS QMJ_LEGS
#define RODS (2 * QMJ_LEGS)

/* the run: its own numbers, plain data (an FMU state copies it whole, with MuJoCo's integration state) */
typedef struct {
    long long t_ns, step_ns, resync_ns, next_resync_ns;
    double q0[LEGS];             /* IK(start): the drives' references are act + q0 */
    qmj_reference ref;
    double rate[LEGS], offset[LEGS];   /* what the drives followed over the last physics step */
} plant_run;

typedef struct {
    mjModel *m;
    mjData *d;
    int loaded;                  /* the rod_model m was loaded for, or -1 */
    /* addresses in the model, found by name when it is loaded */
    int hinge_qpos[LEGS], hinge_dof[LEGS], platform_qpos[3], platform_quat, platform_dof[6], n_platform_dof;
    int act_int[LEGS], act_vel[LEGS], act_state[LEGS], hinge[LEGS];
    int s_q, s_qdot, s_tau, s_B, s_end, s_anchor, s_quat;
    /* the frames reported in body_pose: a body, and a shift along the base frame (the centre-line model's
     * rods stand for two tubes at -+(w/2) y_i; everything else is its body) */
    int frame_body[QMJ_N_BODIES];
    double frame_shift[QMJ_N_BODIES][3];
    plant_run run;
    /* setup() ran, in Initialization Mode, on the variables as they are now (unless x->changed): leaving it
     * need not run it again */
    int set_up;
} plant;

#define VALUES(x) ((quattro_mujoco_values *)(x)->values)
#define SELF(x) ((plant *)(x)->model)

static const char *const body_names[QMJ_N_BODIES] = QMJ_BODY_NAMES;
static const char *const hinge_names[LEGS] = QMJ_HINGE_NAMES;
static const char *const centreline_names[LEGS] = QMJ_CENTRELINE_NAMES;
static const char *const slide_names[3] = QMJ_SLIDE_NAMES;
static const char *const int_names[LEGS] = QMJ_ACT_INT_NAMES;
static const char *const vel_names[LEGS] = QMJ_ACT_VEL_NAMES;
static const char *const mjcf_files[] = QMJ_MJCF;
#define N_ROD_MODELS ((int)(sizeof mjcf_files / sizeof mjcf_files[0]))
static const double leg_cos[LEGS] = QMJ_LEG_COS;
static const double leg_sin[LEGS] = QMJ_LEG_SIN;

/* ------------------------------------------------------------------------- instantiation */

static int find(fc_instance *x, const char *fn, int type, const char *name, const char *what)
{
    int id = mj_name2id(SELF(x)->m, type, name);
    if (id < 0)
        fc_error(x, fn, "resources/%s has no %s \"%s\": it is not the Quattro model this FMU was built with",
                 mjcf_files[SELF(x)->loaded], what, name);
    return id;
}

static int sensor(fc_instance *x, const char *fn, const char *name)
{
    int id = find(x, fn, mjOBJ_SENSOR, name, "sensor");
    return id < 0 ? -1 : SELF(x)->m->sensor_adr[id];
}

static int locate(fc_instance *x, const char *fn)
{
    plant *p = SELF(x);
    const mjModel *m = p->m;
    int id;
    for (int i = 0; i < LEGS; i++) {
        if ((id = find(x, fn, mjOBJ_JOINT, hinge_names[i], "joint")) < 0)
            return -1;
        p->hinge[i] = id;
        p->hinge_qpos[i] = m->jnt_qposadr[id];
        p->hinge_dof[i] = m->jnt_dofadr[id];
        if ((id = find(x, fn, mjOBJ_ACTUATOR, int_names[i], "actuator")) < 0)
            return -1;
        p->act_int[i] = id;
        p->act_state[i] = m->actuator_actadr[id];
        if ((id = find(x, fn, mjOBJ_ACTUATOR, vel_names[i], "actuator")) < 0)
            return -1;
        p->act_vel[i] = id;
    }
    /* the platform: a free joint (two rods per leg hold its orientation), or three slides */
    id = mj_name2id(m, mjOBJ_JOINT, QMJ_FREE_JOINT);
    if (id >= 0) {
        for (int k = 0; k < 3; k++)
            p->platform_qpos[k] = m->jnt_qposadr[id] + k;
        p->platform_quat = m->jnt_qposadr[id] + 3;
        for (int k = 0; k < 6; k++)
            p->platform_dof[k] = m->jnt_dofadr[id] + k;
        p->n_platform_dof = 6;
    } else {
        for (int k = 0; k < 3; k++) {
            if ((id = find(x, fn, mjOBJ_JOINT, slide_names[k], "joint")) < 0)
                return -1;
            p->platform_qpos[k] = m->jnt_qposadr[id];
            p->platform_dof[k] = m->jnt_dofadr[id];
        }
        p->platform_quat = -1;
        p->n_platform_dof = 3;
    }
    /* the frames: two-rod bodies where the model has them, else each centre line twice, shifted */
    const int two_rods = mj_name2id(m, mjOBJ_BODY, body_names[LEGS]) >= 0;
    for (int b = 0; b < QMJ_N_BODIES; b++) {
        memset(p->frame_shift[b], 0, sizeof p->frame_shift[b]);
        const int rod = b >= LEGS && b < LEGS + RODS;
        if (rod && !two_rods) {
            int i = (b - LEGS) / 2, side = (b - LEGS) % 2 ? 1 : -1;
            if ((p->frame_body[b] = find(x, fn, mjOBJ_BODY, centreline_names[i], "body")) < 0)
                return -1;
            p->frame_shift[b][0] = -side * QMJ_ROD_HALF_SPACING * leg_sin[i];   /* side (w/2) y_i */
            p->frame_shift[b][1] = side * QMJ_ROD_HALF_SPACING * leg_cos[i];
        } else if ((p->frame_body[b] = find(x, fn, mjOBJ_BODY, body_names[b], "body")) < 0) {
            return -1;
        }
    }
    if ((p->s_q = sensor(x, fn, QMJ_SENSOR_Q)) < 0 || (p->s_qdot = sensor(x, fn, QMJ_SENSOR_QDOT)) < 0 ||
        (p->s_tau = sensor(x, fn, QMJ_SENSOR_TAU)) < 0 || (p->s_B = sensor(x, fn, QMJ_SENSOR_B)) < 0 ||
        (p->s_end = sensor(x, fn, QMJ_SENSOR_END)) < 0 || (p->s_anchor = sensor(x, fn, QMJ_SENSOR_ANCHOR)) < 0 ||
        (p->s_quat = sensor(x, fn, QMJ_SENSOR_QUAT)) < 0)
        return -1;
    return 0;
}

static void unload(plant *p)
{
    if (p->d)
        mj_deleteData(p->d);
    if (p->m)
        mj_deleteModel(p->m);
    p->d = NULL;
    p->m = NULL;
    p->loaded = -1;
}

static void release(fc_instance *x)
{
    unload(SELF(x));
}

/* the model of rod_model, loaded and located (once: again only if rod_model changes) */
static fc_status load(fc_instance *x, const char *fn, int rod_model)
{
    plant *p = SELF(x);
    if (p->m && p->loaded == rod_model)
        return FC_OK;
    unload(p);
    char path[sizeof x->resources + 64], error[1000] = "";
    snprintf(path, sizeof path, "%s%s", x->resources, mjcf_files[rod_model]);
    mj_guard g;
    if (GUARD_BEGIN(&g)) {
        p->m = mj_loadXML(path, NULL, error, sizeof error);
        if (p->m)
            p->d = mj_makeData(p->m);
    }
    if (guard_end(&g, x, fn) != FC_OK) {
        unload(p);
        return FC_ERROR;
    }
    if (!p->m || !p->d) {
        fc_error(x, fn, "cannot load the model %s: %s", path, error[0] ? error : "out of memory");
        unload(p);
        return FC_ERROR;
    }
    p->loaded = rod_model;
    if (locate(x, fn) != 0) {
        unload(p);
        return FC_ERROR;
    }
    return FC_OK;
}

static fc_status instantiate(fc_instance *x)
{
    const char *fn = x->fn;   /* fmiInstantiate or fmiReset */
    SELF(x)->loaded = -1;
    if (mj_version() != mjVERSION_HEADER) {
        fc_error(x, fn, "the MuJoCo library loaded in this process is version %d, this FMU was built with "
                        "version %d: load the FMU in a process without another MuJoCo, or rebuild it with that one",
                 mj_version(), mjVERSION_HEADER);
        return FC_ERROR;
    }
    if (!x->resources[0]) {
        fc_error(x, fn, "no resource location given: the FMU needs its resources/ folder");
        return FC_ERROR;
    }
    /* the default model now, so that a broken FMU is refused at once */
    return load(x, fn, QMJ_START.rod_model);
}

/* --------------------------------------------------------------------------- parameters */

static int whole_ns(double seconds, long long *ns)
{
    if (!(isfinite(seconds) && seconds >= 0.0 && seconds < 9.0e9))
        return 0;
    double n = seconds * 1e9, r = round(n);
    if (fabs(n - r) > 1e-6 * (r > 1.0 ? r : 1.0))
        return 0;
    *ns = (long long)r;
    return 1;
}

/* every parameter checked, with the range that would be valid, before anything is written */
static int check_parameters(fc_instance *x, const char *fn)
{
    const quattro_mujoco_values *v = VALUES(x);
    long long ns;
#define BAD(...) do { fc_error(x, fn, __VA_ARGS__); return -1; } while (0)
    if (!whole_ns(v->timestep, &ns) || ns <= 0)
        BAD("parameter timestep = %g s must be a positive whole number of nanoseconds", v->timestep);
    if (v->integrator != mjINT_EULER && v->integrator != mjINT_IMPLICIT && v->integrator != mjINT_IMPLICITFAST)
        BAD("parameter integrator = %d must be %d (Euler), %d (implicit) or %d (implicitfast); RK4 cannot run "
            "split steps", (int)v->integrator, mjINT_EULER, mjINT_IMPLICIT, mjINT_IMPLICITFAST);
    if (v->solver_iterations < 1)
        BAD("parameter solver_iterations = %d must be at least 1", (int)v->solver_iterations);
    if (!(isfinite(v->solver_tolerance) && v->solver_tolerance >= 0.0))
        BAD("parameter solver_tolerance = %g must be finite and >= 0", v->solver_tolerance);
    if (v->rod_model < 0 || v->rod_model >= N_ROD_MODELS)
        BAD("parameter rod_model = %d must be 0 (centre lines) or 1 (two rods on balls)", (int)v->rod_model);
    if (!(isfinite(v->gravity) && v->gravity >= 0.0))
        BAD("parameter gravity = %g m/s2 must be finite and >= 0 (it points along -z)", v->gravity);
    if (!(isfinite(v->servo_kv) && v->servo_kv > 0.0))
        BAD("parameter servo_kv = %g N.m.s/rad must be positive", v->servo_kv);
    if (!(isfinite(v->servo_ki) && v->servo_ki > 0.0))
        BAD("parameter servo_ki = %g N.m/rad must be positive", v->servo_ki);
    if (!(v->servo_setpoint_weight >= 0.0 && v->servo_setpoint_weight <= 1.0))
        BAD("parameter servo_setpoint_weight = %g must lie in [0, 1]", v->servo_setpoint_weight);
    if (!(isfinite(v->torque_limit) && v->torque_limit > 0.0))
        BAD("parameter torque_limit = %g N.m must be positive", v->torque_limit);
    if (!whole_ns(v->drive_resync, &ns))
        BAD("parameter drive_resync = %g s must be >= 0 (0: never) and a whole number of nanoseconds",
            v->drive_resync);
    if (!(isfinite(v->eq_solref[0]) && isfinite(v->eq_solref[1]) && v->eq_solref[0] != 0.0))
        BAD("parameter eq_solref = (%g, %g) must be finite with a nonzero first value", v->eq_solref[0],
            v->eq_solref[1]);
    const double *si = v->eq_solimp;
    if (!(si[0] > 0.0 && si[0] <= si[1] && si[1] < 1.0 && si[2] > 0.0 && si[3] > 0.0 && si[3] < 1.0 &&
          si[4] >= 1.0 && isfinite(si[2]) && isfinite(si[4])))
        BAD("parameter eq_solimp = (%g, %g, %g, %g, %g) must have 0 < dmin <= dmax < 1, width > 0, "
            "0 < midpoint < 1, power >= 1", si[0], si[1], si[2], si[3], si[4]);
    for (int k = 0; k < 3; k++)
        if (!isfinite(v->start[k]))
            BAD("parameter start = (%g, %g, %g) m must be finite", v->start[0], v->start[1], v->start[2]);
#undef BAD
    return 0;
}

/* the parameters into the model: options, closures, drive gains and limit (feed-forward: assemble) */
static void apply_parameters(fc_instance *x)
{
    const quattro_mujoco_values *v = VALUES(x);
    plant *p = SELF(x);
    mjModel *m = p->m;
    m->opt.timestep = v->timestep;
    m->opt.integrator = (int)v->integrator;
    m->opt.iterations = (int)v->solver_iterations;
    m->opt.tolerance = v->solver_tolerance;
    m->opt.gravity[0] = m->opt.gravity[1] = 0.0;
    m->opt.gravity[2] = -v->gravity;
    for (int e = 0; e < m->neq; e++) {   /* every equality of the model closes a loop */
        memcpy(m->eq_solref + mjNREF * e, v->eq_solref, sizeof v->eq_solref);
        memcpy(m->eq_solimp + mjNIMP * e, v->eq_solimp, sizeof v->eq_solimp);
    }
    for (int i = 0; i < LEGS; i++) {
        int a = p->act_int[i], b = p->act_vel[i], j = p->hinge[i];
        m->actuator_gainprm[mjNGAIN * a] = v->servo_ki;
        m->actuator_biasprm[mjNBIAS * a] = v->servo_ki * p->run.q0[i] + v->gravity_torque[i];
        m->actuator_biasprm[mjNBIAS * a + 1] = -v->servo_ki;
        m->actuator_gainprm[mjNGAIN * b] = v->servo_setpoint_weight * v->servo_kv;
        m->actuator_biasprm[mjNBIAS * b + 1] = 0.0;
        m->actuator_biasprm[mjNBIAS * b + 2] = -v->servo_kv;
        m->jnt_actfrclimited[j] = 1;
        m->jnt_actfrcrange[2 * j] = -v->torque_limit;
        m->jnt_actfrcrange[2 * j + 1] = v->torque_limit;
    }
}

/* ----------------------------------------------------------------------------- assembly */

/* qpos of the robot assembled with its platform at P: arms at the elbow-out IK, the platform at P and level,
 * and the rods (every other dof) closed on it by Gauss-Newton on the model's constraint rows, from the
 * model's reference configuration. The rods' directions are then the leg directions of P; a ball joint's
 * spin, which the rows do not see, stays at its reference by the damping of the normal equations. */
static int assemble(fc_instance *x, const double P[3], double *qpos)
{
    plant *p = SELF(x);
    const mjModel *m = p->m;
    mjData *d = p->d;
    mju_copy(qpos, m->qpos0, m->nq);
    for (int i = 0; i < LEGS; i++) {
        double q, u[3], J[3];
        if (qmj_leg(P, i, &q, u, J) != 0)
            return -1;
        qpos[p->hinge_qpos[i]] = q;
    }
    for (int k = 0; k < 3; k++)
        qpos[p->platform_qpos[k]] = P[k];
    if (p->platform_quat >= 0) {
        qpos[p->platform_quat] = 1.0;
        qpos[p->platform_quat + 1] = qpos[p->platform_quat + 2] = qpos[p->platform_quat + 3] = 0.0;
    }
    /* the rods' dofs: all but the motors' and the platform's */
    int nv = m->nv, free_dofs[64], nr = 0;
    for (int v = 0; v < nv && nr < 64; v++) {
        int fixed = 0;
        for (int i = 0; i < LEGS; i++)
            fixed |= v == p->hinge_dof[i];
        for (int k = 0; k < p->n_platform_dof; k++)
            fixed |= v == p->platform_dof[k];
        if (!fixed)
            free_dofs[nr++] = v;
    }
    double H[64 * 64], g[64], dq[64], step[128];
    if (nv > 128)
        return -1;
    for (int iter = 0; iter < 50; iter++) {
        mju_copy(d->qpos, qpos, m->nq);
        mj_fwdPosition(m, d);
        const int ne = d->nefc;
        const mjtNum *J = d->efc_J, *r = d->efc_pos;
        double worst = 0.0;
        for (int e = 0; e < ne; e++)
            worst = fmax(worst, fabs(r[e]));
        if (worst < 1e-15)
            return 0;
        /* (A^T A + mu I) dq = -A^T r over the rods' dofs, A = J[:, free] (dense Jacobian) */
        for (int a = 0; a < nr; a++) {
            g[a] = 0.0;
            for (int e = 0; e < ne; e++)
                g[a] += J[e * nv + free_dofs[a]] * r[e];
            for (int b = 0; b <= a; b++) {
                double h = 0.0;
                for (int e = 0; e < ne; e++)
                    h += J[e * nv + free_dofs[a]] * J[e * nv + free_dofs[b]];
                H[a * nr + b] = H[b * nr + a] = h + (a == b ? 1e-12 : 0.0);
            }
        }
        if (mju_cholFactor(H, nr, 0.0) < nr)
            return -1;
        mju_cholSolve(dq, H, g, nr);
        mju_zero(step, nv);
        for (int a = 0; a < nr; a++)
            step[free_dofs[a]] = -dq[a];
        mj_integratePos(m, qpos, step, 1.0);
    }
    return -1;
}

static double potential_energy(const mjModel *m, mjData *d)
{
    mj_kinematics(m, d);
    double V = 0.0;
    for (int b = 1; b < m->nbody; b++)
        V -= m->body_mass[b] * mju_dot3(d->xipos + 3 * b, m->opt.gravity);
    return V;
}

/* Motor torques that hold the robot still at P with no internal force. Virtual work: a platform
 * displacement dP moves the motors by J_inv dP, so static torques satisfy J_inv^T tau = grad V(P),
 * V the potential energy of the whole mechanism; of the one-parameter family (4 motors, 3 dof)
 * the minimum-norm one, tau = (J_inv^+)^T grad V, has no component pushing the legs against each
 * other. grad V by central differences (error ~ h^2 ~ 1e-10 N). */
static int static_torques(fc_instance *x, const double P[3], double tau[LEGS])
{
    plant *p = SELF(x);
    const double h = 1e-5;
    double grad[3];
    double *qpos = malloc(sizeof(double) * (size_t)p->m->nq);
    if (!qpos)
        return -1;
    for (int k = 0; k < 3; k++) {
        double Pp[3] = {P[0], P[1], P[2]}, Pm[3] = {P[0], P[1], P[2]};
        Pp[k] += h, Pm[k] -= h;
        if (assemble(x, Pp, qpos) != 0) {
            free(qpos);
            return -1;
        }
        mju_copy(p->d->qpos, qpos, p->m->nq);
        double Vp = potential_energy(p->m, p->d);
        if (assemble(x, Pm, qpos) != 0) {
            free(qpos);
            return -1;
        }
        mju_copy(p->d->qpos, qpos, p->m->nq);
        grad[k] = (Vp - potential_energy(p->m, p->d)) / (2.0 * h);
    }
    free(qpos);
    double J[LEGS][3], Jp[3][LEGS], q, u[3];
    for (int i = 0; i < LEGS; i++)
        if (qmj_leg(P, i, &q, u, J[i]) != 0)
            return -1;
    if (qmj_pinv(J, Jp) != 0)
        return -1;
    for (int i = 0; i < LEGS; i++)
        tau[i] = Jp[0][i] * grad[0] + Jp[1][i] * grad[1] + Jp[2][i] * grad[2];
    return 0;
}

/* -------------------------------------------------------------------------- warnings */

static const char *warning_text(int i)
{
    switch (i) {
    case mjWARN_INERTIA: return "an inertia matrix that is not positive definite";
    case mjWARN_CNSTRFULL: return "a full constraint buffer";
    case mjWARN_BADQPOS: return "a bad position (NaN or > 1e10)";
    case mjWARN_BADQVEL: return "a bad velocity (NaN or > 1e10)";
    case mjWARN_BADQACC: return "a bad acceleration (NaN or > 1e10)";
    case mjWARN_BADCTRL: return "a bad control (NaN or > 1e10)";
    default: return "a warning";
    }
}

/* MuJoCo counts warnings in mjData (and resets the state after a bad acceleration): any count is a failure */
static int check_warnings(fc_instance *x, const char *fn, const char *when)
{
    const mjData *d = SELF(x)->d;
    char what[400] = "";
    int bad = 0, only_ctrl = 1;
    for (int i = 0; i < mjNWARNING; i++) {
        if (d->warning[i].number <= 0)
            continue;
        char one[160];
        if (i == mjWARN_BADQPOS || i == mjWARN_BADQVEL || i == mjWARN_BADQACC) {
            int dof = d->warning[i].lastinfo;
            const char *joint = (dof >= 0 && dof < SELF(x)->m->nv)
                                    ? mj_id2name(SELF(x)->m, mjOBJ_JOINT, SELF(x)->m->dof_jntid[dof]) : NULL;
            snprintf(one, sizeof one, "%s at dof %d (joint %s)", warning_text(i), dof, joint ? joint : "?");
        } else {
            snprintf(one, sizeof one, "%s", warning_text(i));
        }
        size_t n = strlen(what);
        snprintf(what + n, sizeof what - n, "%s%s", bad ? "; " : "", one);
        bad = 1;
        only_ctrl = only_ctrl && i == mjWARN_BADCTRL;
    }
    if (!bad)
        return 0;
    fc_error(x, fn, "MuJoCo reported %s %s: %s", what, when,
             only_ctrl ? "the command qdot_cmd was NaN, inf or beyond 1e10 rad/s"
                       : "the simulation is unstable (try a smaller timestep or softer drive gains)");
    fc_fail(x);
    return -1;
}

/* -------------------------------------------------------------------------- life cycle */

/* The run from the parameters: checked, written into the model, the robot assembled at `start` with its
 * feed-forward. When outputs are read in Initialization Mode (they are calculated from the parameters set
 * so far), and at fmiExitInitializationMode unless that set-up is still the variables'. */
static fc_status setup(fc_instance *x, const char *fn)
{
    quattro_mujoco_values *v = VALUES(x);
    plant *p = SELF(x);
    p->set_up = 0;
    if (check_parameters(x, fn) != 0)
        return FC_ERROR;
    if (load(x, fn, (int)v->rod_model) != FC_OK)
        return FC_ERROR;
    double u[3], J[3];
    for (int i = 0; i < LEGS; i++)
        if (qmj_leg(v->start, i, &p->run.q0[i], u, J) != 0) {
            fc_error(x, fn, "parameter start = (%g, %g, %g) m is out of reach of leg %d", v->start[0], v->start[1],
                     v->start[2], i + 1);
            return FC_ERROR;
        }
    if (qmj_reference_start(&p->run.ref, v->start) != 0) {
        fc_error(x, fn, "parameter start = (%g, %g, %g) m is a singular pose of the drives", v->start[0],
                 v->start[1], v->start[2]);
        return FC_ERROR;
    }
    whole_ns(v->timestep, &p->run.step_ns);
    whole_ns(v->drive_resync, &p->run.resync_ns);
    p->run.t_ns = llround(x->start_time * 1e9);
    p->run.next_resync_ns = p->run.t_ns;
    memset(p->run.rate, 0, sizeof p->run.rate);
    memset(p->run.offset, 0, sizeof p->run.offset);
    int ok = 1;
    mj_guard g;
    if (GUARD_BEGIN(&g)) {
        mjModel *m = p->m;
        mjData *d = p->d;
        mj_resetData(m, d);
        memset(v->gravity_torque, 0, sizeof v->gravity_torque);
        apply_parameters(x);    /* gravity and the masses are what the static torques need */
        ok = static_torques(x, v->start, v->gravity_torque) == 0;
        if (ok) {
            apply_parameters(x);   /* now with the feed-forward */
            mj_resetData(m, d);
            double *qpos = malloc(sizeof(double) * (size_t)m->nq);
            ok = qpos && assemble(x, v->start, qpos) == 0;
            if (ok)
                mju_copy(d->qpos, qpos, m->nq);
            free(qpos);
            d->time = x->start_time;
            mj_forward(m, d);
        }
    }
    if (guard_end(&g, x, fn) != FC_OK)
        return FC_ERROR;
    if (!ok) {
        fc_error(x, fn, "the robot cannot be assembled at start = (%g, %g, %g) m (or within 10 um of it, for the "
                        "static torques): a pose at the edge of the workspace", v->start[0], v->start[1], v->start[2]);
        return FC_ERROR;
    }
    if (check_warnings(x, fn, "while assembling the start pose") != 0)
        return FC_ERROR;
    p->set_up = 1;
    return FC_OK;
}

static fc_status exit_initialization(fc_instance *x)
{
    /* set up by a read in Initialization Mode, and nothing set since: the same set-up again would change
     * nothing (it depends on the variables and the start time only) */
    if (SELF(x)->set_up && !x->changed)
        return FC_OK;
    return setup(x, x->fn);
}

/* the outputs from sensordata and the body poses of the current state */
static fc_status update(fc_instance *x, const char *fn)
{
    quattro_mujoco_values *v = VALUES(x);
    plant *p = SELF(x);
    if (x->mode == FC_MODE_INITIALIZATION) {
        fc_status rc = setup(x, fn);
        if (rc > FC_WARNING)
            return rc;
    }
    const double *s = p->d->sensordata;
    for (int i = 0; i < LEGS; i++) {
        v->q[i] = s[p->s_q + i];
        v->qdot[i] = s[p->s_qdot + i];
        v->tau[i] = s[p->s_tau + i];
        v->drive_rate[i] = p->run.rate[i];
        v->drive_offset[i] = p->run.offset[i];
    }
    /* C_i is the midpoint of rod i's two far ends, P the mean of the C_i, u_i = (C_i - B_i) / l2 */
    const double *end = s + p->s_end, *anchor = s + p->s_anchor, *B = s + p->s_B;
    double P[3] = {0.0, 0.0, 0.0}, worst = 0.0;
    for (int i = 0; i < LEGS; i++)
        for (int k = 0; k < 3; k++) {
            double C = 0.5 * (end[6 * i + k] + end[6 * i + 3 + k]);
            v->u[i][k] = (C - B[3 * i + k]) / QMJ_L2;
            P[k] += 0.25 * C;
        }
    memcpy(v->P, P, sizeof P);
    for (int r = 0; r < RODS; r++) {
        double g2 = 0.0;
        for (int k = 0; k < 3; k++) {
            double gap = end[3 * r + k] - anchor[3 * r + k];
            g2 += gap * gap;
        }
        if (g2 > worst || r == 0)
            worst = g2;
    }
    v->residual = sqrt(worst);
    const double *qt = s + p->s_quat;
    memcpy(v->quat, qt, sizeof v->quat);
    v->tilt = 2.0 * atan2(sqrt(qt[1] * qt[1] + qt[2] * qt[2] + qt[3] * qt[3]), fabs(qt[0]));
    for (int b = 0; b < QMJ_N_BODIES; b++) {
        const double *pos = p->d->xpos + 3 * p->frame_body[b];
        for (int k = 0; k < 3; k++)
            v->body_pose[b][k] = pos[k] + p->frame_shift[b][k];
        memcpy(v->body_pose[b] + 3, p->d->xquat + 4 * p->frame_body[b], 4 * sizeof(double));
    }
    return FC_OK;
}

static fc_status do_step(fc_instance *x, double t, double h, fc_step_result *result)
{
    const char *fn = x->fn;
    quattro_mujoco_values *v = VALUES(x);
    plant *p = SELF(x);
    const double dt = (double)p->run.step_ns * 1e-9;
    long long n = llround(h / dt);
    if (n < 1 || fabs((double)n * dt - h) > 1e-9 * h) {
        fc_error(x, fn, "the communication step %.9g s is not a whole number of physics steps (timestep %.9g s)",
                 h, dt);
        return FC_ERROR;
    }
    for (int i = 0; i < LEGS; i++)
        if (!isfinite(v->qdot_cmd[i]) || fabs(v->qdot_cmd[i]) > 1e10) {
            fc_error(x, fn, "input qdot_cmd[%d] = %g rad/s is not a finite rate", i + 1, v->qdot_cmd[i]);
            fc_fail(x);
            return FC_ERROR;
        }
    char when[96] = "in a step";
    volatile int reach = 0;
    mj_guard g;
    if (GUARD_BEGIN(&g)) {
        const mjModel *m = p->m;
        mjData *d = p->d;
        for (long long k = 0; k < n; k++) {
            if (p->run.t_ns >= p->run.next_resync_ns && p->run.next_resync_ns >= 0) {
                double act[LEGS];
                for (int i = 0; i < LEGS; i++)
                    act[i] = d->act[p->act_state[i]];
                if (qmj_reference_resync(&p->run.ref, p->run.q0, act) != 0) {
                    reach = 1;
                    break;
                }
                for (int i = 0; i < LEGS; i++)
                    d->act[p->act_state[i]] = act[i];
                /* 0: project once, at the start; never again */
                p->run.next_resync_ns = p->run.resync_ns > 0 ? p->run.t_ns + p->run.resync_ns : -1;
            }
            for (int i = 0; i < LEGS; i++) {
                const double *row = p->run.ref.Pi[i];
                double c = row[0] * v->qdot_cmd[0] + row[1] * v->qdot_cmd[1] + row[2] * v->qdot_cmd[2]
                           + row[3] * v->qdot_cmd[3];
                d->ctrl[p->act_int[i]] = c;
                d->ctrl[p->act_vel[i]] = c;
                p->run.rate[i] = c;
                p->run.offset[i] = d->act[p->act_state[i]];
            }
            mj_step2(m, d);
            mj_step1(m, d);
            p->run.t_ns += p->run.step_ns;
            int warned = 0;
            for (int w = 0; w < mjNWARNING; w++)
                warned |= d->warning[w].number > 0;
            if (warned) {
                snprintf(when, sizeof when, "in the step from t = %.6f s",
                         (double)(p->run.t_ns - p->run.step_ns) * 1e-9);
                break;
            }
        }
    }
    if (guard_end(&g, x, fn) != FC_OK)
        return FC_ERROR;
    if (reach) {
        fc_error(x, fn, "the drive reference left the workspace at P_ref = (%.4f, %.4f, %.4f) m: the velocity "
                        "command drove it out of reach", p->run.ref.P[0], p->run.ref.P[1], p->run.ref.P[2]);
        fc_fail(x);
        return FC_ERROR;
    }
    if (check_warnings(x, fn, when) != 0)
        return FC_ERROR;
    result->last_time = (double)p->run.t_ns * 1e-9;
    (void)t;
    return FC_OK;
}

/* --------------------------------------------------------------------------- FMU states */

/* what a state holds besides the variables: the run's own numbers, MuJoCo's integration state
 * (mj_getState) and the sensors (the torque sensor is not part of the state) */
static size_t mj_state_bytes(fc_instance *x)
{
    const mjModel *m = SELF(x)->m;
    return sizeof(mjtNum) * ((size_t)mj_stateSize(m, mjSTATE_INTEGRATION) + (size_t)m->nsensordata);
}

static size_t state_size(fc_instance *x)
{
    return sizeof(plant_run) + mj_state_bytes(x);
}

static fc_status save_state(fc_instance *x, unsigned char *bytes)
{
    plant *p = SELF(x);
    memcpy(bytes, &p->run, sizeof p->run);
    mjtNum *state = (mjtNum *)(bytes + sizeof p->run);
    mj_getState(p->m, p->d, state, mjSTATE_INTEGRATION);
    mju_copy(state + mj_stateSize(p->m, mjSTATE_INTEGRATION), p->d->sensordata, p->m->nsensordata);
    return FC_OK;
}

static fc_status load_state(fc_instance *x, const unsigned char *bytes)
{
    const char *fn = x->fn;
    plant *p = SELF(x);
    memcpy(&p->run, bytes, sizeof p->run);
    p->set_up = 0;      /* the state's variables were not the ones set up, if any were */
    /* the state's variables are already back: its parameters go into the model again */
    mj_guard g;
    if (GUARD_BEGIN(&g)) {
        apply_parameters(x);
        const mjtNum *state = (const mjtNum *)(bytes + sizeof p->run);
        mj_setState(p->m, p->d, state, mjSTATE_INTEGRATION);
        mj_step1(p->m, p->d);
        mju_copy(p->d->sensordata, state + mj_stateSize(p->m, mjSTATE_INTEGRATION), p->m->nsensordata);
    }
    return guard_end(&g, x, fn);
}

const fc_model FC_MODEL = {
    .identifier = QMJ_IDENTIFIER,
    .token = QMJ_TOKEN,
    .variables = QMJ_VARIABLES,
    .n_variables = QMJ_N_VARIABLES,
    .values_size = sizeof(quattro_mujoco_values),
    .start_values = &QMJ_START,
    .log_categories = QMJ_LOG_CATEGORIES,
    .can_save_state = QMJ_CAN_SAVE_STATE,
    .checks_own_steps = QMJ_CHECKS_OWN_STEPS,
    .private_size = sizeof(plant),
    .instantiate = instantiate,
    .exit_initialization = exit_initialization,
    .update = update,
    .do_step = do_step,
    .release = release,
    .state_size = state_size,
    .save_state = save_state,
    .load_state = load_state,
};
