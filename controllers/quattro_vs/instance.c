/* instance.c: variables, life cycle, messages and FMU states, once for both FMI versions. */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const variable_names[QVS_N_VARIABLES] = QVS_VARIABLE_NAMES;
static const double input_start[QVS_N_INPUT] = QVS_INPUT_START;
static const double param_start[QVS_N_PARAM] = QVS_PARAM_START;
static const bool observe_start[QVS_N_OBSERVE] = QVS_OBSERVE_START;

#define IN_RANGE(vr, first, n) ((vr) >= (unsigned)(first) && (vr) < (unsigned)(first) + (unsigned)(n))
#define IS_INPUT(vr) IN_RANGE(vr, QVS_INPUT_FIRST, QVS_N_INPUT)
#define IS_OUTPUT(vr) IN_RANGE(vr, QVS_OUTPUT_FIRST, QVS_N_OUTPUT)
#define IS_PARAM(vr) IN_RANGE(vr, QVS_PARAM_FIRST, QVS_N_PARAM)
#define IS_OBSERVE(vr) IN_RANGE(vr, QVS_OBSERVE_FIRST, QVS_N_OBSERVE)

#define SETTABLE_INPUT (QVS_MODE_INSTANTIATED | QVS_MODE_INITIALIZATION | QVS_MODE_STEP)
#define SETTABLE_PARAM (QVS_MODE_INSTANTIATED | QVS_MODE_INITIALIZATION)

static const char *mode_name(unsigned mode)
{
    switch (mode) {
    case QVS_MODE_INSTANTIATED: return "Instantiated";
    case QVS_MODE_INITIALIZATION: return "Initialization Mode";
    case QVS_MODE_STEP: return "Step Mode";
    case QVS_MODE_TERMINATED: return "Terminated";
    case QVS_MODE_ERROR: return "the error state";
    default: return "an unknown state";
    }
}

static const char *variable_name(unsigned int vr)
{
    return vr < QVS_N_VARIABLES ? variable_names[vr] : "an unknown variable";
}

void qvs_error(qvs_instance *x, const char *fn, const char *fmt, ...)
{
    char body[sizeof x->msg - 64];
    va_list args;
    if (!x || !x->log)
        return;
    va_start(args, fmt);
    vsnprintf(body, sizeof body, fmt, args);
    va_end(args);
    snprintf(x->msg, sizeof x->msg, "%s: %s", fn ? fn : "?", body);
    x->log(x->log_env, x->name, "logStatusError", x->msg);
}

static void load_start_values(qvs_state *st)
{
    memset(st, 0, sizeof *st);
    st->mode = QVS_MODE_INSTANTIATED;
    memcpy(st->in, input_start, sizeof st->in);
    memcpy(st->par, param_start, sizeof st->par);
    memcpy(st->observe, observe_start, sizeof st->observe);
    st->sampler.visible.status = QVS_STATUS_OK;   /* zeros, status 0: no result yet */
}

void qvs_init(qvs_instance *x, const char *name, qvs_log_fn *log, void *log_env)
{
    memset(x, 0, sizeof *x);
    snprintf(x->name, sizeof x->name, "%s", name ? name : QVS_MODEL_IDENTIFIER);
    x->log = log;
    x->log_env = log_env;
    load_start_values(&x->st);
}

bool qvs_token_ok(qvs_instance *x, const char *fn, const char *token)
{
    if (token && strcmp(token, QVS_INSTANTIATION_TOKEN) == 0)
        return true;
    qvs_error(x, fn, "instantiation token %s does not match this binary's %s: the modelDescription.xml and "
                     "the binary come from different builds", token ? token : "(null)", QVS_INSTANTIATION_TOKEN);
    return false;
}

static bool allowed(qvs_instance *x, const char *fn, unsigned modes)
{
    if (x->st.mode & modes)
        return true;
    char list[160] = "";
    for (unsigned m = QVS_MODE_INSTANTIATED; m <= QVS_MODE_ERROR; m <<= 1)
        if (modes & m) {
            if (list[0])
                strncat(list, ", ", sizeof list - strlen(list) - 1);
            strncat(list, mode_name(m), sizeof list - strlen(list) - 1);
        }
    qvs_error(x, fn, "not allowed in %s (allowed in: %s)%s", mode_name(x->st.mode), list,
              x->st.mode == QVS_MODE_ERROR ? "; after an error, reset the FMU or restore a saved FMU state" : "");
    return false;
}

