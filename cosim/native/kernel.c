/* The compiled engine of the co-simulation master (see cosim/native/__init__.py).
 *
 * It runs the same fixed-step exchange as cosim.master.execution (Gauss-Seidel
 * in three passes per master step, see cosim.master.system) for systems whose
 * every participant has a compiled form:
 *
 *   FMI2, FMI3   an FMU's own C functions (every numeric type and Boolean, one
 *                call per type), called through the pointers of the library FMPy
 *                loaded;
 *   TABLE        a zero-order-hold table of rows against time.
 *
 * It knows nothing of what the FMUs model. The engine returns to Python at the
 * times Python asked for (observers called live, progress) and after at most a
 * segment of steps.
 *
 * No headers beyond the C library: FMI types are spelled out (fmi2Real = double,
 * fmi3Boolean = bool, value references uint32).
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

enum { K_FMI2 = 1, K_FMI3 = 2, K_TABLE = 5 };
enum { OP_GET = 1, OP_GATHER = 2, OP_SET = 3, OP_STEP = 4, OP_CONVERT = 5 };
/* error codes (cosim.master.compiled names them) */
enum { E_OK = 0, E_SET = 1, E_GET = 2, E_STEP = 3, E_TERMINATE = 4, E_BAD_KIND = 6, E_DISCARD = 9, E_EARLY = 10,
       E_CONVERT = 11 };

/* ------------------------------------------------------------------ FMUs */
/* The C type of a group's values as its FMI call takes them. Slots are 8 bytes: a double for
 * the floats, an int64_t for the integers, Booleans (0 or 1) and Enumerations, the bits of a
 * uint64_t for UInt64 (cosim/master/types.py). */
enum { EL_F64, EL_F32, EL_I8, EL_U8, EL_I16, EL_U16, EL_I32, EL_U32, EL_I64, EL_U64, EL_BOOL8, EL_BOOL32 };

typedef int (*fmi2_rw)(void *, const uint32_t *, size_t, void *);
typedef int (*fmi3_rw)(void *, const uint32_t *, size_t, void *, size_t);
typedef int (*fmi2_step)(void *, double, double, int);
typedef int (*fmi2_bool_status)(void *, int, int *);
typedef int (*fmi3_step)(void *, double, double, bool, bool *, bool *, bool *, double *);

/* the variables of one causality and one type: one FMI call */
typedef struct {
    int32_t element, pad;
    void *fn;                 /* fmi2/3Get... or Set... */
    const uint32_t *vr;
    int64_t nvr, nvalues;     /* variables, and their values (arrays have several) */
    void *buf;                /* nvalues of the element type; NULL: the slots themselves (8-byte elements) */
    int64_t slot;             /* first slot among the participant's inputs or outputs */
} group_t;

typedef struct {
    int32_t fmi3, pad;
    void *instance;
    void *step_fn;
    void *status_fn;          /* FMI 2: fmi2GetBooleanStatus, to tell a terminate request from a refusal */
    const group_t *inputs;
    int64_t n_inputs;
    const group_t *outputs;
    int64_t n_outputs;
    bool flags[3];            /* fmi3DoStep: eventHandlingNeeded, terminateSimulation, earlyReturn */
    double last_time;
    int64_t max_early;        /* early returns in a row before giving up */
    int64_t early_returns;    /* completed early returns (Python reads and resets it) */
    int64_t err_group;        /* the group whose call failed */
    int64_t t_ns;
} fmu_t;

static int fmu_call(const fmu_t *f, const group_t *g, void *values) {
    return f->fmi3 ? ((fmi3_rw)g->fn)(f->instance, g->vr, (size_t)g->nvr, values, (size_t)g->nvalues)
                   : ((fmi2_rw)g->fn)(f->instance, g->vr, (size_t)g->nvr, values);
}

