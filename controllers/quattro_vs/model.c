/* model.c: the controller as an fmucore model: parameters to the law, the sampler's clock, outputs.
 *
 * The life cycle, variable access, messages and FMU states are fmucore's; this
 * file says what the controller does at each of its moments:
 *  - leaving Initialization Mode: check the parameters, set the clock;
 *  - inputs set: the sampler knows the sample instant's inputs changed;
 *  - outputs read after that (direct feedthrough at zero latency): take the sample;
 *  - a step: the sampler's samples, holds and output changes inside it.
 * The private state is plain data (the sampler), so FMU states are byte copies.
 */
#include <stdio.h>
#include <string.h>

#include "fmucore.h"
#include "law.h"
#include "quattro_vs_variables.h"
#include "sampler.h"

typedef struct {
    qvs_sampler sampler;
} controller;

#define VALUES(x) ((quattro_vs_values *)(x)->values)
#define SELF(x) ((controller *)(x)->model)

/* what the outputs show: the sampler's visible result */
static void show(fc_instance *x)
{
    const qvs_output *r = &SELF(x)->sampler.visible;
    quattro_vs_values *v = VALUES(x);
    memcpy(v->qdot_cmd, r->qdot_cmd, sizeof v->qdot_cmd);
    memcpy(v->e, r->e, sizeof v->e);
    memcpy(v->e_norm, r->e_norm, sizeof v->e_norm);
    memcpy(v->tau_p, r->tau_p, sizeof v->tau_p);
    v->sigma_min = r->sigma_min;
    v->status = r->status;
}

static fc_status exit_initialization(fc_instance *x)
{
    char reason[400];
    const quattro_vs_values *v = VALUES(x);
    qvs_params p;
    p.lambda = v->lambda_;
    p.l1 = v->l1;
    p.l2 = v->l2;
    p.r_A = v->r_A;
    p.r_C = v->r_C;
    p.sigma_threshold = v->sigma_threshold;
    memcpy(p.observe, v->observe, sizeof p.observe);
    qvs_sampler *s = &SELF(x)->sampler;
    if (qvs_check_params(&p, reason, sizeof reason) != QVS_STATUS_OK ||
        qvs_sampler_configure(s, &p, v->sample_period, v->latency, x->start_time, reason, sizeof reason)
            != QVS_SAMPLER_OK) {
        s->visible.status = QVS_STATUS_INVALID;
        show(x);
        fc_error(x, x->fn, "%s", reason);
        return FC_ERROR;
    }
    if (x->inputs_set)   /* set before Step Mode: they are the inputs of the start time */
        qvs_sampler_inputs_changed(s);
    show(x);
    return FC_OK;
}

static fc_status inputs_changed(fc_instance *x)
{
    if (x->mode == FC_MODE_STEP)
        qvs_sampler_inputs_changed(&SELF(x)->sampler);
    return FC_OK;
}

/* Reading an output at a sample instant after inputs were set takes the sample (direct feedthrough). */
static fc_status update(fc_instance *x, const char *fn)
{
    char reason[400];
    if (x->mode != FC_MODE_STEP)   /* no sample before Step Mode: the outputs are "no result yet" */
        return FC_OK;
    int rc = qvs_sampler_before_read(&SELF(x)->sampler, VALUES(x), reason, sizeof reason);
    show(x);
    if (rc == QVS_SAMPLER_OK)
        return FC_OK;
    fc_fail(x);
    fc_error(x, fn, "%s", reason);
    return FC_ERROR;
}

/* The gain (the one tunable parameter) set in Step Mode: the law uses it from the next sample on. The
 * sample of the current instant, if taken, and a result waiting for its latency keep the old gain. */
static fc_status tuned(fc_instance *x, unsigned int vr)
{
    char reason[400];
    quattro_vs_values *v = VALUES(x);
    qvs_sampler *s = &SELF(x)->sampler;
    qvs_params p = s->law;
    (void)vr;
    p.lambda = v->lambda_;
    if (qvs_check_params(&p, reason, sizeof reason) != QVS_STATUS_OK) {
        v->lambda_ = s->law.lambda;   /* refused: the gain in force stays, and is what a read shows */
        fc_error(x, x->fn, "%s", reason);
        return FC_ERROR;
    }
    s->law = p;
    s->has_last = false;              /* a held result was computed with the old gain */
    return FC_OK;
}

static fc_status do_step(fc_instance *x, double t, double h, fc_step_result *result)
{
    char reason[400];
    qvs_sampler *s = &SELF(x)->sampler;
    int rc = qvs_sampler_step(s, t, h, VALUES(x), reason, sizeof reason);
    show(x);
    result->last_time = qvs_sampler_time(s);
    if (rc == QVS_SAMPLER_OK)
        return FC_OK;
    if (rc == QVS_SAMPLER_FAILED)
        fc_fail(x);
    fc_error(x, x->fn, "%s", reason);
    return FC_ERROR;
}

const fc_model FC_MODEL = {
    .identifier = QVS_IDENTIFIER,
    .token = QVS_TOKEN,
    .variables = QVS_VARIABLES,
    .n_variables = QVS_N_VARIABLES,
    .values_size = sizeof(quattro_vs_values),
    .start_values = &QVS_START,
    .log_categories = QVS_LOG_CATEGORIES,
    .can_save_state = QVS_CAN_SAVE_STATE,
    .checks_own_steps = QVS_CHECKS_OWN_STEPS,
    .private_size = sizeof(controller),
    .exit_initialization = exit_initialization,
    .inputs_changed = inputs_changed,
    .update = update,
    .do_step = do_step,
    .tuned = tuned,
};
