/*
 * TurretPlant model core (thesis 4.1). See docs/plant.md for the equations and parameters.
 *
 * Integration: fixed sub-steps of at most substep_s (default 0.25 ms) inside every
 * communication step, semi-implicit (symplectic) Euler: velocities first from the forces at
 * the start of the sub-step, then positions from the new velocities. It is explicit, cheap,
 * keeps the undamped suspension's energy bounded (no numerical damping or growth), and is
 * stable for the stiffest mode (wheel on ground + bump stop, ~165 rad/s: omega*h = 0.04).
 * Coulomb friction is applied implicitly (velocity-level, as in time-stepping contact
 * schemes): if the free velocity after the sub-step lies within the friction impulse the
 * axis sticks with its relative rate exactly zero, else it slips with the full Coulomb
 * torque. That gives true sticking at any step size without a stiff stick spring.
 */
#include "turret_model.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define TM_PI 3.14159265358979323846
#define TM_G 9.80665
#define DEG (TM_PI / 180.0)
#define TM_MAX_STEP 1000.0 /* longest communication step, s */
#define TM_MAX_TABLE (1 << 21) /* most points of one terrain table */

#define P(id) (s->r[R_##id])
#define IP(id) (s->iv[I_##id])

static const char *const real_names[] = {
#define TV_NAME(id, name, caus, var, start, lo, hi, unit, desc) name,
    TURRET_REALS(TV_NAME)
};
static const char *const int_names[] = {
    TURRET_INTS(TV_NAME)
};
#undef TV_NAME

/* Declared ranges (the modelDescription's min/max). Outputs declare none (NOLIM). */
#define NOLIM 0.0
#define TV_LO(id, name, caus, var, start, lo, hi, unit, desc) (lo),
#define TV_HI(id, name, caus, var, start, lo, hi, unit, desc) (hi),
#define TV_UNIT(id, name, caus, var, start, lo, hi, unit, desc) unit,
static const double real_lo[] = {TURRET_REALS(TV_LO)};
static const double real_hi[] = {TURRET_REALS(TV_HI)};
static const char *const real_units[] = {TURRET_REALS(TV_UNIT)};
static const int32_t int_lo[] = {TURRET_INTS(TV_LO)};
static const int32_t int_hi[] = {TURRET_INTS(TV_HI)};
#undef TV_LO
#undef TV_HI
#undef TV_UNIT
#undef NOLIM

