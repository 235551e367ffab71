/* fmucore.c: life cycle, variables, messages and FMU states, once for every model and both FMI versions. */
#include "fmucore.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const size_t storage_size[FC_N_TYPES] = {
    sizeof(double), sizeof(float), sizeof(int8_t), sizeof(uint8_t), sizeof(int16_t), sizeof(uint16_t),
    sizeof(int32_t), sizeof(uint32_t), sizeof(int64_t), sizeof(uint64_t), sizeof(bool), sizeof(char *),
    sizeof(fc_binary), sizeof(int64_t)};

static const char *const type_name[FC_N_TYPES] = {
    "Real/Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Integer/Int32", "UInt32", "Int64", "UInt64",
    "Boolean", "String", "Binary", "Enumeration"};

#define SETTABLE_INPUT (FC_MODE_INSTANTIATED | FC_MODE_INITIALIZATION | FC_MODE_STEP)
#define SETTABLE_FIXED (FC_MODE_INSTANTIATED | FC_MODE_INITIALIZATION)

/* ---------------------------------------------------------------------------------- messages */

static const char *mode_name(unsigned mode)
{
    switch (mode) {
    case FC_MODE_INSTANTIATED: return "Instantiated";
    case FC_MODE_INITIALIZATION: return "Initialization Mode";
    case FC_MODE_STEP: return "Step Mode";
    case FC_MODE_TERMINATED: return "Terminated";
    case FC_MODE_ERROR: return "the error state";
    default: return "an unknown state";
    }
}

static const char *category(const fc_instance *x, bool warning)
{
    const char *const *c = x->m->log_categories;
    if (!c || !c[0])
        return warning ? "logStatusWarning" : "logStatusError";
    if (warning)
        for (size_t i = 0; c[i]; i++)
            if (strstr(c[i], "Warning"))
                return c[i];
    return c[0];
}

static void emit(fc_instance *x, fc_status status, const char *fn, const char *fmt, va_list args)
{
    char body[sizeof x->msg - 96];
    if (!x || !x->log)
        return;
    vsnprintf(body, sizeof body, fmt, args);
    snprintf(x->msg, sizeof x->msg, "%s: %s", fn ? fn : "?", body);
    x->log(x->log_env, x->name, status, category(x, status == FC_WARNING), x->msg);
}

void fc_error(fc_instance *x, const char *fn, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    emit(x, FC_ERROR, fn, fmt, args);
    va_end(args);
}

void fc_warning(fc_instance *x, const char *fn, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    emit(x, FC_WARNING, fn, fmt, args);
    va_end(args);
}

void fc_fail(fc_instance *x)
{
    if (x)
        x->mode = FC_MODE_ERROR;
}

static bool allowed(fc_instance *x, const char *fn, unsigned modes)
{
    if (x->mode & modes)
        return true;
    char list[160] = "";
    for (unsigned m = FC_MODE_INSTANTIATED; m <= FC_MODE_ERROR; m <<= 1)
        if (modes & m) {
            if (list[0])
                strncat(list, ", ", sizeof list - strlen(list) - 1);
            strncat(list, mode_name(m), sizeof list - strlen(list) - 1);
        }
    fc_error(x, fn, "not allowed in %s (allowed in: %s)%s", mode_name(x->mode), list,
             x->mode == FC_MODE_ERROR ? "; after an error, reset the FMU or restore a saved FMU state" : "");
    return false;
}

fc_status fc_unsupported(fc_instance *x, const char *fn, const char *why)
{
    fc_error(x, fn, "not supported: %s", why);
    return FC_ERROR;
}

/* ---------------------------------------------------------------------------------- values */

static void *element(fc_instance *x, const fc_variable *v, size_t k)
{
    return (char *)x->values + v->offset + k * storage_size[v->type];
}

/* a slot's string or bytes replaced by a copy (copied before the old ones are freed); false: out of memory,
 * the slot unchanged */
static bool replace_string(char **slot, const char *text)
{
    char *copy = malloc(strlen(text) + 1);
    if (!copy)
        return false;
    strcpy(copy, text);
    free(*slot);
    *slot = copy;
    return true;
}

static bool replace_binary(fc_binary *slot, const unsigned char *data, size_t size)
{
    unsigned char *copy = malloc(size ? size : 1);
    if (!copy)
        return false;
    if (size)
        memcpy(copy, data, size);
    free(slot->data);
    slot->data = copy;
    slot->size = size;
    return true;
}

fc_status fc_store_string(fc_instance *x, const char *fn, char **slot, const char *text)
{
    if (replace_string(slot, text))
        return FC_OK;
    fc_error(x, fn, "out of memory");
    return FC_ERROR;
}

fc_status fc_store_binary(fc_instance *x, const char *fn, fc_binary *slot, const unsigned char *data, size_t size)
{
    if (replace_binary(slot, data, size))
        return FC_OK;
    fc_error(x, fn, "out of memory");
    return FC_ERROR;
}

