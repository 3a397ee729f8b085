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

static fmi2Status fail(Instance *c, const char *fn, const char *what) {
    if (c && c->cb.logger)
        c->cb.logger(c->cb.componentEnvironment, c->name, fmi2Error, "logStatusError", "%s: %s",
                     fn, what);
    return fmi2Error;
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

/* 0 if instance i is in mode, else -1 (after logging fn's refusal, why, for an instance). */
static int in_mode(Instance *i, Mode mode, const char *fn, const char *why) {
    if (!i) return -1;
    if (i->mode == mode) return 0;
    fail(i, fn, why);
    return -1;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *i = (Instance *)c;
    if (in_mode(i, M_INSTANTIATED, "fmi2EnterInitializationMode", "not allowed in this state"))
        return fmi2Error;
    i->mode = M_INIT;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *i = (Instance *)c;
    if (in_mode(i, M_INIT, "fmi2ExitInitializationMode", "not in initialization mode") ||
        tm_initialize(i->model))
        return fmi2Error;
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

static int parameters_settable(const Instance *i) {
    return i->mode == M_INSTANTIATED || i->mode == M_INIT;
}

/* The instance behind a get/set call whose arguments are usable, else NULL. */
static Instance *accessible(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                            const void *value) {
    if (!c || (nvr && (!vr || !value))) return NULL;
    return (Instance *)c;
}

/* fmi2GetTYPE / fmi2SetTYPE of a type the model has, through the core's tm_get_KIND and
   tm_set_KIND (the FMI function's name prefixes their messages). */
#define ACCESSORS(TYPE, KIND)                                                                \
    fmi2Status fmi2Get##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,   \
                             fmi2##TYPE value[]) {                                           \
        Instance *i = accessible(c, vr, nvr, value);                                         \
        return i && !tm_get_##KIND(i->model, "fmi2Get" #TYPE, vr, nvr, value) ? fmi2OK     \
                                                                              : fmi2Error;   \
    }                                                                                        \
    fmi2Status fmi2Set##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,   \
                             const fmi2##TYPE value[]) {                                     \
        Instance *i = accessible(c, vr, nvr, value);                                         \
        return i && !tm_set_##KIND(i->model, "fmi2Set" #TYPE, vr, nvr, value,              \
                                   parameters_settable(i)) ? fmi2OK : fmi2Error;             \
    }
ACCESSORS(Real, reals)
ACCESSORS(Integer, ints)

/* fmi2GetTYPE / fmi2SetTYPE of a type the model has no variables of: fine for none (the
   set function answers as the get function does, under its name). */
#define NO_VARIABLES(TYPE)                                                                   \
    fmi2Status fmi2Get##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,   \
                             fmi2##TYPE value[]) {                                           \
        (void)vr; (void)value;                                                               \
        if (!c) return fmi2Error;                                                            \
        return nvr ? fail((Instance *)c, "fmi2Get" #TYPE, "the model has no " #TYPE " variables") \
                   : fmi2OK;                                                                 \
    }                                                                                        \
    fmi2Status fmi2Set##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,   \
                             const fmi2##TYPE value[]) {                                     \
        return fmi2Get##TYPE(c, vr, nvr, (fmi2##TYPE *)value);                               \
    }
NO_VARIABLES(Boolean)
NO_VARIABLES(String)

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
    if (!c || !state || !bytes || size < sizeof(TurretState))
        return fail((Instance *)c, "fmi2SerializeFMUstate", "buffer too small or no state");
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
    return fail((Instance *)c, "fmi2GetDirectionalDerivative", "not provided");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Instance *)c, "fmi2SetRealInputDerivatives", "not supported (inputs are held)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail((Instance *)c, "fmi2GetRealOutputDerivatives", "not supported");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    (void)currentCommunicationPoint; (void)noSetFMUStatePriorToCurrentPoint;
    Instance *i = (Instance *)c;
    if (in_mode(i, M_STEP, "fmi2DoStep", "not initialized (call fmi2ExitInitializationMode first)"))
        return fmi2Error;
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
