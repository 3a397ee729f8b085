/* FMI 3.0 statuses on demand: y integrates u; fail_at_s returns fail_status with a log message,
 * terminate_at_s sets terminateSimulation, nan_at_s makes y NaN, warn_at_s returns Warning. */
#include <math.h>
#include "frame3.h"

const char *MODEL_TOKEN = "{status3-test}";

void model_setup(Inst *m) {
    for (unsigned vr = 1; vr <= 7; vr++) slot(m, vr, vr == 5 ? T_I32 : T_F64, 1);
    m->v[3].f[0] = -1; m->v[4].f[0] = -1; m->v[5].i[0] = 3; m->v[6].f[0] = -1; m->v[7].f[0] = -1;
}
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { (void)m; return fmi3OK; }
void model_outputs(Inst *m) { (void)m; }
static int due(double at, double t) { return at >= 0 && t >= at - 1e-9; }
fmi3Status model_step(Inst *m, double t, double h) {
    if (due(m->v[3].f[0], t)) {
        frame_log(m, (fmi3Status)m->v[5].i[0], "solver diverged at t = %g s (code %d)", t, 42);
        return (fmi3Status)m->v[5].i[0];
    }
    m->v[2].f[0] += h * m->v[1].f[0];
    if (due(m->v[6].f[0], t)) m->v[2].f[0] = NAN;
    if (due(m->v[4].f[0], t)) {
        frame_log(m, fmi3OK, "end of the test track reached at t = %g s", t);
        m->terminate = 1;
    }
    if (due(m->v[7].f[0], t)) {
        frame_log(m, fmi3Warning, "slow convergence at t = %.3f s", t);
        return fmi3Warning;
    }
    return fmi3OK;
}
MODEL_NO_STATES
void model_event(Inst *m) { (void)m; }
