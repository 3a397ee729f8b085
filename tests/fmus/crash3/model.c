/* The crash2 FMU for FMI 3.0, co-simulation and model exchange: y integrates u; from
 * crash_at_s on, fmi3DoStep (co-simulation) or the derivatives (model exchange) do what
 * crash_mode says: 1 dereferences a null pointer (SIGSEGV), 2 calls abort() (SIGABRT),
 * 3 hangs, 4 calls _exit(7), 5 sends itself SIGKILL. */
#define _POSIX_C_SOURCE 200809L
#include "crash.h"
#include "frame3.h"

const char *MODEL_TOKEN = "{crash3-test}";

static void crash(Inst *m, double t) {
    if (m->v[3].f[0] < 0 || t < m->v[3].f[0] - 1e-9) return;
    crash_now(m->v[4].i[0]);
}

void model_setup(Inst *m) {
    for (unsigned vr = 1; vr <= 5; vr++) slot(m, vr, vr == 4 ? T_I32 : T_F64, 1);
    m->v[3].f[0] = -1.0; m->v[4].i[0] = 1;
}
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { m->x[0] = 0.0; return fmi3OK; }
void model_outputs(Inst *m) { if (m->is_me) m->v[2].f[0] = m->x[0]; m->v[5].f[0] = m->v[1].f[0]; }
fmi3Status model_step(Inst *m, double t, double h) {
    crash(m, t);
    m->v[2].f[0] += h * m->v[1].f[0];
    return fmi3OK;
}
size_t model_nx(Inst *m) { (void)m; return 1; }
size_t model_nz(Inst *m) { (void)m; return 0; }
void model_derivs(Inst *m, double *dx) { crash(m, m->t); dx[0] = m->v[1].f[0]; }
void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
void model_event(Inst *m) { (void)m; }
