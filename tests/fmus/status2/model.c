/* Statuses on demand: y integrates u; from warn_at_s doStep returns Warning, from fail_at_s
 * fail_status (Discard/Error/Fatal) with a formatted log message, from nan_at_s y is NaN, and
 * at terminate_at_s the FMU terminates (Discard, fmi2Terminated true). */
#include <math.h>
#include "frame2.h"

const char *MODEL_GUID = "{status2-test}";

void model_setup(Inst *m) {
    m->r[0] = 0.0; m->r[1] = 0.0; m->r[2] = -1.0; m->r[3] = -1.0; m->r[4] = -1.0; m->r[5] = -1.0;
    m->i[0] = 3;
}
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) { (void)m; }
static int due(double at, double t) { return at >= 0 && t >= at - 1e-9; }
fmi2Status model_step(Inst *m, double t, double h) {
    if (due(m->r[5], t)) {
        frame_log(m, fmi2Discard, "end of the test track reached at t = %g s", t);
        m->terminated = 1;
        return fmi2Discard;
    }
    if (due(m->r[3], t)) {
        frame_log(m, (fmi2Status)m->i[0], "solver diverged at t = %g s (code %d, %s)", t, 42,
                  "residual too large");
        return (fmi2Status)m->i[0];
    }
    m->r[1] += h * m->r[0];
    if (due(m->r[4], t)) m->r[1] = NAN;
    if (due(m->r[2], t)) {
        frame_log(m, fmi2Warning, "step %d: slow convergence at t = %.3f s", (int)(t * 1000), t);
        return fmi2Warning;
    }
    return fmi2OK;
}
MODEL_NO_STATES
void model_event(Inst *m) { (void)m; }
