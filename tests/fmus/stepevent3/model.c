/* The step events of stepevent2 for FMI 3.0 model exchange (needsCompletedIntegratorStep):
 * x' = rate; at fmi3CompletedIntegratorStep the FMU asks for event mode once x has reached
 * threshold; the event takes threshold off x and counts it; peak is the largest x seen at
 * such an event, calls counts the reports. */
#include "frame3.h"

const char *MODEL_TOKEN = "{stepevent3-test}";

void model_setup(Inst *m) {
    for (unsigned vr = 1; vr <= 5; vr++) slot(m, vr, T_F64, 1);
    slot(m, 6, T_I32, 1); slot(m, 7, T_I32, 1);
    m->v[3].f[0] = 1.0; m->v[4].f[0] = 0.01234;
}
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { m->x[0] = 0.0; m->v[5].f[0] = 0.0; return fmi3OK; }
void model_outputs(Inst *m) { m->v[1].f[0] = m->x[0]; m->v[2].f[0] = m->v[3].f[0]; }
fmi3Status model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; return fmi3Error; }
size_t model_nx(Inst *m) { (void)m; return 1; }
size_t model_nz(Inst *m) { (void)m; return 0; }
void model_derivs(Inst *m, double *dx) { dx[0] = m->v[3].f[0]; }
void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
int model_step_event(Inst *m) { m->v[7].i[0]++; return m->x[0] >= m->v[4].f[0]; }
void model_event(Inst *m) {
    if (m->x[0] >= m->v[4].f[0]) {
        if (m->x[0] > m->v[5].f[0]) m->v[5].f[0] = m->x[0];
        m->x[0] -= m->v[4].f[0];
        m->v[6].i[0]++;
    }
}
