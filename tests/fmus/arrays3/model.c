/* FMI 3.0 arrays: n (structural) sizes k and y, y[i] = scale k[i] (1 + t); A[i,j] = 10 i + j + t
 * (fixed 2 x 2); w = u[0] + 2 u[1]. */
#include "frame3.h"

const char *MODEL_TOKEN = "{arrays3-test}";

static void size_k(Inst *m) {
    size_t n = (size_t)m->v[1].i[0];
    if (n > MAXN) n = MAXN;
    for (size_t e = m->v[2].n; e < n; e++) m->v[2].f[e] = (double)(e + 1);
    m->v[2].n = n; m->v[3].n = n;
}
void model_setup(Inst *m) {
    slot(m, 1, T_U64, 1); m->v[1].i[0] = 3;
    slot(m, 2, T_F64, 0); slot(m, 3, T_F64, 0);
    size_k(m);
    slot(m, 4, T_F64, 4); slot(m, 5, T_F64, 2); slot(m, 6, T_F64, 1); slot(m, 7, T_F64, 1);
    m->v[7].f[0] = 1.0;
}
void model_configure(Inst *m) { size_k(m); }
fmi3Status model_init(Inst *m) { (void)m; return fmi3OK; }
void model_outputs(Inst *m) {
    for (size_t e = 0; e < m->v[3].n; e++) m->v[3].f[e] = m->v[7].f[0] * m->v[2].f[e] * (1 + m->t);
    for (int i = 0; i < 2; i++) for (int j = 0; j < 2; j++) m->v[4].f[2 * i + j] = 10 * i + j + m->t;
    m->v[6].f[0] = m->v[5].f[0] + 2 * m->v[5].f[1];
}
MODEL_NO_DYNAMICS
void model_event(Inst *m) { (void)m; }