int qvs_set_debug_logging(qvs_instance *x, const char *fn, bool on, size_t n, const char *const categories[])
{
    (void)on;   /* errors are always reported; the FMU has no debug categories */
    if (!x)
        return QVS_ERROR;
    if (n && !categories) {
        qvs_error(x, fn, "categories is NULL with nCategories = %zu", n);
        return QVS_ERROR;
    }
    for (size_t i = 0; i < n; i++)
        if (!categories[i] || strcmp(categories[i], "logStatusError") != 0) {
            qvs_error(x, fn, "unknown log category \"%s\" (this FMU has: logStatusError)",
                      categories[i] ? categories[i] : "(null)");
            return QVS_ERROR;
        }
    return QVS_OK;
}

int qvs_setup(qvs_instance *x, const char *fn, double start_time)
{
    if (!x || !allowed(x, fn, QVS_MODE_INSTANTIATED))
        return QVS_ERROR;
    if (!isfinite(start_time)) {
        qvs_error(x, fn, "start time %g s is not finite", start_time);
        return QVS_ERROR;
    }
    x->st.start_time = start_time;
    return QVS_OK;
}

int qvs_enter_initialization(qvs_instance *x, const char *fn)
{
    if (!x || !allowed(x, fn, QVS_MODE_INSTANTIATED))
        return QVS_ERROR;
    x->st.mode = QVS_MODE_INITIALIZATION;
    return QVS_OK;
}

int qvs_exit_initialization(qvs_instance *x, const char *fn)
{
    char reason[400];
    if (!x || !allowed(x, fn, QVS_MODE_INITIALIZATION))
        return QVS_ERROR;
    const double *par = x->st.par;
    qvs_params p;
    p.lambda = par[QVS_VR_LAMBDA - QVS_PARAM_FIRST];
    p.l1 = par[QVS_VR_L1 - QVS_PARAM_FIRST];
    p.l2 = par[QVS_VR_L2 - QVS_PARAM_FIRST];
    p.r_A = par[QVS_VR_R_A - QVS_PARAM_FIRST];
    p.r_C = par[QVS_VR_R_C - QVS_PARAM_FIRST];
    p.sigma_threshold = par[QVS_VR_SIGMA_THRESHOLD - QVS_PARAM_FIRST];
    memcpy(p.observe, x->st.observe, sizeof p.observe);
    if (qvs_check_params(&p, reason, sizeof reason) != QVS_STATUS_OK ||
        qvs_sampler_configure(&x->st.sampler, &p, par[QVS_VR_SAMPLE_PERIOD - QVS_PARAM_FIRST],
                              par[QVS_VR_LATENCY - QVS_PARAM_FIRST], x->st.start_time, reason,
                              sizeof reason) != QVS_SAMPLER_OK) {
        x->st.mode = QVS_MODE_ERROR;
        x->st.sampler.visible.status = QVS_STATUS_INVALID;
        qvs_error(x, fn, "%s", reason);
        return QVS_ERROR;
    }
    if (x->st.inputs_set)   /* set before Step Mode: they are the inputs of the start time */
        qvs_sampler_inputs_changed(&x->st.sampler);
    x->st.mode = QVS_MODE_STEP;
    return QVS_OK;
}

int qvs_terminate(qvs_instance *x, const char *fn)
{
    if (!x || !allowed(x, fn, QVS_MODE_STEP | QVS_MODE_ERROR))
        return QVS_ERROR;
    x->st.mode = QVS_MODE_TERMINATED;
    return QVS_OK;
}

int qvs_reset(qvs_instance *x, const char *fn)
{
    (void)fn;
    if (!x)
        return QVS_ERROR;
    load_start_values(&x->st);
    return QVS_OK;
}

double qvs_time(const qvs_instance *x)
{
    if (!x)
        return 0.0;
    return (x->st.mode & (QVS_MODE_INSTANTIATED | QVS_MODE_INITIALIZATION)) ? x->st.start_time
                                                                              : qvs_sampler_time(&x->st.sampler);
}

int qvs_do_step(qvs_instance *x, const char *fn, double t, double h)
{
    char reason[400];
    if (!x || !allowed(x, fn, QVS_MODE_STEP))
        return QVS_ERROR;
    int rc = qvs_sampler_step(&x->st.sampler, t, h, x->st.in, reason, sizeof reason);
    if (rc == QVS_SAMPLER_OK)
        return QVS_OK;
    if (rc == QVS_SAMPLER_FAILED)
        x->st.mode = QVS_MODE_ERROR;
    qvs_error(x, fn, "%s", reason);
    return QVS_ERROR;
}

bool qvs_arrays_ok(qvs_instance *x, const char *fn, const void *vr, const void *values, size_t n)
{
    if (n == 0 || (vr && values))
        return true;
    qvs_error(x, fn, "NULL value reference or value array with %zu values", n);
    return false;
}

