/* Tunable parameters and inputs of every FMI 2.0 type, for scenario events:
 * y = gain u + n + 10 flag + 100 gear + 1000 mode (gain Real, n Integer, flag Boolean, gear
 * Enumeration, mode a discrete Integer input), read after every doStep. */
#include "frame2.h"

const char *MODEL_GUID = "{events2-test}";

void model_setup(Inst *m) {
    m->r[0] = 1.0; m->r[1] = 0.0; m->i[0] = 0; m->i[1] = 0; m->i[2] = 3; m->i[3] = 1;
    m->b[0] = fmi2False;
}
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) {
    m->r[2] = m->r[0] * m->r[1] + m->i[0] + 10.0 * (m->b[0] ? 1 : 0) + 100.0 * m->i[3]
        + 1000.0 * m->i[1];
}
MODEL_NO_DYNAMICS
void model_event(Inst *m) { (void)m; }
