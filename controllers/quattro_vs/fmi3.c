/* fmi3.c: the FMI 3.0 Co-Simulation interface over instance.c.
 *
 * FMI 3 binaries export every function of the standard; those of interfaces
 * this FMU does not implement (Model Exchange, Scheduled Execution, clocks,
 * event mode, configuration mode) log why and return fmi3Error.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "instance.h"

typedef char assert_float64_is_double[sizeof(fmi3Float64) == sizeof(double) ? 1 : -1];
typedef char assert_vr_is_unsigned[sizeof(fmi3ValueReference) == sizeof(unsigned int) ? 1 : -1];

typedef struct {
    qvs_instance core;              /* first member: an fmi3Instance is also a qvs_instance* */
    fmi3LogMessageCallback log_message;
    fmi3InstanceEnvironment env;
} fmu3;

#define CORE(instance) ((qvs_instance *)(instance))
#define STATUS(rc) ((rc) == QVS_OK ? fmi3OK : fmi3Error)

static void forward_log(void *env, const char *instance_name, const char *category, const char *message)
{
    fmu3 *x = env;
    (void)instance_name;   /* FMI 3 identifies the instance by its environment */
    if (x->log_message)
        x->log_message(x->env, fmi3Error, category, message);
}

/* an instance created only to report why instantiation failed */
static void refuse(fmi3String instanceName, fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
                   const char *fn, const char *why)
{
    fmu3 x;
    qvs_init(&x.core, instanceName, forward_log, &x);
    x.log_message = logMessage;
    x.env = env;
    qvs_error(&x.core, fn, "%s", why);
}

/* ---- common functions ------------------------------------------------------------------------ */

