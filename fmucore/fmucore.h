/* fmucore.h: the FMI 2.0 and 3.0 Co-Simulation layer every FMU of the project is built on.
 *
 * A model (the controller, the MuJoCo plant, the measurement, ...) is plain C:
 * a struct of variable values generated from its variable table
 * (cosim/models/variables.py renders <model>_variables.h), a private state,
 * and a few functions (fc_model below). This layer does the rest once, for
 * both FMI versions: the life cycle and which call is allowed when, getting
 * and setting every FMI type by value reference with the checks the standard
 * asks for (causality, variability, mode), messages through the importer's
 * logger, FMU states and their serialization, the resource folder, and the
 * translation to the fmi2... and fmi3... functions (fmi2.c, fmi3.c).
 *
 * Every function takes the name of the FMI function it serves, for messages,
 * and a NULL instance is an error, never a crash. Value references are dense:
 * variable vr is variables[vr] of the model's table.
 */
#ifndef FMUCORE_H
#define FMUCORE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

/* status of the model's functions and of the core's; the wrappers map them to fmi2Status/fmi3Status */
typedef enum { FC_OK = 0, FC_WARNING = 1, FC_DISCARD = 2, FC_ERROR = 3, FC_FATAL = 4 } fc_status;

/* storage types of variables (FMI 3 names; FMI 2 uses Float64 = Real, Int32 = Integer, Boolean,
 * String and Enumeration). Enumerations are stored as int64_t, as FMI 3 passes them. */
typedef enum {
    FC_FLOAT64, FC_FLOAT32, FC_INT8, FC_UINT8, FC_INT16, FC_UINT16, FC_INT32, FC_UINT32, FC_INT64, FC_UINT64,
    FC_BOOLEAN, FC_STRING, FC_BINARY, FC_ENUMERATION, FC_N_TYPES
} fc_type;

typedef enum {
    FC_INDEPENDENT, FC_PARAMETER, FC_CALCULATED_PARAMETER, FC_INPUT, FC_OUTPUT, FC_LOCAL,
    FC_STRUCTURAL_PARAMETER
} fc_causality;

typedef enum { FC_CONSTANT, FC_FIXED, FC_TUNABLE, FC_DISCRETE, FC_CONTINUOUS } fc_variability;

/* one variable (FMI 2: always a scalar; FMI 3: a scalar or an array of `count` elements) */
typedef struct {
    const char *name;
    fc_type type;
    fc_causality causality;
    fc_variability variability;
    size_t offset;          /* byte offset of its first element in the model's values struct */
    size_t count;           /* elements: 1 for a scalar */
} fc_variable;

/* a Binary value as stored: bytes owned by the core */
typedef struct {
    unsigned char *data;
    size_t size;
} fc_binary;

typedef enum {
    FC_MODE_INSTANTIATED = 1,
    FC_MODE_INITIALIZATION = 2,
    FC_MODE_STEP = 4,
    FC_MODE_TERMINATED = 8,
    FC_MODE_ERROR = 16
} fc_mode;

typedef void fc_log_fn(void *env, const char *instance_name, fc_status status, const char *category,
                       const char *message);

typedef struct fc_instance fc_instance;

/* The last gets the importer made (one per FMI type it reads, up to FC_PLANS), checked once: the same
 * references read again (an importer asks for the same outputs at every communication point) skip the
 * checks and copy the runs of storage. */
#define FC_PLANS 4
#define FC_PLAN_RUNS 16
typedef struct {
    unsigned int *vr;        /* a copy of the references (malloc'ed), NULL: no plan */
    size_t nvr, nvalues, elem;
    unsigned types;
    bool outputs;            /* reads outputs (so they are brought up to date first) */
    size_t n_runs;
    size_t run_offset[FC_PLAN_RUNS], run_size[FC_PLAN_RUNS];
} fc_get_plan;

/* what a doStep reports besides its status */
typedef struct {
    bool terminate;         /* the model asks the importer to end the simulation */
    bool early_return;      /* FMI 3: stopped before t + h, at last_time */
    double last_time;       /* the time reached (s) */
} fc_step_result;

/* A model. Every function is optional (NULL: nothing to do) unless said otherwise; each returns
 * an fc_status and reports its reason with fc_error/fc_warning. */
typedef struct {
    const char *identifier;
    const char *token;                       /* instantiation token (FMI 2 guid) */
    const fc_variable *variables;            /* indexed by value reference */
    size_t n_variables;
    size_t values_size;                      /* sizeof the values struct */
    const void *start_values;                /* the values struct at instantiation */
    const char *const *log_categories;       /* NULL-terminated; the first is used for errors */
    size_t private_size;                     /* the model's own state, calloc'ed by the core (x->model) */
    bool can_save_state;                     /* FMU states: values and private state; see save/load */
    bool checks_own_steps;                   /* do_step checks t and h itself (else the core does) */

    /* x->fn names the FMI function each of these serves (fmi2Instantiate, fmi3DoStep, ...). */
    /* After instantiation (start values loaded, x->resources set): acquire what the model needs. */
    fc_status (*instantiate)(fc_instance *x);
    /* fmiExitInitializationMode: parameters are final; validate them and set the model up. */
    fc_status (*exit_initialization)(fc_instance *x);
    /* Outputs are about to be read, in Initialization or Step Mode, after inputs or parameters were
     * set or a step was taken (x->changed): bring them up to date (direct feedthrough, lazy output
     * computation, outputs calculated from the parameters in Initialization Mode). */
    fc_status (*update)(fc_instance *x, const char *fn);
    /* Advance from t by h (s). Required for Co-Simulation. */
    fc_status (*do_step)(fc_instance *x, double t, double h, fc_step_result *result);
    /* Inputs were just set (any mode; x->mode says which). */
    fc_status (*inputs_changed)(fc_instance *x);
    /* A tunable parameter was set in Step Mode. */
    fc_status (*tuned)(fc_instance *x, unsigned int vr);
    /* Release what instantiate acquired (not x->model's block, which the core frees). */
    void (*release)(fc_instance *x);
    /* FMU states of models whose private state is not plain data (pointers, libraries): the size
     * of the saved state, and writing/reading it. NULL: the private block is byte-copied. */
    size_t (*state_size)(fc_instance *x);
    fc_status (*save_state)(fc_instance *x, unsigned char *bytes);
    fc_status (*load_state)(fc_instance *x, const unsigned char *bytes);
} fc_model;

