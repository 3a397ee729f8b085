/* FMI 3.0 co-simulation wrapper around the TurretPlant model core.
   FMI3_FUNCTION_PREFIX is deliberately not defined: a shared library must export the plain
   fmi3* names, which is what importers look up. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "turret_guid.h"
#include "turret_model.h"

typedef enum { M_INSTANTIATED, M_INIT, M_STEP, M_EVENT, M_TERMINATED } Mode;

typedef struct {
    TurretModel *model;
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logger;
    char *name;
    int logging;
    Mode mode;
} Instance;

static void log_cb(void *ctx, int is_error, const char *message) {
    Instance *c = (Instance *)ctx;
    if (!c->logger || (!is_error && !c->logging)) return;
    c->logger(c->env, is_error ? fmi3Error : fmi3OK, is_error ? "logStatusError" : "logAll",
              message);
}

static fmi3Status fail(fmi3Instance instance, const char *fn, const char *what) {
    Instance *c = (Instance *)instance;
    if (c && c->logger) {
        char buf[512];
        snprintf(buf, sizeof buf, "%s: %s", fn, what);
        c->logger(c->env, fmi3Error, "logStatusError", buf);
    }
    return fmi3Error;
}

static fmi3Status unsupported(fmi3Instance instance, const char *fn) {
    return fail(instance, fn, "not supported by this co-simulation FMU");
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn,
                               size_t nCategories, const fmi3String categories[]) {
    (void)nCategories; (void)categories;
    if (!instance) return fmi3Error;
    ((Instance *)instance)->logging = loggingOn != 0;
    return fmi3OK;
}

/* What the instantiation functions of the other interface types do: log fn's refusal. */
static fmi3Instance co_simulation_only(fmi3InstanceEnvironment env,
                                       fmi3LogMessageCallback logger, const char *fn) {
    if (logger) {
        char buf[128];
        snprintf(buf, sizeof buf, "%s: only co-simulation is supported", fn);
        logger(env, fmi3Error, "logStatusError", buf);
    }
    return NULL;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName,
                                          fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn;
    return co_simulation_only(instanceEnvironment, logMessage, "fmi3InstantiateModelExchange");
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible;
    (void)loggingOn; (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    return co_simulation_only(instanceEnvironment, logMessage,
                              "fmi3InstantiateScheduledExecution");
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)resourcePath; (void)visible; (void)eventModeUsed; (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables; (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    const char *name = instanceName ? instanceName : "TurretPlant";
    if (!instantiationToken || strcmp(instantiationToken, TURRET_GUID) != 0) {
        if (logMessage)
            logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                       "fmi3InstantiateCoSimulation: instantiation token does not match "
                       "this binary (" TURRET_GUID ")");
        return NULL;
    }
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->env = instanceEnvironment;
    c->logger = logMessage;
    c->logging = loggingOn != 0;
    c->name = (char *)malloc(strlen(name) + 1);
    if (c->name) strcpy(c->name, name);
    c->model = tm_new(log_cb, c);
    if (!c->name || !c->model) {
        tm_free(c->model);
        free(c->name);
        free(c);
        return NULL;
    }
    c->mode = M_INSTANTIATED;
    return c;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *i = (Instance *)instance;
    if (!i) return;
    tm_free(i->model);
    free(i->name);
    free(i);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)startTime; (void)stopTimeDefined;
    (void)stopTime;
    Instance *i = (Instance *)instance;
    if (!i) return fmi3Error;
    if (i->mode != M_INSTANTIATED)
        return fail(instance, "fmi3EnterInitializationMode", "not allowed in this state");
    i->mode = M_INIT;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    Instance *i = (Instance *)instance;
    if (!i) return fmi3Error;
    if (i->mode != M_INIT)
        return fail(instance, "fmi3ExitInitializationMode", "not in initialization mode");
    if (tm_initialize(i->model)) return fmi3Error;
    i->mode = M_STEP;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    Instance *i = (Instance *)instance;
    if (!i) return fmi3Error;
    return fail(instance, "fmi3EnterEventMode", "event mode is not used by this FMU");
}

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    if (!instance) return fmi3Error;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = fmi3False;
    if (nextEventTime) *nextEventTime = 0.0;
    return fmi3OK;
}

fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    Instance *i = (Instance *)instance;
    if (!i) return fmi3Error;
    if (!i->model->s.initialized) return fail(instance, "fmi3EnterStepMode", "not initialized");
    i->mode = M_STEP;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    ((Instance *)instance)->mode = M_TERMINATED;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    Instance *i = (Instance *)instance;
    if (!i) return fmi3Error;
    tm_set_defaults(i->model);
    i->mode = M_INSTANTIATED;
    return fmi3OK;
}

static int parameters_settable(const Instance *i) {
    return i->mode == M_INSTANTIATED || i->mode == M_INIT;
}

/* The instance behind a get/set call whose arguments are usable, else NULL. */
static Instance *accessible(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                            const void *values, size_t nValues) {
    if (!instance || (nvr && (!vr || !values)) || nValues < nvr) return NULL;
    return (Instance *)instance;
}

/* fmi3GetTYPE / fmi3SetTYPE of a type the model has, through the core's tm_get_KIND and
   tm_set_KIND (the FMI function's name prefixes their messages). */
#define ACCESSORS(TYPE, KIND)                                                                \
    fmi3Status fmi3Get##TYPE(fmi3Instance instance, const fmi3ValueReference vr[],          \
                             size_t nvr, fmi3##TYPE values[], size_t nValues) {             \
        Instance *i = accessible(instance, vr, nvr, values, nValues);                       \
        return i && !tm_get_##KIND(i->model, "fmi3Get" #TYPE, vr, nvr, values) ? fmi3OK    \
                                                                               : fmi3Error; \
    }                                                                                        \
    fmi3Status fmi3Set##TYPE(fmi3Instance instance, const fmi3ValueReference vr[],          \
                             size_t nvr, const fmi3##TYPE values[], size_t nValues) {       \
        Instance *i = accessible(instance, vr, nvr, values, nValues);                       \
        return i && !tm_set_##KIND(i->model, "fmi3Set" #TYPE, vr, nvr, values,             \
                                   parameters_settable(i)) ? fmi3OK : fmi3Error;            \
    }
ACCESSORS(Float64, reals)
ACCESSORS(Int32, ints)

/* fmi3GetTYPE / fmi3SetTYPE of a type the model has no variables of: fine for none. */
#define NO_VARIABLES(TYPE)                                                                   \
    fmi3Status fmi3Get##TYPE(fmi3Instance instance, const fmi3ValueReference vr[],          \
                             size_t nvr, fmi3##TYPE values[], size_t nValues) {             \
        (void)vr; (void)values; (void)nValues;                                               \
        if (!instance) return fmi3Error;                                                     \
        return nvr ? fail(instance, "fmi3Get" #TYPE, "the model has no " #TYPE " variables") \
                   : fmi3OK;                                                                 \
    }                                                                                        \
    fmi3Status fmi3Set##TYPE(fmi3Instance instance, const fmi3ValueReference vr[],          \
                             size_t nvr, const fmi3##TYPE values[], size_t nValues) {       \
        (void)vr; (void)values; (void)nValues;                                               \
        if (!instance) return fmi3Error;                                                     \
        return nvr ? fail(instance, "fmi3Set" #TYPE, "the model has no " #TYPE " variables") \
                   : fmi3OK;                                                                 \
    }
