/* A minimal FMI 2.0 frame for the test FMUs: storage per type, lifecycle, logging.
 * Each model (tests/fmus/<name>/model.c) fills in the hooks declared below. */
#ifndef FRAME2_H
#define FRAME2_H
#include <stddef.h>
#include "fmi2Functions.h"

#define MAXV 64

typedef struct Inst {
    double r[MAXV];
    fmi2Integer i[MAXV];
    fmi2Boolean b[MAXV];
    char s[MAXV][128];
    double t;
    double x[8];
    int is_me;
    int initialized;
    int terminated;
    int has_next;
    double next_time;
    char name[64];
    const fmi2CallbackFunctions *cb;
} Inst;

/* printf-style message through the importer's logger */
void frame_log(Inst *m, fmi2Status status, const char *fmt, ...);

extern const char *MODEL_GUID;
void model_setup(Inst *m);                 /* start values */
fmi2Status model_init(Inst *m);            /* at exitInitializationMode */
void model_outputs(Inst *m);               /* before every get */
fmi2Status model_step(Inst *m, double t, double h);  /* CS doStep */
int model_nx(void);
int model_nz(void);
void model_derivs(Inst *m, double *dx);    /* ME: from m->x, m->t */
void model_indicators(Inst *m, double *z);
void model_event(Inst *m);                 /* ME event: may change m->x, m->terminated */
/* optional hooks (the frame's weak defaults: no step event, nothing to do) */
int model_step_event(Inst *m);             /* ME completedIntegratorStep: nonzero = event */
void model_enter_event(Inst *m);           /* ME enterEventMode */

/* A model with no continuous states and no event indicators writes MODEL_NO_STATES in place
   of these four definitions; one that does nothing in doStep either, MODEL_NO_DYNAMICS. */
#define MODEL_NO_STATES \
    int model_nx(void) { return 0; } \
    int model_nz(void) { return 0; } \
    void model_derivs(Inst *m, double *dx) { (void)m; (void)dx; } \
    void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
#define MODEL_NO_DYNAMICS \
    fmi2Status model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; } \
    MODEL_NO_STATES

#endif
