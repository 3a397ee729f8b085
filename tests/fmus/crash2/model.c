/* An FMU that brings its process down on demand, for the crash-isolation tests: y integrates u;
 * from crash_at_s on, doStep does what crash_mode says: 1 dereferences a null pointer
 * (SIGSEGV), 2 calls abort() (SIGABRT), 3 hangs (sleeps forever), 4 calls _exit(7), 5 sends
 * itself SIGKILL. */
#define _POSIX_C_SOURCE 200809L
#include "crash.h"
#include "frame2.h"

const char *MODEL_GUID = "{crash2-test}";

void model_setup(Inst *m) { m->r[0] = 0.0; m->r[1] = 0.0; m->r[2] = -1.0; m->i[0] = 1; }
fmi2Status model_init(Inst *m) { (void)m; return fmi2OK; }
void model_outputs(Inst *m) { (void)m; }

fmi2Status model_step(Inst *m, double t, double h) {
    if (m->r[2] >= 0 && t >= m->r[2] - 1e-9) crash_now(m->i[0]);
    m->r[1] += h * m->r[0];
    return fmi2OK;
}
MODEL_NO_STATES
void model_event(Inst *m) { (void)m; }
