/* A binary that cannot be loaded: it calls a function that no library defines, so dlopen
 * with immediate binding fails with "undefined symbol". */
#include "frame2.h"

extern double turret_cosim_missing_function(double);

const char *MODEL_GUID = "{unloadable2-test}";

void model_setup(Inst *m) { m->r[0] = turret_cosim_missing_function(1.0); }
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) { (void)m; }
MODEL_NO_DYNAMICS
void model_event(Inst *m) { (void)m; }
