/* FMI 3.0 gain with direct feedthrough for the system tests: y = k u. */
#include "frame3.h"

const char *MODEL_TOKEN = "{sysgain3-test}";

void model_setup(Inst *m) {
    slot(m, 1, T_F64, 1); slot(m, 2, T_F64, 1); slot(m, 3, T_F64, 1); m->v[3].f[0] = 1.0;
}
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { (void)m; return fmi3OK; }
void model_outputs(Inst *m) { m->v[2].f[0] = m->v[3].f[0] * m->v[1].f[0]; }
MODEL_NO_DYNAMICS
void model_event(Inst *m) { (void)m; }
