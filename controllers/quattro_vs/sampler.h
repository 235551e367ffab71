/* sampler.h: the controller's clock. Samples at t_k = k T, zero-order hold,
 * output latency L (0 <= L < T), on integer nanoseconds.
 *
 * The semantics (docs/controller-fmu.md, decided for the project):
 *  - a result R_k is computed at t_k from the inputs of that instant and is
 *    the output on [t_k + L, t_{k+1} + L); before the first one, zeros, status 0;
 *  - the sample at t_k is taken lazily: the first time, with the clock at t_k,
 *    that outputs are read after inputs were set, or that a step starts;
 *  - a step (t, t + h] takes the samples strictly inside it with the inputs
 *    held since it started, applies the output changes up to and including
 *    t + h, and leaves the sample at t + h for the inputs of that instant;
 *  - t and t + h must lie on the grid gcd(T, L) (T if L = 0), so that every
 *    sample and every output change falls on a communication point.
 */
#ifndef QVS_SAMPLER_H
#define QVS_SAMPLER_H

#include <stdint.h>

#include "law.h"
#include "quattro_vs_variables.h"

/* what the outputs show: a result of the law, or zeros and status 0 before the first one */
typedef qvs_result qvs_output;

enum {
    QVS_SAMPLER_OK = 0,
    QVS_SAMPLER_REJECTED = 1,   /* the call was refused and changed nothing (e.g. a step off the grid) */
    QVS_SAMPLER_FAILED = 2      /* a sample met invalid input: status 2, outputs hold, the run cannot go on */
};

/* Plain data (no pointers): an FMU state is a copy of it. */
typedef struct {
    qvs_params law;
    int64_t period_ns, latency_ns, grid_ns;
    int64_t now_ns;
    bool sampled_now;          /* the sample at now_ns, when now_ns is a sample instant, was taken */
    bool inputs_set_now;       /* inputs were set since the clock reached now_ns */
    qvs_output visible;        /* what the outputs show */
    qvs_output pending;        /* a result waiting for its output instant pending_ns */
    int64_t pending_ns;
    bool has_pending;
    /* the last result computed and the inputs it was computed from: a long step
     * samples many times with the same held inputs, and computes once */
    qvs_output last;
    uint64_t last_version, inputs_version;
    bool has_last;
    qvs_warm warm;             /* where the next sample's SVDs start */
} qvs_sampler;

/* Reset the clock to start_time (s) with the given law parameters, sample period and latency (s).
 * Returns QVS_SAMPLER_OK or QVS_SAMPLER_REJECTED with the reason in msg. */
int qvs_sampler_configure(qvs_sampler *s, const qvs_params *law, double period, double latency,
                          double start_time, char *msg, size_t msg_size);

/* The inputs were just set (at the current time). */
void qvs_sampler_inputs_changed(qvs_sampler *s);

/* Outputs are about to be read: take the sample now if it is due, with the FMU's current inputs. */
int qvs_sampler_before_read(qvs_sampler *s, const quattro_vs_values *in, char *msg, size_t msg_size);

/* Advance from t by h (s), processing every sample and output change in (t, t + h]. */
int qvs_sampler_step(qvs_sampler *s, double t, double h, const quattro_vs_values *in, char *msg, size_t msg_size);

/* The clock (s). */
double qvs_sampler_time(const qvs_sampler *s);

#endif
