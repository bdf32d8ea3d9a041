/*
 * fmi3.c -- FMI 3.0 Co-Simulation API on top of core.c (compiled when FMI_VERSION == 3).
 * Only Float64 variables exist; the other types accept n = 0 and refuse anything else.
 */
#if FMI_VERSION == 3

#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "core.h"

#define UNUSED(x) (void)(x)

typedef struct {
    fmi3InstanceEnvironment environment;
    fmi3LogMessageCallback log;
} Env;

static void logger3(Instance *inst, int status, const char *message)
{
    Env *env = inst->env;
    if (env && env->log) {
        env->log(env->environment, (fmi3Status)status,
                 status == CORE_OK ? "logEvents" : "logStatusError", message);
    }
}

#define INST ((Instance *)instance)
#define CHECK_INST if (!instance) return fmi3Error

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[])
{
    UNUSED(nCategories);
    UNUSED(categories);
    CHECK_INST;
    INST->logging_on = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage)
{
    UNUSED(instanceName);
    UNUSED(instantiationToken);
    UNUSED(resourcePath);
    UNUSED(visible);
    UNUSED(loggingOn);
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "Model Exchange is not supported (Co-Simulation only)");
    }
    return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate)
{
    Env *env;
    Instance *inst;

    UNUSED(resourcePath);
    UNUSED(visible);
    UNUSED(eventModeUsed);
    UNUSED(earlyReturnAllowed);
    UNUSED(requiredIntermediateVariables);
    UNUSED(nRequiredIntermediateVariables);
    UNUSED(intermediateUpdate);
    env = calloc(1, sizeof *env);
    if (!env) {
        return NULL;
    }
    env->environment = instanceEnvironment;
    env->log = logMessage;
    inst = core_new(instanceName, instantiationToken, logger3, env, loggingOn);
    if (!inst) {
        free(env);
    }
    return inst;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName,
                                               fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption)
{
    UNUSED(instanceName);
    UNUSED(instantiationToken);
    UNUSED(resourcePath);
    UNUSED(visible);
    UNUSED(loggingOn);
    UNUSED(clockUpdate);
    UNUSED(lockPreemption);
    UNUSED(unlockPreemption);
    if (logMessage) {
        logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                   "Scheduled Execution is not supported (Co-Simulation only)");
    }
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance)
{
    if (instance) {
        free(INST->env);
        core_free(INST);
    }
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    UNUSED(toleranceDefined);
    UNUSED(tolerance);
    UNUSED(stopTimeDefined);
    UNUSED(stopTime);
    CHECK_INST;
    return (fmi3Status)core_enter_init(INST, startTime);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    CHECK_INST;
    return (fmi3Status)core_exit_init(INST);
}

/* no events: event mode is a no-op so importers that use it still work */
fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    CHECK_INST;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance)
{
    CHECK_INST;
    INST->phase = PHASE_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance)
{
    CHECK_INST;
    core_reset(INST);
    return fmi3OK;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues)
{
    CHECK_INST;
    if (nValues != nValueReferences) {
        core_log(INST, CORE_ERROR, "fmi3GetFloat64: %zu values for %zu scalar variables",
                 nValues, nValueReferences);
        return fmi3Error;
    }
    return (fmi3Status)core_get_real(INST, valueReferences, nValueReferences, values);
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues)
{
    CHECK_INST;
    if (nValues != nValueReferences) {
        core_log(INST, CORE_ERROR, "fmi3SetFloat64: %zu values for %zu scalar variables",
                 nValues, nValueReferences);
        return fmi3Error;
    }
    return (fmi3Status)core_set_real(INST, valueReferences, nValueReferences, values);
}

static fmi3Status no_vars(fmi3Instance instance, size_t nvr, const char *type)
{
    CHECK_INST;
    if (nvr == 0) {
        return fmi3OK;
    }
    core_log(INST, CORE_ERROR, "this model has no %s variables", type);
    return fmi3Error;
}

