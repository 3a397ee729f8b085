/* A bouncing mass (model exchange): h' = v, v' = f - g; at h = 0 falling, v = -e v.
 * A time event at kick_at_s adds kick_v to v. */
#include "frame2.h"

const char *MODEL_GUID = "{bounce2-test}";

void model_setup(Inst *m) {
    m->r[4] = 9.81; m->r[5] = 0.8; m->r[6] = 1.0; m->r[7] = -1.0; m->r[8] = 0.0; m->r[9] = 0.0;
}
fmi2Status model_init(Inst *m) {
    m->x[0] = m->r[6]; m->x[1] = 0.0;
    m->has_next = m->r[7] > m->t; m->next_time = m->r[7];
    return fmi2OK;
}
void model_outputs(Inst *m) {
    m->r[0] = m->x[0]; m->r[2] = m->x[1]; m->r[1] = m->x[1]; m->r[3] = m->r[9] - m->r[4];
}
fmi2Status model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2Error; }
int model_nx(void) { return 2; }
int model_nz(void) { return 1; }
void model_derivs(Inst *m, double *dx) { dx[0] = m->x[1]; dx[1] = m->r[9] - m->r[4]; }
void model_indicators(Inst *m, double *z) { z[0] = m->x[0]; }
void model_event(Inst *m) {
    if (m->x[0] <= 1e-12 && m->x[1] < 0) { m->x[0] = 0.0; m->x[1] = -m->r[5] * m->x[1]; }
    if (m->has_next && m->t >= m->next_time - 1e-12) { m->x[1] += m->r[8]; m->has_next = 0; }
}
