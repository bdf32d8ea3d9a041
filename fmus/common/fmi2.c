/*
 * fmi2.c -- FMI 2.0 Co-Simulation API on top of core.c (compiled when FMI_VERSION == 2).
 * Only Real variables exist; Integer/Boolean/String calls with n = 0 succeed, others fail.
 */
#if FMI_VERSION == 2

#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "core.h"

#define UNUSED(x) (void)(x)

typedef struct {
    fmi2CallbackFunctions cb;
} Env;

static void logger2(Instance *inst, int status, const char *message)
{
    Env *env = inst->env;
    if (env && env->cb.logger) {
        env->cb.logger(env->cb.componentEnvironment, inst->name, (fmi2Status)status,
                       status == CORE_OK ? "logAll" : "logStatusError", "%s", message);
    }
}

#define INST ((Instance *)c)
#define CHECK_INST if (!c) return fmi2Error

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    UNUSED(nCategories);
    UNUSED(categories);
    CHECK_INST;
    INST->logging_on = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Env *env;
    Instance *inst;

    UNUSED(fmuResourceLocation);
    UNUSED(visible);
    if (!functions || fmuType != fmi2CoSimulation) {
        if (functions && functions->logger) {
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "only Co-Simulation is supported");
        }
        return NULL;
    }
    env = calloc(1, sizeof *env);
    if (!env) {
        return NULL;
    }
    env->cb = *functions;
    inst = core_new(instanceName, fmuGUID, logger2, env, loggingOn);
    if (!inst) {
        free(env);
    }
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    if (c) {
        free(INST->env);
        core_free(INST);
    }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    UNUSED(toleranceDefined);
    UNUSED(tolerance);
    UNUSED(stopTimeDefined);
    UNUSED(stopTime);
    CHECK_INST;
    if (INST->phase != PHASE_INSTANTIATED) {
        core_log(INST, CORE_ERROR, "fmi2SetupExperiment must be called before initialisation");
        return fmi2Error;
    }
    INST->t = startTime;
    INST->r[VR_TIME] = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    CHECK_INST;
    return (fmi2Status)core_enter_init(INST, INST->t);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    CHECK_INST;
    return (fmi2Status)core_exit_init(INST);
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    CHECK_INST;
    INST->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    CHECK_INST;
    core_reset(INST);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    CHECK_INST;
    return (fmi2Status)core_get_real(INST, vr, nvr, value);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    CHECK_INST;
    return (fmi2Status)core_set_real(INST, vr, nvr, value);
}

