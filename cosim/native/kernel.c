/* The compiled engine of the co-simulation master (see cosim/native/__init__.py).
 *
 * It runs the same fixed-step exchange as cosim.master.execution (Gauss-Seidel
 * in three passes per master step, see cosim.master.system) for systems whose
 * every participant has a compiled form:
 *
 *   FMI2, FMI3   an FMU's own C functions (Float64 inputs, Float64 and Int32
 *                outputs), called through the pointers of the library FMPy loaded;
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
enum { OP_GET = 1, OP_GATHER = 2, OP_SET = 3, OP_STEP = 4 };
/* error codes (cosim.master.compiled names them) */
enum { E_OK = 0, E_SET = 1, E_GET = 2, E_STEP = 3, E_TERMINATE = 4, E_BAD_KIND = 6, E_GET_INT = 8 };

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
 * passes 1-2: Python has work before its pass 3 (cosim_inputs). Returns n, or on an error the
 * number of rows written (the error in the engine). */
EXPORT int64_t cosim_run(engine_t *e, int64_t k0, int64_t n, double *rows) {
    for (int64_t j = 0; j < n; j++) {
        int64_t k = k0 + j;
        const int64_t *s = e->sections + 4 * (k % e->hyperperiod);
        if (run_ops(e, s[2], s[3], k) != E_OK) return j;
        const int64_t *s1 = e->sections + 4 * ((k + 1) % e->hyperperiod);
        if (run_ops(e, s1[0], s1[1], k + 1) != E_OK) return j;
        if (j == n - 1) break;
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
    case K_TABLE: return (int64_t)sizeof(table_t);
    }
    return -1;
}
