/* probe.c: a test FMU of every FMI type (tests/master/probe_fmu.py describes it).
 *
 * With k = round(t / 1 ms) the step count at the FMU's time t:
 *   y_f64 = 0.5 k + 0.125          y_f32 = (float)(0.1 k)
 *   y_i8  = k mod 256 - 128        y_u8  = 53 k mod 256
 *   y_i16 = -30000 + (1001 k mod 60000)    y_u16 = 65535 - (k mod 65536)
 *   y_i32 = -2000000000 + 123457 k         y_u32 = 4000000000 + k
 *   y_i64 = -9000000000000000000 + 1000000007 k    y_u64 = 18000000000000000000 + k
 *   y_bool = (k mod 3 == 0)        y_enum = 1 + k mod 3
 *   y_str = "step <k>"             y_bin = {k & 255, 0, 255, (k >> 8) & 255}
 *   y_arr[j] = (j + 1) k           y_mat[a][b] = 10 k + 2 a + b
 * and e_X = x_X, at the same instant (direct feedthrough). The String and Binary variables are
 * left out of one build (the compiled engine's test): their code depends on their macros.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmucore.h"
#include "probe_variables.h"

#define VALUES(x) ((probe_values *)(x)->values)

static int64_t step_count(const fc_instance *x)
{
    return (int64_t)llround(x->time * 1000.0);
}

static fc_status exit_initialization(fc_instance *x)
{
    const probe_values *v = VALUES(x);
    const char *fn = x->fn;
    if (!(isfinite(v->stop_at) && v->stop_at >= 0.0 && isfinite(v->early_at) && v->early_at >= 0.0
          && isfinite(v->fail_at) && v->fail_at >= 0.0)) {
        fc_error(x, fn, "stop_at = %g s, early_at = %g s and fail_at = %g s must be 0 or positive", v->stop_at,
                 v->early_at, v->fail_at);
        return FC_ERROR;
    }
#if PRB_FMI_VERSION == 3
    if (v->n != 3) {
        fc_error(x, fn, "structural parameter n = %llu: this probe's arrays have 3 elements only",
                 (unsigned long long)v->n);
        return FC_ERROR;
    }
#endif
    return FC_OK;
}

static fc_status update(fc_instance *x, const char *fn)
{
    probe_values *v = VALUES(x);
    const int64_t k = step_count(x);
    v->y_f64 = 0.5 * (double)k + 0.125;
    v->y_f32 = (float)(0.1 * (double)k);
    v->y_i8 = (int8_t)(k % 256 - 128);
    v->y_u8 = (uint8_t)((k * 53) % 256);
    v->y_i16 = (int16_t)(-30000 + (k * 1001) % 60000);
    v->y_u16 = (uint16_t)(65535 - k % 65536);
    v->y_i32 = (int32_t)(INT64_C(-2000000000) + k * 123457);
    v->y_u32 = (uint32_t)(UINT64_C(4000000000) + (uint64_t)k);
    v->y_i64 = INT64_C(-9000000000000000000) + k * INT64_C(1000000007);
    v->y_u64 = UINT64_C(18000000000000000000) + (uint64_t)k;
    v->y_bool = k % 3 == 0;
    v->y_enum = 1 + k % 3;
#ifdef PRB_VR_Y_STR
    char text[32];
    snprintf(text, sizeof text, "step %lld", (long long)k);
    if (fc_store_string(x, fn, &v->y_str, text) != FC_OK)
        return FC_ERROR;
#endif
    for (int j = 0; j < 3; j++)
        v->y_arr[j] = (double)((j + 1) * k);
    for (int a = 0; a < 2; a++)
        for (int b = 0; b < 2; b++)
            v->y_mat[a][b] = (int32_t)(10 * k + 2 * a + b);

    v->e_f64 = v->x_f64, v->e_f32 = v->x_f32;
    v->e_i8 = v->x_i8, v->e_u8 = v->x_u8, v->e_i16 = v->x_i16, v->e_u16 = v->x_u16;
    v->e_i32 = v->x_i32, v->e_u32 = v->x_u32, v->e_i64 = v->x_i64, v->e_u64 = v->x_u64;
    v->e_bool = v->x_bool, v->e_enum = v->x_enum;
    memcpy(v->e_arr, v->x_arr, sizeof v->e_arr);
#ifdef PRB_VR_Y_STR
    if (fc_store_string(x, fn, &v->e_str, v->x_str ? v->x_str : "") != FC_OK)
        return FC_ERROR;
#endif
#ifdef PRB_VR_Y_BIN
    /* Binary exists in FMI 3 only: in an FMI 2 build its storage is not the core's to free */
    const unsigned char bin[4] = {(unsigned char)(k & 255), 0, 255, (unsigned char)((k >> 8) & 255)};
    if (fc_store_binary(x, fn, &v->y_bin, bin, sizeof bin) != FC_OK
        || fc_store_binary(x, fn, &v->e_bin, v->x_bin.data, v->x_bin.size) != FC_OK)
        return FC_ERROR;
#endif
    return FC_OK;
}

static fc_status do_step(fc_instance *x, double t, double h, fc_step_result *result)
{
    const probe_values *v = VALUES(x);
    const double eps = 1e-9 * h;
    if (v->early_at > 0.0 && x->early_return_allowed && t < v->early_at - eps && v->early_at < t + h - eps) {
        result->early_return = true;
        result->last_time = v->early_at;
        return FC_OK;
    }
    if (v->fail_at > 0.0 && t + h >= v->fail_at - eps) {
        fc_error(x, x->fn, "failing as asked (fail_at = %g s) in the step from t = %g s", v->fail_at, t);
        return FC_ERROR;
    }
    if (v->stop_at > 0.0 && t + h >= v->stop_at - eps)
        result->terminate = true;
    return FC_OK;
}

const fc_model FC_MODEL = {
    .identifier = PRB_IDENTIFIER,
    .token = PRB_TOKEN,
    .variables = PRB_VARIABLES,
    .n_variables = PRB_N_VARIABLES,
    .values_size = sizeof(probe_values),
    .start_values = &PRB_START,
    .log_categories = PRB_LOG_CATEGORIES,
    .can_save_state = PRB_CAN_SAVE_STATE,
    .checks_own_steps = PRB_CHECKS_OWN_STEPS,
    .exit_initialization = exit_initialization,
    .update = update,
    .do_step = do_step,
};
