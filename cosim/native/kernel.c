/* The compiled engine of the co-simulation master (see cosim/native/__init__.py).
 *
 * It runs the same fixed-step exchange as cosim.master.execution (Gauss-Seidel
 * in three passes per master step, see cosim.master.system) for systems whose
 * every participant has a compiled form:
 *
 *   FMI2, FMI3   an FMU's own C functions (reals only), called through the
 *                pointers of the library FMPy loaded;
 *   MUJOCO       mj_step2/mj_step1 through libmujoco's pointers, outputs as a
 *                linear map of sensordata plus two derived values, controls as
 *                a linear map of the inputs (the plant states the maps);
 *   DIRECTIONS   normalise n 3-vectors, then rotate each (a fixed rotation, or
 *                an error drawn beforehand by Python);
 *   TABLE        a zero-order-hold table of rows against time.
 *
 * The plant's reference re-sync and the divergence monitor's test run here too,
 * as twins of their Python code. Python keeps the rest: building the maps,
 * drawing random numbers, the observers. The engine returns to Python at the
 * times Python asked for, and where the divergence test fails.
 *
 * No headers beyond the C library: MuJoCo's model and data are opaque pointers,
 * FMI types are spelled out (fmi2Real = double, fmi3Boolean = bool, value
 * references uint32). Compile without floating-point contraction, so the
 * scalar arithmetic matches Python's operation for operation.
 */
#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#ifdef _WIN32
#define EXPORT __declspec(dllexport)
#else
#define EXPORT __attribute__((visibility("default")))
#endif

enum { K_FMI2 = 1, K_FMI3 = 2, K_MUJOCO = 3, K_DIRECTIONS = 4, K_TABLE = 5 };
enum { OP_GET = 1, OP_GATHER = 2, OP_SET = 3, OP_STEP = 4 };
/* error codes (cosim.master.compiled names them) */
enum { E_OK = 0, E_SET = 1, E_GET = 2, E_STEP = 3, E_TERMINATE = 4, E_WARNING = 5, E_BAD_KIND = 6, E_LOG_FULL = 7, E_GET_INT = 8, E_CHECK = 9, E_REACH = 10 };

/* ------------------------------------------------------------------ FMUs */
typedef int (*fmi2_rw)(void *, const uint32_t *, size_t, double *);
typedef int (*fmi2_step)(void *, double, double, int);
typedef int (*fmi3_rw)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*fmi2_ri)(void *, const uint32_t *, size_t, int32_t *);
typedef int (*fmi3_ri)(void *, const uint32_t *, size_t, int32_t *, size_t);
typedef int (*fmi3_step)(void *, double, double, bool, bool *, bool *, bool *, double *);

typedef struct {
    int32_t fmi3, pad;
    void *instance;
    void *set_fn, *get_fn, *step_fn;
    const uint32_t *vr_in;
    int64_t n_in;
    const uint32_t *vr_out;
    int64_t n_out;
    double *out;          /* n_out, the FMU's output buffer */
    void *get_int_fn;     /* integer outputs follow the reals, as float64 */
    const uint32_t *vr_out_int;
    int64_t n_out_int;
    int32_t *out_int;
    bool flags[3];        /* fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn */
    double last_time;
    int64_t t_ns;
} fmu_t;

static int fmu_set(fmu_t *f, const double *in) {
    if (f->n_in == 0) return E_OK;
    int s = f->fmi3 ? ((fmi3_rw)f->set_fn)(f->instance, f->vr_in, (size_t)f->n_in, (double *)in, (size_t)f->n_in)
                    : ((fmi2_rw)f->set_fn)(f->instance, f->vr_in, (size_t)f->n_in, (double *)in);
    return s > 1 ? E_SET : E_OK;
}

