/* A minimal FMI 3.0 frame for the test FMUs: one slot per value reference (scalars and
 * arrays of up to MAXN elements of any type), lifecycle, logging. Each model
 * (tests/fmus/<name>/model.c) fills in the hooks of model_hooks.h and below. */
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

#define FRAME_FMI(name) fmi3##name /* this FMI version's spelling of name */
#include "model_hooks.h"

void slot(Inst *m, unsigned vr, int type, size_t n);  /* declare a variable */

extern const char *MODEL_TOKEN;
void model_configure(Inst *m);             /* after configuration mode (structural params) */
size_t model_nx(Inst *m);
size_t model_nz(Inst *m);
#define MODEL_NO_STATES \
    size_t model_nx(Inst *m) { (void)m; return 0; } \
    size_t model_nz(Inst *m) { (void)m; return 0; } \
    MODEL_NO_DERIVATIVES

#endif
