/* Integer and Boolean connections for the system tests: m = n + 1, nb = not b. */
#include "frame2.h"

const char *MODEL_GUID = "{syscount2-test}";

void model_setup(Inst *m) { m->i[0] = 0; m->i[1] = 1; m->b[0] = fmi2False; m->b[1] = fmi2True; }
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) { m->i[1] = m->i[0] + 1; m->b[1] = m->b[0] ? fmi2False : fmi2True; }
MODEL_NO_DYNAMICS
void model_event(Inst *m) { (void)m; }