/* the other variable types: the framework has Float64 variables only */
#define NO_TYPE(Name, T)                                                                      \
    fmi3Status fmi3Get##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             T values[], size_t nValues)                                     \
    {                                                                                         \
        UNUSED(vr);                                                                           \
        UNUSED(values);                                                                       \
        UNUSED(nValues);                                                                      \
        return no_vars(instance, nvr, #Name);                                                 \
    }                                                                                         \
    fmi3Status fmi3Set##Name(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                             const T values[], size_t nValues)                               \
    {                                                                                         \
        UNUSED(vr);                                                                           \
        UNUSED(values);                                                                       \
        UNUSED(nValues);                                                                      \
        return no_vars(instance, nvr, #Name);                                                 \
    }

NO_TYPE(Float32, fmi3Float32)
NO_TYPE(Int8, fmi3Int8)
NO_TYPE(UInt8, fmi3UInt8)
NO_TYPE(Int16, fmi3Int16)
NO_TYPE(UInt16, fmi3UInt16)
NO_TYPE(Int32, fmi3Int32)
NO_TYPE(UInt32, fmi3UInt32)
NO_TYPE(Int64, fmi3Int64)
NO_TYPE(UInt64, fmi3UInt64)
NO_TYPE(Boolean, fmi3Boolean)
NO_TYPE(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues)
{
    UNUSED(vr);
    UNUSED(valueSizes);
    UNUSED(values);
    UNUSED(nValues);
    return no_vars(instance, nvr, "Binary");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    UNUSED(vr);
    UNUSED(valueSizes);
    UNUSED(values);
    UNUSED(nValues);
    return no_vars(instance, nvr, "Binary");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Clock values[])
{
    UNUSED(vr);
    UNUSED(values);
    return no_vars(instance, nvr, "Clock");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Clock values[])
{
    UNUSED(vr);
    UNUSED(values);
    return no_vars(instance, nvr, "Clock");
}

static fmi3Status unsupported(fmi3Instance instance, const char *what)
{
    CHECK_INST;
    core_log(INST, CORE_ERROR, "%s is not supported", what);
    return fmi3Error;
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance,
                                               fmi3ValueReference valueReference,
                                               size_t *nDependencies)
{
    UNUSED(valueReference);
    UNUSED(nDependencies);
    return unsupported(instance, "fmi3GetNumberOfVariableDependencies (see modelDescription)");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[],
                                       fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[],
                                       size_t nDependencies)
{
    UNUSED(dependent);
    UNUSED(elementIndicesOfDependent);
    UNUSED(independents);
    UNUSED(elementIndicesOfIndependents);
    UNUSED(dependencyKinds);
    UNUSED(nDependencies);
    return unsupported(instance, "fmi3GetVariableDependencies (see modelDescription)");
}

/* ---- FMU state ------------------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    CHECK_INST;
    if (!FMUState) {
        return fmi3Error;
    }
    if (!*FMUState) {
        *FMUState = calloc(core_state_len(), sizeof(double));
        if (!*FMUState) {
            core_log(INST, CORE_ERROR, "out of memory for the FMU state");
            return fmi3Error;
        }
    }
    core_state_save(INST, *FMUState);
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    CHECK_INST;
    if (!FMUState) {
        return fmi3Error;
    }
    return (fmi3Status)core_state_load(INST, FMUState);
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState)
{
    CHECK_INST;
    if (FMUState) {
        free(*FMUState);
        *FMUState = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size)
{
    UNUSED(FMUState);
    CHECK_INST;
    *size = core_state_len() * sizeof(double);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size)
{
    CHECK_INST;
    if (!FMUState || size != core_state_len() * sizeof(double)) {
        core_log(INST, CORE_ERROR, "serialize: buffer of %zu bytes, need %zu", size,
                 core_state_len() * sizeof(double));
        return fmi3Error;
    }
    memcpy(serializedState, FMUState, size);
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState)
{
    CHECK_INST;
    if (size != core_state_len() * sizeof(double)) {
        core_log(INST, CORE_ERROR, "deserialize: %zu bytes, expected %zu for this model", size,
                 core_state_len() * sizeof(double));
        return fmi3Error;
    }
    if (!*FMUState) {
        *FMUState = calloc(core_state_len(), sizeof(double));
        if (!*FMUState) {
            return fmi3Error;
        }
    }
    memcpy(*FMUState, serializedState, size);
    return fmi3OK;
}

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[],
                                        size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                        fmi3Float64 sensitivity[], size_t nSensitivity)
{
    UNUSED(unknowns);
    UNUSED(nUnknowns);
    UNUSED(knowns);
    UNUSED(nKnowns);
    UNUSED(seed);
    UNUSED(nSeed);
    UNUSED(sensitivity);
    UNUSED(nSensitivity);
    return unsupported(instance, "fmi3GetDirectionalDerivative");
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[],
                                    size_t nKnowns, const fmi3Float64 seed[], size_t nSeed,
                                    fmi3Float64 sensitivity[], size_t nSensitivity)
{
    UNUSED(unknowns);
    UNUSED(nUnknowns);
    UNUSED(knowns);
    UNUSED(nKnowns);
    UNUSED(seed);
    UNUSED(nSeed);
    UNUSED(sensitivity);
    UNUSED(nSensitivity);
    return unsupported(instance, "fmi3GetAdjointDerivative");
}

fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "configuration mode (no structural parameters)");
}

fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return unsupported(instance, "configuration mode (no structural parameters)");
}

/* ---- clocks: none ---------------------------------------------------------------------- */

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[])
{
    UNUSED(vr);
    UNUSED(intervals);
    UNUSED(qualifiers);
    return no_vars(instance, nvr, "Clock");
}

fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[])
{
    UNUSED(vr);
    UNUSED(counters);
    UNUSED(resolutions);
    UNUSED(qualifiers);
    return no_vars(instance, nvr, "Clock");
}

fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               fmi3Float64 shifts[])
{
    UNUSED(vr);
    UNUSED(shifts);
    return no_vars(instance, nvr, "Clock");
}

fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    UNUSED(vr);
    UNUSED(counters);
    UNUSED(resolutions);
    return no_vars(instance, nvr, "Clock");
}

fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[],
                                  size_t nvr, const fmi3Float64 intervals[])
{
    UNUSED(vr);
    UNUSED(intervals);
    return no_vars(instance, nvr, "Clock");
}

fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[],
                                   size_t nvr, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[])
{
    UNUSED(vr);
    UNUSED(counters);
    UNUSED(resolutions);
    return no_vars(instance, nvr, "Clock");
}

fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Float64 shifts[])
{
    UNUSED(vr);
    UNUSED(shifts);
    return no_vars(instance, nvr, "Clock");
}

fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    UNUSED(vr);
    UNUSED(counters);
    UNUSED(resolutions);
    return no_vars(instance, nvr, "Clock");
}

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    CHECK_INST;
    return fmi3OK;
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime)
{
    CHECK_INST;
    /* no discrete states: nothing changes at an event */
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = INST->stop_requested ? fmi3True : fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

/* ---- Model Exchange: not provided ---------------------------------------------------- */

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return unsupported(instance, "Model Exchange");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance,
                                       fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode,
                                       fmi3Boolean *terminateSimulation)
{
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    UNUSED(enterEventMode);
    UNUSED(terminateSimulation);
    return unsupported(instance, "Model Exchange");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    UNUSED(time);
    return unsupported(instance, "Model Exchange");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    UNUSED(continuousStates);
    UNUSED(nContinuousStates);
    return unsupported(instance, "Model Exchange");
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                             size_t nContinuousStates)
{
    UNUSED(derivatives);
    UNUSED(nContinuousStates);
    return unsupported(instance, "Model Exchange");
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                  size_t nEventIndicators)
{
    UNUSED(eventIndicators);
    UNUSED(nEventIndicators);
    return unsupported(instance, "Model Exchange");
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                   size_t nContinuousStates)
{
    UNUSED(continuousStates);
    UNUSED(nContinuousStates);
    return unsupported(instance, "Model Exchange");
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                             size_t nContinuousStates)
{
    UNUSED(nominals);
    UNUSED(nContinuousStates);
    return unsupported(instance, "Model Exchange");
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators)
{
    CHECK_INST;
    *nEventIndicators = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates)
{
    CHECK_INST;
    *nContinuousStates = MODEL.n_states;
    return fmi3OK;
}

/* ---- Co-Simulation -------------------------------------------------------------------- */

fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    CHECK_INST;
    return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[],
                                    size_t nvr, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues)
{
    UNUSED(vr);
    UNUSED(nvr);
    UNUSED(orders);
    UNUSED(values);
    UNUSED(nValues);
    return unsupported(instance, "fmi3GetOutputDerivatives");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime)
{
    int status;

    UNUSED(noSetFMUStatePriorToCurrentPoint);
    CHECK_INST;
    status = core_step(INST, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (terminateSimulation) *terminateSimulation = INST->stop_requested ? fmi3True : fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = INST->t;
    return (fmi3Status)status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime)
{
    UNUSED(clockReference);
    UNUSED(activationTime);
    return unsupported(instance, "Scheduled Execution");
}

#endif /* FMI_VERSION == 3 */
