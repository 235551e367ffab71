/* fmi2.c: the FMI 2.0 Co-Simulation interface over fmucore.c. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmucore.h"

typedef char assert_real_is_double[sizeof(fmi2Real) == sizeof(double) ? 1 : -1];
typedef char assert_integer_is_int32[sizeof(fmi2Integer) == sizeof(int32_t) ? 1 : -1];
typedef char assert_vr_is_unsigned[sizeof(fmi2ValueReference) == sizeof(unsigned int) ? 1 : -1];

/* the instance and what FMI 2 needs besides: the logger and whether the model asked to stop */
typedef struct {
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
    bool terminated;
} fmu2;

static fmi2Status status2(fc_status rc)
{
    switch (rc) {
    case FC_OK: return fmi2OK;
    case FC_WARNING: return fmi2Warning;
    case FC_DISCARD: return fmi2Discard;
    case FC_ERROR: return fmi2Error;
    default: return fmi2Fatal;
    }
}

#define CORE(c) ((fc_instance *)(c))
#define WRAP(c) ((fmu2 *)CORE(c)->log_env)

static void forward_log(void *env, const char *instance_name, fc_status status, const char *category,
                        const char *message)
{
    fmu2 *w = env;
    if (w && w->logger)   /* the logger is printf-like: never pass a message as its format */
        w->logger(w->env, instance_name, status2(status), category, "%s", message);
}

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    return status2(fc_set_debug_logging(CORE(c), "fmi2SetDebugLogging", loggingOn != fmi2False, nCategories,
                                        categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)visible, (void)loggingOn;
    /* calloc, not functions->allocateMemory: the description says canNotUseMemoryManagementFunctions */
    fmu2 *w = calloc(1, sizeof *w);
    if (!w)
        return NULL;
    if (functions) {   /* copied: the importer's struct need not outlive this call */
        w->logger = functions->logger;
        w->env = functions->componentEnvironment;
    }
    if (fmuType != fmi2CoSimulation) {
        if (w->logger)
            w->logger(w->env, instanceName ? instanceName : "", fmi2Error, "logStatusError", "%s",
                      "fmi2Instantiate: this FMU implements Co-Simulation only");
        free(w);
        return NULL;
    }
    fc_instance *x = fc_new(2, instanceName, fmuGUID, fmuResourceLocation, false, forward_log, w, "fmi2Instantiate");
    if (!x)
        free(w);
    return x;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (!c)
        return;
    fmu2 *w = WRAP(c);
    fc_free(CORE(c));
    free(w);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    return status2(fc_setup(CORE(c), "fmi2SetupExperiment", startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return status2(fc_enter_initialization(CORE(c), "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return status2(fc_exit_initialization(CORE(c), "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return status2(fc_terminate(CORE(c), "fmi2Terminate"));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    if (c)
        WRAP(c)->terminated = false;
    return status2(fc_reset(CORE(c), "fmi2Reset"));
}

/* ---- variables -------------------------------------------------------------------------------- */

static void integer2(fc_type stored, void *storage, void *value, bool to_storage)
{
    if (stored == FC_INT32) {
        if (to_storage)
            *(int32_t *)storage = *(fmi2Integer *)value;
        else
            *(fmi2Integer *)value = *(int32_t *)storage;
    } else {   /* an enumeration, stored as int64 */
        if (to_storage)
            *(int64_t *)storage = *(fmi2Integer *)value;
        else
            *(fmi2Integer *)value = (fmi2Integer) * (int64_t *)storage;
    }
}

static void boolean2(fc_type stored, void *storage, void *value, bool to_storage)
{
    (void)stored;
    if (to_storage)
        *(bool *)storage = *(fmi2Boolean *)value != fmi2False;
    else
        *(fmi2Boolean *)value = *(bool *)storage ? fmi2True : fmi2False;
}

#define INTEGER_TYPES (FC_BIT(FC_INT32) | FC_BIT(FC_ENUMERATION))

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return status2(fc_get(CORE(c), "fmi2GetReal", vr, nvr, value, nvr, FC_BIT(FC_FLOAT64), sizeof *value, NULL));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return status2(fc_get(CORE(c), "fmi2GetInteger", vr, nvr, value, nvr, INTEGER_TYPES, sizeof *value, integer2));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return status2(fc_get(CORE(c), "fmi2GetBoolean", vr, nvr, value, nvr, FC_BIT(FC_BOOLEAN), sizeof *value,
                          boolean2));
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    return status2(fc_get_strings(CORE(c), "fmi2GetString", vr, nvr, value, nvr));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return status2(fc_set(CORE(c), "fmi2SetReal", vr, nvr, value, nvr, FC_BIT(FC_FLOAT64), sizeof *value, NULL));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return status2(fc_set(CORE(c), "fmi2SetInteger", vr, nvr, value, nvr, INTEGER_TYPES, sizeof *value, integer2));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    return status2(fc_set(CORE(c), "fmi2SetBoolean", vr, nvr, value, nvr, FC_BIT(FC_BOOLEAN), sizeof *value,
                          boolean2));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return status2(fc_set_strings(CORE(c), "fmi2SetString", vr, nvr, value, nvr));
}

/* ---- states ----------------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return status2(fc_get_state(CORE(c), "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    return status2(fc_set_state(CORE(c), "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return status2(fc_free_state(CORE(c), "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    return status2(fc_serialized_size(CORE(c), "fmi2SerializedFMUstateSize", FMUstate, size));
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    return status2(fc_serialize(CORE(c), "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    return status2(fc_deserialize(CORE(c), "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size,
                                  FMUstate));
}

/* ---- not provided ----------------------------------------------------------------------------- */

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return status2(fc_unsupported(CORE(c), "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false"));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return status2(fc_unsupported(CORE(c), "fmi2SetRealInputDerivatives",
                                  "canInterpolateInputs is false: inputs are held over a step"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return status2(fc_unsupported(CORE(c), "fmi2GetRealOutputDerivatives", "maxOutputDerivativeOrder is 0"));
}

/* ---- stepping --------------------------------------------------------------------------------- */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    fc_step_result r;
    fc_status rc = fc_do_step(CORE(c), "fmi2DoStep", currentCommunicationPoint, communicationStepSize, &r);
    if (c && r.terminate && rc <= FC_WARNING) {
        /* FMI 2 has no flag for it: the step is discarded and fmi2Terminated says why */
        WRAP(c)->terminated = true;
        return fmi2Discard;
    }
    return status2(rc);
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return status2(fc_unsupported(CORE(c), "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending"));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s, (void)value;
    return status2(fc_unsupported(CORE(c), "fmi2GetStatus", "fmi2DoStep is synchronous"));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (!c || !value)
        return fmi2Error;
    if (s != fmi2LastSuccessfulTime)
        return status2(fc_unsupported(CORE(c), "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is a Real status"));
    *value = CORE(c)->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s, (void)value;
    return status2(fc_unsupported(CORE(c), "fmi2GetIntegerStatus", "there is no Integer status"));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (!c || !value)
        return fmi2Error;
    if (s != fmi2Terminated)
        return status2(fc_unsupported(CORE(c), "fmi2GetBooleanStatus", "only fmi2Terminated is a Boolean status"));
    *value = WRAP(c)->terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s, (void)value;
    return status2(fc_unsupported(CORE(c), "fmi2GetStringStatus", "there is no String status"));
}
