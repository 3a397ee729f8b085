/* A binary that crashes while it is being loaded: a constructor (run by dlopen, before any FMI
 * function) stores through a null pointer (SIGSEGV). */
#include "frame2.h"

const char *MODEL_GUID = "{crashload2-test}";

static volatile int *volatile nowhere = 0;

__attribute__((constructor)) static void crash_on_load(void) { *nowhere = 1; }

void model_setup(Inst *m) { m->r[0] = 0.0; m->r[1] = 0.0; }
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) { (void)m; }
fmi2Status model_step(Inst *m, double t, double h) { (void)t; m->r[1] += h * m->r[0];
    return fmi2OK; }
MODEL_NO_STATES
void model_event(Inst *m) { (void)m; }