NO_VARIABLES(Boolean)
NO_VARIABLES(String)

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    Instance *i = (Instance *)instance;
    if (!i || !state) return fmi3Error;
    TurretState *copy = tm_state_save(i->model, (TurretState *)*state);
    if (!copy) return fmi3Error;
    *state = copy;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    Instance *i = (Instance *)instance;
    if (!i || !state) return fmi3Error;
    if (tm_state_restore(i->model, "fmi3SetFMUState", (const TurretState *)state))
        return fmi3Error;
    if (i->model->s.initialized && i->mode != M_TERMINATED) i->mode = M_STEP;
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    (void)instance;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state, size_t *size) {
    (void)state;
    if (!instance || !size) return fmi3Error;
    *size = sizeof(TurretState);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state, fmi3Byte bytes[],
                                 size_t size) {
    if (!instance || !state || !bytes || size < sizeof(TurretState))
        return fail(instance, "fmi3SerializeFMUState", "buffer too small or no state");
    memcpy(bytes, state, sizeof(TurretState));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte bytes[], size_t size,
                                   fmi3FMUState *state) {
    Instance *i = (Instance *)instance;
    if (!i || !bytes || !state) return fmi3Error;
    if (tm_state_check(i->model, "fmi3DeserializeFMUState", bytes, size)) return fmi3Error;
    TurretState *copy = (TurretState *)(*state ? *state : malloc(sizeof(TurretState)));
    if (!copy) return fail(instance, "fmi3DeserializeFMUState", "out of memory");
    memcpy(copy, bytes, sizeof(TurretState));
    *state = copy;
    return fmi3OK;
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    (void)currentCommunicationPoint; (void)noSetFMUStatePriorToCurrentPoint;
    Instance *i = (Instance *)instance;
    if (!i) return fmi3Error;
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (i->mode != M_STEP) {
        if (lastSuccessfulTime) *lastSuccessfulTime = i->model->s.time;
        return fail(instance, "fmi3DoStep", "not initialized (call fmi3ExitInitializationMode first)");
    }
    int rc = tm_do_step(i->model, communicationStepSize);
    if (lastSuccessfulTime) *lastSuccessfulTime = i->model->s.time;
    return rc ? fmi3Error : fmi3OK;
}

/* ---- functions of other interface types or features this FMU does not provide ---- */

/* Each logs "<name>: not supported by this co-simulation FMU" and returns fmi3Error; the
   parameters after the instance go unused. */
