/* The integrator of sysint2 for FMI 3.0 (both interfaces): x' = u (rad/s in, rad out), no
 * feedthrough. Co-simulation: x(t + h) = x(t) + h u; model exchange: one state. */
#include "frame3.h"

const char *MODEL_TOKEN = "{sysint3-test}";

void model_setup(Inst *m) { for (unsigned vr = 1; vr <= 4; vr++) slot(m, vr, T_F64, 1); }
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { m->v[2].f[0] = m->v[3].f[0]; m->x[0] = m->v[3].f[0];
    return fmi3OK; }
void model_outputs(Inst *m) { if (m->is_me) m->v[2].f[0] = m->x[0]; m->v[4].f[0] = m->v[1].f[0]; }
fmi3Status model_step(Inst *m, double t, double h) { (void)t; m->v[2].f[0] += h * m->v[1].f[0];
    return fmi3OK; }
size_t model_nx(Inst *m) { (void)m; return 1; }
size_t model_nz(Inst *m) { (void)m; return 0; }
void model_derivs(Inst *m, double *dx) { dx[0] = m->v[1].f[0]; }
void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
void model_event(Inst *m) { (void)m; }