/* slots -> a group's buffer (only values that fit reach a slot of a type: no check here) */
static void narrow(const group_t *g, const double *slots) {
    const int64_t *si = (const int64_t *)slots;
    int64_t n = g->nvalues;
    switch (g->element) {
    case EL_F32: for (int64_t j = 0; j < n; j++) ((float *)g->buf)[j] = (float)slots[j]; break;
    case EL_I8: for (int64_t j = 0; j < n; j++) ((int8_t *)g->buf)[j] = (int8_t)si[j]; break;
    case EL_U8: for (int64_t j = 0; j < n; j++) ((uint8_t *)g->buf)[j] = (uint8_t)si[j]; break;
    case EL_I16: for (int64_t j = 0; j < n; j++) ((int16_t *)g->buf)[j] = (int16_t)si[j]; break;
    case EL_U16: for (int64_t j = 0; j < n; j++) ((uint16_t *)g->buf)[j] = (uint16_t)si[j]; break;
    case EL_I32: for (int64_t j = 0; j < n; j++) ((int32_t *)g->buf)[j] = (int32_t)si[j]; break;
    case EL_U32: for (int64_t j = 0; j < n; j++) ((uint32_t *)g->buf)[j] = (uint32_t)si[j]; break;
    case EL_BOOL8: for (int64_t j = 0; j < n; j++) ((bool *)g->buf)[j] = si[j] != 0; break;
    case EL_BOOL32: for (int64_t j = 0; j < n; j++) ((int32_t *)g->buf)[j] = si[j] != 0; break;
    }
}

/* a group's buffer -> slots */
static void widen(const group_t *g, double *slots) {
    int64_t *si = (int64_t *)slots;
    int64_t n = g->nvalues;
    switch (g->element) {
    case EL_F32: for (int64_t j = 0; j < n; j++) slots[j] = (double)((const float *)g->buf)[j]; break;
    case EL_I8: for (int64_t j = 0; j < n; j++) si[j] = ((const int8_t *)g->buf)[j]; break;
    case EL_U8: for (int64_t j = 0; j < n; j++) si[j] = ((const uint8_t *)g->buf)[j]; break;
    case EL_I16: for (int64_t j = 0; j < n; j++) si[j] = ((const int16_t *)g->buf)[j]; break;
    case EL_U16: for (int64_t j = 0; j < n; j++) si[j] = ((const uint16_t *)g->buf)[j]; break;
    case EL_I32: for (int64_t j = 0; j < n; j++) si[j] = ((const int32_t *)g->buf)[j]; break;
    case EL_U32: for (int64_t j = 0; j < n; j++) si[j] = ((const uint32_t *)g->buf)[j]; break;
    case EL_BOOL8: for (int64_t j = 0; j < n; j++) si[j] = ((const bool *)g->buf)[j] ? 1 : 0; break;
    case EL_BOOL32: for (int64_t j = 0; j < n; j++) si[j] = ((const int32_t *)g->buf)[j] != 0; break;
    }
}

static int fmu_set(fmu_t *f, const double *in) {
    for (int64_t k = 0; k < f->n_inputs; k++) {
        const group_t *g = &f->inputs[k];
        if (g->buf) narrow(g, in + g->slot);
        if (fmu_call(f, g, g->buf ? g->buf : (void *)(in + g->slot)) > 1) {
            f->err_group = k;
            return E_SET;
        }
    }
    return E_OK;
}

static int fmu_get(fmu_t *f, double *out) {
    for (int64_t k = 0; k < f->n_outputs; k++) {
        const group_t *g = &f->outputs[k];
        if (fmu_call(f, g, g->buf ? g->buf : (void *)(out + g->slot)) > 1) {
            f->err_group = k;
            return E_GET;
        }
        if (g->buf) widen(g, out + g->slot);
    }
    return E_OK;
}

/* A step on the master's grid. FMI 3: a step that returns early is completed from where it
 * stopped; FMI 2: fmi2Discard is a terminate request if fmi2Terminated (3) says so. */