/* Strings and binaries own their bytes: copy the start values in, free them on the way out. */
static bool own_values(fc_instance *x)
{
    for (size_t i = 0; i < x->m->n_variables; i++) {
        const fc_variable *v = &x->m->variables[i];
        for (size_t k = 0; k < v->count; k++) {
            /* the slot holds the start value of the model's table, which is not to be freed */
            if (v->type == FC_STRING) {
                char **s = element(x, v, k);
                const char *start = *s ? *s : "";
                *s = NULL;
                if (!replace_string(s, start))
                    return false;
            } else if (v->type == FC_BINARY) {
                fc_binary *b = element(x, v, k);
                const fc_binary start = *b;
                b->data = NULL;
                if (!replace_binary(b, start.data, start.size))
                    return false;
            }
        }
    }
    return true;
}

static void free_values(fc_instance *x)
{
    if (!x->values)
        return;
    for (size_t i = 0; i < x->m->n_variables; i++) {
        const fc_variable *v = &x->m->variables[i];
        for (size_t k = 0; k < v->count; k++) {
            if (v->type == FC_STRING) {
                char **s = element(x, v, k);
                free(*s);
                *s = NULL;
            } else if (v->type == FC_BINARY) {
                fc_binary *b = element(x, v, k);
                free(b->data);
                b->data = NULL;
                b->size = 0;
            }
        }
    }
}

static bool load_start_values(fc_instance *x)
{
    const fc_model *m = x->m;
    memcpy(x->values, m->start_values, m->values_size);
    if (m->private_size)
        memset(x->model, 0, m->private_size);
    x->mode = FC_MODE_INSTANTIATED;
    x->time = x->start_time = 0.0;
    x->changed = x->inputs_set = false;
    return own_values(x);
}

/* ------------------------------------------------------------------------------ life cycle */

/* FMI 2 passes the resources as a file URI (file:///a%20b/resources, maybe without the final '/'). */
static bool uri_to_path(const char *uri, char *out, size_t size)
{
    const char *p = uri;
    if (strncmp(p, "file://", 7) == 0) {
        p += 7;
        if (*p != '/') {                      /* file://host/path: only the local host is a path here */
            const char *slash = strchr(p, '/');
            if (!slash || strncmp(p, "localhost", (size_t)(slash - p)) != 0)
                return false;
            p = slash;
        }
    } else if (strncmp(p, "file:", 5) == 0) {
        p += 5;
    } else {
        return false;
    }
    size_t n = 0;
    for (; *p; p++) {
        char c = *p;
        if (c == '%' && p[1] && p[2]) {
            char hex[3] = {p[1], p[2], 0};
            char *end;
            long v = strtol(hex, &end, 16);
            if (*end)
                return false;
            c = (char)v;
            p += 2;
        }
        if (n + 2 >= size)
            return false;
        out[n++] = c;
    }
#ifdef _WIN32
    /* file:///C:/x -> C:/x */
    if (n >= 3 && out[0] == '/' && out[2] == ':') {
        memmove(out, out + 1, n - 1);
        n--;
    }
#endif
    out[n] = '\0';
    return true;
}

static void set_resources(fc_instance *x, const char *where, bool is_path)
{
    x->resources[0] = '\0';
    if (!where || !where[0])
        return;
    if (is_path) {
        snprintf(x->resources, sizeof x->resources - 1, "%s", where);
    } else if (!uri_to_path(where, x->resources, sizeof x->resources - 1)) {
        x->resources[0] = '\0';
        return;
    }
    size_t n = strlen(x->resources);
    if (n && x->resources[n - 1] != '/' && x->resources[n - 1] != '\\') {
        x->resources[n] = '/';
        x->resources[n + 1] = '\0';
    }
}

fc_instance *fc_new(int fmi_version, const char *name, const char *token, const char *resources, bool is_path,
                    fc_log_fn *log, void *log_env, const char *fn)
{
    const fc_model *m = &FC_MODEL;
    fc_instance *x = calloc(1, sizeof *x);
    if (!x)
        return NULL;
    x->m = m;
    x->fmi_version = fmi_version;
    x->fn = fn;
    snprintf(x->name, sizeof x->name, "%s", name ? name : m->identifier);
    x->log = log;
    x->log_env = log_env;
    x->values = calloc(1, m->values_size ? m->values_size : 1);
    x->model = calloc(1, m->private_size ? m->private_size : 1);
    if (!x->values || !x->model || !load_start_values(x)) {
        fc_error(x, fn, "out of memory");
        fc_free(x);
        return NULL;
    }
    if (!token || strcmp(token, m->token) != 0) {
        fc_error(x, fn, "instantiation token %s does not match this binary's %s: the modelDescription.xml and "
                        "the binary come from different builds", token ? token : "(null)", m->token);
        fc_free(x);
        return NULL;
    }
    set_resources(x, resources, is_path);
    if (m->instantiate && m->instantiate(x) > FC_WARNING) {
        fc_free(x);
        return NULL;
    }
    return x;
}

