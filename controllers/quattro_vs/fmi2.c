/* fmi2.c: the FMI 2.0 Co-Simulation interface over instance.c. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "instance.h"

/* fmi2Real/fmi2Integer must be the core's double/int32_t for the arrays to pass through */
typedef char assert_real_is_double[sizeof(fmi2Real) == sizeof(double) ? 1 : -1];
typedef char assert_integer_is_int32[sizeof(fmi2Integer) == sizeof(int32_t) ? 1 : -1];

typedef struct {
    qvs_instance core;              /* first member: an fmi2Component is also a qvs_instance* */
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment env;
} fmu2;

#define CORE(c) ((qvs_instance *)(c))
#define STATUS(rc) ((rc) == QVS_OK ? fmi2OK : fmi2Error)

static void forward_log(void *env, const char *instance_name, const char *category, const char *message)
{
    fmu2 *x = env;
    if (x->logger)   /* the logger is printf-like: never pass a message as its format */
        x->logger(x->env, instance_name, fmi2Error, category, "%s", message);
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
    return STATUS(qvs_set_debug_logging(CORE(c), "fmi2SetDebugLogging", loggingOn != fmi2False, nCategories,
                                        categories));
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuResourceLocation;
    (void)visible;
    (void)loggingOn;
    /* calloc, not functions->allocateMemory: the description says canNotUseMemoryManagementFunctions */
    fmu2 *x = calloc(1, sizeof *x);
    if (!x)
        return NULL;
    qvs_init(&x->core, instanceName, forward_log, x);
    if (functions) {   /* copied: the importer's struct need not outlive this call */
        x->logger = functions->logger;
        x->env = functions->componentEnvironment;
    }
    if (fmuType != fmi2CoSimulation) {
        qvs_error(&x->core, "fmi2Instantiate", "this FMU implements Co-Simulation only");
        free(x);
        return NULL;
    }
    if (!qvs_token_ok(&x->core, "fmi2Instantiate", fmuGUID)) {
        free(x);
        return NULL;
    }
    return x;
}

void fmi2FreeInstance(fmi2Component c)
{
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    return STATUS(qvs_setup(CORE(c), "fmi2SetupExperiment", startTime));
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return STATUS(qvs_enter_initialization(CORE(c), "fmi2EnterInitializationMode"));
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return STATUS(qvs_exit_initialization(CORE(c), "fmi2ExitInitializationMode"));
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    return STATUS(qvs_terminate(CORE(c), "fmi2Terminate"));
}

fmi2Status fmi2Reset(fmi2Component c)
{
    return STATUS(qvs_reset(CORE(c), "fmi2Reset"));
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return STATUS(qvs_get_float64(CORE(c), "fmi2GetReal", vr, nvr, value));
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return STATUS(qvs_get_int32(CORE(c), "fmi2GetInteger", vr, nvr, (int32_t *)value));
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    if (!c || !qvs_arrays_ok(CORE(c), "fmi2GetBoolean", vr, value, nvr))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        bool b;
        if (qvs_get_bool(CORE(c), "fmi2GetBoolean", vr[i], &b) != QVS_OK)
            return fmi2Error;
        value[i] = b ? fmi2True : fmi2False;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    (void)value;
    return STATUS(qvs_no_variables(CORE(c), "fmi2GetString", "String", vr, nvr));
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return STATUS(qvs_set_float64(CORE(c), "fmi2SetReal", vr, nvr, value));
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return STATUS(qvs_set_int32(CORE(c), "fmi2SetInteger", vr, nvr, (const int32_t *)value));
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    if (!c || !qvs_arrays_ok(CORE(c), "fmi2SetBoolean", vr, value, nvr))
        return fmi2Error;
    for (size_t i = 0; i < nvr; i++)
        if (qvs_set_bool(CORE(c), "fmi2SetBoolean", vr[i], value[i] != fmi2False) != QVS_OK)
            return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    (void)value;
    return STATUS(qvs_no_variables(CORE(c), "fmi2SetString", "String", vr, nvr));
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return STATUS(qvs_get_state(CORE(c), "fmi2GetFMUstate", FMUstate));
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    return STATUS(qvs_set_state(CORE(c), "fmi2SetFMUstate", FMUstate));
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    return STATUS(qvs_free_state(CORE(c), "fmi2FreeFMUstate", FMUstate));
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    if (!c || !size)
        return fmi2Error;
    *size = qvs_serialized_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    return STATUS(qvs_serialize(CORE(c), "fmi2SerializeFMUstate", FMUstate, (unsigned char *)serializedState, size));
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    return STATUS(qvs_deserialize(CORE(c), "fmi2DeSerializeFMUstate", (const unsigned char *)serializedState, size,
                                  FMUstate));
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref, (void)nUnknown, (void)vKnown_ref, (void)nKnown, (void)dvKnown, (void)dvUnknown;
    return STATUS(qvs_unsupported(CORE(c), "fmi2GetDirectionalDerivative", "providesDirectionalDerivative is false"));
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return STATUS(qvs_unsupported(CORE(c), "fmi2SetRealInputDerivatives",
                                  "canInterpolateInputs is false: inputs are sampled, not interpolated"));
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr, (void)nvr, (void)order, (void)value;
    return STATUS(qvs_unsupported(CORE(c), "fmi2GetRealOutputDerivatives",
                                  "maxOutputDerivativeOrder is 0: outputs are piecewise constant"));
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    return STATUS(qvs_do_step(CORE(c), "fmi2DoStep", currentCommunicationPoint, communicationStepSize));
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return STATUS(qvs_unsupported(CORE(c), "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending"));
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s, (void)value;
    return STATUS(qvs_unsupported(CORE(c), "fmi2GetStatus", "fmi2DoStep is synchronous"));
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    if (!c || !value)
        return fmi2Error;
    if (s != fmi2LastSuccessfulTime)
        return STATUS(qvs_unsupported(CORE(c), "fmi2GetRealStatus", "only fmi2LastSuccessfulTime is a Real status"));
    *value = qvs_time(CORE(c));
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s, (void)value;
    return STATUS(qvs_unsupported(CORE(c), "fmi2GetIntegerStatus", "there is no Integer status"));
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    if (!c || !value)
        return fmi2Error;
    if (s != fmi2Terminated)
        return STATUS(qvs_unsupported(CORE(c), "fmi2GetBooleanStatus", "only fmi2Terminated is a Boolean status"));
    *value = fmi2False;   /* the controller never asks to end a run */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s, (void)value;
    return STATUS(qvs_unsupported(CORE(c), "fmi2GetStringStatus", "there is no String status"));
}