/* the framework has Real variables only */
static fmi2Status no_vars(fmi2Component c, size_t nvr, const char *type)
{
    CHECK_INST;
    if (nvr == 0) {
        return fmi2OK;
    }
    core_log(INST, CORE_ERROR, "this model has no %s variables", type);
    return fmi2Error;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    UNUSED(vr);
    UNUSED(value);
    return no_vars(c, nvr, "Integer");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    UNUSED(vr);
    UNUSED(value);
    return no_vars(c, nvr, "Boolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    UNUSED(vr);
    UNUSED(value);
    return no_vars(c, nvr, "String");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    UNUSED(vr);
    UNUSED(value);
    return no_vars(c, nvr, "Integer");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    UNUSED(vr);
    UNUSED(value);
    return no_vars(c, nvr, "Boolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    UNUSED(vr);
    UNUSED(value);
    return no_vars(c, nvr, "String");
}

/* ---- FMU state ------------------------------------------------------------------------ */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    CHECK_INST;
    if (!state) {
        return fmi2Error;
    }
    if (!*state) {
        *state = calloc(core_state_len(), sizeof(double));
        if (!*state) {
            core_log(INST, CORE_ERROR, "out of memory for the FMU state");
            return fmi2Error;
        }
    }
    core_state_save(INST, *state);
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state)
{
    CHECK_INST;
    if (!state) {
        return fmi2Error;
    }
    return (fmi2Status)core_state_load(INST, state);
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state)
{
    CHECK_INST;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size)
{
    UNUSED(state);
    CHECK_INST;
    *size = core_state_len() * sizeof(double);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte serialized[],
                                 size_t size)
{
    CHECK_INST;
    if (!state || size != core_state_len() * sizeof(double)) {
        core_log(INST, CORE_ERROR, "serialize: buffer of %zu bytes, need %zu", size,
                 core_state_len() * sizeof(double));
        return fmi2Error;
    }
    memcpy(serialized, state, size);
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serialized[], size_t size,
                                   fmi2FMUstate *state)
{
    CHECK_INST;
    if (size != core_state_len() * sizeof(double)) {
        core_log(INST, CORE_ERROR, "deserialize: %zu bytes, expected %zu for this model", size,
                 core_state_len() * sizeof(double));
        return fmi2Error;
    }
    if (!*state) {
        *state = calloc(core_state_len(), sizeof(double));
        if (!*state) {
            return fmi2Error;
        }
    }
    memcpy(*state, serialized, size);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    UNUSED(vUnknown);
    UNUSED(nUnknown);
    UNUSED(vKnown);
    UNUSED(nKnown);
    UNUSED(dvKnown);
    UNUSED(dvUnknown);
    CHECK_INST;
    core_log(INST, CORE_ERROR, "directional derivatives are not provided");
    return fmi2Error;
}

/* ---- Co-Simulation -------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    UNUSED(vr);
    UNUSED(nvr);
    UNUSED(order);
    UNUSED(value);
    CHECK_INST;
    core_log(INST, CORE_ERROR, "input derivatives are not supported");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    UNUSED(vr);
    UNUSED(nvr);
    UNUSED(order);
    UNUSED(value);
    CHECK_INST;
    core_log(INST, CORE_ERROR, "output derivatives are not supported");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    int status;

    UNUSED(noSetFMUStatePriorToCurrentPoint);
    CHECK_INST;
    status = core_step(INST, currentCommunicationPoint, communicationStepSize);
    /* FMI 2 has no terminateSimulation flag: fmi2Discard + fmi2Terminated status instead */
    if (status == CORE_OK && INST->stop_requested) {
        return fmi2Discard;
    }
    return (fmi2Status)status;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    CHECK_INST;
    core_log(INST, CORE_ERROR, "doStep is synchronous; nothing to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    UNUSED(s);
    CHECK_INST;
    *value = fmi2OK;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    CHECK_INST;
    if (s == fmi2LastSuccessfulTime) {
        *value = INST->t;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    UNUSED(s);
    UNUSED(value);
    CHECK_INST;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    CHECK_INST;
    if (s == fmi2Terminated) {
        *value = INST->stop_requested ? fmi2True : fmi2False;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    UNUSED(s);
    UNUSED(value);
    CHECK_INST;
    return fmi2Discard;
}

/* ---- Model Exchange: not provided (the model description declares Co-Simulation only) ---- */

#define ME_ONLY(c) do { CHECK_INST; core_log(INST, CORE_ERROR, "Model Exchange is not supported"); \
                        return fmi2Error; } while (0)

fmi2Status fmi2EnterEventMode(fmi2Component c) { ME_ONLY(c); }

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info)
{
    UNUSED(info);
    ME_ONLY(c);
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { ME_ONLY(c); }

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode, fmi2Boolean *terminateSimulation)
{
    UNUSED(noSetFMUStatePriorToCurrentPoint);
    UNUSED(enterEventMode);
    UNUSED(terminateSimulation);
    ME_ONLY(c);
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    UNUSED(time);
    ME_ONLY(c);
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    UNUSED(x);
    UNUSED(nx);
    ME_ONLY(c);
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    UNUSED(derivatives);
    UNUSED(nx);
    ME_ONLY(c);
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    UNUSED(eventIndicators);
    UNUSED(ni);
    ME_ONLY(c);
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    UNUSED(x);
    UNUSED(nx);
    ME_ONLY(c);
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    UNUSED(x_nominal);
    UNUSED(nx);
    ME_ONLY(c);
}

#endif /* FMI_VERSION == 2 */
