/* A tunable parameter in FMI 3.0 model exchange, checked as a strict FMU would: x' = k_used,
 * where k_used takes the tunable parameter k over in the event iteration
 * (fmi3UpdateDiscreteStates). FMI 3.0 lets an importer change k in event mode only; a k that
 * differs from k_used when event mode is entered (it was set in continuous-time mode), or while
 * derivatives are evaluated (set without an event iteration after it), is a violation: counted
 * in the output violations and logged. */
#include "frame3.h"

const char *MODEL_TOKEN = "{tunable3-test}";

void model_setup(Inst *m) {
    for (unsigned vr = 1; vr <= 5; vr++) slot(m, vr, vr == 4 ? T_I32 : T_F64, 1);
    m->v[3].f[0] = 1.0;
}
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { m->x[0] = 0.0; m->v[5].f[0] = m->v[3].f[0]; return fmi3OK; }
void model_outputs(Inst *m) { m->v[1].f[0] = m->x[0]; m->v[2].f[0] = m->v[5].f[0]; }
fmi3Status model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; return fmi3Error; }
size_t model_nx(Inst *m) { (void)m; return 1; }
size_t model_nz(Inst *m) { (void)m; return 0; }
static void check(Inst *m, const char *where) {
    if (m->v[3].f[0] != m->v[5].f[0]) {
        m->v[4].i[0]++;
        frame_log(m, fmi3Warning, "k = %g is not in use (k_used = %g) %s", m->v[3].f[0],
                  m->v[5].f[0], where);
    }
}
void model_derivs(Inst *m, double *dx) {
    check(m, "in continuous-time mode");
    dx[0] = m->v[5].f[0];
}
void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
void model_enter_event(Inst *m) { check(m, "at enterEventMode"); }
void model_event(Inst *m) { m->v[5].f[0] = m->v[3].f[0]; }
