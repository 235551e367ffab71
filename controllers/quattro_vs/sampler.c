/* sampler.c: samples, hold and latency on an integer-nanosecond clock.
 *
 * Time is kept in integer nanoseconds because "is this a sample instant" and
 * "is this output change inside the step" must be exact comparisons; doubles
 * from a master (k * 0.001 accumulated or multiplied) are snapped to the grid
 * once, with a tolerance of 1e-6 grid spacings, and never compared again.
 */
#include "sampler.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define NS_PER_S 1e9
/* |t| above this (s) would overflow int64 nanoseconds */
#define MAX_SECONDS 9.0e9

static int64_t floor_div(int64_t a, int64_t b)
{
    int64_t q = a / b;
    return (a % b != 0 && (a < 0) != (b < 0)) ? q - 1 : q;
}

static int64_t gcd(int64_t a, int64_t b)
{
    while (b) {
        int64_t r = a % b;
        a = b;
        b = r;
    }
    return a;
}

static double seconds(int64_t ns)
{
    return (double)ns / NS_PER_S;
}

static bool is_sample_instant(const qvs_sampler *s, int64_t t_ns)
{
    return t_ns % s->period_ns == 0;
}

/* first sample instant strictly after t_ns, last one strictly before */
static int64_t sample_after(const qvs_sampler *s, int64_t t_ns)
{
    return (floor_div(t_ns, s->period_ns) + 1) * s->period_ns;
}

static int64_t sample_before(const qvs_sampler *s, int64_t t_ns)
{
    return -sample_after(s, -t_ns);
}

/* A duration (s) as whole nanoseconds; false if it is not one (to 1e-3 ns). */
static bool whole_ns(double t, int64_t *ns)
{
    if (!(isfinite(t) && fabs(t) < MAX_SECONDS))
        return false;
    double x = t * NS_PER_S, r = round(x);
    if (fabs(x - r) > 1e-3 + 1e-12 * fabs(x))
        return false;
    *ns = (int64_t)r;
    return true;
}

/* A time (s) snapped to the grid, if within 1e-6 grid spacings of a grid point. */
static bool on_grid(const qvs_sampler *s, double t, int64_t *ns)
{
    if (!(isfinite(t) && fabs(t) < MAX_SECONDS))
        return false;
    double k = t * NS_PER_S / (double)s->grid_ns, r = round(k);
    if (fabs(k - r) > 1e-6)
        return false;
    *ns = (int64_t)r * s->grid_ns;
    return true;
}

int qvs_sampler_configure(qvs_sampler *s, const qvs_params *law, double period, double latency,
                          double start_time, char *msg, size_t msg_size)
{
    int64_t period_ns, latency_ns;
    memset(s, 0, sizeof *s);
    if (!(period > 0.0) || !whole_ns(period, &period_ns) || period_ns < 1) {
        snprintf(msg, msg_size, "parameter sample_period = %.9g s must be a positive whole number of "
                                "nanoseconds", period);
        return QVS_SAMPLER_REJECTED;
    }
    if (!(latency >= 0.0) || !whole_ns(latency, &latency_ns) || latency_ns >= period_ns) {
        snprintf(msg, msg_size, "parameter latency = %.9g s must lie in [0, sample_period) = [0, %.9g) s, "
                                "in whole nanoseconds", latency, period);
        return QVS_SAMPLER_REJECTED;
    }
    s->law = *law;
    s->period_ns = period_ns;
    s->latency_ns = latency_ns;
    s->grid_ns = latency_ns == 0 ? period_ns : gcd(period_ns, latency_ns);
    if (!on_grid(s, start_time, &s->now_ns)) {
        snprintf(msg, msg_size, "start time %.9g s is not on the controller's time grid: multiples of "
                                "%.9g s (the gcd of sample_period and latency)", start_time, seconds(s->grid_ns));
        return QVS_SAMPLER_REJECTED;
    }
    s->visible.status = QVS_STATUS_OK;
    return QVS_SAMPLER_OK;
}

void qvs_sampler_inputs_changed(qvs_sampler *s)
{
    s->inputs_version++;
    s->inputs_set_now = true;
}

double qvs_sampler_time(const qvs_sampler *s)
{
    return seconds(s->now_ns);
}

/* The result for the current inputs, computed once per input version. */
static int compute(qvs_sampler *s, const quattro_vs_values *in, int64_t at_ns, char *msg, size_t msg_size)
{
    if (s->has_last && s->last_version == s->inputs_version)
        return QVS_SAMPLER_OK;
    char reason[256];
    qvs_result r;
    if (qvs_law(&s->law, (const double (*)[3])in->u, (const double (*)[3])in->u_d, in->q, &s->warm, &r, reason,
                sizeof reason) == QVS_STATUS_INVALID) {
        /* FMI: after an error the run stops here; the outputs keep the last valid values */
        s->now_ns = at_ns;
        s->has_pending = false;
        s->visible.status = QVS_STATUS_INVALID;
        snprintf(msg, msg_size, "sample at t = %.9g s: %s; status = 2, the other outputs hold their last "
                                "valid values", seconds(at_ns), reason);
        return QVS_SAMPLER_FAILED;
    }
    s->last = r;
    s->last_version = s->inputs_version;
    s->has_last = true;
    return QVS_SAMPLER_OK;
}