/* Reading an output at a sample instant after inputs were set takes the sample (direct feedthrough). */
static int before_read(qvs_instance *x, const char *fn, const unsigned int vr[], size_t n)
{
    char reason[400];
    if (x->st.mode != QVS_MODE_STEP)
        return QVS_OK;
    for (size_t i = 0; i < n; i++)
        if (IS_OUTPUT(vr[i]) || vr[i] == QVS_VR_STATUS) {
            if (qvs_sampler_before_read(&x->st.sampler, x->st.in, reason, sizeof reason) == QVS_SAMPLER_OK)
                return QVS_OK;
            x->st.mode = QVS_MODE_ERROR;
            qvs_error(x, fn, "%s", reason);
            return QVS_ERROR;
        }
    return QVS_OK;
}

static void wrong_type(qvs_instance *x, const char *fn, unsigned int vr, const char *type)
{
    if (vr < QVS_N_VARIABLES)
        qvs_error(x, fn, "%s (value reference %u) is not a %s variable", variable_name(vr), vr, type);
    else
        qvs_error(x, fn, "unknown value reference %u (this FMU has 0..%d)", vr, QVS_N_VARIABLES - 1);
}

int qvs_get_float64(qvs_instance *x, const char *fn, const unsigned int vr[], size_t n, double v[])
{
    if (!x || !qvs_arrays_ok(x, fn, vr, v, n))
        return QVS_ERROR;
    /* values are filled even when the sample fails: status 2 and the held outputs, for diagnosis */
    int rc = before_read(x, fn, vr, n);
    for (size_t i = 0; i < n; i++) {
        unsigned int r = vr[i];
        if (r == QVS_VR_TIME)
            v[i] = qvs_time(x);
        else if (IS_INPUT(r))
            v[i] = x->st.in[r - QVS_INPUT_FIRST];
        else if (IS_OUTPUT(r))
            v[i] = x->st.sampler.visible.y[r - QVS_OUTPUT_FIRST];
        else if (IS_PARAM(r))
            v[i] = x->st.par[r - QVS_PARAM_FIRST];
        else {
            wrong_type(x, fn, r, "Real/Float64");
            return QVS_ERROR;
        }
    }
    return rc;
}

int qvs_set_float64(qvs_instance *x, const char *fn, const unsigned int vr[], size_t n, const double v[])
{
    bool inputs = false;
    if (!x || !qvs_arrays_ok(x, fn, vr, v, n))
        return QVS_ERROR;
    /* check every reference before writing any, so that a refused call changes nothing */
    for (size_t i = 0; i < n; i++) {
        unsigned int r = vr[i];
        if (IS_INPUT(r)) {
            if (!allowed(x, fn, SETTABLE_INPUT))
                return QVS_ERROR;
            inputs = true;
        } else if (IS_PARAM(r)) {
            if (x->st.mode & ~SETTABLE_PARAM) {
                qvs_error(x, fn, "%s is a fixed parameter: set it before fmiExitInitializationMode",
                          variable_name(r));
                return QVS_ERROR;
            }
        } else if (r == QVS_VR_TIME || IS_OUTPUT(r)) {
            qvs_error(x, fn, "%s is %s and cannot be set", variable_name(r),
                      r == QVS_VR_TIME ? "the independent variable" : "an output");
            return QVS_ERROR;
        } else {
            wrong_type(x, fn, r, "Real/Float64");
            return QVS_ERROR;
        }
    }
    for (size_t i = 0; i < n; i++) {
        unsigned int r = vr[i];
        if (IS_INPUT(r))
            x->st.in[r - QVS_INPUT_FIRST] = v[i];
        else
            x->st.par[r - QVS_PARAM_FIRST] = v[i];
    }
    if (inputs) {
        if (x->st.mode == QVS_MODE_STEP)
            qvs_sampler_inputs_changed(&x->st.sampler);
        else
            x->st.inputs_set = true;
    }
    return QVS_OK;
}

int qvs_get_int32(qvs_instance *x, const char *fn, const unsigned int vr[], size_t n, int32_t v[])
{
    if (!x || !qvs_arrays_ok(x, fn, vr, v, n))
        return QVS_ERROR;
    int rc = before_read(x, fn, vr, n);
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != QVS_VR_STATUS) {
            wrong_type(x, fn, vr[i], "Integer/Int32");
            return QVS_ERROR;
        }
        v[i] = (int32_t)x->st.sampler.visible.status;
    }
    return rc;
}

int qvs_set_int32(qvs_instance *x, const char *fn, const unsigned int vr[], size_t n, const int32_t v[])
{
    if (!x || !qvs_arrays_ok(x, fn, vr, v, n))
        return QVS_ERROR;
    if (n == 0)
        return QVS_OK;
    if (vr[0] == QVS_VR_STATUS)
        qvs_error(x, fn, "status is an output and cannot be set");
    else
        wrong_type(x, fn, vr[0], "Integer/Int32");
    return QVS_ERROR;
}

