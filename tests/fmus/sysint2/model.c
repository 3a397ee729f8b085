/* An integrator without feedthrough for the system tests: x' = u (rad/s in, rad out), both
 * interfaces. Co-simulation: x(t + h) = x(t) + h u (exact for the input held over the step);
 * model exchange: one state. */
#include "frame2.h"

const char *MODEL_GUID = "{sysint2-test}";

void model_setup(Inst *m) { m->r[0] = 0.0; m->r[1] = 0.0; m->r[2] = 0.0; m->r[3] = 0.0; }
fmi2Status model_init(Inst *m) { m->r[1] = m->r[2]; m->x[0] = m->r[2]; return fmi2OK; }
void model_outputs(Inst *m) { if (m->is_me) m->r[1] = m->x[0]; m->r[3] = m->r[0]; }
fmi2Status model_step(Inst *m, double t, double h) { (void)t; m->r[1] += h * m->r[0];
    return fmi2OK; }
int model_nx(void) { return 1; }
int model_nz(void) { return 0; }
void model_derivs(Inst *m, double *dx) { dx[0] = m->r[0]; }
void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
void model_event(Inst *m) { (void)m; }