static int fmu_step(fmu_t *f, int64_t t_ns, int64_t dt_ns) {
    int s;
    if (f->fmi3) {
        double t_end = (double)(t_ns + dt_ns) / 1e9;
        s = ((fmi3_step)f->step_fn)(f->instance, (double)t_ns / 1e9, (double)dt_ns / 1e9, true,
                                    &f->flags[0], &f->flags[1], &f->flags[2], &f->last_time);
        int64_t tries = 0;
        while (s <= 1 && f->flags[2] && !f->flags[1] && f->last_time < t_end) {
            if (++tries > f->max_early) return E_EARLY;
            f->early_returns++;
            double from = f->last_time;
            s = ((fmi3_step)f->step_fn)(f->instance, from, t_end - from, true,
                                        &f->flags[0], &f->flags[1], &f->flags[2], &f->last_time);
        }
        if (s <= 1 && f->flags[1]) {
            f->t_ns = t_ns + dt_ns;
            return E_TERMINATE;
        }
        if (s == 2) return E_DISCARD;
    } else {
        s = ((fmi2_step)f->step_fn)(f->instance, (double)t_ns / 1e9, (double)dt_ns / 1e9, 1);
        if (s == 2) {
            int terminated = 0;
            if (((fmi2_bool_status)f->status_fn)(f->instance, 3, &terminated) <= 1 && terminated) {
                f->t_ns = t_ns + dt_ns;
                return E_TERMINATE;
            }
            return E_DISCARD;
        }
    }
    if (s > 1) return E_STEP;
    f->t_ns = t_ns + dt_ns;
    return E_OK;
}

/* One converted value (cosim/master/types.py convert: the same rules). code = source kind * 16 +
 * target type (fmucore.h's fc_type order); kinds 0 float64, 1 int64, 2 uint64. */
enum { T_F64 = 0, T_F32 = 1, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64, T_BOOL, T_ENUM = 13 };

static int convert(int64_t code, const double *src, double *dst) {
    int kind = (int)(code / 16), target = (int)(code % 16);
    double x;
    int64_t i = 0;
    uint64_t u = 0;
    bool is_float = kind == 0;
    if (kind == 0) x = *src;
    else if (kind == 1) { memcpy(&i, src, 8); x = (double)i; }
    else { memcpy(&u, src, 8); x = (double)u; }
    if (target == T_BOOL) {
        if (is_float && isnan(x)) return E_CONVERT;
        int64_t b = is_float ? (x != 0.0) : (kind == 1 ? i != 0 : u != 0);
        memcpy(dst, &b, 8);
        return E_OK;
    }
    if (target == T_F64) { *dst = x; return E_OK; }
    if (target == T_F32) {
        float y = (float)x;
        if (isinf(y) && !isinf(x)) return E_CONVERT;
        *dst = (double)y;
        return E_OK;
    }
    /* integer targets: the value as an int64 (kind 1) or, from 2^63 up, a uint64 (kind 2), checked
     * against the range */
    if (is_float) {
        if (!isfinite(x)) return E_CONVERT;
        double r = nearbyint(x);              /* ties to even in the default rounding mode */
        if (r < -9223372036854775808.0 || r >= 18446744073709551616.0) return E_CONVERT;
        if (r >= 9223372036854775808.0) { u = (uint64_t)r; kind = 2; }
        else { i = (int64_t)r; kind = 1; }
    }
    if (kind == 2 && u > (uint64_t)INT64_MAX) {       /* only UInt64 holds it */
        if (target != T_U64) return E_CONVERT;
        memcpy(dst, &u, 8);
        return E_OK;
    }
    if (kind == 2) i = (int64_t)u;
    int64_t lo, hi;
    switch (target) {
    case T_I8: lo = INT8_MIN; hi = INT8_MAX; break;
    case T_U8: lo = 0; hi = UINT8_MAX; break;
    case T_I16: lo = INT16_MIN; hi = INT16_MAX; break;
    case T_U16: lo = 0; hi = UINT16_MAX; break;
    case T_I32: lo = INT32_MIN; hi = INT32_MAX; break;
    case T_U32: lo = 0; hi = UINT32_MAX; break;
    case T_I64: case T_ENUM: lo = INT64_MIN; hi = INT64_MAX; break;
    case T_U64: lo = 0; hi = INT64_MAX; break;     /* values above INT64_MAX were taken above */
    default: return E_CONVERT;
    }
    if (i < lo || i > hi) return E_CONVERT;
    memcpy(dst, &i, 8);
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
    int64_t a, b;              /* GET: offset, count; GATHER: first pair, pair count; CONVERT: first
                                  triple, triple count; STEP: dt_ns */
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
    const int64_t *pairs;      /* (destination in the input buffer, source in outputs): 8-byte copies */
    const int64_t *convs;      /* (destination, source, conversion code): converted values */
    int32_t err_code, err_part;
    int64_t err_k;
    int64_t err_conv;          /* the triple whose conversion failed */
    int32_t terminated, term_part;   /* a participant asked to end the simulation (the first to ask) */
} engine_t;

