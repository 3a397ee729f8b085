/*
 * TurretPlant model core: Leopard-1-class hull on road wheels plus turret traverse and gun
 * elevation axes (thesis chapter 4.1). Shared by the FMI 2.0 and FMI 3.0 co-simulation
 * wrappers. No globals: everything lives in a TurretModel allocated per instance.
 */
#ifndef TURRET_MODEL_H
#define TURRET_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "turret_vars.h"

#define TM_STATIONS 7
#define TM_WHEELS (2 * TM_STATIONS)
#define TM_ISO_POINTS 32768
#define TM_APG_BUMPS 64
#define TM_STATE_MAGIC 0x54505354u /* "TPST" */

/* Everything that makes up the FMU state: plain data, copied and serialized as bytes. */
typedef struct {
    uint32_t magic;
    uint32_t size;
    double r[N_REALS];    /* values of all Real variables (inputs, parameters, outputs) */
    int32_t iv[N_INTS];   /* values of all Integer variables */
    int32_t initialized;  /* 0 before exitInitializationMode */
    int32_t lazy_valid;   /* hull_energy / wheels_in_contact are up to date */
    double time;
    double x;             /* distance travelled, m */
    double z, zd;         /* hull COG height from the unloaded position, m, m/s */
    double th, thd;       /* pitch, nose up, rad */
    double ph, phd;       /* roll, right side down (rotation about +x, y left), rad */
    double w[TM_WHEELS], wd[TM_WHEELS]; /* wheel heights from the unloaded position */
    double el, eld;       /* gun elevation relative to the turret */
    double tr, trd;       /* turret angle relative to the hull */
    double tm_el, tm_tr;  /* drive torques (with the current-loop lag) */
    double z_el, z_tr;    /* LuGre bristle deflections, rad */
    double gap_el, gap_tr; /* backlash: motor minus load angle, within +-half the dead band */
    double wm_el, wm_tr;  /* backlash: motor side rates relative to the frame, rad/s */
    double tf_el, tf_tr;  /* last friction torques */
    double tunb;          /* last unbalance torque */
    double accel_el;      /* last specific force perpendicular to the bore */
    double zdd, thdd, phdd; /* last hull accelerations */
    double z_eq, e_eq;    /* static equilibrium height and energy */
    uint64_t rng;         /* sensor-noise generator state */
} TurretState;

/* Terrain tables: derived from the terrain parameters, rebuilt when they change. */
typedef struct {
    double key[12];
    int32_t ikey[3];
    int32_t valid;
    int32_t n;            /* points per table (periodic) */
    double dx, inv_dx;
    double *raw[2];       /* unfiltered profile, left/right */
    double *smooth[2];    /* profile bridged over contact_length_m, left/right */
} TerrainTables;

/* The model core is internal to the shared library: only the fmi2* / fmi3* names are exported. */
#if defined(__GNUC__) && !defined(_WIN32)
#define TM_API __attribute__((visibility("hidden")))
#else
#define TM_API
#endif

typedef void (*tm_logger)(void *ctx, int is_error, const char *message);

typedef struct {
    TurretState s;
    TerrainTables t;
    tm_logger log;
    void *log_ctx;
} TurretModel;

TM_API TurretModel *tm_new(tm_logger log, void *log_ctx);
TM_API void tm_free(TurretModel *m);
TM_API void tm_set_defaults(TurretModel *m);
/* Validates the parameters, builds the terrain, puts the plant at its initial state.
   Returns 0 on success, -1 (after logging why) on bad parameters. */
TM_API int tm_initialize(TurretModel *m);
/* Validates the inputs and advances by h. Returns 0, or -1 after logging. */
TM_API int tm_do_step(TurretModel *m, double h);
/* Checks a new value of Real variable index against its declared range (finite, within
   [min, max]) and, for run-time inputs, the relations that keep the plant stable; returns 0
   if acceptable, -1 after logging (prefixed with the FMI function name fn). */
TM_API int tm_check_real(TurretModel *m, const char *fn, size_t index, double value);
/* The declared range alone (no relations). */
TM_API int tm_check_range(TurretModel *m, const char *fn, size_t index, double value);
TM_API int tm_check_int(TurretModel *m, const char *fn, size_t index, int32_t value);
/* Variable access by value reference (0 = time, reals 1.., integers 1001..). Each returns
   0, or -1 after logging what is wrong, prefixed with the FMI function name fn. */
TM_API int tm_get_reals(TurretModel *m, const char *fn, const unsigned int *vr, size_t n,
                        double *out);
TM_API int tm_set_reals(TurretModel *m, const char *fn, const unsigned int *vr, size_t n,
                        const double *values, int parameters_settable);
TM_API int tm_get_ints(TurretModel *m, const char *fn, const unsigned int *vr, size_t n,
                       int32_t *out);
TM_API int tm_set_ints(TurretModel *m, const char *fn, const unsigned int *vr, size_t n,
                       const int32_t *values, int parameters_settable);
/* FMU state: a copy of TurretState (into, or newly allocated if into == NULL). */
TM_API TurretState *tm_state_save(TurretModel *m, TurretState *into);
/* Checks that size bytes are a TurretPlant state of this build. */
TM_API int tm_state_check(TurretModel *m, const char *fn, const void *bytes, size_t size);
/* Restores a state (and rebuilds the terrain tables if its parameters need other ones). */
TM_API int tm_state_restore(TurretModel *m, const char *fn, const TurretState *state);
TM_API int tm_is_input_real(size_t index);
/* Computes the outputs that cost a full force evaluation (hull_energy, wheels_in_contact). */
TM_API void tm_lazy_outputs(TurretModel *m);

#endif
