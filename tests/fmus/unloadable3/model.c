/* An FMI 3.0 binary that cannot be loaded: it calls a function that no library defines, so
 * dlopen with immediate binding fails with "undefined symbol". */
#include "frame3.h"

extern double turret_cosim_missing_function3(double);

const char *MODEL_TOKEN = "{unloadable3-test}";

void model_setup(Inst *m) {
    slot(m, 1, T_F64, 1); slot(m, 2, T_F64, 1);
    m->v[2].f[0] = turret_cosim_missing_function3(1.0);
}
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { (void)m; return fmi3OK; }
void model_outputs(Inst *m) { (void)m; }
MODEL_NO_DYNAMICS
void model_event(Inst *m) { (void)m; }