static void publish(qvs_sampler *s, int64_t sampled_ns)
{
    if (s->latency_ns == 0) {
        s->visible = s->last;
    } else {
        s->pending = s->last;
        s->pending_ns = sampled_ns + s->latency_ns;
        s->has_pending = true;
    }
}

static int sample_now(qvs_sampler *s, const quattro_vs_values *in, char *msg, size_t msg_size)
{
    s->sampled_now = true;
    int rc = compute(s, in, s->now_ns, msg, msg_size);
    if (rc == QVS_SAMPLER_OK)
        publish(s, s->now_ns);
    return rc;
}

int qvs_sampler_before_read(qvs_sampler *s, const quattro_vs_values *in, char *msg, size_t msg_size)
{
    if (!s->inputs_set_now || s->sampled_now || !is_sample_instant(s, s->now_ns))
        return QVS_SAMPLER_OK;
    return sample_now(s, in, msg, msg_size);
}

int qvs_sampler_step(qvs_sampler *s, double t, double h, const quattro_vs_values *in, char *msg, size_t msg_size)
{
    int64_t t_ns, end_ns;
    const double grid = seconds(s->grid_ns);

    if (!(isfinite(h) && h > 0.0)) {
        snprintf(msg, msg_size, "step size h = %.9g s must be positive and finite", h);
        return QVS_SAMPLER_REJECTED;
    }
    if (!on_grid(s, t, &t_ns)) {
        snprintf(msg, msg_size, "communication point t = %.9g s is not on the controller's time grid of "
                                "%.9g s (the gcd of sample_period = %.9g s and latency = %.9g s)",
                 t, grid, seconds(s->period_ns), seconds(s->latency_ns));
        return QVS_SAMPLER_REJECTED;
    }
    if (t_ns != s->now_ns) {
        snprintf(msg, msg_size, "communication point t = %.9g s is not the FMU's time %.9g s (where the "
                                "last step ended)", t, seconds(s->now_ns));
        return QVS_SAMPLER_REJECTED;
    }
    if (!on_grid(s, t + h, &end_ns)) {
        double below = grid * floor(h / grid), above = below + grid;
        char nearest[96];
        if (below > 0.0)
            snprintf(nearest, sizeof nearest, "the nearest are %.9g s and %.9g s", below, above);
        else
            snprintf(nearest, sizeof nearest, "the nearest is %.9g s", above);
        snprintf(msg, msg_size, "step from t = %.9g s by h = %.9g s ends off the controller's time grid of "
                                "%.9g s (the gcd of sample_period = %.9g s and latency = %.9g s): valid h "
                                "are multiples of %.9g s; %s",
                 t, h, grid, seconds(s->period_ns), seconds(s->latency_ns), grid, nearest);
        return QVS_SAMPLER_REJECTED;
    }
    if (end_ns <= t_ns) {   /* h below half a grid spacing snaps to an empty step */
        snprintf(msg, msg_size, "step size h = %.9g s is shorter than the controller's time grid of %.9g s",
                 h, grid);
        return QVS_SAMPLER_REJECTED;
    }

    /* the sample at the step's start, unless a read already took it */
    if (is_sample_instant(s, s->now_ns) && !s->sampled_now) {
        int rc = sample_now(s, in, msg, msg_size);
        if (rc != QVS_SAMPLER_OK)
            return rc;
    }
    /* its output change (L < T puts it before the next sample) */
    if (s->has_pending && s->pending_ns <= end_ns) {
        s->visible = s->pending;
        s->has_pending = false;
    }
    /* samples strictly inside the step all see the held inputs, hence one result */
    int64_t first = sample_after(s, s->now_ns);
    if (first < end_ns) {
        int64_t last = sample_before(s, end_ns);
        int rc = compute(s, in, first, msg, msg_size);
        if (rc != QVS_SAMPLER_OK)
            return rc;
        if (last + s->latency_ns <= end_ns || last > first)
            s->visible = s->last;   /* shown from last + L, or already from first + L < last */
        if (last + s->latency_ns > end_ns) {
            s->pending = s->last;
            s->pending_ns = last + s->latency_ns;
            s->has_pending = true;
        }
    }
    s->now_ns = end_ns;
    s->sampled_now = false;
    s->inputs_set_now = false;
    return QVS_SAMPLER_OK;
}
