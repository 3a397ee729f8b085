/* A binary that cannot be loaded: it calls a function that no library defines, so dlopen
 * with immediate binding fails with "undefined symbol". */
#include "frame2.h"

extern double turret_cosim_missing_function(double);

const char *MODEL_GUID = "{unloadable2-test}";

void model_setup(Inst *m) { m->r[0] = turret_cosim_missing_function(1.0); }
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) { (void)m; }
fmi2Status model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; }
int model_nx(void) { return 0; }
int model_nz(void) { return 0; }
void model_derivs(Inst *m, double *dx) { (void)m; (void)dx; }
void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
void model_event(Inst *m) { (void)m; }