static int part_get(part_t *p, double *out) {
    switch (p->kind) {
    case K_FMI2: case K_FMI3: return fmu_get((fmu_t *)p->state, out);
    case K_TABLE: return table_get((table_t *)p->state, out);
    }
    return E_BAD_KIND;
}

static int part_set(part_t *p) {
    switch (p->kind) {
    case K_FMI2: case K_FMI3: return fmu_set((fmu_t *)p->state, p->in);
    case K_TABLE: return E_OK;
    }
    return E_BAD_KIND;
}

static int part_step(part_t *p, int64_t t_ns, int64_t dt_ns) {
    switch (p->kind) {
    case K_FMI2: case K_FMI3: return fmu_step((fmu_t *)p->state, t_ns, dt_ns);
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
            /* bit copies: a slot holds a double or the bits of an integer alike */
            const int64_t *pr = e->pairs + 2 * op->a;
            uint64_t *in = (uint64_t *)p->in;
            const uint64_t *outputs = (const uint64_t *)e->outputs;
            for (int64_t j = 0; j < op->b; j++) in[pr[2 * j]] = outputs[pr[2 * j + 1]];
            break;
        }
        case OP_CONVERT: {
            const int64_t *tr = e->convs + 3 * op->a;
            for (int64_t j = 0; j < op->b && rc == E_OK; j++) {
                rc = convert(tr[3 * j + 2], e->outputs + tr[3 * j + 1], p->in + tr[3 * j]);
                if (rc != E_OK) e->err_conv = op->a + j;
            }
            break;
        }
        case OP_SET: rc = part_set(p); break;
        case OP_STEP:
            rc = part_step(p, t_ns, op->a);
            if (rc == E_TERMINATE) {
                /* the end of the run, not a failure: the other participants finish this step */
                if (!e->terminated) {
                    e->terminated = 1;
                    e->term_part = op->part;
                }
                rc = E_OK;
            }
            break;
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
 * passes 1-2: Python has work before its pass 3 (cosim_inputs). Returns n, or on an error the
 * number of rows written (the error in the engine). A participant that asks to end the
 * simulation in the steps at k ends the segment there, as if n had been j + 1: the exchange at
 * k + 1 is the run's last, after its passes 1-2 (e->terminated says so). */
EXPORT int64_t cosim_run(engine_t *e, int64_t k0, int64_t n, double *rows) {
    for (int64_t j = 0; j < n; j++) {
        int64_t k = k0 + j;
        const int64_t *s = e->sections + 4 * (k % e->hyperperiod);
        if (run_ops(e, s[2], s[3], k) != E_OK) return j;
        const int64_t *s1 = e->sections + 4 * ((k + 1) % e->hyperperiod);
        if (run_ops(e, s1[0], s1[1], k + 1) != E_OK) return j;
        if (e->terminated) return j + 1;
        if (j == n - 1) break;
        if (run_ops(e, s1[1], s1[2], k + 1) != E_OK) return j;
        memcpy(rows + j * e->n_outputs, e->outputs, sizeof(double) * (size_t)e->n_outputs);
    }
    return n;
}

/* Sizes of the structures (by kind; -1 engine, -2 participant, -3 op, -4 group), so Python can check its mirror. */
EXPORT int64_t cosim_sizeof(int32_t which) {
    switch (which) {
    case -1: return (int64_t)sizeof(engine_t);
    case -2: return (int64_t)sizeof(part_t);
    case -3: return (int64_t)sizeof(op_t);
    case K_FMI2: return (int64_t)sizeof(fmu_t);
    case K_TABLE: return (int64_t)sizeof(table_t);
    case -4: return (int64_t)sizeof(group_t);
    }
    return -1;
}
