/* FMI 2.0 functions over the storage of frame2.h (test FMUs only); those frame3.c has
 * alike come from frame_common.h. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "frame2.h"

/* hand the importer a format with an argument, as real FMUs do */
static void frame_emit(Inst *m, fmi2Status status, const char *message) {
    if (m->cb && m->cb->logger)
        m->cb->logger(m->cb->componentEnvironment, m->name, status, "log", "%s", message);
}
typedef fmi2Component FrameInstance;
#define FRAME_TERMINATED(m) ((m)->terminated)
#include "frame_common.h"

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean logging) {
    (void)location; (void)visible; (void)logging;
    Inst *m = calloc(1, sizeof(Inst));
    if (!m) return NULL;
    m->cb = cb;
    snprintf(m->name, sizeof m->name, "%s", name ? name : "");
    if (!guid || strcmp(guid, MODEL_GUID) != 0) {
        frame_log(m, fmi2Error, "wrong GUID %s, this binary is %s", guid ? guid : "(null)",
                  MODEL_GUID);
        free(m);
        return NULL;
    }
    m->is_me = type == fmi2ModelExchange;
    model_setup(m);
    return m;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String k[])
{ (void)c; (void)on; (void)n; (void)k; return fmi2OK; }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean td, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean sd, fmi2Real stop) {
    (void)td; (void)tol; (void)sd; (void)stop; ((Inst *)c)->t = t0; return fmi2OK; }
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Inst *m = c; m->initialized = 1; return model_init(m); }

#define CHECK_VR(v) if ((v) >= MAXV) { frame_log(m, fmi2Error, "unknown value reference %u", \
    (unsigned)(v)); return fmi2Error; }

/* fmi2GetTYPE / fmi2SetTYPE over the array FIELD; STORE(slot, value) sets one */
#define ACCESSORS(TYPE, FIELD, STORE)                                                    \
fmi2Status fmi2Get##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t n,      \
                         fmi2##TYPE v[]) {                                               \
    Inst *m = c; model_outputs(m);                                                       \
    for (size_t k = 0; k < n; k++) { CHECK_VR(vr[k]); v[k] = m->FIELD[vr[k]]; }          \
    return fmi2OK; }                                                                     \
fmi2Status fmi2Set##TYPE(fmi2Component c, const fmi2ValueReference vr[], size_t n,      \
                         const fmi2##TYPE v[]) {                                         \
    Inst *m = c;                                                                         \
    for (size_t k = 0; k < n; k++) { CHECK_VR(vr[k]); STORE(m->FIELD[vr[k]], v[k]); }    \
    return fmi2OK; }
#define ASSIGN(slot, value) ((slot) = (value))
#define COPY_STRING(slot, value) snprintf(slot, sizeof slot, "%s", (value) ? (value) : "")
ACCESSORS(Real, r, ASSIGN)
ACCESSORS(Integer, i, ASSIGN)
ACCESSORS(Boolean, b, ASSIGN)
ACCESSORS(String, s, COPY_STRING)

FRAME_NO_FMU_STATE(state, DeSerialize)
FRAME_REFUSED(fmi2GetDirectionalDerivative, const fmi2ValueReference a[], size_t na,
              const fmi2ValueReference b[], size_t nb, const fmi2Real d[], fmi2Real e[])

/* co-simulation */
FRAME_REFUSED(fmi2SetRealInputDerivatives, const fmi2ValueReference vr[], size_t n,
              const fmi2Integer o[], const fmi2Real v[])
FRAME_REFUSED(fmi2GetRealOutputDerivatives, const fmi2ValueReference vr[], size_t n,
              const fmi2Integer o[], fmi2Real v[])
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean x) {
    (void)x; Inst *m = c; fmi2Status st = model_step(m, t, h); if (st <= fmi2Warning) m->t = t + h;
    return st; }
fmi2Status fmi2CancelStep(fmi2Component c) { (void)c; return fmi2Error; }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
{ (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind k, fmi2Real *v) {
    (void)k; *v = ((Inst *)c)->t; return fmi2OK; }
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
{ (void)c; (void)k; (void)v; return fmi2Discard; }
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v) {
    if (k != fmi2Terminated) return fmi2Discard;
    *v = ((Inst *)c)->terminated; return fmi2OK; }
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind k, fmi2String *v)
{ (void)c; (void)k; (void)v; return fmi2Discard; }

/* model exchange */
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *e) {
    Inst *m = c;
    model_event(m);
    e->newDiscreteStatesNeeded = fmi2False;
    e->terminateSimulation = m->terminated ? fmi2True : fmi2False;
    e->nominalsOfContinuousStatesChanged = fmi2False;
    e->valuesOfContinuousStatesChanged = fmi2True;
    e->nextEventTimeDefined = m->has_next ? fmi2True : fmi2False;
    e->nextEventTime = m->next_time;
    return fmi2OK; }
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t n) {
    (void)n; model_derivs(c, dx); return fmi2OK; }