static int fmu_get(fmu_t *f, double *out) {
    int s = 0;
    if (f->n_out)
        s = f->fmi3 ? ((fmi3_rw)f->get_fn)(f->instance, f->vr_out, (size_t)f->n_out, f->out, (size_t)f->n_out)
                    : ((fmi2_rw)f->get_fn)(f->instance, f->vr_out, (size_t)f->n_out, f->out);
    if (s > 1) return E_GET;
    memcpy(out, f->out, sizeof(double) * (size_t)f->n_out);
    if (f->n_out_int) {
        s = f->fmi3 ? ((fmi3_ri)f->get_int_fn)(f->instance, f->vr_out_int, (size_t)f->n_out_int, f->out_int, (size_t)f->n_out_int)
                    : ((fmi2_ri)f->get_int_fn)(f->instance, f->vr_out_int, (size_t)f->n_out_int, f->out_int);
        if (s > 1) return E_GET_INT;
        for (int64_t j = 0; j < f->n_out_int; j++) out[f->n_out + j] = (double)f->out_int[j];
    }
    return E_OK;
}

static int fmu_step(fmu_t *f, int64_t t_ns, int64_t dt_ns) {
    int s;
    if (f->fmi3) {
        s = ((fmi3_step)f->step_fn)(f->instance, (double)t_ns / 1e9, (double)dt_ns / 1e9, true,
                                    &f->flags[0], &f->flags[1], &f->flags[2], &f->last_time);
        if (s <= 1 && f->flags[1]) return E_TERMINATE;
    } else {
        s = ((fmi2_step)f->step_fn)(f->instance, (double)t_ns / 1e9, (double)dt_ns / 1e9, 1);
    }
    if (s > 1) return E_STEP;
    f->t_ns = t_ns + dt_ns;
    return E_OK;
}

/* --------------------------------------------------------------- MuJoCo */
typedef void (*mj_fn)(const void *m, void *d);

typedef struct {
    const void *m;
    void *d;
    mj_fn step1, step2;
    const double *sensordata;
    int64_t nsens;
    double *ctrl;
    int64_t nctrl;
    const double *in_map;      /* (nctrl, n_in): ctrl = in_map . inputs */
    int64_t n_in;
    /* the output map (n_rows, nsens) by rows, its nonzeros only (CSR, columns ascending):
     * rows 0..n_out-1 the outputs, then the gap triples */
    const int64_t *map_start;  /* n_rows + 1 */
    const int64_t *map_col;
    const double *map_val;
    int64_t n_rows, n_out;
    int64_t i_quat;            /* outputs[i_angle] = rotation angle of the quaternion at i_quat */
    int64_t i_angle;
    int64_t i_gap;             /* outputs[i_gap] = largest norm of the triples in rows n_out.. */
    int64_t n_gaps;
    double *work;              /* n_rows */
    const int32_t *warnings;   /* MuJoCo's warning counters */
    int64_t n_warnings, warning_stride;
    int64_t substeps, physics_step_ns;
    int32_t fresh, out_valid, keep, pad;
    double *last_out;          /* n_out */
    double *log_out;           /* (log_cap, n_out) */
    int64_t *log_t;
    uint8_t *log_done;
    int64_t log_n, log_cap;
    int64_t t_ns;
    /* the drives' reference re-sync, every resync_ns at set_inputs: the arithmetic of
     * cosim.plant.drive.ReferenceGenerator.resync, operation for operation */
    int64_t resync_ns, next_resync_ns;
    double *act;               /* mjData.act */
    int64_t act_adr[4];
    double *pi8;               /* the command projection (= in_map), rewritten at each re-sync */
    double legs[8];            /* cos, sin of each leg's azimuth */
    double q0[4];
    double dr, l1, l2, kk;     /* r_C - r_A, l1, l2, l1^2 - l2^2 */
    double ref_P[3], ref_act[4], ref_Jp[12];
} mujoco_t;