const char *fmi3GetVersion(void)
{
    return fmi3Version;
}

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    return STATUS(qvs_set_debug_logging(CORE(instance), "fmi3SetDebugLogging", loggingOn, nCategories, categories));
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    refuse(instanceName, instanceEnvironment, logMessage, "fmi3InstantiateModelExchange",
           "this FMU implements Co-Simulation only");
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
    /* no event mode (hasEventMode is false), never an early return, no intermediate updates:
     * those flags only permit behaviour this FMU never shows */
    (void)resourcePath, (void)visible, (void)loggingOn, (void)eventModeUsed, (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables, (void)nRequiredIntermediateVariables, (void)intermediateUpdate;
    fmu3 *x = calloc(1, sizeof *x);
    if (!x)
        return NULL;
    qvs_init(&x->core, instanceName, forward_log, x);
    x->log_message = logMessage;
    x->env = instanceEnvironment;
    if (!qvs_token_ok(&x->core, "fmi3InstantiateCoSimulation", instantiationToken)) {
        free(x);
        return NULL;
    }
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
    (void)instantiationToken, (void)resourcePath, (void)visible, (void)loggingOn;
    (void)clockUpdate, (void)lockPreemption, (void)unlockPreemption;
    refuse(instanceName, instanceEnvironment, logMessage, "fmi3InstantiateScheduledExecution",
           "this FMU implements Co-Simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined, (void)tolerance, (void)stopTimeDefined, (void)stopTime;
    const char *fn = "fmi3EnterInitializationMode";
    if (qvs_setup(CORE(instance), fn, startTime) != QVS_OK)
        return fmi3Error;
    return STATUS(qvs_enter_initialization(CORE(instance), fn));
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return STATUS(qvs_exit_initialization(CORE(instance), "fmi3ExitInitializationMode"));
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return STATUS(qvs_unsupported(CORE(instance), "fmi3EnterEventMode", "hasEventMode is false"));
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return STATUS(qvs_terminate(CORE(instance), "fmi3Terminate"));
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    return STATUS(qvs_reset(CORE(instance), "fmi3Reset"));
}

/* ---- getting and setting variables ----------------------------------------------------------- */

static bool scalars(qvs_instance *x, const char *fn, size_t nValueReferences, size_t nValues)
{
    if (nValues == nValueReferences)
        return true;
    qvs_error(x, fn, "nValues = %zu but nValueReferences = %zu: every variable of this FMU is a scalar", nValues,
              nValueReferences);
    return false;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    const char *fn = "fmi3GetFloat64";
    if (!instance || !scalars(CORE(instance), fn, nValueReferences, nValues))
        return fmi3Error;
    return STATUS(qvs_get_float64(CORE(instance), fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    const char *fn = "fmi3SetFloat64";
    if (!instance || !scalars(CORE(instance), fn, nValueReferences, nValues))
        return fmi3Error;
    return STATUS(qvs_set_float64(CORE(instance), fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Int32 values[], size_t nValues)
{
    const char *fn = "fmi3GetInt32";
    if (!instance || !scalars(CORE(instance), fn, nValueReferences, nValues))
        return fmi3Error;
    return STATUS(qvs_get_int32(CORE(instance), fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Int32 values[], size_t nValues)
{
    const char *fn = "fmi3SetInt32";
    if (!instance || !scalars(CORE(instance), fn, nValueReferences, nValues))
        return fmi3Error;
    return STATUS(qvs_set_int32(CORE(instance), fn, valueReferences, nValueReferences, values));
}

fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Boolean values[], size_t nValues)
{
    const char *fn = "fmi3GetBoolean";
    if (!instance || !scalars(CORE(instance), fn, nValueReferences, nValues))
        return fmi3Error;
    if (!qvs_arrays_ok(CORE(instance), fn, valueReferences, values, nValueReferences))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++)
        if (qvs_get_bool(CORE(instance), fn, valueReferences[i], &values[i]) != QVS_OK)
            return fmi3Error;
    return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Boolean values[], size_t nValues)
{
    const char *fn = "fmi3SetBoolean";
    if (!instance || !scalars(CORE(instance), fn, nValueReferences, nValues))
        return fmi3Error;
    if (!qvs_arrays_ok(CORE(instance), fn, valueReferences, values, nValueReferences))
        return fmi3Error;
    for (size_t i = 0; i < nValueReferences; i++)
        if (qvs_set_bool(CORE(instance), fn, valueReferences[i], values[i]) != QVS_OK)
            return fmi3Error;
    return fmi3OK;
}

/* types the FMU has no variable of: an empty call succeeds, any reference is an error */
#define NO_VARIABLES(TYPE, NAME)                                                                           \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],           \
                             size_t nValueReferences, TYPE values[], size_t nValues)                      \
    {                                                                                                      \
        (void)values, (void)nValues;                                                                       \
        return STATUS(qvs_no_variables(CORE(instance), "fmi3Get" #NAME, #NAME, valueReferences,           \
                                       nValueReferences));                                                 \
    }                                                                                                      \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[],           \
                             size_t nValueReferences, const TYPE values[], size_t nValues)                \
    {                                                                                                      \
        (void)values, (void)nValues;                                                                       \
        return STATUS(qvs_no_variables(CORE(instance), "fmi3Set" #NAME, #NAME, valueReferences,           \
                                       nValueReferences));                                                 \
    }

NO_VARIABLES(fmi3Float32, Float32)
NO_VARIABLES(fmi3Int8, Int8)
NO_VARIABLES(fmi3UInt8, UInt8)
NO_VARIABLES(fmi3Int16, Int16)
NO_VARIABLES(fmi3UInt16, UInt16)
NO_VARIABLES(fmi3UInt32, UInt32)
NO_VARIABLES(fmi3Int64, Int64)
NO_VARIABLES(fmi3UInt64, UInt64)
NO_VARIABLES(fmi3String, String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return STATUS(qvs_no_variables(CORE(instance), "fmi3GetBinary", "Binary", valueReferences, nValueReferences));
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues)
{
    (void)valueSizes, (void)values, (void)nValues;
    return STATUS(qvs_no_variables(CORE(instance), "fmi3SetBinary", "Binary", valueReferences, nValueReferences));
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[])
{
    (void)values;
    return STATUS(qvs_no_variables(CORE(instance), "fmi3GetClock", "Clock", valueReferences, nValueReferences));
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[])
{
    (void)values;
    return STATUS(qvs_no_variables(CORE(instance), "fmi3SetClock", "Clock", valueReferences, nValueReferences));
}

/* ---- dependencies, states, derivatives ------------------------------------------------------- */

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    (void)valueReference, (void)nDependencies;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetNumberOfVariableDependencies",
                                  "providesPerElementDependencies is false; see ModelStructure"));
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    (void)dependent, (void)elementIndicesOfDependent, (void)independents, (void)elementIndicesOfIndependents;
    (void)dependencyKinds, (void)nDependencies;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetVariableDependencies",
                                  "providesPerElementDependencies is false; see ModelStructure"));
}

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return STATUS(qvs_get_state(CORE(instance), "fmi3GetFMUState", FMUState));
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    return STATUS(qvs_set_state(CORE(instance), "fmi3SetFMUState", FMUState));
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    return STATUS(qvs_free_state(CORE(instance), "fmi3FreeFMUState", FMUState));
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    (void)FMUState;
    if (!instance || !size)
        return fmi3Error;
    *size = qvs_serialized_size();
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size)
{
    return STATUS(qvs_serialize(CORE(instance), "fmi3SerializeFMUState", FMUState, serializedState, size));
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState)
{
    return STATUS(qvs_deserialize(CORE(instance), "fmi3DeserializeFMUState", serializedState, size, FMUState));
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetDirectionalDerivative",
                                  "providesDirectionalDerivatives is false"));
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[], size_t nUnknowns,
                                    const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[],
                                    size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
{
    (void)unknowns, (void)nUnknowns, (void)knowns, (void)nKnowns, (void)seed, (void)nSeed;
    (void)sensitivity, (void)nSensitivity;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetAdjointDerivative", "providesAdjointDerivatives is false"));
}

