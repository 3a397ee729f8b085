/* A gain with direct feedthrough for the system tests: y = k u (rad/s to rad/s). */
#include "frame2.h"

const char *MODEL_GUID = "{sysgain2-test}";

void model_setup(Inst *m) { m->r[0] = 0.0; m->r[1] = 0.0; m->r[2] = 1.0; }
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) { m->r[1] = m->r[2] * m->r[0]; }
fmi2Status model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2OK; }
int model_nx(void) { return 0; }
int model_nz(void) { return 0; }
void model_derivs(Inst *m, double *dx) { (void)m; (void)dx; }
void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
void model_event(Inst *m) { (void)m; }
