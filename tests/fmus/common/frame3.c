/* FMI 3.0 functions over the slots of frame3.h (test FMUs only); those frame2.c has
 * alike come from frame_common.h. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "frame3.h"

static void frame_emit(Inst *m, fmi3Status status, const char *message) {
    if (m->log) m->log(m->env, status, "log", message);
}
typedef fmi3Instance FrameInstance;
#define FRAME_TERMINATED(m) ((m)->terminate)
#include "frame_common.h"

void slot(Inst *m, unsigned vr, int type, size_t n) { m->v[vr].type = type; m->v[vr].n = n; }

static Inst *create(fmi3String name, fmi3String token, fmi3InstanceEnvironment env,
                    fmi3LogMessageCallback log, int me) {
    Inst *m = calloc(1, sizeof(Inst));
    if (!m) return NULL;
    m->env = env; m->log = log; m->is_me = me;
    snprintf(m->name, sizeof m->name, "%s", name ? name : "");
    if (!token || strcmp(token, MODEL_TOKEN) != 0) {
        frame_log(m, fmi3Error, "wrong instantiation token %s, this binary is %s",
                  token ? token : "(null)", MODEL_TOKEN);
        free(m);
        return NULL;
    }
    model_setup(m);
    return m;
}

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String k[])
{ (void)c; (void)on; (void)n; (void)k; return fmi3OK; }
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res,
    fmi3Boolean vis, fmi3Boolean lo, fmi3InstanceEnvironment env, fmi3LogMessageCallback log)
{ (void)res; (void)vis; (void)lo; return create(name, token, env, log, 1); }
fmi3Instance fmi3InstantiateCoSimulation(fmi3String name, fmi3String token, fmi3String res,
    fmi3Boolean vis, fmi3Boolean lo, fmi3Boolean em, fmi3Boolean er,
    const fmi3ValueReference rv[], size_t nr, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback log, fmi3IntermediateUpdateCallback iu) {
    (void)res; (void)vis; (void)lo; (void)em; (void)er; (void)rv; (void)nr; (void)iu;
    return create(name, token, env, log, 0); }
fmi3Instance fmi3InstantiateScheduledExecution(fmi3String name, fmi3String token, fmi3String res,
    fmi3Boolean vis, fmi3Boolean lo, fmi3InstanceEnvironment env, fmi3LogMessageCallback log,
    fmi3ClockUpdateCallback cu, fmi3LockPreemptionCallback lp,
    fmi3UnlockPreemptionCallback up) {
    (void)name; (void)token; (void)res; (void)vis; (void)lo; (void)env; (void)log; (void)cu;
    (void)lp; (void)up; return NULL; }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean td, fmi3Float64 tol,
    fmi3Float64 t0, fmi3Boolean sd, fmi3Float64 stop) {
    (void)td; (void)tol; (void)sd; (void)stop; ((Inst *)c)->t = t0; return fmi3OK; }
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { return model_init(c); }

static fmi3Status check(Inst *m, int type, fmi3ValueReference vr, size_t k, size_t nValues) {
    if (vr >= MAXV || m->v[vr].type == T_NONE) {
        frame_log(m, fmi3Error, "unknown value reference %u", (unsigned)vr); return fmi3Error; }
    if (m->v[vr].type != type) {
        frame_log(m, fmi3Error, "value reference %u has another type", (unsigned)vr);
        return fmi3Error; }
    if (k + m->v[vr].n > nValues) {
        frame_log(m, fmi3Error, "Expected nValues >= %zu but was %zu", k + m->v[vr].n, nValues);
        return fmi3Error; }
    return fmi3OK;
}

#define GET(NAME, CT, TY, FIELD) \
fmi3Status fmi3Get##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                          CT values[], size_t nValues) { \
    Inst *m = c; size_t k = 0; model_outputs(m); \
    for (size_t j = 0; j < nvr; j++) { \
        if (check(m, TY, vr[j], k, nValues)) return fmi3Error; \
        for (size_t e = 0; e < m->v[vr[j]].n; e++) values[k++] = (CT)m->v[vr[j]].FIELD[e]; } \
    return fmi3OK; } \
fmi3Status fmi3Set##NAME(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr, \
                          const CT values[], size_t nValues) { \
    Inst *m = c; size_t k = 0; \
    for (size_t j = 0; j < nvr; j++) { \
        if (check(m, TY, vr[j], k, nValues)) return fmi3Error; \
        for (size_t e = 0; e < m->v[vr[j]].n; e++) m->v[vr[j]].FIELD[e] = values[k++]; } \
    return fmi3OK; }

GET(Float64, fmi3Float64, T_F64, f)
GET(Float32, fmi3Float32, T_F32, f)
GET(Int8, fmi3Int8, T_I8, i)
GET(UInt8, fmi3UInt8, T_U8, i)
GET(Int16, fmi3Int16, T_I16, i)
GET(UInt16, fmi3UInt16, T_U16, i)
GET(Int32, fmi3Int32, T_I32, i)
GET(UInt32, fmi3UInt32, T_U32, i)
GET(Int64, fmi3Int64, T_I64, i)
GET(UInt64, fmi3UInt64, T_U64, i)
GET(Boolean, fmi3Boolean, T_BOOL, b)

fmi3Status fmi3GetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    Inst *m = c; model_outputs(m);
    for (size_t j = 0; j < nvr; j++) { if (check(m, T_STR, vr[j], j, nValues)) return fmi3Error;
        values[j] = m->v[vr[j]].s; }
    return fmi3OK; }
fmi3Status fmi3SetString(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    Inst *m = c;
    for (size_t j = 0; j < nvr; j++) { if (check(m, T_STR, vr[j], j, nValues)) return fmi3Error;
        snprintf(m->v[vr[j]].s, sizeof m->v[0].s, "%s", values[j] ? values[j] : ""); }
    return fmi3OK; }
fmi3Status fmi3GetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         size_t sizes[], fmi3Binary values[], size_t nValues) {
    Inst *m = c; model_outputs(m);
    for (size_t j = 0; j < nvr; j++) { if (check(m, T_BIN, vr[j], j, nValues)) return fmi3Error;
        values[j] = m->v[vr[j]].bin; sizes[j] = m->v[vr[j]].binlen; }
    return fmi3OK; }
fmi3Status fmi3SetBinary(fmi3Instance c, const fmi3ValueReference vr[], size_t nvr,
                         const size_t sizes[], const fmi3Binary values[], size_t nValues) {
    Inst *m = c;
    for (size_t j = 0; j < nvr; j++) { if (check(m, T_BIN, vr[j], j, nValues)) return fmi3Error;
        size_t n = sizes[j] < 32 ? sizes[j] : 32;
        memcpy(m->v[vr[j]].bin, values[j], n); m->v[vr[j]].binlen = n; }
    return fmi3OK; }
FRAME_REFUSED(fmi3GetClock, const fmi3ValueReference vr[], size_t n, fmi3Clock v[])
FRAME_REFUSED(fmi3SetClock, const fmi3ValueReference vr[], size_t n, const fmi3Clock v[])

FRAME_REFUSED(fmi3GetNumberOfVariableDependencies, fmi3ValueReference vr, size_t *n)
FRAME_REFUSED(fmi3GetVariableDependencies, fmi3ValueReference d, size_t e[], fmi3ValueReference i[],
              size_t k[], fmi3DependencyKind dk[], size_t n)
FRAME_NO_FMU_STATE(State, Deserialize)
#define REFUSED_DERIVATIVE(name) \
    FRAME_REFUSED(name, const fmi3ValueReference u[], size_t nu, const fmi3ValueReference k[], \
                  size_t nk, const fmi3Float64 s[], size_t ns, fmi3Float64 r[], size_t nr)
REFUSED_DERIVATIVE(fmi3GetDirectionalDerivative)
REFUSED_DERIVATIVE(fmi3GetAdjointDerivative)
fmi3Status fmi3EnterConfigurationMode(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3ExitConfigurationMode(fmi3Instance c) { model_configure(c); return fmi3OK; }
FRAME_REFUSED(fmi3GetIntervalDecimal, const fmi3ValueReference vr[], size_t n, fmi3Float64 iv[],
              fmi3IntervalQualifier q[])
FRAME_REFUSED(fmi3GetIntervalFraction, const fmi3ValueReference vr[], size_t n, fmi3UInt64 ic[],
              fmi3UInt64 r[], fmi3IntervalQualifier q[])
FRAME_REFUSED(fmi3GetShiftDecimal, const fmi3ValueReference vr[], size_t n, fmi3Float64 s[])
FRAME_REFUSED(fmi3GetShiftFraction, const fmi3ValueReference vr[], size_t n, fmi3UInt64 sc[],
              fmi3UInt64 r[])
FRAME_REFUSED(fmi3SetIntervalDecimal, const fmi3ValueReference vr[], size_t n,
              const fmi3Float64 iv[])
FRAME_REFUSED(fmi3SetIntervalFraction, const fmi3ValueReference vr[], size_t n,
              const fmi3UInt64 ic[], const fmi3UInt64 r[])
FRAME_REFUSED(fmi3SetShiftDecimal, const fmi3ValueReference vr[], size_t n, const fmi3Float64 s[])
FRAME_REFUSED(fmi3SetShiftFraction, const fmi3ValueReference vr[], size_t n, const fmi3UInt64 sc[],
              const fmi3UInt64 r[])
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance c) { (void)c; return fmi3OK; }
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *need, fmi3Boolean *term,
    fmi3Boolean *nom, fmi3Boolean *vals, fmi3Boolean *defined, fmi3Float64 *next) {
    Inst *m = c;
    model_event(m);
    *need = false; *term = m->terminate ? true : false; *nom = false; *vals = true;
    *defined = m->has_next ? true : false; *next = m->next_time;
    return fmi3OK; }
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t n) {
    (void)n; model_derivs(c, dx); return fmi3OK; }
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) {
    *n = model_nz(c); return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) {
    *n = model_nx(c); return fmi3OK; }
fmi3Status fmi3EnterStepMode(fmi3Instance c) { (void)c; return fmi3OK; }
FRAME_REFUSED(fmi3GetOutputDerivatives, const fmi3ValueReference vr[], size_t n,
              const fmi3Int32 o[], fmi3Float64 v[], size_t nv)
fmi3Status fmi3DoStep(fmi3Instance c, fmi3Float64 t, fmi3Float64 h, fmi3Boolean nsp,
    fmi3Boolean *ev, fmi3Boolean *term, fmi3Boolean *early, fmi3Float64 *last) {
    (void)nsp; Inst *m = c;
    fmi3Status st = model_step(m, t, h);
    if (st <= fmi3Warning) m->t = t + h;
    *ev = false; *term = m->terminate ? true : false; *early = false; *last = m->t;
    return st; }
FRAME_REFUSED(fmi3ActivateModelPartition, fmi3ValueReference vr, fmi3Float64 t)
