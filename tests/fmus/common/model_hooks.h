/* The hooks every test model defines (tests/fmus/<name>/model.c), as both frames declare
 * them: frame2.h / frame3.h include this after their Inst, with FRAME_FMI(name) spelling a
 * name of their FMI version (FRAME_FMI(Status) is fmi2Status or fmi3Status). */
#ifndef MODEL_HOOKS_H
#define MODEL_HOOKS_H

typedef FRAME_FMI(Status) FrameStatus;

/* printf-style message through the importer's logger */
void frame_log(Inst *m, FrameStatus status, const char *fmt, ...);

void model_setup(Inst *m);                 /* start values (FMI 3: and slots) */
FrameStatus model_init(Inst *m);           /* at exitInitializationMode */
void model_outputs(Inst *m);               /* before every get */
FrameStatus model_step(Inst *m, double t, double h);  /* CS doStep */
void model_derivs(Inst *m, double *dx);    /* ME: from m->x, m->t */
void model_indicators(Inst *m, double *z);
void model_event(Inst *m);                 /* ME event: may change m->x and end the run */
/* optional hooks (the frame's weak defaults: no step event, nothing to do) */
int model_step_event(Inst *m);             /* ME completedIntegratorStep: nonzero = event */
void model_enter_event(Inst *m);           /* ME enterEventMode */

/* A model with no continuous states and no event indicators writes MODEL_NO_STATES (the
   frame's: model_nx, model_nz and these two) in place of their definitions; one that does
   nothing in doStep either, MODEL_NO_DYNAMICS. */
#define MODEL_NO_DERIVATIVES \
    void model_derivs(Inst *m, double *dx) { (void)m; (void)dx; } \
    void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
#define MODEL_NO_DYNAMICS \
    FrameStatus model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; \
                                                          return FRAME_FMI(OK); } \
    MODEL_NO_STATES

#endif