void fc_free(fc_instance *x)
{
    if (!x)
        return;
    if (x->m->release)
        x->m->release(x);
    free_values(x);
    for (int k = 0; k < FC_PLANS; k++)
        free(x->get_plans[k].vr);
    free(x->values);
    free(x->model);
    free(x);
}

fc_status fc_set_debug_logging(fc_instance *x, const char *fn, bool on, size_t n, const char *const categories[])
{
    (void)on;   /* errors and warnings are always reported; there are no debug categories */
    if (!x)
        return FC_ERROR;
    if (n && !categories) {
        fc_error(x, fn, "categories is NULL with nCategories = %zu", n);
        return FC_ERROR;
    }
    const char *const *known = x->m->log_categories;
    for (size_t i = 0; i < n; i++) {
        bool found = false;
        for (size_t k = 0; known && known[k] && categories[i]; k++)
            found = found || strcmp(categories[i], known[k]) == 0;
        if (!found) {
            char list[256] = "";
            for (size_t k = 0; known && known[k]; k++) {
                if (k)
                    strncat(list, ", ", sizeof list - strlen(list) - 1);
                strncat(list, known[k], sizeof list - strlen(list) - 1);
            }
            fc_error(x, fn, "unknown log category \"%s\" (this FMU has: %s)", categories[i] ? categories[i] : "(null)",
                     list);
            return FC_ERROR;
        }
    }
    return FC_OK;
}

fc_status fc_setup(fc_instance *x, const char *fn, double start_time)
{
    if (!x || !allowed(x, fn, FC_MODE_INSTANTIATED))
        return FC_ERROR;
    if (!isfinite(start_time)) {
        fc_error(x, fn, "start time %g s is not finite", start_time);
        return FC_ERROR;
    }
    x->start_time = x->time = start_time;
    return FC_OK;
}

fc_status fc_enter_initialization(fc_instance *x, const char *fn)
{
    if (!x || !allowed(x, fn, FC_MODE_INSTANTIATED))
        return FC_ERROR;
    x->mode = FC_MODE_INITIALIZATION;
    return FC_OK;
}

fc_status fc_exit_initialization(fc_instance *x, const char *fn)
{
    if (!x || !allowed(x, fn, FC_MODE_INITIALIZATION))
        return FC_ERROR;
    x->fn = fn;
    x->time = x->start_time;
    if (x->m->exit_initialization) {
        fc_status rc = x->m->exit_initialization(x);
        if (rc > FC_WARNING) {
            x->mode = FC_MODE_ERROR;
            return rc;
        }
    }
    x->mode = FC_MODE_STEP;
    x->changed = true;          /* the first read in Step Mode brings the outputs up to date */
    return FC_OK;
}

fc_status fc_terminate(fc_instance *x, const char *fn)
{
    if (!x || !allowed(x, fn, FC_MODE_STEP | FC_MODE_ERROR))
        return FC_ERROR;
    x->mode = FC_MODE_TERMINATED;
    return FC_OK;
}

fc_status fc_reset(fc_instance *x, const char *fn)
{
    if (!x)
        return FC_ERROR;
    x->fn = fn;
    if (x->m->release)
        x->m->release(x);
    free_values(x);
    if (!load_start_values(x)) {
        fc_error(x, fn, "out of memory");
        x->mode = FC_MODE_ERROR;
        return FC_ERROR;
    }
    if (x->m->instantiate && x->m->instantiate(x) > FC_WARNING) {
        x->mode = FC_MODE_ERROR;
        return FC_ERROR;
    }
    return FC_OK;
}

fc_status fc_do_step(fc_instance *x, const char *fn, double t, double h, fc_step_result *result)
{
    fc_step_result local;
    if (!result)
        result = &local;
    result->terminate = result->early_return = false;
    if (!x)
        return FC_ERROR;
    result->last_time = x->time;
    if (!allowed(x, fn, FC_MODE_STEP))
        return FC_ERROR;
    if (!x->m->checks_own_steps) {
        if (!isfinite(t) || !isfinite(h) || h <= 0.0) {
            fc_error(x, fn, "needs a finite time and a positive step, got t = %.17g s, h = %.17g s", t, h);
            return FC_ERROR;
        }
        /* the standard asks for t to be where the last step ended; tolerate a master's rounding */
        if (fabs(t - x->time) > 1e-6 * h + 1e-12 * fabs(t)) {
            fc_error(x, fn, "currentCommunicationPoint %.17g s is not where the FMU is (%.17g s)", t, x->time);
            return FC_ERROR;
        }
    }
    result->last_time = t + h;
    x->fn = fn;
    fc_status rc = x->m->do_step(x, t, h, result);
    if (rc <= FC_WARNING || rc == FC_DISCARD) {
        x->time = result->last_time;
        x->changed = true;
    }
    return rc;
}

