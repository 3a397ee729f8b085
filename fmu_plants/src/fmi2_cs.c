/* FMI 2.0 co-simulation wrapper around the TurretPlant model core. */
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"
#include "turret_guid.h"
#include "turret_model.h"

typedef enum { M_INSTANTIATED, M_INIT, M_STEP, M_TERMINATED } Mode;

typedef struct {
    TurretModel *model;
    fmi2CallbackFunctions cb;
    char *name;
    int logging;
    Mode mode;
} Instance;

static void log_cb(void *ctx, int is_error, const char *message) {
    Instance *c = (Instance *)ctx;
    if (!c->cb.logger || (!is_error && !c->logging)) return;
    c->cb.logger(c->cb.componentEnvironment, c->name, is_error ? fmi2Error : fmi2OK,
                 is_error ? "logStatusError" : "logAll", "%s", message);
}

static void fail(Instance *c, const char *fn, const char *what) {
    if (c && c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error, "logStatusError", "%s: %s",
                     fn, what);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[]) {
    (void)n; (void)categories;
    if (!c) return fmi2Error;
    ((Instance *)c)->logging = loggingOn != 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    (void)fmuResourceLocation; (void)visible;
    if (!functions) return NULL;
    const char *name = instanceName ? instanceName : "TurretPlant";
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error,
                              "logStatusError", "fmi2Instantiate: only co-simulation is supported");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, TURRET_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error,
                              "logStatusError", "fmi2Instantiate: GUID '%s' does not match '%s'",
                              fmuGUID ? fmuGUID : "(null)", TURRET_GUID);
        return NULL;
    }
    Instance *c = (Instance *)calloc(1, sizeof(Instance));
    if (!c) return NULL;
    c->cb = *functions;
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

void fmi2FreeInstance(fmi2Component c) {
    Instance *i = (Instance *)c;
    if (!i) return;
    tm_free(i->model);
    free(i->name);
    free(i);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined,
                               fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    if (startTime != 0.0) {
        /* the plant's clock only matters relative to the start */
        log_cb(c, 0, "start time is not 0: the plant counts time from the start");
    }
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *i = (Instance *)c;
    if (!i) return fmi2Error;
    if (i->mode != M_INSTANTIATED) {
        fail(i, "fmi2EnterInitializationMode", "not allowed in this state");
        return fmi2Error;
    }
    i->mode = M_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *i = (Instance *)c;
    if (!i) return fmi2Error;
    if (i->mode != M_INIT) {
        fail(i, "fmi2ExitInitializationMode", "not in initialization mode");
        return fmi2Error;
    }
    if (tm_initialize(i->model)) return fmi2Error;
    i->mode = M_STEP;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    if (!c) return fmi2Error;
    ((Instance *)c)->mode = M_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *i = (Instance *)c;
    if (!i) return fmi2Error;
    tm_set_defaults(i->model);
    i->mode = M_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *i = (Instance *)c;
    if (!i || (nvr && (!vr || !value))) return fmi2Error;
    return tm_get_reals(i->model, "fmi2GetReal", vr, nvr, value) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    Instance *i = (Instance *)c;
    if (!i || (nvr && (!vr || !value))) return fmi2Error;
    return tm_get_ints(i->model, "fmi2GetInteger", vr, nvr, value) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr; (void)value;
    if (!c) return fmi2Error;
    if (nvr) {
        fail((Instance *)c, "fmi2GetBoolean", "the model has no Boolean variables");
        return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr; (void)value;
    if (!c) return fmi2Error;
    if (nvr) {
        fail((Instance *)c, "fmi2GetString", "the model has no String variables");
        return fmi2Error;
    }
    return fmi2OK;
}

static int parameters_settable(const Instance *i) {
    return i->mode == M_INSTANTIATED || i->mode == M_INIT;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *i = (Instance *)c;
    if (!i || (nvr && (!vr || !value))) return fmi2Error;
    return tm_set_reals(i->model, "fmi2SetReal", vr, nvr, value, parameters_settable(i))
               ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    Instance *i = (Instance *)c;
    if (!i || (nvr && (!vr || !value))) return fmi2Error;
    return tm_set_ints(i->model, "fmi2SetInteger", vr, nvr, value, parameters_settable(i))
               ? fmi2Error : fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    return fmi2GetBoolean(c, vr, nvr, (fmi2Boolean *)value);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    return fmi2GetString(c, vr, nvr, (fmi2String *)value);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *i = (Instance *)c;
    if (!i || !state) return fmi2Error;
    TurretState *copy = tm_state_save(i->model, (TurretState *)*state);
    if (!copy) return fmi2Error;
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *i = (Instance *)c;
    if (!i || !state) return fmi2Error;
    if (tm_state_restore(i->model, "fmi2SetFMUstate", (const TurretState *)state))
        return fmi2Error;
    if (i->model->s.initialized && i->mode != M_TERMINATED) i->mode = M_STEP;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    if (!c || !size) return fmi2Error;
    *size = sizeof(TurretState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    if (!c || !state || !bytes || size < sizeof(TurretState)) {
        fail((Instance *)c, "fmi2SerializeFMUstate", "buffer too small or no state");
        return fmi2Error;
    }
    memcpy(bytes, state, sizeof(TurretState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    Instance *i = (Instance *)c;
    if (!i || !bytes || !state) return fmi2Error;
    if (tm_state_check(i->model, "fmi2DeSerializeFMUstate", bytes, size)) return fmi2Error;
    TurretState *copy = (TurretState *)(*state ? *state : malloc(sizeof(TurretState)));
    if (!copy) return fmi2Error;
    memcpy(copy, bytes, sizeof(TurretState));
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    fail((Instance *)c, "fmi2GetDirectionalDerivative", "not provided");
    return fmi2Error;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    fail((Instance *)c, "fmi2SetRealInputDerivatives", "not supported (inputs are held)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    fail((Instance *)c, "fmi2GetRealOutputDerivatives", "not supported");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)currentCommunicationPoint; (void)noSetFMUStatePriorToCurrentPoint;
    Instance *i = (Instance *)c;
    if (!i) return fmi2Error;
    if (i->mode != M_STEP) {
        fail(i, "fmi2DoStep", "not initialized (call fmi2ExitInitializationMode first)");
        return fmi2Error;
    }
    return tm_do_step(i->model, communicationStepSize) ? fmi2Error : fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    (void)c;
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *i = (Instance *)c;
    if (!i || !value) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) {
        *value = i->model->s.time;
        return fmi2OK;
    }
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    (void)c; (void)s;
    if (value) *value = fmi2False;
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)c; (void)s; (void)value;
    return fmi2Discard;
}