static void logf_(TurretModel *m, int is_error, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

#include <stdarg.h>
static void logf_(TurretModel *m, int is_error, const char *fmt, ...) {
    char buf[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (m->log) m->log(m->log_ctx, is_error, buf);
}

/* ------------------------------------------------------------------ random numbers */

static uint64_t splitmix64(uint64_t *state) {
    uint64_t z = (*state += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

static double uniform01(uint64_t *state) { /* in (0, 1) */
    return ((double)(splitmix64(state) >> 11) + 0.5) * (1.0 / 9007199254740992.0);
}

static double gaussian(uint64_t *state) {
    double u1 = uniform01(state), u2 = uniform01(state);
    return sqrt(-2.0 * log(u1)) * cos(2.0 * TM_PI * u2);
}

/* ------------------------------------------------------------------ terrain */

static void fft_inplace(double *re, double *im, int n) { /* radix-2, e^{+i}, unnormalized */
    for (int i = 1, j = 0; i < n; i++) {
        int bit = n >> 1;
        for (; j & bit; bit >>= 1) j ^= bit;
        j ^= bit;
        if (i < j) {
            double t = re[i]; re[i] = re[j]; re[j] = t;
            t = im[i]; im[i] = im[j]; im[j] = t;
        }
    }
    for (int len = 2; len <= n; len <<= 1) {
        double ang = 2.0 * TM_PI / len;
        double wr = cos(ang), wi = sin(ang);
        for (int i = 0; i < n; i += len) {
            double cr = 1.0, ci = 0.0;
            for (int k = 0; k < len / 2; k++) {
                int a = i + k, b = i + k + len / 2;
                double xr = re[b] * cr - im[b] * ci, xi = re[b] * ci + im[b] * cr;
                re[b] = re[a] - xr; im[b] = im[a] - xi;
                re[a] += xr; im[a] += xi;
                double t = cr * wr - ci * wi;
                ci = cr * wi + ci * wr;
                cr = t;
            }
        }
    }
}

static void terrain_key(const TurretState *s, double *key, int32_t *ikey) {
    key[0] = P(APG_HEIGHT); key[1] = P(APG_LENGTH); key[2] = P(APG_SPACING);
    key[3] = P(APG_LR_OFFSET); key[4] = P(SINUS_AMPLITUDE); key[5] = P(SINUS_WAVELENGTH);
    key[6] = P(SINUS_PHASE_LR); key[7] = P(CONTACT_LENGTH); key[8] = P(APG_JITTER); key[9] = 0.0;
    key[10] = 0.0; key[11] = 0.0;
    ikey[0] = IP(TERRAIN); ikey[1] = IP(SEED); ikey[2] = IP(ISO_CLASS);
}

static void terrain_free(TerrainTables *t) {
    for (int k = 0; k < 2; k++) {
        free(t->raw[k]); free(t->smooth[k]);
        t->raw[k] = t->smooth[k] = NULL;
    }
    t->valid = 0;
}

static int terrain_build(TurretModel *m) {
    TurretState *s = &m->s;
    TerrainTables *t = &m->t;
    double key[12];
    int32_t ikey[3];
    terrain_key(s, key, ikey);
    if (t->valid && memcmp(key, t->key, sizeof key) == 0 && memcmp(ikey, t->ikey, sizeof ikey) == 0)
        return 0;
    terrain_free(t);
    int kind = IP(TERRAIN);
    double period = 1.0;
    int n;
    /* APG-style course: TM_APG_BUMPS bump positions per period, the gaps drawn uniformly
       within +-apg_spacing_jitter of apg_spacing_m (never shorter than a bump) */
    double centres[TM_APG_BUMPS];
    if (kind == 1) {
        uint64_t rs = 0xB0B5ull ^ ((uint64_t)(uint32_t)IP(SEED) * 0x9E3779B97F4A7C15ull);
        double jit = P(APG_JITTER), sp = P(APG_SPACING), len = P(APG_LENGTH), pos = 0.0;
        int nb = jit > 0.0 ? TM_APG_BUMPS : 1;
        for (int b = 0; b < nb; b++) {
            double gap = sp * (1.0 + jit * (2.0 * uniform01(&rs) - 1.0));
            if (gap < len) gap = len;
            centres[b] = pos + 0.5 * gap;
            pos += gap;
        }
        for (int b = nb; b < TM_APG_BUMPS; b++) centres[b] = -1.0;
        period = pos;
    }
    else if (kind == 2) period = P(SINUS_WAVELENGTH);
    if (kind == 3) {
        n = TM_ISO_POINTS;
        t->dx = 0.05;
    } else if (kind == 0) {
        n = 16;
        t->dx = 1.0;
    } else {
        double nd = ceil(period / 0.02);
        n = nd > TM_MAX_TABLE ? TM_MAX_TABLE + 1 : (int)nd;
        if (n < 16) n = 16;
        t->dx = period / n;
    }
    if (!(n >= 16 && n <= TM_MAX_TABLE)) { /* the declared ranges keep n far below this */
        logf_(m, 1, "terrain table of %d points outside [16, %d]: terrain period %g m", n,
              TM_MAX_TABLE, period);
        return -1;
    }
    t->n = n;
    t->inv_dx = 1.0 / t->dx;
    for (int k = 0; k < 2; k++) {
        t->raw[k] = (double *)calloc((size_t)n + 1, sizeof(double));
        t->smooth[k] = (double *)calloc((size_t)n + 1, sizeof(double));
        if (!t->raw[k] || !t->smooth[k]) {
            terrain_free(t);
            logf_(m, 1, "out of memory building the terrain tables (%d points)", n);
            return -1;
        }
    }
    if (kind == 1) {
        double h = P(APG_HEIGHT), len = P(APG_LENGTH), off = P(APG_LR_OFFSET);
        for (int k = 0; k < 2; k++) {
            for (int i = 0; i < n; i++) {
                double xs = i * t->dx - (k == 1 ? off : 0.0);
                xs -= floor(xs / period) * period;
                double z = 0.0;
                for (int b = 0; b < TM_APG_BUMPS && centres[b] >= 0.0; b++) {
                    double u = (xs - centres[b] + 0.5 * len) / len;
                    if (u >= 0.0 && u <= 1.0) z = h * sin(TM_PI * u);
                }
                t->raw[k][i] = z;
            }
        }
    } else if (kind == 2) {
        double a = P(SINUS_AMPLITUDE), ph = P(SINUS_PHASE_LR) * DEG;
        for (int i = 0; i < n; i++) {
            double arg = 2.0 * TM_PI * i / n;
            t->raw[0][i] = a * sin(arg);
            t->raw[1][i] = a * sin(arg - ph);
        }
    } else if (kind == 3) {
        /* ISO 8608: G_d(n) = G_d(n0) (n/n0)^-2, n0 = 0.1 cycle/m, class k: G_d(n0) =
           16e-6 * 4^(k-1) m^3 (geometric mean of the class); random-phase synthesis over
           0.011..2.83 cycle/m with amplitude sqrt(2 G_d dn) per spectral line. */
        double g0 = 16e-6 * pow(4.0, IP(ISO_CLASS) - 1);
        double length = n * t->dx, dn = 1.0 / length;
        double *re = (double *)calloc((size_t)n, sizeof(double));
        double *im = (double *)calloc((size_t)n, sizeof(double));
        if (!re || !im) {
            free(re); free(im); terrain_free(t);
            logf_(m, 1, "out of memory synthesizing the ISO 8608 profile");
            return -1;
        }
        uint64_t rs = 0x5EEDull ^ ((uint64_t)(uint32_t)IP(SEED) * 0x9E3779B97F4A7C15ull);
        for (int k = 0; k < 2; k++) {
            memset(re, 0, (size_t)n * sizeof(double));
            memset(im, 0, (size_t)n * sizeof(double));
            for (int j = 1; j < n / 2; j++) {
                double phase = 2.0 * TM_PI * uniform01(&rs); /* drawn for every line */
                double nf = j * dn;
                if (nf < 0.011 || nf > 2.83) continue;
                double amp = sqrt(2.0 * g0 * pow(nf / 0.1, -2.0) * dn);
                re[j] = amp * cos(phase);
                im[j] = amp * sin(phase);
            }
            fft_inplace(re, im, n);
            for (int i = 0; i < n; i++) t->raw[k][i] = re[i];
        }
        free(re); free(im);
    }
    /* wheel and track bridging: moving average over contact_length_m (periodic) */
    int w = (int)floor(P(CONTACT_LENGTH) * t->inv_dx + 0.5);
    for (int k = 0; k < 2; k++) {
        if (w <= 1 || kind == 0) {
            memcpy(t->smooth[k], t->raw[k], (size_t)n * sizeof(double));
        } else {
            int half = w / 2;
            double sum = 0.0;
            for (int j = -half; j < w - half; j++) sum += t->raw[k][((j % n) + n) % n];
            for (int i = 0; i < n; i++) {
                t->smooth[k][i] = sum / w;
                sum += t->raw[k][(i + w - half) % n] - t->raw[k][((i - half) % n + n) % n];
            }
        }
        t->raw[k][n] = t->raw[k][0];
        t->smooth[k][n] = t->smooth[k][0];
    }
    memcpy(t->key, key, sizeof key);
    memcpy(t->ikey, ikey, sizeof ikey);
    t->valid = 1;
    return 0;
}

/* Height and slope (dh/dx) of both tracks at distance xs; the profile starts at
   terrain_start_m with a 5 m linear ramp-in. */
static inline void terrain_at(const TerrainTables *t, const double *const tab[2], double start,
                              double xs, double *hl, double *hr, double *sl, double *sr) {
    double d = xs - start;
    if (d <= 0.0) {
        *hl = *hr = *sl = *sr = 0.0;
        return;
    }
    double ramp = 1.0, dramp = 0.0;
    if (d < 5.0) {
        ramp = d * 0.2;
        dramp = 0.2;
    }
    double q = d * t->inv_dx;
    double per = floor(q / t->n);
    q -= per * t->n;
    int i = (int)q;
    if (i >= t->n) i = t->n - 1;
    double f = q - i;
    double l0 = tab[0][i], l1 = tab[0][i + 1], r0 = tab[1][i], r1 = tab[1][i + 1];
    double l = l0 + f * (l1 - l0), r = r0 + f * (r1 - r0);
    *hl = ramp * l;
    *hr = ramp * r;
    *sl = ramp * (l1 - l0) * t->inv_dx + dramp * l;
    *sr = ramp * (r1 - r0) * t->inv_dx + dramp * r;
}

/* ------------------------------------------------------------------ parameters */

TurretModel *tm_new(tm_logger log, void *log_ctx) {
    TurretModel *m = (TurretModel *)calloc(1, sizeof(TurretModel));
    if (!m) return NULL;
    m->log = log;
    m->log_ctx = log_ctx;
    tm_set_defaults(m);
    return m;
}

void tm_free(TurretModel *m) {
    if (!m) return;
    terrain_free(&m->t);
    free(m);
}

void tm_set_defaults(TurretModel *m) {
    TurretState *s = &m->s;
    memset(s, 0, sizeof *s);
    s->magic = TM_STATE_MAGIC;
    s->size = (uint32_t)sizeof(TurretState);
#define TV_START_R(id, name, caus, var, start, lo, hi, unit, desc) s->r[R_##id] = (start);
#define TV_START_I(id, name, caus, var, start, lo, hi, unit, desc) s->iv[I_##id] = (start);
    TURRET_REALS(TV_START_R)
    TURRET_INTS(TV_START_I)
#undef TV_START_R
#undef TV_START_I
}

int tm_is_input_real(size_t index) { return index <= R_INERTIA_SCALE_TR; }

/* a unit to append to a message: "" for dimensionless values */
static const char *unit_of(size_t index) {
    const char *u = real_units[index];
    return strcmp(u, "1") == 0 ? "" : u;
}

int tm_check_range(TurretModel *m, const char *fn, size_t index, double v) {
    if (index >= R_GYRO_EL) return 0; /* outputs declare no range */
    if (!isfinite(v)) {
        logf_(m, 1, "%s: %s = %g is not a finite number (range [%g, %g]%s%s)", fn,
              real_names[index], v, real_lo[index], real_hi[index], *unit_of(index) ? " " : "",
              unit_of(index));
        return -1;
    }
    if (v < real_lo[index] || v > real_hi[index]) {
        logf_(m, 1, "%s: %s = %g is outside its range [%g, %g]%s%s", fn, real_names[index], v,
              real_lo[index], real_hi[index], *unit_of(index) ? " " : "", unit_of(index));
        return -1;
    }
    return 0;
}

int tm_check_int(TurretModel *m, const char *fn, size_t index, int32_t v) {
    if (v < int_lo[index] || v > int_hi[index]) {
        logf_(m, 1, "%s: %s = %d is outside its range [%d, %d]", fn, int_names[index], (int)v,
              (int)int_lo[index], (int)int_hi[index]);
        return -1;
    }
    return 0;
}

/* Sub-step of a parameter set: the one doStep will use for a 1 ms or shorter step is at
   most substep_s, so the stability checks below use substep_s itself. */

/* Explicit parts of one axis (viscous friction, elevation stop spring and damper) must be
   stable for the sub-step h: symplectic Euler on J x'' = -K x - C x' is stable for
   h^2 K/J + 2 h C/J < 4; we require <= 2. Returns 0, or -1 after logging (prefixed fn). */
static int axis_stable(TurretModel *m, const TurretState *s, const char *fn, int el,
                       double scale) {
    double h = s->r[R_SUBSTEP];
    double j = el ? s->r[R_J_EL] : s->r[R_J_TR];
    /* with backlash the stops and the viscous friction act on the load side alone */
    if ((el ? s->r[R_BACKLASH_EL] : s->r[R_BACKLASH_TR]) > 0.0)
        j -= el ? s->r[R_MOTOR_J_EL] : s->r[R_MOTOR_J_TR];
    j *= scale;
    if (!(j > 0.0)) {
        logf_(m, 1, "%s: %s must be below %s when %s > 0", fn,
              el ? "motor_inertia_el_kgm2" : "motor_inertia_tr_kgm2",
              el ? "j_el_kgm2" : "j_tr_kgm2", el ? "backlash_el_deg" : "backlash_tr_deg");
        return -1;
    }
    double b = el ? s->r[R_VISCOUS_EL] : s->r[R_VISCOUS_TR];
    double k = el ? s->r[R_EL_STOP_K] : 0.0, c = el ? s->r[R_EL_STOP_C] : 0.0;
    double q = (h * h * k + 2.0 * h * (b + c)) / j;
    if (q <= 2.0) return 0;
    if (el)
        logf_(m, 1, "%s: elevation axis too stiff for substep_s = %g s: with j_el_kgm2 x "
              "inertia_scale_el = %g kg.m2, (substep_s^2 elevation_stop_stiffness + 2 substep_s "
              "(elevation_stop_damping + viscous_el_nms)) / J = %g must be <= 2: lower the "
              "stop stiffness/damping or substep_s, or raise the inertia", fn, h, j, q);
    else
        logf_(m, 1, "%s: traverse axis too stiff for substep_s = %g s: with j_tr_kgm2 x "
              "inertia_scale_tr = %g kg.m2, 2 substep_s viscous_tr_nms / J = %g must be <= 2",
              fn, h, j, q);
    return -1;
}

int tm_check_real(TurretModel *m, const char *fn, size_t index, double v) {
    if (tm_check_range(m, fn, index, v)) return -1;
    /* a run-time change of an inertia scale must keep the axis stable */
    if (m->s.initialized && (index == R_INERTIA_SCALE_EL || index == R_INERTIA_SCALE_TR))
        return axis_stable(m, &m->s, fn, index == R_INERTIA_SCALE_EL, v);
    return 0;
}

/* ------------------------------------------------------------------ dynamics */

typedef struct {      /* derived constants of one sub-step */
    double ms, mw, iyy, ixx, k, kb, travel, kg, cg, c[TM_WHEELS];
    double xs[TM_WHEELS], ys[TM_WHEELS];
} Hull;

static void hull_constants(const TurretState *s, Hull *h) {
    h->ms = P(VEHICLE_MASS) - TM_WHEELS * P(WHEEL_MASS);
    h->mw = P(WHEEL_MASS);
    h->iyy = P(PITCH_INERTIA);
    h->ixx = P(ROLL_INERTIA);
    h->k = P(SPRING_RATE);
    h->kb = P(BUMP_K);
    h->travel = P(WHEEL_TRAVEL);
    h->kg = P(GROUND_K);
    h->cg = P(GROUND_C);
    for (int j = 0; j < TM_STATIONS; j++) {
        double xj = (3 - j) * P(WHEEL_SPACING); /* station 1 (j = 0) is the front */
        double cj = (IP(DAMPER_MASK) >> j) & 1 ? P(DAMPER_RATE) : 0.0;
        for (int side = 0; side < 2; side++) {
            int i = side * TM_STATIONS + j;
            h->xs[i] = xj;
            h->ys[i] = side == 0 ? 0.5 * P(TRACK_WIDTH) : -0.5 * P(TRACK_WIDTH);
            h->c[i] = cj;
        }
    }
}

/* Hull and wheel accelerations at the current state. Returns the number of wheels in contact
   and, if energy != NULL, the mechanical energy (without the static equilibrium offset). */
static int hull_accel(const TurretModel *m, const Hull *h, double v, double *zdd, double *thdd,
                      double *phdd, double *wdd, double *energy) {
    const TurretState *s = &m->s;
    const double *const tab[2] = {m->t.smooth[0], m->t.smooth[1]};
    double fz = 0.0, my = 0.0, mx = 0.0, pe = 0.0;
    int contacts = 0;
    for (int j = 0; j < TM_STATIONS; j++) {
        double gl, gr, sl, sr;
        terrain_at(&m->t, tab, P(TERRAIN_START), s->x + h->xs[j], &gl, &gr, &sl, &sr);
        for (int side = 0; side < 2; side++) {
            int i = side * TM_STATIONS + j;
            double ground = side == 0 ? gl : gr, gslope = side == 0 ? sl : sr;
            double zs = s->z + h->xs[i] * s->th + h->ys[i] * s->ph;
            double zsd = s->zd + h->xs[i] * s->thd + h->ys[i] * s->phd;
            double d = s->w[i] - zs, dd = s->wd[i] - zsd;
            double f = h->k * d + h->c[i] * dd;
            double over = d - h->travel;
            if (over > 0.0) f += h->kb * over; /* bump stop: pushes wheel and hull apart */
            double pen = ground - s->w[i], fg = 0.0;
            if (pen > 0.0) {
                fg = h->kg * pen + h->cg * (gslope * v - s->wd[i]);
                if (fg < 0.0) fg = 0.0; /* the ground never pulls */
                contacts++;
            }
            fz += f;
            my += h->xs[i] * f;
            mx += h->ys[i] * f;
            wdd[i] = (fg - f) / h->mw - TM_G;
            if (energy) {
                pe += 0.5 * h->k * d * d + h->mw * TM_G * s->w[i];
                if (over > 0.0) pe += 0.5 * h->kb * over * over;
                if (pen > 0.0) pe += 0.5 * h->kg * pen * pen;
                pe += 0.5 * h->mw * s->wd[i] * s->wd[i];
            }
        }
    }
    *zdd = fz / h->ms - TM_G;
    *thdd = my / h->iyy;
    *phdd = mx / h->ixx;
    if (energy)
        *energy = pe + h->ms * TM_G * s->z + 0.5 * h->ms * s->zd * s->zd +
                  0.5 * h->iyy * s->thd * s->thd + 0.5 * h->ixx * s->phd * s->phd;
    return contacts;
}

/* Heading of the path and its first two derivatives with respect to distance. */
static inline void path_heading(const TurretState *s, double *psi_x, double *psi_xx) {
    if (IP(PATH) == 0) {
        *psi_x = *psi_xx = 0.0;
        return;
    }
    double kw = 2.0 * TM_PI / P(PATH_WAVELENGTH), a = P(PATH_HEADING_AMP) * DEG;
    double arg = kw * s->x;
    *psi_x = a * kw * cos(arg);
    *psi_xx = -a * kw * kw * sin(arg);
}

/* Implicit Coulomb friction with sticking for one axis: returns the new relative rate and
   stores the applied friction torque. */
static inline double friction_step(double rate, double tnf, double j, double h, double tc,
                                   double ts, double *tf) {
    double vfree = rate + h * tnf / j;
    double limit = (rate == 0.0 ? ts : tc) * h / j;
    if (fabs(vfree) <= limit) {
        *tf = -j * vfree / h;
        return 0.0;
    }
    double sgn = vfree > 0.0 ? 1.0 : -1.0;
    *tf = -sgn * tc;
    return vfree - sgn * tc * h / j;
}

/* ------------------------------------------------------------------ friction family */

/* One axis' friction law and drive train, fixed over a doStep. */
typedef struct {
    int law;          /* 0 Coulomb with sticking, 1 Stribeck, 2 LuGre */
    int general;      /* 0: the default Coulomb law (no ripple, asymmetry or backlash) */
    int backlash;     /* a dead band between motor and load */
    double tc, ts;    /* Coulomb and breakaway levels in the positive direction, N.m */
    double asym;      /* factor on both levels in the negative direction */
    double inv_vs;    /* 1 / Stribeck velocity, s/rad */
    double s0, s1;    /* LuGre bristle stiffness and damping */
    double rip, rip_k; /* ripple: amplitude (fraction of the level) and 2 pi / period, 1/rad */
    double half;      /* half the backlash dead band, rad */
    double jl, jm;    /* load and motor inertia with backlash (jl is the axis inertia without) */
} Axis;

static void axis_setup(const TurretState *s, int el, double j, double tc, double ts, Axis *a) {
#define AXP(name) (el ? P(name##_EL) : P(name##_TR))
    a->law = el ? IP(FRICTION_LAW_EL) : IP(FRICTION_LAW_TR);
    a->backlash = AXP(BACKLASH) > 0.0;
    a->general = a->law != 0 || AXP(RIPPLE) > 0.0 || AXP(ASYM) != 1.0 || a->backlash;
    if (!a->general) return; /* the default law: friction_step needs none of the rest */
    a->tc = tc;
    a->ts = ts;
    a->asym = AXP(ASYM);
    a->inv_vs = 1.0 / (AXP(STRIBECK_V) * DEG);
    a->s0 = AXP(LUGRE_S0);
    a->s1 = AXP(LUGRE_S1);
    a->rip = AXP(RIPPLE);
    a->rip_k = 2.0 * TM_PI / (AXP(RIPPLE_PERIOD) * DEG);
    a->half = 0.5 * AXP(BACKLASH) * DEG;
    double scale = el ? P(INERTIA_SCALE_EL) : P(INERTIA_SCALE_TR);
    a->jm = AXP(MOTOR_J);
    a->jl = a->backlash ? ((el ? P(J_EL) : P(J_TR)) - a->jm) * scale : j;
#undef AXP
}

/* factor on the friction levels: direction (asymmetry) and angle (ripple) */
static inline double level_scale(const Axis *a, double dir, double angle) {
    double k = dir < 0.0 ? a->asym : 1.0;
    if (a->rip > 0.0) k *= 1.0 + a->rip * sin(a->rip_k * angle);
    return k;
}

/* Stribeck curve: tc + (ts - tc) exp(-(v/vs)^2) at speed |v| */
static inline double stribeck(const Axis *a, double tc, double ts, double speed) {
    double r = speed * a->inv_vs;
    return tc + (ts - tc) * exp(-r * r);
}

/* One sub-step of a body of inertia j under the axis' friction law: rate at the start of
   the sub-step, tnf every other torque. Returns the new rate and stores the friction torque
   applied (*tf) and the new LuGre bristle state (*zn; z unchanged by the other laws).
   Coulomb and Stribeck: velocity-level sticking as friction_step, with the level at the
   current speed (Stribeck: breakaway at ts from rest, the Stribeck curve while sliding).
   LuGre: dz/dt = v - s0 |v| z / g(v), F = s0 z + s1 dz/dt, backward Euler in (v, z)
   together with |v| in the relaxation rate taken at the start: unconditionally stable for
   any bristle stiffness, and at rest z holds the torque as a spring (pre-sliding). */
static double fric_solve(const Axis *a, double rate, double z, double angle, double tnf,
                         double j, double h, double *tf, double *zn) {
    if (a->law == 2) {
        double dir = rate > 0.0 ? 1.0 : (rate < 0.0 ? -1.0 : (tnf >= 0.0 ? 1.0 : -1.0));
        double k = level_scale(a, dir, angle);
        double g = stribeck(a, k * a->tc, k * a->ts, fabs(rate));
        double den = g + a->s0 * fabs(rate) * h;
        double al = den > 0.0 ? g / den : 1.0; /* 1 / (1 + h s0 |v| / g) */
        double v = (j * rate + h * tnf - h * a->s0 * al * z - a->s1 * (al - 1.0) * z) /
                   (j + h * al * (a->s0 * h + a->s1));
        double z1 = al * (z + h * v);
        /* the bristles deflect at most to the static level (|s0 z| <= g(0) in LuGre's
           continuous form); from rest the frozen |v| = 0 cannot see that, so project */
        double zmax = level_scale(a, z1 < 0.0 ? -1.0 : 1.0, angle) * a->ts / a->s0;
        if (fabs(z1) > zmax) {
            z1 = z1 < 0.0 ? -zmax : zmax;
            *tf = -(a->s0 * z1 + a->s1 * (z1 - z) / h);
            *zn = z1;
            return rate + h * (tnf + *tf) / j;
        }
        *tf = -(a->s0 * z1 + a->s1 * (z1 - z) / h);
        *zn = z1;
        return v;
    }
    *zn = z;
    double vfree = rate + h * tnf / j;
    double dir = vfree > 0.0 ? 1.0 : -1.0;
    double k = level_scale(a, dir, angle);
    double tc = k * a->tc, ts = k * a->ts;
    double slip = tc, stick = rate == 0.0 ? ts : tc;
    if (a->law == 1) slip = stick = rate == 0.0 ? ts : stribeck(a, tc, ts, fabs(rate));
    if (fabs(vfree) <= stick * h / j) {
        *tf = -j * vfree / h;
        return 0.0;
    }
    *tf = -dir * slip;
    return vfree - dir * slip * h / j;
}

/* One sub-step of an axis with backlash. The motor side (inertia jm, drive torque tmot
   including its frame term) and the load side (jl, torques tl including its frame term,
   and the friction) move apart while the gap is open; at a side of the dead band, pushed
   into it, they move as one body; a gap closing within the sub-step ends in a plastic
   impact (common velocity, momentum kept; the overshoot of the gap is shared so that the
   centre of inertia stays where it was). Returns the friction torque and adds the load
   side's share of the overshoot to *shift (a position correction, rad). */
static double backlash_step(const Axis *a, double h, double angle, double tl, double tmot,
                            double *rate, double *z, double *gap, double *wm, double *shift) {
    double tf, zn, jt = a->jl + a->jm;
    double wmn = *wm + h * tmot / a->jm;
    double vl = fric_solve(a, *rate, *z, angle, tl, a->jl, h, &tf, &zn);
    double closing = wmn - vl;
    if ((*gap >= a->half && closing > 0.0) || (*gap <= -a->half && closing < 0.0)) {
        double v0 = (a->jl * *rate + a->jm * *wm) / jt;
        vl = fric_solve(a, v0, *z, angle, tl + tmot, jt, h, &tf, &zn);
        wmn = vl;
    }
    double g = *gap + h * (wmn - vl);
    *shift = 0.0;
    if (g > a->half || g < -a->half) {
        double edge = g > 0.0 ? a->half : -a->half;
        *shift = (g - edge) * a->jm / jt;
        g = edge;
        vl = wmn = (a->jl * vl + a->jm * wmn) / jt;
    }
    *rate = vl;
    *wm = wmn;
    *z = zn;
    *gap = g;
    return tf;
}

/* specific force at the trunnions perpendicular to the bore (hull frame, small angles) */
static inline double trunnion_accel(const TurretState *s, double ca, double sa, double zdd,
                                    double thdd, double phdd, double psid, double psidd,
                                    double v) {
    double ce = cos(s->el), se = sin(s->el);
    double xt = P(RING_X) + P(TRUNNION_OFFSET) * ca, yt = P(TRUNNION_OFFSET) * sa;
    double zt = P(TRUNNION_HEIGHT);
    double fx = -thdd * zt - psidd * yt + TM_G * sin(s->th);
    double fy = psidd * xt - phdd * zt + v * psid + TM_G * sin(s->ph);
    double fz = zdd + thdd * xt + phdd * yt + TM_G * cos(s->th) * cos(s->ph);
    return -se * ca * fx - se * sa * fy + ce * fz;
}

static inline double quantize(double x, double q) { return q > 0.0 ? q * floor(x / q + 0.5) : x; }

static void update_outputs(TurretModel *m) {
    TurretState *s = &m->s;
    double v = P(SPEED_KMH) / 3.6, psi_x, psi_xx;
    path_heading(s, &psi_x, &psi_xx);
    double psid = psi_x * v;
    double ca = cos(s->tr), sa = sin(s->tr);
    double hull_el = s->thd * ca + s->phd * sa;
    double gyro[4] = {hull_el + s->eld, psid + s->trd, hull_el, psid};
    double sigma = P(GYRO_NOISE_SIGMA) * DEG, bound = P(GYRO_NOISE_MAX) * DEG;
    double q = P(GYRO_QUANT) * DEG;
    for (int k = 0; k < 4; k++) {
        if (sigma > 0.0) {
            double n = sigma * gaussian(&s->rng);
            if (bound > 0.0) n = n > bound ? bound : (n < -bound ? -bound : n);
            gyro[k] += n;
        }
        gyro[k] = quantize(gyro[k], q);
    }
    P(GYRO_EL) = gyro[0];
    P(GYRO_TR) = gyro[1];
    P(HULL_RATE_EL) = gyro[2];
    P(HULL_RATE_TR) = gyro[3];
    P(REL_RATE_EL) = s->eld;
    P(REL_RATE_TR) = s->trd;
    P(REL_ANGLE_EL) = s->el;
    P(REL_ANGLE_TR) = s->tr;
    P(ACCEL_EL) = s->accel_el;
    P(FRICTION_TORQUE_EL) = s->tf_el - P(VISCOUS_EL) * s->eld;
    P(FRICTION_TORQUE_TR) = s->tf_tr - P(VISCOUS_TR) * s->trd;
    P(UNBALANCE_TORQUE_EL) = s->tunb;
    P(MOTOR_TORQUE_EL) = s->tm_el;
    P(MOTOR_TORQUE_TR) = s->tm_tr;
    P(MOTOR_ANGLE_EL) = s->el + s->gap_el;
    P(MOTOR_ANGLE_TR) = s->tr + s->gap_tr;
    P(MOTOR_RATE_EL) = P(BACKLASH_EL) > 0.0 ? s->wm_el : s->eld;
    P(MOTOR_RATE_TR) = P(BACKLASH_TR) > 0.0 ? s->wm_tr : s->trd;
    P(HULL_BOUNCE) = s->z - s->z_eq;
    P(HULL_PITCH) = s->th;
    P(HULL_ROLL) = s->ph;
    P(HULL_BOUNCE_RATE) = s->zd;
    P(HULL_PITCH_RATE) = s->thd;
    P(HULL_ROLL_RATE) = s->phd;
    P(HULL_YAW_RATE) = psid;
    P(DISTANCE) = s->x;
    P(HULL_SAG) = -s->z;
    s->lazy_valid = 0;
    double gl, gr, sl, sr;
    const double *const raw[2] = {m->t.raw[0], m->t.raw[1]};
    terrain_at(&m->t, raw, P(TERRAIN_START), s->x, &gl, &gr, &sl, &sr);
    P(TERRAIN_LEFT) = gl;
    P(TERRAIN_RIGHT) = gr;
}

/* ------------------------------------------------------------------ parameter checks */

#define REQUIRE(cond, fmt, ...)                                                  \
    do {                                                                         \
        if (!(cond)) {                                                           \
            logf_(m, 1, "bad parameter: " fmt, __VA_ARGS__);                     \
            return -1;                                                           \
        }                                                                        \
    } while (0)

/* The suspension is integrated explicitly: each body's springs and dampers must be stable
   for the sub-step, (h^2 K + 2 h C) / M <= 1 per body (symplectic Euler's limit is 4 for a
   single mass; the margin covers the coupling between hull and wheels). */
static int hull_stable(TurretModel *m, const TurretState *s) {
    Hull hc;
    hull_constants(s, &hc);
    double h = P(SUBSTEP), kk = hc.k + hc.kb, cmax = 0.0, csum = 0.0;
    double kx = 0.0, cx = 0.0, ky = 0.0, cy = 0.0;
    for (int i = 0; i < TM_WHEELS; i++) {
        if (hc.c[i] > cmax) cmax = hc.c[i];
        csum += hc.c[i];
        kx += hc.xs[i] * hc.xs[i] * kk;
        cx += hc.xs[i] * hc.xs[i] * hc.c[i];
        ky += hc.ys[i] * hc.ys[i] * kk;
        cy += hc.ys[i] * hc.ys[i] * hc.c[i];
    }
    struct { const char *mode; double k, c, mass; } body[4] = {
        {"wheel hop (wheel_mass_kg)", kk + hc.kg, cmax + hc.cg, hc.mw},
        {"hull bounce (sprung mass)", TM_WHEELS * kk, csum, hc.ms},
        {"hull pitch (hull_pitch_inertia_kgm2)", kx, cx, hc.iyy},
        {"hull roll (hull_roll_inertia_kgm2)", ky, cy, hc.ixx},
    };
    for (int b = 0; b < 4; b++) {
        double q = (h * h * body[b].k + 2.0 * h * body[b].c) / body[b].mass;
        REQUIRE(q <= 1.0, "suspension too stiff for substep_s = %g s: %s has (substep_s^2 K + "
                "2 substep_s C) / M = %g, must be <= 1 (K from spring_rate_npm, "
                "bump_stop_stiffness_npm, ground_stiffness_npm; C from damper_nspm, "
                "ground_damping_nspm)", h, body[b].mode, q);
    }
    return 0;
}

/* Every input and parameter of state s within its declared range, then the relations
   between them. Returns 0, or -1 after logging. */
static int check_parameters(TurretModel *m, const TurretState *s, const char *fn) {
    for (size_t i = 0; i < R_GYRO_EL; i++)
        if (tm_check_range(m, fn, i, s->r[i])) return -1;
    for (size_t i = 0; i < N_INTS; i++)
        if (tm_check_int(m, fn, i, s->iv[i])) return -1;
    REQUIRE(P(EL_MIN) < P(EL_MAX), "elevation_min_deg = %g must be below elevation_max_deg = %g",
            P(EL_MIN), P(EL_MAX));
    REQUIRE(P(INIT_ELEVATION) >= P(EL_MIN) && P(INIT_ELEVATION) <= P(EL_MAX),
            "initial_elevation_deg = %g outside the stops [%g, %g]", P(INIT_ELEVATION), P(EL_MIN),
            P(EL_MAX));
    REQUIRE(P(APG_LENGTH) <= P(APG_SPACING), "apg_length_m = %g longer than apg_spacing_m = %g",
            P(APG_LENGTH), P(APG_SPACING));
    double ms = P(VEHICLE_MASS) - TM_WHEELS * P(WHEEL_MASS);
    REQUIRE(ms > 0.0, "vehicle_mass_kg = %g must exceed the %d wheel masses (wheel_mass_kg = %g)",
            P(VEHICLE_MASS), TM_WHEELS, P(WHEEL_MASS));
    double sag = ms * TM_G / (TM_WHEELS * P(SPRING_RATE));
    REQUIRE(sag < P(WHEEL_TRAVEL), "static spring deflection %g m (vehicle_mass_kg = %g, "
            "spring_rate_npm = %g) exceeds wheel_travel_m = %g", sag, P(VEHICLE_MASS),
            P(SPRING_RATE), P(WHEEL_TRAVEL));
    if (hull_stable(m, s)) return -1;
    if (axis_stable(m, s, "bad parameter", 1, P(INERTIA_SCALE_EL))) return -1;
    if (axis_stable(m, s, "bad parameter", 0, P(INERTIA_SCALE_TR))) return -1;
    return 0;
}

void tm_lazy_outputs(TurretModel *m) {
    TurretState *s = &m->s;
    if (s->lazy_valid || !s->initialized) return;
    Hull h;
    hull_constants(s, &h);
    double wdd[TM_WHEELS], zdd, thdd, phdd, e;
    int contacts = hull_accel(m, &h, P(SPEED_KMH) / 3.6, &zdd, &thdd, &phdd, wdd, &e);
    P(HULL_ENERGY) = e - s->e_eq;
    P(WHEELS_IN_CONTACT) = contacts;
    s->lazy_valid = 1;
}

int tm_initialize(TurretModel *m) {
    TurretState *s = &m->s;
    if (check_parameters(m, s, "bad parameter")) return -1;
    if (terrain_build(m)) return -1;
    Hull h;
    hull_constants(s, &h);
    /* static equilibrium on flat ground (the course starts flat) */
    double pen0 = (h.ms / TM_WHEELS + h.mw) * TM_G / h.kg;
    double d0 = h.ms * TM_G / (TM_WHEELS * h.k);
    s->time = 0.0;
    s->x = 0.0;
    s->z_eq = -pen0 - d0;
    s->z = s->z_eq;
    s->zd = s->th = s->thd = s->ph = s->phd = 0.0;
    for (int i = 0; i < TM_WHEELS; i++) {
        s->w[i] = -pen0;
        s->wd[i] = 0.0;
    }
    double wdd[TM_WHEELS], zdd, thdd, phdd, e;
    hull_accel(m, &h, 0.0, &zdd, &thdd, &phdd, wdd, &e);
    s->e_eq = e;
    s->z += P(INIT_BOUNCE);
    s->th = P(INIT_PITCH) * DEG;
    s->ph = P(INIT_ROLL) * DEG;
    s->el = P(INIT_ELEVATION) * DEG;
    s->tr = P(INIT_TRAVERSE) * DEG;
    s->eld = s->trd = 0.0;
    s->tm_el = s->tm_tr = s->tf_el = s->tf_tr = 0.0;
    s->z_el = s->z_tr = s->gap_el = s->gap_tr = s->wm_el = s->wm_tr = 0.0;
    s->zdd = s->thdd = s->phdd = 0.0;
    s->accel_el = trunnion_accel(s, cos(s->tr), sin(s->tr), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    s->tunb = -P(GUN_MASS) * P(GUN_COG) * s->accel_el;
    s->rng = 0xA5A5ull ^ ((uint64_t)(uint32_t)IP(SEED) * 0xD1B54A32D192ED03ull);
    s->initialized = 1;
    update_outputs(m);
    return 0;
}

static inline double command(double u, int bits) {
    if (u > 1.0) u = 1.0;
    if (u < -1.0) u = -1.0;
    if (bits > 0) {
        double q = 2.0 / (double)(1 << bits);
        u = q * floor(u / q + 0.5);
        if (u > 1.0) u = 1.0;
    }
    return u;
}

int tm_do_step(TurretModel *m, double H) {
    TurretState *s = &m->s;
    if (!(H > 0.0 && H <= TM_MAX_STEP)) {
        logf_(m, 1, "doStep: communication step size %g s must be finite, > 0 and <= %g s", H,
              TM_MAX_STEP);
        return -1;
    }
    for (size_t i = 0; i <= R_INERTIA_SCALE_TR; i++)
        if (tm_check_range(m, "doStep", i, s->r[i])) return -1;
    /* H <= TM_MAX_STEP and substep_s >= its declared minimum keep n far below INT_MAX */
    int n = (int)ceil(H / P(SUBSTEP) - 1e-9);
    if (n < 1) n = 1;
    double h = H / n;
    Hull hc;
    hull_constants(s, &hc);
    double v = P(SPEED_KMH) / 3.6;
    double jel = P(J_EL) * P(INERTIA_SCALE_EL), jtr = P(J_TR) * P(INERTIA_SCALE_TR);
    double tcel = P(FRICTION_EL) * P(FRICTION_SCALE_EL), tctr = P(FRICTION_TR) * P(FRICTION_SCALE_TR);
    double tsel = tcel * P(STICTION_RATIO_EL), tstr = tctr * P(STICTION_RATIO_TR);
    double tcmd_el = command(P(U_EL), IP(DAC_BITS)) * P(MAX_TORQUE_EL);
    double tcmd_tr = command(P(U_TR), IP(DAC_BITS)) * P(MAX_TORQUE_TR);
    double tau_el = P(CURRENT_TAU_EL) > 0.0 ? P(CURRENT_TAU_EL) : P(CURRENT_TAU);
    double tau_tr = P(CURRENT_TAU_TR) > 0.0 ? P(CURRENT_TAU_TR) : P(CURRENT_TAU);
    double lag_el = tau_el > 0.0 ? 1.0 - exp(-h / tau_el) : 1.0;
    double lag_tr = tau_tr > 0.0 ? 1.0 - exp(-h / tau_tr) : 1.0;
    Axis ael, atr;
    axis_setup(s, 1, jel, tcel, tsel, &ael);
    axis_setup(s, 0, jtr, tctr, tstr, &atr);
    double ml = P(GUN_MASS) * P(GUN_COG);
    double elmin = P(EL_MIN) * DEG, elmax = P(EL_MAX) * DEG;
    double wdd[TM_WHEELS], zdd, thdd, phdd, psi_x0, psi_x1, psi_xx;
    path_heading(s, &psi_x1, &psi_xx);
    for (int k = 0; k < n; k++) {
        hull_accel(m, &hc, v, &zdd, &thdd, &phdd, wdd, NULL);
        /* hull and wheels: symplectic Euler (velocities, then positions) */
        double thd0 = s->thd, phd0 = s->phd;
        psi_x0 = psi_x1;
        s->zd += h * zdd;
        s->thd += h * thdd;
        s->phd += h * phdd;
        s->z += h * s->zd;
        s->th += h * s->thd;
        s->ph += h * s->phd;
        for (int i = 0; i < TM_WHEELS; i++) {
            s->wd[i] += h * wdd[i];
            s->w[i] += h * s->wd[i];
        }
        s->x += h * v;
        path_heading(s, &psi_x1, &psi_xx);
        /* the frame's angular accelerations as exact differences over the sub-step, so that
           a free axis keeps its inertial rate to rounding */
        double psid = psi_x1 * v, psidd = (psi_x1 - psi_x0) * v / h;
        /* drives */
        s->tm_el += lag_el * (tcmd_el - s->tm_el);
        s->tm_tr += lag_tr * (tcmd_tr - s->tm_tr);
        /* elevation: J (w_a + eld)' = Tm + Tunb + Tstop - b eld + Tf, one-way coupled */
        double ca = cos(s->tr), sa = sin(s->tr);
        double wa_dot = ((s->thd - thd0) * ca + (s->phd - phd0) * sa) / h +
                        s->trd * (s->phd * ca - s->thd * sa);
        s->accel_el = trunnion_accel(s, ca, sa, zdd, thdd, phdd, psid, psidd, v);
        s->tunb = -ml * s->accel_el;
        double tstop = 0.0;
        if (s->el > elmax) {
            tstop = -P(EL_STOP_K) * (s->el - elmax) - P(EL_STOP_C) * s->eld;
            if (tstop > 0.0) tstop = 0.0;
        } else if (s->el < elmin) {
            tstop = -P(EL_STOP_K) * (s->el - elmin) - P(EL_STOP_C) * s->eld;
            if (tstop < 0.0) tstop = 0.0;
        }
        if (!ael.backlash) {
            double tnf = s->tm_el + s->tunb + tstop - P(VISCOUS_EL) * s->eld - jel * wa_dot;
            s->eld = ael.general ? fric_solve(&ael, s->eld, s->z_el, s->el, tnf, jel, h,
                                              &s->tf_el, &s->z_el)
                                 : friction_step(s->eld, tnf, jel, h, tcel, tsel, &s->tf_el);
        } else {
            double tl = s->tunb + tstop - P(VISCOUS_EL) * s->eld - ael.jl * wa_dot;
            double shift;
            s->tf_el = backlash_step(&ael, h, s->el, tl, s->tm_el - ael.jm * wa_dot, &s->eld,
                                     &s->z_el, &s->gap_el, &s->wm_el, &shift);
            s->el += shift;
        }
        s->el += h * s->eld;
        /* traverse: J (psid + trd)' = Tm - b trd + Tf */
        if (!atr.backlash) {
            double tnf = s->tm_tr - P(VISCOUS_TR) * s->trd - jtr * psidd;
            s->trd = atr.general ? fric_solve(&atr, s->trd, s->z_tr, s->tr, tnf, jtr, h,
                                              &s->tf_tr, &s->z_tr)
                                 : friction_step(s->trd, tnf, jtr, h, tctr, tstr, &s->tf_tr);
        } else {
            double tl = -P(VISCOUS_TR) * s->trd - atr.jl * psidd;
            double shift;
            s->tf_tr = backlash_step(&atr, h, s->tr, tl, s->tm_tr - atr.jm * psidd, &s->trd,
                                     &s->z_tr, &s->gap_tr, &s->wm_tr, &shift);
            s->tr += shift;
        }
        s->tr += h * s->trd;
    }
    s->zdd = zdd;
    s->thdd = thdd;
    s->phdd = phdd;
    s->time += H;
    update_outputs(m);
    /* every state feeds the rates within one sub-step: a non-finite one shows here */
    double chk = (s->zd + s->thd) + (s->phd + s->x) + (s->eld + s->trd) + (s->tm_el + s->tm_tr) +
                 (s->accel_el + s->wd[0]);
    if (!isfinite(chk)) {
        logf_(m, 1, "doStep: the plant state became non-finite at t = %g s (parameters beyond "
              "what the integration can hold)", s->time);
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------ variable access */

/* Index of value reference vr in the block of count variables that starts at vr0; -1 after
   logging "fn: vr is not the value reference of <kind> variable" if it lies outside. */
static long vr_index(TurretModel *m, const char *fn, unsigned int vr, unsigned int vr0,
                     size_t count, const char *kind) {
    if (vr < vr0 || vr - vr0 >= count) {
        logf_(m, 1, "%s: %u is not the value reference of %s variable", fn, vr, kind);
        return -1;
    }
    return (long)(vr - vr0);
}

int tm_get_reals(TurretModel *m, const char *fn, const unsigned int *vr, size_t n, double *out) {
    TurretState *s = &m->s;
    for (size_t k = 0; k < n; k++) {
        if (vr[k] == VR_TIME) {
            out[k] = s->time;
            continue;
        }
        long idx = vr_index(m, fn, vr[k], VR_REAL0, N_REALS, "a Real");
        if (idx < 0) return -1;
        if (idx == R_HULL_ENERGY || idx == R_WHEELS_IN_CONTACT) tm_lazy_outputs(m);
        out[k] = s->r[idx];
    }
    return 0;
}

/* Whether variable name may be set now: never an output, a parameter only before
   initialization ends; 0 after logging why not. */
static int writable(TurretModel *m, const char *fn, const char *name, int is_output,
                    int is_input, int parameters_settable) {
    if (is_output) {
        logf_(m, 1, "%s: %s is an output and cannot be set", fn, name);
        return 0;
    }
    if (!is_input && !parameters_settable) {
        logf_(m, 1, "%s: %s is a parameter, fixed after initialization", fn, name);
        return 0;
    }
    return 1;
}

int tm_set_reals(TurretModel *m, const char *fn, const unsigned int *vr, size_t n,
                 const double *values, int parameters_settable) {
    for (size_t k = 0; k < n; k++) {
        long idx = vr_index(m, fn, vr[k], VR_REAL0, N_REALS, "a settable Real");
        if (idx < 0 ||
            !writable(m, fn, real_names[idx], idx >= R_GYRO_EL, tm_is_input_real((size_t)idx),
                      parameters_settable) ||
            tm_check_real(m, fn, (size_t)idx, values[k]))
            return -1;
        m->s.r[idx] = values[k];
    }
    return 0;
}

int tm_get_ints(TurretModel *m, const char *fn, const unsigned int *vr, size_t n, int32_t *out) {
    for (size_t k = 0; k < n; k++) {
        long idx = vr_index(m, fn, vr[k], VR_INT0, N_INTS, "an Integer");
        if (idx < 0) return -1;
        out[k] = m->s.iv[idx];
    }
    return 0;
}

int tm_set_ints(TurretModel *m, const char *fn, const unsigned int *vr, size_t n,
                const int32_t *values, int parameters_settable) {
    for (size_t k = 0; k < n; k++) {
        long idx = vr_index(m, fn, vr[k], VR_INT0, N_INTS, "an Integer");
        if (idx < 0 || !writable(m, fn, int_names[idx], 0, 0, parameters_settable) ||
            tm_check_int(m, fn, (size_t)idx, values[k]))
            return -1;
        m->s.iv[idx] = values[k];
    }
    return 0;
}

/* ------------------------------------------------------------------ FMU state */

TurretState *tm_state_save(TurretModel *m, TurretState *into) {
    TurretState *copy = into ? into : (TurretState *)malloc(sizeof(TurretState));
    if (!copy) {
        logf_(m, 1, "out of memory saving the FMU state");
        return NULL;
    }
    memcpy(copy, &m->s, sizeof(TurretState));
    return copy;
}

int tm_state_check(TurretModel *m, const char *fn, const void *bytes, size_t size) {
    TurretState head;
    if (size != sizeof(TurretState)) {
        logf_(m, 1, "%s: %zu bytes is not the size of a TurretPlant state (%zu)", fn, size,
              sizeof(TurretState));
        return -1;
    }
    memcpy(&head, bytes, sizeof head);
    if (head.magic != TM_STATE_MAGIC || head.size != sizeof(TurretState)) {
        logf_(m, 1, "%s: not a TurretPlant state (wrong magic or size)", fn);
        return -1;
    }
    return 0;
}

int tm_state_restore(TurretModel *m, const char *fn, const TurretState *state) {
    if (tm_state_check(m, fn, state, sizeof(TurretState))) return -1;
    /* the bytes may come from anywhere: their parameters must pass the same checks as set
       values before the terrain tables are built from them */
    if (check_parameters(m, state, fn)) return -1;
    memcpy(&m->s, state, sizeof(TurretState));
    if (!m->s.initialized) return 0;
    return terrain_build(m); /* the restored parameters may need other tables */
}
