/* An FMI 3.0 FMU with a clock: count is a clocked output that counts the ticks of the
 * triggered input clock tick; y = u. (An importer without clocks must refuse it: the
 * clocked output would never change.) */
#include "frame3.h"

const char *MODEL_TOKEN = "{clock3-test}";

void model_setup(Inst *m) { slot(m, 2, T_I32, 1); slot(m, 3, T_F64, 1); slot(m, 4, T_F64, 1); }
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { (void)m; return fmi3OK; }
void model_outputs(Inst *m) { m->v[4].f[0] = m->v[3].f[0]; }
MODEL_NO_DYNAMICS
void model_event(Inst *m) { m->v[2].i[0]++; }
