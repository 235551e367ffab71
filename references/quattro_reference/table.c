/* table.c: the desired trajectory of a run, played from a table, as an fmucore model.
 *
 * The project plans the reference before a run (cosim.simulation.reference_table: the desired
 * leg directions u_d from the inverse kinematics of the desired position P_d, a step or a straight
 * line) and hands it to the master as a table. Another tool has no such table, so an SSP export
 * ships it in this FMU: resources/reference.txt holds the rows (cosim.models.reference writes it),
 * and the outputs are the row whose time is the last one at or before the FMU's time, held until
 * the next (zero-order hold), exactly as the project's own table participant plays it.
 *
 * The file: lines starting with '#' are comments; every other line is a time in integer
 * nanoseconds followed by the 15 outputs in value-reference order (u_d[1,1] .. u_d[4,3],
 * P_d[1] .. P_d[3]), separated by blanks. Times start at 0 and increase. Times are compared in
 * whole nanoseconds (the FMU's time rounded), so a row at k T is reached at the k-th step of T
 * whatever rounding the importer's time carries.
 *
 * No inputs: outputs depend on time only, and are brought up to date when they are read.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmucore.h"
#include "quattro_reference_variables.h"

#define N_OUT (QRF_N_U_D + QRF_N_P_D)
#define FILE_NAME "reference.txt"

typedef struct {
    size_t n_rows;
    long long *t_ns;       /* n_rows times */
    double *rows;          /* n_rows x N_OUT values */
} table;

#define VALUES(x) ((quattro_reference_values *)(x)->values)
#define SELF(x) ((table *)(x)->model)

static fc_status read_table(fc_instance *x)
{
    const char *fn = x->fn;   /* fmiInstantiate or fmiReset */
    table *tb = SELF(x);
    if (!x->resources[0]) {
        fc_error(x, fn, "no resource location given: the FMU needs resources/" FILE_NAME);
        return FC_ERROR;
    }
    char path[sizeof x->resources + 32];
    snprintf(path, sizeof path, "%s%s", x->resources, FILE_NAME);
    FILE *f = fopen(path, "r");
    if (!f) {
        fc_error(x, fn, "cannot open %s: %s", path, strerror(errno));
        return FC_ERROR;
    }
    size_t capacity = 0;
    char line[8192];
    unsigned long number = 0;
    fc_status rc = FC_OK;
    while (fgets(line, sizeof line, f)) {
        number++;
        char *p = line;
        while (*p == ' ' || *p == '\t')
            p++;
        if (*p == '#' || *p == '\n' || *p == '\r' || *p == '\0')
            continue;
        if (!strchr(line, '\n') && !feof(f)) {
            fc_error(x, fn, "%s line %lu is longer than %zu characters", FILE_NAME, number, sizeof line - 1);
            rc = FC_ERROR;
            break;
        }
        if (tb->n_rows == capacity) {
            capacity = capacity ? 2 * capacity : 1024;
            long long *t = realloc(tb->t_ns, capacity * sizeof *t);
            double *r = t ? realloc(tb->rows, capacity * N_OUT * sizeof *r) : NULL;
            if (t)
                tb->t_ns = t;
            if (!t || !r) {
                fc_error(x, fn, "out of memory reading %s", FILE_NAME);
                rc = FC_ERROR;
                break;
            }
            tb->rows = r;
        }
        char *end;
        errno = 0;
        long long t = strtoll(p, &end, 10);
        if (end == p || errno) {
            fc_error(x, fn, "%s line %lu: a time in integer ns must start the line", FILE_NAME, number);
            rc = FC_ERROR;
            break;
        }
        if ((tb->n_rows == 0 && t != 0) || (tb->n_rows > 0 && t <= tb->t_ns[tb->n_rows - 1])) {
            fc_error(x, fn, "%s line %lu: time %lld ns; times must start at 0 and increase", FILE_NAME, number, t);
            rc = FC_ERROR;
            break;
        }
        double *row = tb->rows + tb->n_rows * N_OUT;
        int k;
        for (k = 0; k < N_OUT; k++) {
            p = end;
            row[k] = strtod(p, &end);
            if (end == p || !isfinite(row[k]))
                break;
        }
        while (*end == ' ' || *end == '\t' || *end == '\r' || *end == '\n')
            end++;
        if (k < N_OUT || *end) {
            fc_error(x, fn, "%s line %lu: a time and %d finite numbers expected", FILE_NAME, number, N_OUT);
            rc = FC_ERROR;
            break;
        }
        tb->t_ns[tb->n_rows++] = t;
    }
    fclose(f);
    if (rc == FC_OK && tb->n_rows == 0) {
        fc_error(x, fn, "%s has no rows", FILE_NAME);
        rc = FC_ERROR;
    }
    return rc;
}

static void release(fc_instance *x)
{
    table *tb = SELF(x);
    free(tb->t_ns);
    free(tb->rows);
    tb->t_ns = NULL, tb->rows = NULL, tb->n_rows = 0;
}

static fc_status update(fc_instance *x, const char *fn)
{
    (void)fn;
    const table *tb = SELF(x);
    const long long now = llround(x->time * 1e9);
    /* the last row at or before now (binary search: rows are sorted, the first is at 0) */
    size_t lo = 0, hi = tb->n_rows;
    while (hi - lo > 1) {
        size_t mid = lo + (hi - lo) / 2;
        if (tb->t_ns[mid] <= now)
            lo = mid;
        else
            hi = mid;
    }
    const double *row = tb->rows + lo * N_OUT;
    quattro_reference_values *v = VALUES(x);
    memcpy(v->u_d, row, QRF_N_U_D * sizeof *row);
    memcpy(v->P_d, row + QRF_N_U_D, QRF_N_P_D * sizeof *row);
    return FC_OK;
}

static fc_status do_step(fc_instance *x, double t, double h, fc_step_result *result)
{
    /* nothing to integrate: the core moves the time on, and update() reads the row when asked */
    (void)x, (void)t, (void)h, (void)result;
    return FC_OK;
}

const fc_model FC_MODEL = {
    .identifier = QRF_IDENTIFIER,
    .token = QRF_TOKEN,
    .variables = QRF_VARIABLES,
    .n_variables = QRF_N_VARIABLES,
    .values_size = sizeof(quattro_reference_values),
    .start_values = &QRF_START,
    .log_categories = QRF_LOG_CATEGORIES,
    .can_save_state = QRF_CAN_SAVE_STATE,
    .checks_own_steps = QRF_CHECKS_OWN_STEPS,
    .private_size = sizeof(table),
    .instantiate = read_table,
    .update = update,
    .do_step = do_step,
    .release = release,
};