/* ------------------------------------------------------------------------------ variables */

static bool arrays_ok(fc_instance *x, const char *fn, const void *vr, const void *values, size_t nvr)
{
    if (nvr == 0 || (vr && values))
        return true;
    fc_error(x, fn, "NULL value reference or value array with %zu values", nvr);
    return false;
}

static const fc_variable *find(fc_instance *x, const char *fn, unsigned int vr, unsigned types)
{
    if (vr >= x->m->n_variables) {
        fc_error(x, fn, "unknown value reference %u (this FMU has 0..%zu)", vr, x->m->n_variables - 1);
        return NULL;
    }
    const fc_variable *v = &x->m->variables[vr];
    if (!(types & FC_BIT(v->type))) {
        char want[96] = "";
        for (int t = 0; t < FC_N_TYPES; t++)
            if (types & FC_BIT(t)) {
                if (want[0])
                    strncat(want, " or ", sizeof want - strlen(want) - 1);
                strncat(want, type_name[t], sizeof want - strlen(want) - 1);
            }
        fc_error(x, fn, "%s (value reference %u) is not a %s variable (it is %s)", v->name, vr, want,
                 type_name[v->type]);
        return NULL;
    }
    return v;
}

/* Check every reference and count the elements before touching any value. */
static bool check_all(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, size_t nvalues,
                      unsigned types, bool setting, bool *reads_outputs, bool *sets_inputs)
{
    size_t count = 0;
    *reads_outputs = *sets_inputs = false;
    for (size_t i = 0; i < nvr; i++) {
        const fc_variable *v = find(x, fn, vr[i], types);
        if (!v)
            return false;
        count += v->count;
        if (!setting) {
            if (v->causality == FC_OUTPUT || v->causality == FC_CALCULATED_PARAMETER || v->causality == FC_LOCAL)
                *reads_outputs = true;
            continue;
        }
        switch (v->causality) {
        case FC_INPUT:
            if (!allowed(x, fn, SETTABLE_INPUT))
                return false;
            *sets_inputs = true;
            break;
        case FC_PARAMETER:
            if (v->variability == FC_TUNABLE) {
                if (!allowed(x, fn, SETTABLE_INPUT))
                    return false;
            } else if (v->variability == FC_CONSTANT) {
                fc_error(x, fn, "%s is a constant and cannot be set", v->name);
                return false;
            } else if (!(x->mode & SETTABLE_FIXED)) {
                fc_error(x, fn, "%s is a fixed parameter: set it before fmiExitInitializationMode", v->name);
                return false;
            }
            break;
        case FC_STRUCTURAL_PARAMETER:
            if (!(x->mode & FC_MODE_INSTANTIATED)) {
                fc_error(x, fn, "%s is a structural parameter: set it before fmiEnterInitializationMode", v->name);
                return false;
            }
            break;
        default:
            fc_error(x, fn, "%s is %s and cannot be set", v->name,
                     v->causality == FC_INDEPENDENT ? "the independent variable"
                     : v->causality == FC_OUTPUT    ? "an output"
                     : v->causality == FC_LOCAL     ? "a local variable"
                                                    : "a calculated parameter");
            return false;
        }
    }
    if (count != nvalues) {
        fc_error(x, fn, "nValues = %zu but the %zu variables asked for have %zu values", nvalues, nvr, count);
        return false;
    }
    return true;
}

/* bring outputs up to date before they are read in Step Mode; the values are read even when this
 * fails (held outputs, for diagnosis) and the failure is the call's status */
static fc_status before_read(fc_instance *x, const char *fn)
{
    /* in Initialization Mode too: calculated outputs follow the parameters and inputs set so far */
    if (!(x->mode & (FC_MODE_STEP | FC_MODE_INITIALIZATION)) || !x->changed || !x->m->update)
        return FC_OK;
    fc_status rc = x->m->update(x, fn);
    if (rc <= FC_WARNING)
        x->changed = false;
    return rc;
}

static void after_set(fc_instance *x, const unsigned int vr[], size_t nvr, bool inputs, fc_status *rc)
{
    x->changed = true;          /* inputs or parameters: what the outputs are computed from */
    if (inputs) {
        if (x->mode != FC_MODE_STEP)
            x->inputs_set = true;
        if (x->m->inputs_changed)
            *rc = x->m->inputs_changed(x);
    }
    if (x->mode == FC_MODE_STEP && x->m->tuned)
        for (size_t i = 0; i < nvr && *rc <= FC_WARNING; i++) {
            const fc_variable *v = &x->m->variables[vr[i]];
            if (v->causality == FC_PARAMETER && v->variability == FC_TUNABLE) {
                fc_status r = x->m->tuned(x, vr[i]);
                if (r > *rc)
                    *rc = r;
            }
        }
}