/* defined by each model (its C file), found by the core at link time */
extern const fc_model FC_MODEL;

struct fc_instance {
    const fc_model *m;
    fc_mode mode;
    int fmi_version;             /* 2 or 3 */
    const char *fn;              /* the FMI function the core is serving (fmi2DoStep, ...): set before every
                                  * call of a model's function, for its messages */
    double start_time, time;     /* s: the start, and the communication point reached */
    bool changed;                /* inputs set or a step taken since the last update() */
    bool inputs_set;             /* inputs were set before Step Mode */
    bool early_return_allowed;   /* FMI 3: the importer accepts a step that ends before t + h */
    void *values;                /* the model's values struct */
    void *model;                 /* the model's private block (private_size bytes) */
    char resources[4096];        /* the resources folder, with a trailing '/', or "" */
    char name[128];
    fc_log_fn *log;
    void *log_env;
    char msg[1024];
    fc_get_plan get_plans[FC_PLANS];
    unsigned next_plan;      /* the one a new plan replaces */
};

/* messages, printf-like; the category is the model's first (errors) */
void fc_error(fc_instance *x, const char *fn, const char *fmt, ...);
void fc_warning(fc_instance *x, const char *fn, const char *fmt, ...);
/* End the instance's usefulness: Step Mode becomes the error state (reset or restore a state to leave it). */
void fc_fail(fc_instance *x);
/* A String or Binary value the model writes (an output): the slot takes a copy, its old bytes are freed.
 * FC_ERROR (logged) when out of memory, the slot unchanged. */
fc_status fc_store_string(fc_instance *x, const char *fn, char **slot, const char *text);
fc_status fc_store_binary(fc_instance *x, const char *fn, fc_binary *slot, const unsigned char *data, size_t size);

/* life cycle (the wrappers' calls) */
fc_instance *fc_new(int fmi_version, const char *name, const char *token, const char *resources_uri,
                    bool uri_is_path, fc_log_fn *log, void *log_env, const char *fn);
void fc_free(fc_instance *x);
fc_status fc_set_debug_logging(fc_instance *x, const char *fn, bool on, size_t n, const char *const categories[]);
fc_status fc_setup(fc_instance *x, const char *fn, double start_time);
fc_status fc_enter_initialization(fc_instance *x, const char *fn);
fc_status fc_exit_initialization(fc_instance *x, const char *fn);
fc_status fc_terminate(fc_instance *x, const char *fn);
fc_status fc_reset(fc_instance *x, const char *fn);
fc_status fc_do_step(fc_instance *x, const char *fn, double t, double h, fc_step_result *result);
fc_status fc_unsupported(fc_instance *x, const char *fn, const char *why);

/* Getting and setting. `types` is a bit mask of the fc_types the FMI function may touch (e.g.
 * FMI 2 Integer: Int32 and Enumeration), `elem` the size of one element of `values` in the
 * importer's type, `convert` moves one element between the storage and the importer's type
 * (NULL: same type, memcpy). nvalues: the number of elements in `values` (FMI 3 arrays). */
typedef void fc_convert_fn(fc_type stored, void *storage, void *value, bool to_storage);
fc_status fc_get(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, void *values, size_t nvalues,
                 unsigned types, size_t elem, fc_convert_fn *convert);
fc_status fc_set(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, const void *values,
                 size_t nvalues, unsigned types, size_t elem, fc_convert_fn *convert);
/* strings and binaries (pointers valid until the value changes) */
fc_status fc_get_strings(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, const char *values[],
                         size_t nvalues);
fc_status fc_set_strings(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr,
                         const char *const values[], size_t nvalues);
fc_status fc_get_binaries(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, size_t sizes[],
                          const unsigned char *values[], size_t nvalues);
fc_status fc_set_binaries(fc_instance *x, const char *fn, const unsigned int vr[], size_t nvr, const size_t sizes[],
                          const unsigned char *const values[], size_t nvalues);

/* FMU states: an opaque heap block; serialized, a tagged byte copy of it */
fc_status fc_get_state(fc_instance *x, const char *fn, void **state);
fc_status fc_set_state(fc_instance *x, const char *fn, const void *state);
fc_status fc_free_state(fc_instance *x, const char *fn, void **state);
fc_status fc_serialized_size(fc_instance *x, const char *fn, const void *state, size_t *size);
fc_status fc_serialize(fc_instance *x, const char *fn, const void *state, unsigned char *bytes, size_t size);
fc_status fc_deserialize(fc_instance *x, const char *fn, const unsigned char *bytes, size_t size, void **state);

#define FC_BIT(type) (1u << (type))

#endif
