/* Every FMI 3.0 type: each output echoes its parameter (f64_out = 2 f64_par), y = f64_par u + t. */
#include <string.h>
#include "frame3.h"

const char *MODEL_TOKEN = "{types3-test}";

static const int TYPES[] = {T_F64, T_F32, T_I8, T_U8, T_I16, T_U16, T_I32, T_U32, T_I64, T_U64,
                            T_BOOL, T_I64, T_STR, T_BIN};

void model_setup(Inst *m) {
    for (unsigned k = 0; k < 14; k++) { slot(m, 1 + 2 * k, TYPES[k], 1);
        slot(m, 2 + 2 * k, TYPES[k], 1); }
    m->v[1].f[0] = 1.5; m->v[3].f[0] = 0.25; m->v[5].i[0] = -5; m->v[7].i[0] = 200;
    m->v[9].i[0] = -300; m->v[11].i[0] = 60000; m->v[13].i[0] = 12;
    m->v[15].i[0] = 4000000000LL; m->v[17].i[0] = -5000000000LL;
    m->v[19].i[0] = 10000000000LL; m->v[21].b[0] = false; m->v[23].i[0] = 2;
    strcpy(m->v[25].s, "abc"); m->v[27].bin[0] = 0x0a; m->v[27].bin[1] = 0x0b;
    m->v[27].binlen = 2;
    slot(m, 29, T_F64, 1); slot(m, 30, T_F64, 1);
}
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { (void)m; return fmi3OK; }
void model_outputs(Inst *m) {
    for (unsigned k = 1; k < 14; k++) m->v[2 + 2 * k] = m->v[1 + 2 * k];
    m->v[2].f[0] = 2.0 * m->v[1].f[0];
    m->v[22].b[0] = !m->v[21].b[0];
    m->v[30].f[0] = m->v[1].f[0] * m->v[29].f[0] + m->t;
}
MODEL_NO_DYNAMICS
void model_event(Inst *m) { (void)m; }