int qvs_get_bool(qvs_instance *x, const char *fn, unsigned int vr, bool *v)
{
    if (!x || !v)
        return QVS_ERROR;
    if (!IS_OBSERVE(vr)) {
        wrong_type(x, fn, vr, "Boolean");
        return QVS_ERROR;
    }
    *v = x->st.observe[vr - QVS_OBSERVE_FIRST];
    return QVS_OK;
}

int qvs_set_bool(qvs_instance *x, const char *fn, unsigned int vr, bool v)
{
    if (!x)
        return QVS_ERROR;
    if (!IS_OBSERVE(vr)) {
        wrong_type(x, fn, vr, "Boolean");
        return QVS_ERROR;
    }
    if (x->st.mode & ~SETTABLE_PARAM) {
        qvs_error(x, fn, "%s is a fixed parameter: set it before fmiExitInitializationMode", variable_name(vr));
        return QVS_ERROR;
    }
    x->st.observe[vr - QVS_OBSERVE_FIRST] = v;
    return QVS_OK;
}

int qvs_no_variables(qvs_instance *x, const char *fn, const char *type, const unsigned int vr[], size_t n)
{
    if (n == 0)
        return QVS_OK;
    if (x && vr)
        qvs_error(x, fn, "%s (value reference %u) is not a %s variable: this FMU has none", variable_name(vr[0]),
                  vr[0], type);
    return QVS_ERROR;
}

int qvs_unsupported(qvs_instance *x, const char *fn, const char *why)
{
    qvs_error(x, fn, "not supported: %s", why);
    return QVS_ERROR;
}

/* ----------------------------------------------------------------------------------------- */
/* FMU states                                                                                */

typedef struct {
    char magic[8];
    uint64_t size;
    char token[48];
} state_header;

static const char state_magic[8] = {'q', 'v', 's', 's', 't', 'a', 't', '1'};

int qvs_get_state(qvs_instance *x, const char *fn, void **state)
{
    if (!x)
        return QVS_ERROR;
    if (!state) {
        qvs_error(x, fn, "the FMU state pointer is NULL");
        return QVS_ERROR;
    }
    if (!*state && !(*state = malloc(sizeof(qvs_state)))) {
        qvs_error(x, fn, "out of memory");
        return QVS_ERROR;
    }
    memcpy(*state, &x->st, sizeof x->st);
    return QVS_OK;
}

int qvs_set_state(qvs_instance *x, const char *fn, const void *state)
{
    if (!x)
        return QVS_ERROR;
    if (!state) {
        qvs_error(x, fn, "the FMU state is NULL");
        return QVS_ERROR;
    }
    memcpy(&x->st, state, sizeof x->st);
    return QVS_OK;
}

int qvs_free_state(qvs_instance *x, const char *fn, void **state)
{
    (void)fn;
    if (!x)
        return QVS_ERROR;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return QVS_OK;
}

size_t qvs_serialized_size(void)
{
    return sizeof(state_header) + sizeof(qvs_state);
}

int qvs_serialize(qvs_instance *x, const char *fn, const void *state, unsigned char *bytes, size_t size)
{
    state_header h;
    if (!x)
        return QVS_ERROR;
    if (!state || !bytes || size < qvs_serialized_size()) {
        qvs_error(x, fn, "needs a state and a buffer of %zu bytes", qvs_serialized_size());
        return QVS_ERROR;
    }
    memset(&h, 0, sizeof h);
    memcpy(h.magic, state_magic, sizeof h.magic);
    h.size = sizeof(qvs_state);
    snprintf(h.token, sizeof h.token, "%s", QVS_INSTANTIATION_TOKEN);
    memcpy(bytes, &h, sizeof h);
    memcpy(bytes + sizeof h, state, sizeof(qvs_state));
    return QVS_OK;
}

int qvs_deserialize(qvs_instance *x, const char *fn, const unsigned char *bytes, size_t size, void **state)
{
    state_header h;
    if (!x)
        return QVS_ERROR;
    if (!bytes || !state || size != qvs_serialized_size()) {
        qvs_error(x, fn, "expects %zu bytes of a state serialized by this binary", qvs_serialized_size());
        return QVS_ERROR;
    }
    memcpy(&h, bytes, sizeof h);
    h.token[sizeof h.token - 1] = '\0';
    if (memcmp(h.magic, state_magic, sizeof h.magic) != 0 || h.size != sizeof(qvs_state) ||
        strcmp(h.token, QVS_INSTANTIATION_TOKEN) != 0) {
        qvs_error(x, fn, "the bytes are not a state serialized by this binary");
        return QVS_ERROR;
    }
    if (!*state && !(*state = malloc(sizeof(qvs_state)))) {
        qvs_error(x, fn, "out of memory");
        return QVS_ERROR;
    }
    memcpy(*state, bytes + sizeof h, sizeof(qvs_state));
    return QVS_OK;
}
