/* Step events (model exchange): x' = rate; the FMU checks x only when the importer reports a
 * completed integrator step (fmi2CompletedIntegratorStep), and asks for event mode once x has
 * reached threshold; the event takes threshold off x and counts it (resets). peak is the
 * largest x seen at such an event, so peak - threshold is how far past the threshold the
 * integration went before the step was reported; calls counts the reports. */
#include "frame2.h"

const char *MODEL_GUID = "{stepevent2-test}";

void model_setup(Inst *m) {
    m->r[0] = 0.0; m->r[2] = 1.0; m->r[3] = 0.01234; m->r[4] = 0.0; m->i[0] = 0; m->i[1] = 0;
}
fmi2Status model_init(Inst *m) { m->x[0] = 0.0; return fmi2OK; }
void model_outputs(Inst *m) { m->r[0] = m->x[0]; m->r[1] = m->r[2]; }
fmi2Status model_step(Inst *m, double t, double h) { (void)m; (void)t; (void)h; return fmi2Error; }
int model_nx(void) { return 1; }
int model_nz(void) { return 0; }
void model_derivs(Inst *m, double *dx) { dx[0] = m->r[2]; }
void model_indicators(Inst *m, double *z) { (void)m; (void)z; }
int model_step_event(Inst *m) { m->i[1]++; return m->x[0] >= m->r[3]; }
void model_event(Inst *m) {
    if (m->x[0] >= m->r[3]) {
        if (m->x[0] > m->r[4]) m->r[4] = m->x[0];
        m->x[0] -= m->r[3];
        m->i[0]++;
    }
}