static int mujoco_resync(mujoco_t *p) {
    double d[4];
    for (int i = 0; i < 4; i++) d[i] = p->act[p->act_adr[i]] - p->ref_act[i];
    const double *px = p->ref_Jp, *py = p->ref_Jp + 4, *pz = p->ref_Jp + 8;
    double x0 = p->ref_P[0], y0 = p->ref_P[1], z = p->ref_P[2];
    x0 += px[0] * d[0] + px[1] * d[1] + px[2] * d[2] + px[3] * d[3];
    y0 += py[0] * d[0] + py[1] * d[1] + py[2] * d[2] + py[3] * d[3];
    z += pz[0] * d[0] + pz[1] * d[1] + pz[2] * d[2] + pz[3] * d[3];
    p->ref_P[0] = x0; p->ref_P[1] = y0; p->ref_P[2] = z;
    const double l1 = p->l1, l2 = p->l2, dr = p->dr, k = p->kk;
    double act[4], J[4][3];
    const double zz = z * z;
    const double beta = -2.0 * l1 * z;
    for (int i = 0; i < 4; i++) {
        const double ce = p->legs[2 * i], se = p->legs[2 * i + 1];
        double x = x0 * ce + y0 * se + dr;
        double y = y0 * ce - x0 * se;
        double alpha = -2.0 * l1 * x;
        double gamma = x * x + y * y + zz + k;
        double r2 = alpha * alpha + beta * beta;
        double disc = r2 - gamma * gamma;
        if (!(disc >= 0.0)) return E_REACH;
        double root = sqrt(disc);
        if (beta < 0.0) root = -root;
        double cq = (beta * root - gamma * alpha) / r2;
        double sq = (-gamma * beta - alpha * root) / r2;
        act[i] = atan2(sq, cq) - p->q0[i];
        double ux = (x - l1 * cq) / l2;
        double uz = (z - l1 * sq) / l2;
        double dinv = 1.0 / (l1 * (uz * cq - ux * sq));
        double jx = ux * dinv, jy = y / l2 * dinv;
        J[i][0] = jx * ce - jy * se;
        J[i][1] = jx * se + jy * ce;
        J[i][2] = uz * dinv;
    }
    double a = 0.0, b = 0.0, c = 0.0, dd = 0.0, e = 0.0, f = 0.0;
    for (int i = 0; i < 4; i++) {
        double jx = J[i][0], jy = J[i][1], jz = J[i][2];
        a += jx * jx; b += jx * jy; c += jx * jz; dd += jy * jy; e += jy * jz; f += jz * jz;
    }
    double c00 = dd * f - e * e, c01 = c * e - b * f, c02 = b * e - c * dd;
    double c11 = a * f - c * c, c12 = b * c - a * e, c22 = a * dd - b * b;
    double det = a * c00 + b * c01 + c * c02;
    double *Jp = p->ref_Jp;
    for (int i = 0; i < 4; i++) {
        double jx = J[i][0], jy = J[i][1], jz = J[i][2];
        Jp[i] = (c00 * jx + c01 * jy + c02 * jz) / det;
        Jp[4 + i] = (c01 * jx + c11 * jy + c12 * jz) / det;
        Jp[8 + i] = (c02 * jx + c12 * jy + c22 * jz) / det;
    }
    for (int i = 0; i < 4; i++) {
        double jx = J[i][0], jy = J[i][1], jz = J[i][2];
        for (int col = 0; col < 4; col++) {
            double v = jx * Jp[col] + jy * Jp[4 + col] + jz * Jp[8 + col];
            p->pi8[4 * i + col] = v;          /* integral paths */
            p->pi8[16 + 4 * i + col] = v;     /* velocity paths */
        }
        p->act[p->act_adr[i]] = act[i];
        p->ref_act[i] = act[i];
    }
    p->next_resync_ns = p->t_ns + p->resync_ns;
    return E_OK;
}

static void mujoco_decode(mujoco_t *p, double *out) {
    const double *s = p->sensordata;
    double *b = p->work;
    for (int64_t r = 0; r < p->n_rows; r++) {
        double acc = 0.0;
        for (int64_t j = p->map_start[r]; j < p->map_start[r + 1]; j++) acc += p->map_val[j] * s[p->map_col[j]];
        b[r] = acc;
    }
    if (p->i_angle >= 0) {
        double w = b[p->i_quat], x = b[p->i_quat + 1], y = b[p->i_quat + 2], z = b[p->i_quat + 3];
        b[p->i_angle] = 2.0 * atan2(sqrt(x * x + y * y + z * z), fabs(w));
    }
    if (p->i_gap >= 0 && p->n_gaps > 0) {
        /* as Python's max(): the first value unless a later one is larger (a NaN only if first) */
        const double *v0 = b + p->n_out;
        double worst = v0[0] * v0[0] + v0[1] * v0[1] + v0[2] * v0[2];
        for (int64_t g = 1; g < p->n_gaps; g++) {
            const double *v = b + p->n_out + 3 * g;
            double n2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
            if (n2 > worst) worst = n2;
        }
        b[p->i_gap] = sqrt(worst);
    }
    memcpy(out, b, sizeof(double) * (size_t)p->n_out);
}

