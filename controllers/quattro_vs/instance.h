/* instance.h: the FMU instance both FMI wrappers share.
 *
 * Variables by value reference, the life cycle (instantiated, initialization,
 * step, terminated, error), error messages and FMU states live here once;
 * fmi2.c and fmi3.c only translate types, callbacks and function names.
 * Every function takes the name of the FMI function it serves, for messages,
 * and returns QVS_OK or QVS_ERROR; a NULL instance is an error, never a crash.
 */
#ifndef QVS_INSTANCE_H
#define QVS_INSTANCE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "sampler.h"

enum { QVS_OK = 0, QVS_ERROR = 1 };

typedef enum {
    QVS_MODE_INSTANTIATED = 1,
    QVS_MODE_INITIALIZATION = 2,
    QVS_MODE_STEP = 4,
    QVS_MODE_TERMINATED = 8,
    QVS_MODE_ERROR = 16
} qvs_mode;

/* How the core reports a message; the wrapper forwards it to the importer's logger. */
typedef void qvs_log_fn(void *env, const char *instance_name, const char *category, const char *message);

/* Everything an FMU state saves: plain data, so a state is a byte copy. */
typedef struct {
    qvs_mode mode;
    double start_time;
    bool inputs_set;                 /* inputs were set before Step Mode (they count as set at the start) */
    double in[QVS_N_INPUT];
    double par[QVS_N_PARAM];
    bool observe[QVS_N_OBSERVE];
    qvs_sampler sampler;
} qvs_state;

typedef struct {
    qvs_state st;
    char name[128];
    qvs_log_fn *log;                 /* NULL: no logging */
    void *log_env;
    char msg[512];
} qvs_instance;

void qvs_init(qvs_instance *x, const char *name, qvs_log_fn *log, void *log_env);
/* Log an error on behalf of an instance (or, with x NULL, drop it). */
void qvs_error(qvs_instance *x, const char *fn, const char *fmt, ...);
bool qvs_token_ok(qvs_instance *x, const char *fn, const char *token);

int qvs_set_debug_logging(qvs_instance *x, const char *fn, bool on, size_t n, const char *const categories[]);
int qvs_setup(qvs_instance *x, const char *fn, double start_time);
int qvs_enter_initialization(qvs_instance *x, const char *fn);
int qvs_exit_initialization(qvs_instance *x, const char *fn);
int qvs_terminate(qvs_instance *x, const char *fn);
int qvs_reset(qvs_instance *x, const char *fn);
int qvs_do_step(qvs_instance *x, const char *fn, double t, double h);
double qvs_time(const qvs_instance *x);

int qvs_get_float64(qvs_instance *x, const char *fn, const unsigned int vr[], size_t n, double v[]);
int qvs_set_float64(qvs_instance *x, const char *fn, const unsigned int vr[], size_t n, const double v[]);
int qvs_get_int32(qvs_instance *x, const char *fn, const unsigned int vr[], size_t n, int32_t v[]);
int qvs_set_int32(qvs_instance *x, const char *fn, const unsigned int vr[], size_t n, const int32_t v[]);
/* Booleans one at a time (FMI 2 and 3 store them differently); check the arrays first. */
bool qvs_arrays_ok(qvs_instance *x, const char *fn, const void *vr, const void *values, size_t n);
int qvs_get_bool(qvs_instance *x, const char *fn, unsigned int vr, bool *v);
int qvs_set_bool(qvs_instance *x, const char *fn, unsigned int vr, bool v);
/* Any variable of a type the FMU does not have: fine for n = 0, an error otherwise. */
int qvs_no_variables(qvs_instance *x, const char *fn, const char *type, const unsigned int vr[], size_t n);
/* A function of an interface or capability the FMU does not provide. */
int qvs_unsupported(qvs_instance *x, const char *fn, const char *why);

/* FMU states: a heap copy of qvs_state; serialized, a tagged byte copy. */
int qvs_get_state(qvs_instance *x, const char *fn, void **state);
int qvs_set_state(qvs_instance *x, const char *fn, const void *state);
int qvs_free_state(qvs_instance *x, const char *fn, void **state);
size_t qvs_serialized_size(void);
int qvs_serialize(qvs_instance *x, const char *fn, const void *state, unsigned char *bytes, size_t size);
int qvs_deserialize(qvs_instance *x, const char *fn, const unsigned char *bytes, size_t size, void **state);

#endif
