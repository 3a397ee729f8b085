/* A rate axis in degrees: rate_dps' = (gain_dps u - rate_dps) / tau_s, angle_deg' = rate_dps;
 * motor_temp in degC (20 + |rate| / 10). Exact first-order step per doStep. */
#include <math.h>
#include "frame2.h"

const char *MODEL_GUID = "{units2-test}";

void model_setup(Inst *m) { m->r[0] = 0.0; m->r[1] = 0.0; m->r[2] = 0.0; m->r[4] = 0.05;
    m->r[5] = 60.0; m->r[3] = 20.0; }
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) { m->r[3] = 20.0 + fabs(m->r[1]) / 10.0; }
fmi2Status model_step(Inst *m, double t, double h) {
    (void)t;
    double target = m->r[5] * m->r[0], a = exp(-h / m->r[4]);
    double w0 = m->r[1], w1 = target + (w0 - target) * a;
    m->r[2] += target * h + (w0 - target) * m->r[4] * (1.0 - a);
    m->r[1] = w1;
    return fmi2OK;
}
MODEL_NO_STATES
void model_event(Inst *m) { (void)m; }