/* A get as runs of storage, remembered when it needed no conversion (fc_get_plan). */
static void store_plan(fc_instance *x, const unsigned int vr[], size_t nvr, size_t nvalues, unsigned types,
                       size_t elem, bool outputs, size_t n_runs, const size_t offset[], const size_t size[])
{
    fc_get_plan *plan = &x->get_plans[x->next_plan];
    unsigned int *copy = realloc(plan->vr, (nvr ? nvr : 1) * sizeof *copy);
    if (!copy)
        return;
    memcpy(copy, vr, nvr * sizeof *vr);
    plan->vr = copy;
    plan->nvr = nvr, plan->nvalues = nvalues, plan->elem = elem, plan->types = types, plan->outputs = outputs;
    plan->n_runs = n_runs;
    memcpy(plan->run_offset, offset, n_runs * sizeof *offset);
    memcpy(plan->run_size, size, n_runs * sizeof *size);
    x->next_plan = (x->next_plan + 1) % FC_PLANS;
}

/* Reading is the hot path of a co-simulation (a plant's 150 outputs at every physics step): the references
 * read before are copied by their plan, without checks; otherwise one pass checks the references and counts
 * (the messages are worked out only when a check fails), and variables stored one after the other are
 * copied as one run. */
fc_status fc_get(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, void *values, size_t nvalues,
                 unsigned types, size_t elem, fc_convert_fn *convert)
{
    if (!x || !arrays_ok(x, fn, vr, values, nvr))
        return FC_ERROR;
    x->fn = fn;
    for (int k = 0; k < FC_PLANS && !convert; k++) {
        const fc_get_plan *plan = &x->get_plans[k];
        if (!(plan->vr && nvr == plan->nvr && nvalues == plan->nvalues && elem == plan->elem
              && types == plan->types && memcmp(vr, plan->vr, nvr * sizeof *vr) == 0))
            continue;
        /* the references were checked when the plan was made, and variables do not change */
        fc_status rc = plan->outputs ? before_read(x, fn) : FC_OK;
        char *out = values;
        for (size_t r = 0; r < plan->n_runs; r++) {
            memcpy(out, (const char *)x->values + plan->run_offset[r], plan->run_size[r]);
            out += plan->run_size[r];
        }
        return rc;
    }
    bool outputs, unused;
    if (!check_all(x, fn, vr, nvr, nvalues, types, false, &outputs, &unused))
        return FC_ERROR;
    fc_status rc = outputs ? before_read(x, fn) : FC_OK;
    const fc_variable *vars = x->m->variables;
    char *out = values;
    const char *base = x->values;
    /* without a conversion, variables stored one after the other (the elements of a block, asked
     * for in order: the common case) are copied as one run; the runs become the plan, unless the get
     * reads the independent variable (its value is not stored) or has more runs than a plan holds */
    size_t run_from = 0, run_size = 0, n_runs = 0, plan_offset[FC_PLAN_RUNS], plan_size[FC_PLAN_RUNS];
    bool plannable = !convert;
#define FLUSH_RUN()                                                                                            \
    do {                                                                                                       \
        memcpy(out, base + run_from, run_size);                                                                \
        out += run_size;                                                                                       \
        if (plannable && n_runs == FC_PLAN_RUNS)                                                               \
            plannable = false;                                                                                 \
        else if (plannable)                                                                                    \
            plan_offset[n_runs] = run_from, plan_size[n_runs++] = run_size;                                    \
    } while (0)
    for (size_t i = 0; i < nvr; i++) {
        const fc_variable *v = &vars[vr[i]];
        const bool time = v->causality == FC_INDEPENDENT && v->type == FC_FLOAT64;
        if (v->causality == FC_INDEPENDENT)
            plannable = false;
        if (!convert && !time) {
            if (run_size && v->offset == run_from + run_size) {
                run_size += elem * v->count;
                continue;
            }
            if (run_size)
                FLUSH_RUN();
            run_from = v->offset, run_size = elem * v->count;
            continue;
        }
        if (run_size) {
            FLUSH_RUN();
            run_size = 0;
        }
        if (time) {
            double t = x->time;
            if (convert)
                convert(v->type, &t, out, false);
            else
                memcpy(out, &t, elem);
            out += elem;
        } else {
            for (size_t k = 0; k < v->count; k++, out += elem)
                convert(v->type, element(x, v, k), out, false);
        }
    }
    if (run_size)
        FLUSH_RUN();
#undef FLUSH_RUN
    if (plannable)
        store_plan(x, vr, nvr, nvalues, types, elem, outputs, n_runs, plan_offset, plan_size);
    return rc;
}