static int mujoco_warned(const mujoco_t *p) {
    for (int64_t i = 0; i < p->n_warnings; i++)
        if (p->warnings[i * p->warning_stride] != 0) return 1;
    return 0;
}

static int mujoco_get(mujoco_t *p, double *out) {
    if (!p->fresh) { p->step1(p->m, p->d); p->fresh = 1; }
    if (!p->out_valid) {
        mujoco_decode(p, p->last_out);
        p->out_valid = 1;
        if (p->keep && p->log_n && !p->log_done[p->log_n - 1]) {
            memcpy(p->log_out + (p->log_n - 1) * p->n_out, p->last_out, sizeof(double) * (size_t)p->n_out);
            p->log_done[p->log_n - 1] = 1;
        }
    }
    memcpy(out, p->last_out, sizeof(double) * (size_t)p->n_out);
    return E_OK;
}

static int mujoco_set(mujoco_t *p, const double *in) {
    if (p->t_ns >= p->next_resync_ns) {
        int rc = mujoco_resync(p);
        if (rc != E_OK) return rc;
    }
    for (int64_t r = 0; r < p->nctrl; r++) {
        const double *row = p->in_map + r * p->n_in;
        double acc = 0.0;
        for (int64_t c = 0; c < p->n_in; c++) acc += row[c] * in[c];
        p->ctrl[r] = acc;
    }
    return E_OK;
}

static int mujoco_step(mujoco_t *p, int64_t t_ns, int64_t dt_ns) {
    (void)dt_ns;   /* the master checked it against substeps x physics step when building */
    if (!p->fresh) p->step1(p->m, p->d);
    for (int64_t k = 1; k <= p->substeps; k++) {
        p->step2(p->m, p->d);
        p->step1(p->m, p->d);
        if (p->keep) {
            int64_t n = p->log_n;   /* Python grew the log for the whole segment */
            if (n >= p->log_cap) return E_LOG_FULL;
            mujoco_decode(p, p->log_out + n * p->n_out);
            p->log_t[n] = t_ns + k * p->physics_step_ns;
            p->log_done[n] = 1;
            p->log_n = n + 1;
        }
    }
    p->fresh = 1;
    p->out_valid = 0;
    p->t_ns = t_ns + p->substeps * p->physics_step_ns;
    if (p->keep) {   /* the last row is this state: the next get_outputs returns it as decoded */
        memcpy(p->last_out, p->log_out + (p->log_n - 1) * p->n_out, sizeof(double) * (size_t)p->n_out);
        p->out_valid = 1;
    }
    return mujoco_warned(p) ? E_WARNING : E_OK;
}

/* ----------------------------------------------------------- directions */
typedef struct {
    int64_t n;
    int32_t kind, pad;         /* 0 none, 1 constant rotation, 2 white error */
    const double *rot;         /* (n, 3, 3) */
    const double *white;       /* (cap, n, 3): cos, sin cos az, sin sin az per direction */
    int64_t k, base, cap;      /* next sample, sample index of white row 0, rows held */
    double *out;               /* (n, 3) */
} directions_t;

static int directions_set(directions_t *p, const double *in) {
    double *o = p->out;
    for (int64_t i = 0; i < p->n; i++) {
        double x = in[3 * i], y = in[3 * i + 1], z = in[3 * i + 2];
        if (p->kind == 0) {
            double r = 1.0 / sqrt(x * x + y * y + z * z);
            o[3 * i] = x * r; o[3 * i + 1] = y * r; o[3 * i + 2] = z * r;
            continue;
        }
        double norm = sqrt(x * x + y * y + z * z);
        double u[3] = {x / norm, y / norm, z / norm};
        if (p->kind == 1) {
            const double *R = p->rot + 9 * i;
            for (int a = 0; a < 3; a++) o[3 * i + a] = R[3 * a] * u[0] + R[3 * a + 1] * u[1] + R[3 * a + 2] * u[2];
            continue;
        }
        int64_t row = p->k - p->base;
        if (row < 0 || row >= p->cap) return E_SET;   /* Python keeps it ahead; never expected */
        const double *w = p->white + (row * p->n + i) * 3;
        double ref[3] = {0.0, 0.0, 1.0};
        if (!(fabs(u[2]) < 0.9)) { ref[0] = 1.0; ref[2] = 0.0; }
        double a[3] = {u[1] * ref[2] - u[2] * ref[1], u[2] * ref[0] - u[0] * ref[2], u[0] * ref[1] - u[1] * ref[0]};
        double an = sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
        a[0] /= an; a[1] /= an; a[2] /= an;
        double b[3] = {u[1] * a[2] - u[2] * a[1], u[2] * a[0] - u[0] * a[2], u[0] * a[1] - u[1] * a[0]};
        for (int c = 0; c < 3; c++) o[3 * i + c] = w[0] * u[c] + w[1] * a[c] + w[2] * b[c];
    }
    if (p->kind == 2) p->k += 1;
    return E_OK;
}

