/* A minimal FMI 3.0 frame for the test FMUs: one slot per value reference (scalars and
 * arrays of up to MAXN elements of any type), lifecycle, logging. Each model
 * (tests/fmus/<name>/model.c) fills in the hooks declared below. */
#ifndef FRAME3_H
#define FRAME3_H
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include "fmi3Functions.h"

#define MAXV 64
#define MAXN 16

enum { T_NONE, T_F64, T_F32, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64, T_BOOL,
       T_STR, T_BIN };

typedef struct {
    int type;
    size_t n;              /* current number of elements */
    double f[MAXN];        /* Float32 / Float64 */
    int64_t i[MAXN];       /* every integer type (UInt64 through a cast) */
    bool b[MAXN];
    char s[128];
    unsigned char bin[32];
    size_t binlen;
} Slot;

typedef struct Inst {
    Slot v[MAXV];
    double t;
    double x[8];
    int is_me;
    int terminate;
    int has_next;
    double next_time;
    char name[64];
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback log;
} Inst;

void frame_log(Inst *m, fmi3Status status, const char *fmt, ...);
void slot(Inst *m, unsigned vr, int type, size_t n);  /* declare a variable */

extern const char *MODEL_TOKEN;
void model_setup(Inst *m);                 /* slots and start values */
void model_configure(Inst *m);             /* after configuration mode (structural params) */
fmi3Status model_init(Inst *m);            /* at exitInitializationMode */
void model_outputs(Inst *m);               /* before every get */
fmi3Status model_step(Inst *m, double t, double h);  /* CS doStep; may set m->terminate */
size_t model_nx(Inst *m);
size_t model_nz(Inst *m);
void model_derivs(Inst *m, double *dx);
void model_indicators(Inst *m, double *z);
void model_event(Inst *m);                 /* ME event; may change m->x, m->terminate */
/* optional hooks (the frame's weak defaults: no step event, nothing to do) */
int model_step_event(Inst *m);             /* ME completedIntegratorStep: nonzero = event */
void model_enter_event(Inst *m);           /* ME enterEventMode */

/* A model with no continuous states and no event indicators writes MODEL_NO_STATES in place
   of these four definitions; one that does nothing in doStep either, MODEL_NO_DYNAMICS. */
#define MODEL_NO_STATES \
    size_t model_nx(Inst *m) { (void)m; return 0; } \
    size_t model_nz(Inst *m) { (void)m; return 0; } \
    void model_derivs(Inst *m, double *dx) { (void)m; (void)dx; } \
    void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
#define MODEL_NO_DYNAMICS \
    fmi3Status model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; return fmi3OK; } \
    MODEL_NO_STATES

#endif