fc_status fc_set(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, const void *values,
                 size_t nvalues, unsigned types, size_t elem, fc_convert_fn *convert)
{
    bool unused, inputs = true;
    if (!x || !arrays_ok(x, fn, vr, values, nvr))
        return FC_ERROR;
    x->fn = fn;
    /* the hot path: inputs of the right type in a mode that takes them, counted in one pass; anything
     * else (parameters, or a check that fails and needs its message) goes through check_all */
    const fc_variable *vars = x->m->variables;
    size_t count = 0;
    bool plain = (x->mode & SETTABLE_INPUT) != 0;
    for (size_t i = 0; i < nvr && plain; i++) {
        const unsigned int r = vr[i];
        plain = r < x->m->n_variables && (types & FC_BIT(vars[r].type)) && vars[r].causality == FC_INPUT;
        if (plain)
            count += vars[r].count;
    }
    if (!plain || count != nvalues) {
        if (!check_all(x, fn, vr, nvr, nvalues, types, true, &unused, &inputs))
            return FC_ERROR;
    }
    const char *in = values;
    char *base = x->values;
    size_t run_to = 0, run_size = 0;      /* without a conversion, variables stored one after the other
                                             are copied as one run */
    for (size_t i = 0; i < nvr; i++) {
        const fc_variable *v = &vars[vr[i]];
        if (!convert) {
            if (run_size && v->offset == run_to + run_size) {
                run_size += elem * v->count;
                continue;
            }
            if (run_size) {
                memcpy(base + run_to, in, run_size);
                in += run_size;
            }
            run_to = v->offset, run_size = elem * v->count;
            continue;
        }
        for (size_t k = 0; k < v->count; k++, in += elem)
            convert(v->type, element(x, v, k), (void *)in, true);
    }
    if (run_size)
        memcpy(base + run_to, in, run_size);
    fc_status rc = FC_OK;
    after_set(x, vr, nvr, inputs, &rc);
    return rc;
}

fc_status fc_get_strings(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, const char *values[],
                         size_t nvalues)
{
    bool outputs, unused;
    if (!x || !arrays_ok(x, fn, vr, values, nvr))
        return FC_ERROR;
    x->fn = fn;
    if (!check_all(x, fn, vr, nvr, nvalues, FC_BIT(FC_STRING), false, &outputs, &unused))
        return FC_ERROR;
    fc_status rc = outputs ? before_read(x, fn) : FC_OK;
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        const fc_variable *v = &x->m->variables[vr[i]];
        for (size_t k = 0; k < v->count; k++)
            values[n++] = *(char **)element(x, v, k);
    }
    return rc;
}

fc_status fc_set_strings(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr,
                         const char *const values[], size_t nvalues)
{
    bool unused, inputs;
    if (!x || !arrays_ok(x, fn, vr, values, nvr))
        return FC_ERROR;
    x->fn = fn;
    if (!check_all(x, fn, vr, nvr, nvalues, FC_BIT(FC_STRING), true, &unused, &inputs))
        return FC_ERROR;
    for (size_t i = 0; i < nvalues; i++)
        if (!values[i]) {
            fc_error(x, fn, "value %zu is a NULL string", i);
            return FC_ERROR;
        }
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        const fc_variable *v = &x->m->variables[vr[i]];
        for (size_t k = 0; k < v->count; k++, n++)
            if (fc_store_string(x, fn, element(x, v, k), values[n]) != FC_OK)
                return FC_ERROR;
    }
    fc_status rc = FC_OK;
    after_set(x, vr, nvr, inputs, &rc);
    return rc;
}

fc_status fc_get_binaries(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, size_t sizes[],
                          const unsigned char *values[], size_t nvalues)
{
    bool outputs, unused;
    if (!x || !arrays_ok(x, fn, vr, values, nvr) || !arrays_ok(x, fn, vr, sizes, nvr))
        return FC_ERROR;
    x->fn = fn;
    if (!check_all(x, fn, vr, nvr, nvalues, FC_BIT(FC_BINARY), false, &outputs, &unused))
        return FC_ERROR;
    fc_status rc = outputs ? before_read(x, fn) : FC_OK;
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        const fc_variable *v = &x->m->variables[vr[i]];
        for (size_t k = 0; k < v->count; k++, n++) {
            const fc_binary *b = element(x, v, k);
            values[n] = b->data;
            sizes[n] = b->size;
        }
    }
    return rc;
}

fc_status fc_set_binaries(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, const size_t sizes[],
                          const unsigned char *const values[], size_t nvalues)
{
    bool unused, inputs;
    if (!x || !arrays_ok(x, fn, vr, values, nvr) || !arrays_ok(x, fn, vr, sizes, nvr))
        return FC_ERROR;
    x->fn = fn;
    if (!check_all(x, fn, vr, nvr, nvalues, FC_BIT(FC_BINARY), true, &unused, &inputs))
        return FC_ERROR;
    for (size_t i = 0; i < nvalues; i++)
        if (sizes[i] && !values[i]) {
            fc_error(x, fn, "value %zu is NULL with size %zu", i, sizes[i]);
            return FC_ERROR;
        }
    size_t n = 0;
    for (size_t i = 0; i < nvr; i++) {
        const fc_variable *v = &x->m->variables[vr[i]];
        for (size_t k = 0; k < v->count; k++, n++)
            if (fc_store_binary(x, fn, element(x, v, k), values[n], sizes[n]) != FC_OK)
                return FC_ERROR;
    }
    fc_status rc = FC_OK;
    after_set(x, vr, nvr, inputs, &rc);
    return rc;
}