/* ---------------------------------------------------------------- table */
typedef struct {
    const int64_t *times;
    const double *values;      /* (n_rows, n_out) */
    int64_t n_rows, n_out, row, t_ns;
} table_t;

static int table_get(table_t *p, double *out) {
    while (p->row + 1 < p->n_rows && p->times[p->row + 1] <= p->t_ns) p->row++;
    memcpy(out, p->values + p->row * p->n_out, sizeof(double) * (size_t)p->n_out);
    return E_OK;
}

/* --------------------------------------------------------------- engine */
typedef struct {
    int32_t kind, pad;
    void *state;
    double *in;                /* the participant's input buffer (unconnected inputs keep their values) */
} part_t;

typedef struct {
    int32_t code, part;
    int64_t a, b;              /* GET: offset, count; GATHER: first pair, pair count; STEP: dt_ns */
} op_t;

typedef struct {
    part_t *parts;
    int64_t n_parts;
    const op_t *ops;
    const int64_t *sections;   /* per phase 4 offsets into ops: passes 1-2, pass 3, steps, end */
    int64_t hyperperiod;
    int64_t master_step_ns;
    double *outputs;
    int64_t n_outputs;
    const int64_t *pairs;      /* (destination in the input buffer, source in outputs) */
    int32_t err_code, err_part;
    int64_t err_k;
    /* a divergence check every check_stride steps (0: none), after pass 3: every output finite,
     * outputs[check_index[j]] within [check_low[j], check_high[j]]; a failure ends the segment
     * with E_CHECK so Python's monitor can word it */
    int64_t check_stride;
    const int64_t *check_index;
    int64_t n_check;
    const double *check_low, *check_high;
} engine_t;

static int check_bad(const engine_t *e) {
    for (int64_t i = 0; i < e->n_outputs; i++)
        if (!isfinite(e->outputs[i])) return 1;
    for (int64_t j = 0; j < e->n_check; j++) {
        double v = e->outputs[e->check_index[j]];
        if (v < e->check_low[j] || v > e->check_high[j]) return 1;
    }
    return 0;
}

static int part_get(part_t *p, double *out) {
    switch (p->kind) {
    case K_FMI2: case K_FMI3: return fmu_get((fmu_t *)p->state, out);
    case K_MUJOCO: return mujoco_get((mujoco_t *)p->state, out);
    case K_DIRECTIONS: {
        directions_t *d = (directions_t *)p->state;
        memcpy(out, d->out, sizeof(double) * (size_t)(3 * d->n));
        return E_OK;
    }
    case K_TABLE: return table_get((table_t *)p->state, out);
    }
    return E_BAD_KIND;
}

static int part_set(part_t *p) {
    switch (p->kind) {
    case K_FMI2: case K_FMI3: return fmu_set((fmu_t *)p->state, p->in);
    case K_MUJOCO: return mujoco_set((mujoco_t *)p->state, p->in);
    case K_DIRECTIONS: return directions_set((directions_t *)p->state, p->in);
    case K_TABLE: return E_OK;
    }
    return E_BAD_KIND;
}

static int part_step(part_t *p, int64_t t_ns, int64_t dt_ns) {
    switch (p->kind) {
    case K_FMI2: case K_FMI3: return fmu_step((fmu_t *)p->state, t_ns, dt_ns);
    case K_MUJOCO: return mujoco_step((mujoco_t *)p->state, t_ns, dt_ns);
    case K_DIRECTIONS: return E_OK;
    case K_TABLE: ((table_t *)p->state)->t_ns = t_ns + dt_ns; return E_OK;
    }
    return E_BAD_KIND;
}

