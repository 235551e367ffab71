/* directions.c: the leg-direction measurement as an fmucore model.
 *
 * A camera reconstructs each leg's direction from the image of its rods and
 * reports a unit vector, off the true direction by its error. This model takes
 * the plant's directions u_true (eq. 10, whose norm differs from 1 by the
 * loop-closure residual), normalises them and turns each by an angular error of
 * one of three kinds (parameter `kind`):
 *
 *   0 none       no error;
 *   1 white      a new error at every communication point, independent between points and legs;
 *   2 constant   one fixed rotation per leg for the whole run (a calibration error).
 *
 * White errors are uniform over the spherical cap of half-angle `angle` about the
 * true direction (cos of the deviation uniform on [cos angle, 1], azimuth uniform),
 * so every reported direction lies in the cone eq. (21) assumes. A constant error
 * turns about an axis uniform on the sphere by an angle drawn the same way, so the
 * deviation is at most `angle` whatever the direction.
 *
 * Random numbers (fmucore/rng.h) are a function of (seed, sample, leg, draw): the
 * sample is the number of steps taken since initialisation, so any importer that
 * communicates at the same points gets the same errors, however often it sets or
 * reads the variables.
 *
 * Direct feedthrough: the outputs at a communication point are those of the inputs
 * set at that point, computed when they are read (fmucore's update).
 */
#include <math.h>
#include <string.h>

#include "fmucore.h"
#include "leg_directions_variables.h"
#include "rng.h"

#define N (LGD_N_U_TRUE / 3)
#define PI 3.14159265358979323846

enum { KIND_NONE = 0, KIND_WHITE = 1, KIND_CONSTANT = 2 };

/* draws of the constant rotations live far from those of the samples */
#define CONSTANT_STREAM (UINT64_C(1) << 62)

typedef struct {
    uint64_t sample;            /* communication points passed since initialisation */
    double rotation[N][3][3];   /* the constant errors */
} measurement;

#define VALUES(x) ((leg_directions_values *)(x)->values)
#define SELF(x) ((measurement *)(x)->model)

static void cross(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

/* cos and sin of a deviation uniform on the cap: 1 - cos = r (1 - cos angle), 1 - cos angle = 2 sin^2(angle/2) */
static void cap(double angle, double r, double *c, double *s)
{
    double h = sin(0.5 * angle);
    double one_minus_c = r * 2.0 * h * h;
    *c = 1.0 - one_minus_c;
    *s = sqrt(one_minus_c * (2.0 - one_minus_c));
}

static fc_status exit_initialization(fc_instance *x)
{
    const leg_directions_values *v = VALUES(x);
    measurement *m = SELF(x);
    const char *fn = x->fn;
    if (v->kind < KIND_NONE || v->kind > KIND_CONSTANT) {
        fc_error(x, fn, "parameter kind = %d must be 0 (none), 1 (white) or 2 (constant)", (int)v->kind);
        return FC_ERROR;
    }
    if (!(isfinite(v->angle) && v->angle >= 0.0 && v->angle < 0.5 * PI)) {
        fc_error(x, fn, "parameter angle = %g rad must lie in [0, pi/2) rad ([0, 90) degrees)", v->angle);
        return FC_ERROR;
    }
    m->sample = 0;
    const uint64_t seed = (uint64_t)(int64_t)v->seed;
    for (int i = 0; i < N; i++) {
        /* axis uniform on the sphere (z uniform on [-1, 1], azimuth uniform), angle as on the cap */
        uint64_t n = CONSTANT_STREAM + 4 * (uint64_t)i;
        double z = 2.0 * rng_uniform(seed, n) - 1.0, phi = 2.0 * PI * rng_uniform(seed, n + 1);
        double rho = sqrt(fmax(0.0, 1.0 - z * z));
        double k[3] = {rho * cos(phi), rho * sin(phi), z};
        double c, s;
        cap(v->angle, rng_uniform(seed, n + 2), &c, &s);
        /* Rodrigues: R = c I + s [k]x + (1 - c) k k^T */
        double (*R)[3] = m->rotation[i];
        for (int a = 0; a < 3; a++)
            for (int b = 0; b < 3; b++)
                R[a][b] = (1.0 - c) * k[a] * k[b] + (a == b ? c : 0.0);
        R[0][1] -= s * k[2], R[0][2] += s * k[1];
        R[1][0] += s * k[2], R[1][2] -= s * k[0];
        R[2][0] -= s * k[1], R[2][1] += s * k[0];
    }
    return FC_OK;
}

static fc_status update(fc_instance *x, const char *fn)
{
    leg_directions_values *v = VALUES(x);
    measurement *m = SELF(x);
    const uint64_t seed = (uint64_t)(int64_t)v->seed;
    for (int i = 0; i < N; i++) {
        const double *w = v->u_true[i];
        double norm = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
        if (!(isfinite(norm) && norm > 0.0)) {
            fc_error(x, fn, "u_true of leg %d = (%g, %g, %g) is not a direction (finite, nonzero)", i + 1, w[0],
                     w[1], w[2]);
            return FC_ERROR;
        }
        double u[3] = {w[0] / norm, w[1] / norm, w[2] / norm};
        double *out = v->u[i];
        if (v->kind == KIND_NONE || v->angle == 0.0) {
            memcpy(out, u, sizeof u);
            v->angle_error[i] = 0.0;    /* what atan2(|u x u|, u . u) gives, without its cost */
            continue;
        } else if (v->kind == KIND_CONSTANT) {
            double (*R)[3] = m->rotation[i];
            for (int a = 0; a < 3; a++)
                out[a] = R[a][0] * u[0] + R[a][1] * u[1] + R[a][2] * u[2];
        } else {
            uint64_t n = 2 * (m->sample * N + (uint64_t)i);
            double c, s, phi = 2.0 * PI * rng_uniform(seed, n + 1);
            cap(v->angle, rng_uniform(seed, n), &c, &s);
            /* an orthonormal basis (a, b) of the plane normal to u */
            double ref[3] = {0.0, 0.0, 1.0}, a[3], b[3];
            if (!(fabs(u[2]) < 0.9))
                ref[0] = 1.0, ref[2] = 0.0;
            cross(u, ref, a);
            double an = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
            a[0] /= an, a[1] /= an, a[2] /= an;
            cross(u, a, b);
            for (int k = 0; k < 3; k++)
                out[k] = c * u[k] + s * cos(phi) * a[k] + s * sin(phi) * b[k];
        }
        /* the deviation, from the cross and dot products (accurate for small angles too) */
        double d[3];
        cross(u, out, d);
        v->angle_error[i] = atan2(sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]),
                                  u[0] * out[0] + u[1] * out[1] + u[2] * out[2]);
    }
    return FC_OK;
}

static fc_status do_step(fc_instance *x, double t, double h, fc_step_result *result)
{
    (void)t, (void)h, (void)result;
    SELF(x)->sample++;
    return FC_OK;
}

const fc_model FC_MODEL = {
    .identifier = LGD_IDENTIFIER,
    .token = LGD_TOKEN,
    .variables = LGD_VARIABLES,
    .n_variables = LGD_N_VARIABLES,
    .values_size = sizeof(leg_directions_values),
    .start_values = &LGD_START,
    .log_categories = LGD_LOG_CATEGORIES,
    .can_save_state = LGD_CAN_SAVE_STATE,
    .checks_own_steps = LGD_CHECKS_OWN_STEPS,
    .private_size = sizeof(measurement),
    .exit_initialization = exit_initialization,
    .update = update,
    .do_step = do_step,
};