/* ---------------------------------------------------------------------------------- states */

/* A state is one heap block: this header, the values struct (its string and binary pointers
 * zeroed), the strings and binaries (length, bytes) in variable order, then the private state. */
typedef struct {
    char magic[8];
    uint64_t size;               /* of the whole block */
    char token[64];
    int32_t mode;
    int32_t changed, inputs_set, pad;
    double start_time, time;
} state_header;

static const char state_magic[8] = {'f', 'm', 'u', 'c', 's', 't', '0', '1'};

static size_t private_bytes(fc_instance *x)
{
    return x->m->state_size ? x->m->state_size(x) : x->m->private_size;
}

static size_t owned_bytes(fc_instance *x)
{
    size_t n = 0;
    for (size_t i = 0; i < x->m->n_variables; i++) {
        const fc_variable *v = &x->m->variables[i];
        for (size_t k = 0; k < v->count; k++) {
            if (v->type == FC_STRING)
                n += sizeof(uint64_t) + strlen(*(char **)element(x, v, k));
            else if (v->type == FC_BINARY)
                n += sizeof(uint64_t) + ((fc_binary *)element(x, v, k))->size;
        }
    }
    return n;
}

static bool states_supported(fc_instance *x, const char *fn)
{
    if (x->m->can_save_state)
        return true;
    fc_error(x, fn, "not supported: this FMU cannot save its state (canGetAndSetFMUState is false)");
    return false;
}

fc_status fc_get_state(fc_instance *x, const char *fn, void **state)
{
    if (!x || !states_supported(x, fn))
        return FC_ERROR;
    x->fn = fn;
    if (!state) {
        fc_error(x, fn, "the FMU state pointer is NULL");
        return FC_ERROR;
    }
    size_t vals = x->m->values_size, owned = owned_bytes(x), priv = private_bytes(x);
    size_t size = sizeof(state_header) + vals + owned + priv;
    unsigned char *block = realloc(*state, size);
    if (!block) {
        fc_error(x, fn, "out of memory");
        return FC_ERROR;
    }
    state_header h;
    memset(&h, 0, sizeof h);
    memcpy(h.magic, state_magic, sizeof h.magic);
    h.size = size;
    snprintf(h.token, sizeof h.token, "%s", x->m->token);
    h.mode = (int32_t)x->mode;
    h.changed = x->changed;
    h.inputs_set = x->inputs_set;
    h.start_time = x->start_time;
    h.time = x->time;
    memcpy(block, &h, sizeof h);
    unsigned char *p = block + sizeof h;
    memcpy(p, x->values, vals);
    unsigned char *q = p + vals;
    for (size_t i = 0; i < x->m->n_variables; i++) {
        const fc_variable *v = &x->m->variables[i];
        for (size_t k = 0; k < v->count; k++) {
            const void *src;
            uint64_t n;
            if (v->type == FC_STRING) {
                char **s = (char **)(p + v->offset + k * sizeof(char *));
                src = *(char **)element(x, v, k);
                n = strlen(src);
                *s = NULL;
            } else if (v->type == FC_BINARY) {
                fc_binary *b = (fc_binary *)(p + v->offset + k * sizeof(fc_binary));
                src = ((fc_binary *)element(x, v, k))->data;
                n = ((fc_binary *)element(x, v, k))->size;
                b->data = NULL;
            } else {
                continue;
            }
            memcpy(q, &n, sizeof n);
            if (n)
                memcpy(q + sizeof n, src, n);
            q += sizeof n + n;
        }
    }
    fc_status rc = FC_OK;
    if (x->m->save_state)
        rc = x->m->save_state(x, q);
    else if (priv)
        memcpy(q, x->model, priv);
    if (rc > FC_WARNING) {
        free(block);
        *state = NULL;
        return rc;
    }
    *state = block;
    return FC_OK;
}

static bool valid_block(fc_instance *x, const unsigned char *block, size_t size)
{
    state_header h;
    if (size < sizeof h)
        return false;
    memcpy(&h, block, sizeof h);
    h.token[sizeof h.token - 1] = '\0';
    return memcmp(h.magic, state_magic, sizeof h.magic) == 0 && h.size == size && strcmp(h.token, x->m->token) == 0
           && size >= sizeof h + x->m->values_size;
}

