/* A minimal FMI 2.0 frame for the test FMUs: storage per type, lifecycle, logging.
 * Each model (tests/fmus/<name>/model.c) fills in the hooks of model_hooks.h and below. */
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

#define FRAME_FMI(name) fmi2##name /* this FMI version's spelling of name */
#include "model_hooks.h"

extern const char *MODEL_GUID;
int model_nx(void);
int model_nz(void);
#define MODEL_NO_STATES \
    int model_nx(void) { return 0; } \
    int model_nz(void) { return 0; } \
    MODEL_NO_DERIVATIVES

#endif
