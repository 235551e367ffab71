/* fmi3.c: the FMI 3.0 Co-Simulation interface over fmucore.c.
 *
 * FMI 3 binaries export every function of the standard; those of interfaces the
 * project's FMUs do not implement (Model Exchange, Scheduled Execution, clocks,
 * event mode, configuration mode) log why and return fmi3Error.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmucore.h"

typedef char assert_float64_is_double[sizeof(fmi3Float64) == sizeof(double) ? 1 : -1];
typedef char assert_boolean_is_bool[sizeof(fmi3Boolean) == sizeof(bool) ? 1 : -1];
typedef char assert_vr_is_unsigned[sizeof(fmi3ValueReference) == sizeof(unsigned int) ? 1 : -1];

typedef struct {
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment env;
} fmu3;

static fmi3Status status3(fc_status rc)
{
    switch (rc) {
    case FC_OK: return fmi3OK;
    case FC_WARNING: return fmi3Warning;
    case FC_DISCARD: return fmi3Discard;
    case FC_ERROR: return fmi3Error;
    default: return fmi3Fatal;
    }
}

#define CORE(instance) ((fc_instance *)(instance))

static void forward_log(void *env, const char *instance_name, fc_status status, const char *category,
                        const char *message)
{
    fmu3 *w = env;
    (void)instance_name;   /* FMI 3 identifies the instance by its environment */
    if (w && w->log_message)
        w->log_message(w->env, status3(status), category, message);
}

static void refuse(fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage, const char *fn, const char *why)
{
    if (logMessage) {
        char msg[256];
        strcpy(msg, fn);
        strncat(msg, ": ", sizeof msg - strlen(msg) - 1);
        strncat(msg, why, sizeof msg - strlen(msg) - 1);
        logMessage(env, fmi3Error, "logStatusError", msg);
    }
}

