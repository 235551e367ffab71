/* guard.c: see guard.h. */
#include "guard.h"

#include <stdio.h>
#include <string.h>

#include "mujoco_api.h"

static mj_guard *current;

static void on_error(const char *message)
{
    mj_guard *g = current;
    if (!g) {   /* not ours (cannot happen while installed); hand it on */
        return;
    }
    snprintf(g->error, sizeof g->error, "%s", message ? message : "(no message)");
    g->failed = 1;
    longjmp(g->jump, 1);
}

static void on_warning(const char *message)
{
    mj_guard *g = current;
    if (!g)
        return;
    size_t n = strlen(g->warning);
    snprintf(g->warning + n, sizeof g->warning - n, "%s%s", n ? "; " : "", message ? message : "");
}

void guard_enter(mj_guard *g)
{
    g->failed = 0;
    g->error[0] = g->warning[0] = '\0';
    g->previous_error = mju_user_error;
    g->previous_warning = mju_user_warning;
    g->outer = current;
    current = g;
    mju_user_error = on_error;
    mju_user_warning = on_warning;
}

fc_status guard_end(mj_guard *g, fc_instance *x, const char *fn)
{
    mju_user_error = g->previous_error;
    mju_user_warning = g->previous_warning;
    current = g->outer;
    if (g->warning[0])
        fc_warning(x, fn, "MuJoCo warned: %s", g->warning);
    if (!g->failed)
        return FC_OK;
    fc_error(x, fn, "MuJoCo failed: %s", g->error);
    fc_fail(x);
    return FC_ERROR;
}
