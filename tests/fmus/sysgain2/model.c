/* A gain with direct feedthrough for the system tests: y = k u (rad/s to rad/s). */
#include "frame2.h"

const char *MODEL_GUID = "{sysgain2-test}";

void model_setup(Inst *m) { m->r[0] = 0.0; m->r[1] = 0.0; m->r[2] = 1.0; }
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) { m->r[1] = m->r[2] * m->r[0]; }
MODEL_NO_DYNAMICS
void model_event(Inst *m) { (void)m; }