/* ---- common functions ------------------------------------------------------------------------ */

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    return status3(fc_set_debug_logging(CORE(instance), "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    refuse(instanceEnvironment, logMessage, "fmi3InstantiateModelExchange", "this FMU implements Co-Simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    /* no event mode (hasEventMode is false) and no intermediate updates: those flags only permit
     * behaviour these FMUs never ask for; a model returns early only when the importer allows it */
    (void)visible, (void)loggingOn, (void)eventModeUsed;
    (void)requiredIntermediateVariables, (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    fmu3 *w = calloc(1, sizeof *w);
    if (!w)
        return NULL;
    w->log_message = logMessage;
    w->env = instanceEnvironment;
    fc_instance *x = fc_new(3, instanceName, instantiationToken, resourcePath, true, forward_log, w,
                            "fmi3InstantiateCoSimulation");
    if (!x)
        free(w);
    else
        x->early_return_allowed = earlyReturnAllowed;
    return x;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName, (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    refuse(instanceEnvironment, logMessage, "fmi3InstantiateScheduledExecution",
           "this FMU implements Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (!instance)
        return;
    void *w = CORE(instance)->log_env;
    fc_free(CORE(instance));
    free(w);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    const char *fn = "fmi3EnterInitializationMode";
    if (fc_setup(CORE(instance), fn, startTime) != FC_OK)
        return fmi3Error;
    return status3(fc_enter_initialization(CORE(instance), fn));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return status3(fc_exit_initialization(CORE(instance), "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return status3(fc_unsupported(CORE(instance), "fmi3EnterEventMode", "hasEventMode is false"));
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return status3(fc_terminate(CORE(instance), "fmi3Terminate"));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    return status3(fc_reset(CORE(instance), "fmi3Reset"));
}

/* ---- getting and setting variables ----------------------------------------------------------- */

/* numeric types: stored as the FMI 3 type itself, so values pass through unconverted */
#define NUMERIC(NAME, CTYPE, TYPES)                                                                        \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],           \
                             size_t nValueReferences, CTYPE values[], size_t nValues)                     \
    {                                                                                                      \
        return status3(fc_get(CORE(instance), "fmi3Get" #NAME, valueReferences, nValueReferences, values,  \
                              nValues, TYPES, sizeof(CTYPE), NULL));                                       \
    }                                                                                                      \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],           \
                             size_t nValueReferences, const CTYPE values[], size_t nValues)               \
    {                                                                                                      \
        return status3(fc_set(CORE(instance), "fmi3Set" #NAME, valueReferences, nValueReferences, values,  \
                              nValues, TYPES, sizeof(CTYPE), NULL));                                       \
    }

NUMERIC(Float64, fmi3Float64, FC_BIT(FC_FLOAT64))
NUMERIC(Float32, fmi3Float32, FC_BIT(FC_FLOAT32))
NUMERIC(Int8, fmi3Int8, FC_BIT(FC_INT8))
NUMERIC(UInt8, fmi3UInt8, FC_BIT(FC_UINT8))
NUMERIC(Int16, fmi3Int16, FC_BIT(FC_INT16))
NUMERIC(UInt16, fmi3UInt16, FC_BIT(FC_UINT16))
NUMERIC(Int32, fmi3Int32, FC_BIT(FC_INT32))
NUMERIC(UInt32, fmi3UInt32, FC_BIT(FC_UINT32))
NUMERIC(Int64, fmi3Int64, FC_BIT(FC_INT64) | FC_BIT(FC_ENUMERATION))   /* enumerations travel as Int64 */
NUMERIC(UInt64, fmi3UInt64, FC_BIT(FC_UINT64))
NUMERIC(Boolean, fmi3Boolean, FC_BIT(FC_BOOLEAN))

fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         fmi3String values[], size_t nValues)
{
    return status3(fc_get_strings(CORE(instance), "fmi3GetString", valueReferences, nValueReferences, values,
                                  nValues));
}

fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference valueReferences[], size_t nValueReferences,
                         const fmi3String values[], size_t nValues)
{
    return status3(fc_set_strings(CORE(instance), "fmi3SetString", valueReferences, nValueReferences, values,
                                  nValues));
}

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    return status3(fc_get_binaries(CORE(instance), "fmi3GetBinary", valueReferences, nValueReferences, valueSizes,
                                   values, nValues));
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues)
{
    return status3(fc_set_binaries(CORE(instance), "fmi3SetBinary", valueReferences, nValueReferences, valueSizes,
                                   values, nValues));
}

#define NO_CLOCKS "the FMU has no clocks"

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)valueReferences, (void)nValueReferences, (void)values;
    return status3(fc_unsupported(CORE(instance), "fmi3GetClock", NO_CLOCKS));
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)valueReferences, (void)nValueReferences, (void)values;
    return status3(fc_unsupported(CORE(instance), "fmi3SetClock", NO_CLOCKS));
}

/* ---- dependencies, states, derivatives ------------------------------------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    return status3(fc_unsupported(CORE(instance), "fmi3GetNumberOfVariableDependencies",
                                  "providesPerElementDependencies is false; see ModelStructure"));
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return status3(fc_unsupported(CORE(instance), "fmi3GetVariableDependencies",
                                  "providesPerElementDependencies is false; see ModelStructure"));
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return status3(fc_get_state(CORE(instance), "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    return status3(fc_set_state(CORE(instance), "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return status3(fc_free_state(CORE(instance), "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    return status3(fc_serialized_size(CORE(instance), "fmi3SerializedFMUStateSize", FMUState, size));
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    return status3(fc_serialize(CORE(instance), "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    return status3(fc_deserialize(CORE(instance), "fmi3DeserializeFMUState", serializedState, size, FMUState));
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return status3(fc_unsupported(CORE(instance), "fmi3GetDirectionalDerivative",
                                  "providesDirectionalDerivatives is false"));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return status3(fc_unsupported(CORE(instance), "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false"));
}

/* ---- configuration mode, clocks, event mode: not provided ------------------------------------- */

