/* What frame2.c and frame3.c define alike, written once over the FMI version's names
 * (FRAME_FMI of frame2.h / frame3.h): the frame defines FrameInstance (the instance handle),
 * FRAME_TERMINATED(m) (the model's request to end the run) and frame_emit (hands a message
 * to the importer's logger), then includes this. */
#ifndef FRAME_COMMON_H
#define FRAME_COMMON_H
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

void frame_log(Inst *m, FrameStatus status, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    frame_emit(m, status, buf);
}

__attribute__((weak)) int model_step_event(Inst *m) { (void)m; return 0; }
__attribute__((weak)) void model_enter_event(Inst *m) { (void)m; }

#define FRAME_OK FRAME_FMI(OK)
typedef FRAME_FMI(Boolean) FrameBoolean;

void FRAME_FMI(FreeInstance)(FrameInstance c) { free(c); }
FrameStatus FRAME_FMI(Terminate)(FrameInstance c) { (void)c; return FRAME_OK; }
FrameStatus FRAME_FMI(Reset)(FrameInstance c) { model_setup(c); return FRAME_OK; }

/* model exchange: the states live in m->x[8], nominals are 1 */
FrameStatus FRAME_FMI(EnterEventMode)(FrameInstance c) { model_enter_event(c); return FRAME_OK; }
FrameStatus FRAME_FMI(EnterContinuousTimeMode)(FrameInstance c) { (void)c; return FRAME_OK; }
FrameStatus FRAME_FMI(SetTime)(FrameInstance c, double t) { ((Inst *)c)->t = t; return FRAME_OK; }
FrameStatus FRAME_FMI(SetContinuousStates)(FrameInstance c, const double x[], size_t n) {
    Inst *m = c; for (size_t k = 0; k < n && k < 8; k++) m->x[k] = x[k]; return FRAME_OK; }
FrameStatus FRAME_FMI(GetContinuousStates)(FrameInstance c, double x[], size_t n) {
    Inst *m = c; for (size_t k = 0; k < n && k < 8; k++) x[k] = m->x[k]; return FRAME_OK; }
FrameStatus FRAME_FMI(GetNominalsOfContinuousStates)(FrameInstance c, double x[], size_t n) {
    (void)c; for (size_t k = 0; k < n; k++) x[k] = 1.0; return FRAME_OK; }
FrameStatus FRAME_FMI(GetEventIndicators)(FrameInstance c, double z[], size_t n) {
    (void)n; model_indicators(c, z); return FRAME_OK; }
FrameStatus FRAME_FMI(CompletedIntegratorStep)(FrameInstance c, FrameBoolean p,
                                              FrameBoolean *enter, FrameBoolean *term) {
    (void)p; *enter = model_step_event(c) != 0;
    *term = FRAME_TERMINATED((Inst *)c) != 0; return FRAME_OK; }

/* A function the test FMUs do not provide: it answers an error, its parameters unused. */
#define FRAME_REFUSED(name, ...) \
    FrameStatus name(FrameInstance c, __VA_ARGS__) { (void)c; return FRAME_FMI(Error); }

/* No FMU state: the six functions, spelt FMU##S (FMI 2: FMUstate, FMI 3: FMUState) with
   DESERIALIZE (DeSerialize, Deserialize) for the last */
#define FRAME_NO_FMU_STATE(S, DESERIALIZE)                                                   \
    FRAME_REFUSED(FRAME_FMI(GetFMU##S), FRAME_FMI(FMU##S) *s)                               \
    FRAME_REFUSED(FRAME_FMI(SetFMU##S), FRAME_FMI(FMU##S) s)                                \
    FRAME_REFUSED(FRAME_FMI(FreeFMU##S), FRAME_FMI(FMU##S) *s)                              \
    FRAME_REFUSED(FRAME_FMI(SerializedFMU##S##Size), FRAME_FMI(FMU##S) s, size_t *n)        \
    FRAME_REFUSED(FRAME_FMI(SerializeFMU##S), FRAME_FMI(FMU##S) s, FRAME_FMI(Byte) b[],     \
                  size_t n)                                                                  \
    FRAME_REFUSED(FRAME_FMI(DESERIALIZE##FMU##S), const FRAME_FMI(Byte) b[], size_t n,       \
                  FRAME_FMI(FMU##S) *s)

#endif
