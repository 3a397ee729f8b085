/* Every FMI 2.0 type: each output echoes its parameter (r_out = 2 gain, i_out = n_teeth + 1,
 * e_out = gear, b_out = !flag, s_out = label), y = gain * u + t. */
#include <stdio.h>
#include "frame2.h"

const char *MODEL_GUID = "{types2-test}";

void model_setup(Inst *m) {
    m->r[0] = 1.5; m->r[2] = 0.0; m->i[0] = 12; m->i[2] = 2; m->b[0] = fmi2False;
    snprintf(m->s[0], sizeof m->s[0], "abc");
}
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) {
    m->r[1] = 2.0 * m->r[0]; m->r[3] = m->r[0] * m->r[2] + m->t;
    m->i[1] = m->i[0] + 1; m->i[3] = m->i[2]; m->b[1] = !m->b[0];
    snprintf(m->s[1], sizeof m->s[1], "%s", m->s[0]);
}
MODEL_NO_DYNAMICS
void model_event(Inst *m) { (void)m; }