#define UNSUPPORTED(NAME, WHY)                                                                             \
    fmi3Status NAME(fmi3Instance instance)                                                                 \
    {                                                                                                      \
        return status3(fc_unsupported(CORE(instance), #NAME, WHY));                                       \
    }

UNSUPPORTED(fmi3EnterConfigurationMode, "structural parameters are set in Instantiated mode")
UNSUPPORTED(fmi3ExitConfigurationMode, "structural parameters are set in Instantiated mode")
UNSUPPORTED(fmi3EvaluateDiscreteStates, "hasEventMode is false")
UNSUPPORTED(fmi3EnterContinuousTimeMode, "this FMU implements Co-Simulation only")
UNSUPPORTED(fmi3EnterStepMode, "hasEventMode is false: the FMU is in Step Mode after initialization")

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
    return status3(fc_unsupported(CORE(instance), "fmi3GetIntervalDecimal", NO_CLOCKS));
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions, (void)qualifiers;
    return status3(fc_unsupported(CORE(instance), "fmi3GetIntervalFraction", NO_CLOCKS));
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return status3(fc_unsupported(CORE(instance), "fmi3GetShiftDecimal", NO_CLOCKS));
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return status3(fc_unsupported(CORE(instance), "fmi3GetShiftFraction", NO_CLOCKS));
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals;
    return status3(fc_unsupported(CORE(instance), "fmi3SetIntervalDecimal", NO_CLOCKS));
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return status3(fc_unsupported(CORE(instance), "fmi3SetIntervalFraction", NO_CLOCKS));
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return status3(fc_unsupported(CORE(instance), "fmi3SetShiftDecimal", NO_CLOCKS));
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return status3(fc_unsupported(CORE(instance), "fmi3SetShiftFraction", NO_CLOCKS));
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    return status3(fc_unsupported(CORE(instance), "fmi3UpdateDiscreteStates", "hasEventMode is false"));
}

/* ---- Model Exchange: not provided ------------------------------------------------------------ */

#define NO_ME "this FMU implements Co-Simulation only"

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return status3(fc_unsupported(CORE(instance), "fmi3CompletedIntegratorStep", NO_ME));
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return status3(fc_unsupported(CORE(instance), "fmi3SetTime", NO_ME));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return status3(fc_unsupported(CORE(instance), "fmi3SetContinuousStates", NO_ME));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives, (void)nContinuousStates;
    return status3(fc_unsupported(CORE(instance), "fmi3GetContinuousStateDerivatives", NO_ME));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators, (void)nEventIndicators;
    return status3(fc_unsupported(CORE(instance), "fmi3GetEventIndicators", NO_ME));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return status3(fc_unsupported(CORE(instance), "fmi3GetContinuousStates", NO_ME));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals, (void)nContinuousStates;
    return status3(fc_unsupported(CORE(instance), "fmi3GetNominalsOfContinuousStates", NO_ME));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return status3(fc_unsupported(CORE(instance), "fmi3GetNumberOfEventIndicators", NO_ME));
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return status3(fc_unsupported(CORE(instance), "fmi3GetNumberOfContinuousStates", NO_ME));
}

/* ---- Co-Simulation ----------------------------------------------------------------------------- */

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    return status3(fc_unsupported(CORE(instance), "fmi3GetOutputDerivatives", "maxOutputDerivativeOrder is 0"));
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    fc_step_result r;
    fc_status rc = fc_do_step(CORE(instance), "fmi3DoStep", currentCommunicationPoint, communicationStepSize, &r);
    if (eventHandlingNeeded)
        *eventHandlingNeeded = fmi3False;
    if (terminateSimulation)
        *terminateSimulation = r.terminate;
    if (earlyReturn)
        *earlyReturn = r.early_return;
    if (lastSuccessfulTime)
        *lastSuccessfulTime = instance ? CORE(instance)->time : 0.0;
    return status3(rc);
}

/* ---- Scheduled Execution: not provided --------------------------------------------------------- */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    return status3(fc_unsupported(CORE(instance), "fmi3ActivateModelPartition",
                                  "this FMU implements Co-Simulation only"));
}