/* ---- configuration mode, clocks, event mode: not provided ------------------------------------- */

#define UNSUPPORTED(NAME, WHY)                                                                             \
    fmi3Status NAME(fmi3Instance instance)                                                                 \
    {                                                                                                      \
        return STATUS(qvs_unsupported(CORE(instance), #NAME, WHY));                                       \
    }

UNSUPPORTED(fmi3EnterConfigurationMode, "the FMU has no structural parameters")
UNSUPPORTED(fmi3ExitConfigurationMode, "the FMU has no structural parameters")
UNSUPPORTED(fmi3EvaluateDiscreteStates, "hasEventMode is false")
UNSUPPORTED(fmi3EnterContinuousTimeMode, "this FMU implements Co-Simulation only")
UNSUPPORTED(fmi3EnterStepMode, "hasEventMode is false: the FMU is in Step Mode after initialization")

#define NO_CLOCKS "the FMU has no clocks"

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals, (void)qualifiers;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetIntervalDecimal", NO_CLOCKS));
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions, (void)qualifiers;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetIntervalFraction", NO_CLOCKS));
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetShiftDecimal", NO_CLOCKS));
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetShiftFraction", NO_CLOCKS));
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[])
{
    (void)valueReferences, (void)nValueReferences, (void)intervals;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3SetIntervalDecimal", NO_CLOCKS));
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3SetIntervalFraction", NO_CLOCKS));
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[])
{
    (void)valueReferences, (void)nValueReferences, (void)shifts;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3SetShiftDecimal", NO_CLOCKS));
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[])
{
    (void)valueReferences, (void)nValueReferences, (void)counters, (void)resolutions;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3SetShiftFraction", NO_CLOCKS));
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime)
{
    (void)discreteStatesNeedUpdate, (void)terminateSimulation, (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged, (void)nextEventTimeDefined, (void)nextEventTime;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3UpdateDiscreteStates", "hasEventMode is false"));
}

/* ---- Model Exchange: not provided ------------------------------------------------------------ */

#define NO_ME "this FMU implements Co-Simulation only"

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint, (void)enterEventMode, (void)terminateSimulation;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3CompletedIntegratorStep", NO_ME));
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3SetTime", NO_ME));
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3SetContinuousStates", NO_ME));
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    (void)derivatives, (void)nContinuousStates;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetContinuousStateDerivatives", NO_ME));
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[], size_t nEventIndicators)
{
    (void)eventIndicators, (void)nEventIndicators;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetEventIndicators", NO_ME));
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[], size_t nContinuousStates)
{
    (void)continuousStates, (void)nContinuousStates;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetContinuousStates", NO_ME));
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    (void)nominals, (void)nContinuousStates;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetNominalsOfContinuousStates", NO_ME));
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    (void)nEventIndicators;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetNumberOfEventIndicators", NO_ME));
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    (void)nContinuousStates;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetNumberOfContinuousStates", NO_ME));
}

/* ---- Co-Simulation ----------------------------------------------------------------------------- */

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    (void)valueReferences, (void)nValueReferences, (void)orders, (void)values, (void)nValues;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3GetOutputDerivatives",
                                  "maxOutputDerivativeOrder is 0: outputs are piecewise constant"));
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation, fmi3Boolean *earlyReturn,
                      fmi3Float64 *lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    int rc = qvs_do_step(CORE(instance), "fmi3DoStep", currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded)
        *eventHandlingNeeded = fmi3False;
    if (terminateSimulation)
        *terminateSimulation = fmi3False;
    if (earlyReturn)
        *earlyReturn = fmi3False;
    if (lastSuccessfulTime)
        *lastSuccessfulTime = qvs_time(CORE(instance));
    return STATUS(rc);
}

/* ---- Scheduled Execution: not provided --------------------------------------------------------- */

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    (void)clockReference, (void)activationTime;
    return STATUS(qvs_unsupported(CORE(instance), "fmi3ActivateModelPartition",
                                  "this FMU implements Co-Simulation only"));
}
