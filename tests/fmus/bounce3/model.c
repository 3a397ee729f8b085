/* The bouncing mass of bounce2 for FMI 3.0 model exchange. */
#include "frame3.h"

const char *MODEL_TOKEN = "{bounce3-test}";

void model_setup(Inst *m) {
    for (unsigned vr = 1; vr <= 11; vr++) slot(m, vr, T_F64, 1);
    m->v[5].f[0] = 9.81; m->v[6].f[0] = 0.8; m->v[7].f[0] = 1.0; m->v[8].f[0] = -1.0;
}
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) {
    m->x[0] = m->v[7].f[0]; m->x[1] = 0.0;
    m->has_next = m->v[8].f[0] > m->t; m->next_time = m->v[8].f[0];
    return fmi3OK;
}
void model_outputs(Inst *m) {
    m->v[1].f[0] = m->x[0]; m->v[3].f[0] = m->x[1]; m->v[2].f[0] = m->x[1];
    m->v[4].f[0] = m->v[10].f[0] - m->v[5].f[0]; m->v[11].f[0] = m->x[0];
}
fmi3Status model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; return fmi3Error; }
size_t model_nx(Inst *m) { (void)m; return 2; }
size_t model_nz(Inst *m) { (void)m; return 1; }
void model_derivs(Inst *m, double *dx) { dx[0] = m->x[1]; dx[1] = m->v[10].f[0] - m->v[5].f[0]; }
void model_indicators(Inst *m, double *z) { z[0] = m->x[0]; }
void model_event(Inst *m) {
    if (m->x[0] <= 1e-12 && m->x[1] < 0) { m->x[0] = 0.0; m->x[1] = -m->v[6].f[0] * m->x[1]; }
    if (m->has_next && m->t >= m->next_time - 1e-12) { m->x[1] += m->v[9].f[0]; m->has_next = 0; }
}