/* run ops [from, to) at master step k; 0 or an error code (recorded in the engine) */
static int run_ops(engine_t *e, int64_t from, int64_t to, int64_t k) {
    int64_t t_ns = k * e->master_step_ns;
    for (int64_t i = from; i < to; i++) {
        const op_t *op = &e->ops[i];
        part_t *p = &e->parts[op->part];
        int rc = E_OK;
        switch (op->code) {
        case OP_GET: rc = part_get(p, e->outputs + op->a); break;
        case OP_GATHER: {
            const int64_t *pr = e->pairs + 2 * op->a;
            for (int64_t j = 0; j < op->b; j++) p->in[pr[2 * j]] = e->outputs[pr[2 * j + 1]];
            break;
        }
        case OP_SET: rc = part_set(p); break;
        case OP_STEP: rc = part_step(p, t_ns, op->a); break;
        default: rc = E_BAD_KIND;
        }
        if (rc != E_OK) {
            e->err_code = rc;
            e->err_part = op->part;
            e->err_k = k;
            return rc;
        }
    }
    return E_OK;
}

/* Passes 1-2 of the exchange at master step k (outputs, feedthrough). */
EXPORT int cosim_exchange(engine_t *e, int64_t k) {
    const int64_t *s = e->sections + 4 * (k % e->hyperperiod);
    return run_ops(e, s[0], s[1], k);
}

/* Pass 3 of the exchange at master step k (inputs of the participants without feedthrough). */
EXPORT int cosim_inputs(engine_t *e, int64_t k) {
    const int64_t *s = e->sections + 4 * (k % e->hyperperiod);
    return run_ops(e, s[1], s[2], k);
}

/* From the state "exchange at k0 complete" (passes 1-3), n master steps: the steps at k, then the
 * exchange at k + 1, whose outputs are copied to a row of rows (n - 1, n_outputs) once its pass 3
 * has run, as the Python loop shows them to observers. The last exchange, at k0 + n, stops after
 * passes 1-2: Python has work before its pass 3 (cosim_inputs). Returns n; or, with E_CHECK in
 * the engine, m < n: a segment of m steps, its last exchange failed the divergence test; or on
 * an error the number of rows written (the error in the engine). */
EXPORT int64_t cosim_run(engine_t *e, int64_t k0, int64_t n, double *rows) {
    for (int64_t j = 0; j < n; j++) {
        int64_t k = k0 + j;
        const int64_t *s = e->sections + 4 * (k % e->hyperperiod);
        if (run_ops(e, s[2], s[3], k) != E_OK) return j;
        const int64_t *s1 = e->sections + 4 * ((k + 1) % e->hyperperiod);
        if (run_ops(e, s1[0], s1[1], k + 1) != E_OK) return j;
        if (j == n - 1) break;
        /* the divergence test sees the outputs of passes 1-2 (pass 3 changes none); where it
         * fails the segment ends here, like any other, so Python runs pass 3 and the observers */
        if (e->check_stride && (k + 1) % e->check_stride == 0 && check_bad(e)) {
            e->err_code = E_CHECK;
            e->err_part = -1;
            e->err_k = k + 1;
            return j + 1;
        }
        if (run_ops(e, s1[1], s1[2], k + 1) != E_OK) return j;
        memcpy(rows + j * e->n_outputs, e->outputs, sizeof(double) * (size_t)e->n_outputs);
    }
    return n;
}

/* Sizes of the structures (by kind; -1 engine, -2 participant, -3 op), so Python can check its mirror. */
EXPORT int64_t cosim_sizeof(int32_t which) {
    switch (which) {
    case -1: return (int64_t)sizeof(engine_t);
    case -2: return (int64_t)sizeof(part_t);
    case -3: return (int64_t)sizeof(op_t);
    case K_FMI2: return (int64_t)sizeof(fmu_t);
    case K_MUJOCO: return (int64_t)sizeof(mujoco_t);
    case K_DIRECTIONS: return (int64_t)sizeof(directions_t);
    case K_TABLE: return (int64_t)sizeof(table_t);
    }
    return -1;
}