fc_status fc_set_state(fc_instance *x, const char *fn, const void *state)
{
    if (!x || !states_supported(x, fn))
        return FC_ERROR;
    x->fn = fn;
    if (!state) {
        fc_error(x, fn, "the FMU state is NULL");
        return FC_ERROR;
    }
    const unsigned char *block = state;
    state_header h;
    memcpy(&h, block, sizeof h);
    if (!valid_block(x, block, (size_t)h.size)) {
        fc_error(x, fn, "the FMU state was not saved by this FMU");
        return FC_ERROR;
    }
    const unsigned char *p = block + sizeof h;
    /* keep the owned buffers of now aside, take the state's fixed values, then its strings */
    void *values = malloc(x->m->values_size ? x->m->values_size : 1);
    if (!values) {
        fc_error(x, fn, "out of memory");
        return FC_ERROR;
    }
    memcpy(values, p, x->m->values_size);
    const unsigned char *q = p + x->m->values_size;
    const unsigned char *end = block + h.size;
    bool ok = true;
    for (size_t i = 0; ok && i < x->m->n_variables; i++) {
        const fc_variable *v = &x->m->variables[i];
        for (size_t k = 0; ok && k < v->count; k++) {
            if (v->type != FC_STRING && v->type != FC_BINARY)
                continue;
            uint64_t n;
            if ((size_t)(end - q) < sizeof n) {
                ok = false;
                break;
            }
            memcpy(&n, q, sizeof n);
            q += sizeof n;
            if ((uint64_t)(end - q) < n) {
                ok = false;
                break;
            }
            unsigned char *copy = malloc(n + 1);
            if (!copy) {
                ok = false;
                break;
            }
            memcpy(copy, q, n);
            copy[n] = 0;
            q += n;
            if (v->type == FC_STRING)
                *(char **)((char *)values + v->offset + k * sizeof(char *)) = (char *)copy;
            else {
                fc_binary *b = (fc_binary *)((char *)values + v->offset + k * sizeof(fc_binary));
                b->data = copy;
                b->size = n;
            }
        }
    }
    if (!ok) {
        /* free what was copied so far: the pointers not yet filled are NULL */
        void *mine = x->values;
        x->values = values;
        free_values(x);
        x->values = mine;
        free(values);
        fc_error(x, fn, "the FMU state is damaged");
        return FC_ERROR;
    }
    /* the model restores its own state seeing the state's variables (its parameters, say) */
    void *mine = x->values;
    x->values = values;
    fc_status rc = FC_OK;
    size_t priv = (size_t)(end - q);
    if (x->m->load_state)
        rc = x->m->load_state(x, q);
    else if (priv != x->m->private_size) {
        fc_error(x, fn, "the FMU state is damaged");
        rc = FC_ERROR;
    } else if (priv)
        memcpy(x->model, q, priv);
    if (rc > FC_WARNING) {
        free_values(x);
        free(values);
        x->values = mine;
        return rc;
    }
    x->values = mine;
    free_values(x);
    free(mine);
    x->values = values;
    x->mode = (fc_mode)h.mode;
    x->changed = h.changed;
    x->inputs_set = h.inputs_set;
    x->start_time = h.start_time;
    x->time = h.time;
    return FC_OK;
}

fc_status fc_free_state(fc_instance *x, const char *fn, void **state)
{
    (void)fn;
    if (!x)
        return FC_ERROR;
    if (state && *state) {
        free(*state);
        *state = NULL;
    }
    return FC_OK;
}

fc_status fc_serialized_size(fc_instance *x, const char *fn, const void *state, size_t *size)
{
    if (!x || !states_supported(x, fn))
        return FC_ERROR;
    if (!state || !size) {
        fc_error(x, fn, "needs an FMU state and a place for its size");
        return FC_ERROR;
    }
    state_header h;
    memcpy(&h, state, sizeof h);
    *size = (size_t)h.size;
    return FC_OK;
}

fc_status fc_serialize(fc_instance *x, const char *fn, const void *state, unsigned char *bytes, size_t size)
{
    size_t need;
    if (fc_serialized_size(x, fn, state, &need) != FC_OK)
        return FC_ERROR;
    if (!bytes || size < need) {
        fc_error(x, fn, "needs a buffer of %zu bytes", need);
        return FC_ERROR;
    }
    memcpy(bytes, state, need);
    return FC_OK;
}

fc_status fc_deserialize(fc_instance *x, const char *fn, const unsigned char *bytes, size_t size, void **state)
{
    if (!x || !states_supported(x, fn))
        return FC_ERROR;
    if (!bytes || !state || !valid_block(x, bytes, size)) {
        fc_error(x, fn, "the bytes are not a state serialized by this FMU");
        return FC_ERROR;
    }
    unsigned char *block = realloc(*state, size);
    if (!block) {
        fc_error(x, fn, "out of memory");
        return FC_ERROR;
    }
    memcpy(block, bytes, size);
    *state = block;
    return FC_OK;
}
