/* A rate axis in degrees driven by a torque in kN.m (FMI 3.0): rate_dps' = (dps_per_knm
 * torque_knm - rate_dps) / tau_s, angle_deg' = rate_dps; motor_temp in degC (20 + |rate| / 10).
 * rate_dps has its unit (deg/s) through its declared type. Exact first-order step per doStep. */
#include <math.h>
#include "frame3.h"

const char *MODEL_TOKEN = "{units3-test}";

void model_setup(Inst *m) {
    for (unsigned vr = 1; vr <= 6; vr++) slot(m, vr, T_F64, 1);
    m->v[4].f[0] = 20.0; m->v[5].f[0] = 0.05; m->v[6].f[0] = 30.0;
}
void model_configure(Inst *m) { (void)m; }
fmi3Status model_init(Inst *m) { (void)m; return fmi3OK; }
void model_outputs(Inst *m) { m->v[4].f[0] = 20.0 + fabs(m->v[2].f[0]) / 10.0; }
fmi3Status model_step(Inst *m, double t, double h) {
    (void)t;
    double tau = m->v[5].f[0], target = m->v[6].f[0] * m->v[1].f[0], a = exp(-h / tau);
    double w0 = m->v[2].f[0];
    m->v[3].f[0] += target * h + (w0 - target) * tau * (1.0 - a);
    m->v[2].f[0] = target + (w0 - target) * a;
    return fmi3OK;
}
MODEL_NO_STATES
void model_event(Inst *m) { (void)m; }