#if defined(__GNUC__)
#pragma GCC diagnostic ignored "-Wunused-parameter"
#endif
#define UNSUPPORTED(name, ...) \
    fmi3Status name(fmi3Instance instance, __VA_ARGS__) { return unsupported(instance, #name); }
#define UNSUPPORTED_NOARGS(name) \
    fmi3Status name(fmi3Instance instance) { return unsupported(instance, #name); }

/* Get and set of the variable types the model has none of, nor says it supports */
#define UNSUPPORTED_ACCESS(TYPE)                                                     \
    UNSUPPORTED(fmi3Get##TYPE, const fmi3ValueReference valueReferences[],          \
                size_t nValueReferences, fmi3##TYPE values[], size_t nValues)       \
    UNSUPPORTED(fmi3Set##TYPE, const fmi3ValueReference valueReferences[],          \
                size_t nValueReferences, const fmi3##TYPE values[], size_t nValues)
UNSUPPORTED_ACCESS(Float32)
UNSUPPORTED_ACCESS(Int8)
UNSUPPORTED_ACCESS(UInt8)
UNSUPPORTED_ACCESS(Int16)
UNSUPPORTED_ACCESS(UInt16)
UNSUPPORTED_ACCESS(UInt32)
UNSUPPORTED_ACCESS(Int64)
UNSUPPORTED_ACCESS(UInt64)

UNSUPPORTED(fmi3GetBinary, const fmi3ValueReference valueReferences[], size_t nValueReferences,
            size_t valueSizes[], fmi3Binary values[], size_t nValues)
UNSUPPORTED(fmi3SetBinary, const fmi3ValueReference valueReferences[], size_t nValueReferences,
            const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
UNSUPPORTED(fmi3GetClock, const fmi3ValueReference valueReferences[], size_t nValueReferences,
            fmi3Clock values[])
UNSUPPORTED(fmi3SetClock, const fmi3ValueReference valueReferences[], size_t nValueReferences,
            const fmi3Clock values[])

/* model structure and derivatives */
UNSUPPORTED(fmi3GetNumberOfVariableDependencies, fmi3ValueReference valueReference,
            size_t *nDependencies)
UNSUPPORTED(fmi3GetVariableDependencies, fmi3ValueReference dependent,
            size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
            size_t elementIndicesOfIndependents[], fmi3DependencyKind dependencyKinds[],
            size_t nDependencies)
#define UNSUPPORTED_DERIVATIVE(name)                                                     \
    UNSUPPORTED(name, const fmi3ValueReference unknowns[], size_t nUnknowns,            \
                const fmi3ValueReference knowns[], size_t nKnowns, const fmi3Float64 seed[], \
                size_t nSeed, fmi3Float64 sensitivity[], size_t nSensitivity)
UNSUPPORTED_DERIVATIVE(fmi3GetDirectionalDerivative)
UNSUPPORTED_DERIVATIVE(fmi3GetAdjointDerivative)
UNSUPPORTED(fmi3GetOutputDerivatives, const fmi3ValueReference valueReferences[],
            size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
            size_t nValues)

/* configuration mode and clocks (scheduled execution) */
UNSUPPORTED_NOARGS(fmi3EnterConfigurationMode)
UNSUPPORTED_NOARGS(fmi3ExitConfigurationMode)
UNSUPPORTED(fmi3GetIntervalDecimal, const fmi3ValueReference valueReferences[],
            size_t nValueReferences, fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetIntervalFraction, const fmi3ValueReference valueReferences[],
            size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
            fmi3IntervalQualifier qualifiers[])
UNSUPPORTED(fmi3GetShiftDecimal, const fmi3ValueReference valueReferences[],
            size_t nValueReferences, fmi3Float64 shifts[])
UNSUPPORTED(fmi3GetShiftFraction, const fmi3ValueReference valueReferences[],
            size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetIntervalDecimal, const fmi3ValueReference valueReferences[],
            size_t nValueReferences, const fmi3Float64 intervals[])
UNSUPPORTED(fmi3SetIntervalFraction, const fmi3ValueReference valueReferences[],
            size_t nValueReferences, const fmi3UInt64 counters[],
            const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3SetShiftDecimal, const fmi3ValueReference valueReferences[],
            size_t nValueReferences, const fmi3Float64 shifts[])
UNSUPPORTED(fmi3SetShiftFraction, const fmi3ValueReference valueReferences[],
            size_t nValueReferences, const fmi3UInt64 counters[],
            const fmi3UInt64 resolutions[])
UNSUPPORTED(fmi3ActivateModelPartition, fmi3ValueReference clockReference,
            fmi3Float64 activationTime)

/* model exchange */
UNSUPPORTED_NOARGS(fmi3EvaluateDiscreteStates)
UNSUPPORTED_NOARGS(fmi3EnterContinuousTimeMode)
UNSUPPORTED(fmi3CompletedIntegratorStep, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
            fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation)
UNSUPPORTED(fmi3SetTime, fmi3Float64 time)
UNSUPPORTED(fmi3SetContinuousStates, const fmi3Float64 continuousStates[],
            size_t nContinuousStates)
UNSUPPORTED(fmi3GetContinuousStateDerivatives, fmi3Float64 derivatives[],
            size_t nContinuousStates)
UNSUPPORTED(fmi3GetEventIndicators, fmi3Float64 eventIndicators[], size_t nEventIndicators)
UNSUPPORTED(fmi3GetContinuousStates, fmi3Float64 continuousStates[], size_t nContinuousStates)
UNSUPPORTED(fmi3GetNominalsOfContinuousStates, fmi3Float64 nominals[], size_t nContinuousStates)
UNSUPPORTED(fmi3GetNumberOfEventIndicators, size_t *nEventIndicators)
UNSUPPORTED(fmi3GetNumberOfContinuousStates, size_t *nContinuousStates)
