/* Core of a coordsim model-exchange FMU (FMI 2 and FMI 3 wrappers: fmi2_me.c, fmi3_me.c).
 *
 * Parametrised by the generated header "me_model.h" (sizes, start values, names, work sizes)
 * and the CasADi-generated functions of "me_funcs.h" (times are relative to startTime):
 *     me_deriv(t, S, u)          -> xdot        continuous right-hand side, discrete part held
 *     me_out(t, S, u)            -> y           outputs between events (discrete outputs held)
 *     me_pending(k, S, u)        -> y           outputs at the sample instant k*h before its event
 *     me_event(k, S, u)          -> D           discrete part [z; held outputs] after the event
 *     me_fwd(t, S, u, dx, du)    -> (dxdot, dy) forward derivative (CasADi AD): J * [dx; du]
 * S = [x (ME_NX continuous states); z; held outputs]. Time events at startTime + k*h (ME_H,
 * the diagram's base tick) when the model has discrete blocks: at each one the discrete
 * blocks at their hits compute their outputs from the inputs at that instant (held until
 * their next hit) and update their states -- the engine's tick without the integration,
 * which the importer's integrator does. Elements (scalar reals): outputs | inputs | S |
 * derivatives (the FMI 2 value references; FMI 3 maps its array variables onto them).
 * A non-finite output, derivative or discrete state is an error naming the variable.
 */
#ifndef ME_CORE_H
#define ME_CORE_H

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "me_model.h"
#include "me_funcs.h"

#define A1(n) ((n) > 0 ? (n) : 1)
#define ME_Y0 0
#define ME_U0 (ME_NY)
#define ME_S0 (ME_NY + ME_NU)
#define ME_DX0 (ME_NY + ME_NU + ME_NS)
#define ME_NEL (ME_NY + ME_NU + ME_NS + ME_NX)

enum { M_INST = 1, M_INIT, M_EVENT, M_CONT, M_TERM, M_ERROR };
#define B(x) (1u << (x))

typedef void (*me_log_fn)(void *env, int status, const char *category, const char *message);

typedef struct {
    char magic[8];
    void *env;
    me_log_fn log;
    const char *fmi;
    int logging_on;
    int mode;
    double t0, time;
    long long k_next; /* next sample instant (base ticks) whose event has not been handled */
    double S[A1(ME_NS)];
    double u[A1(ME_NU)];
    double y[A1(ME_NY)];
    double xdot[A1(ME_NX)];
    int y_valid, xdot_valid;
    const casadi_real *arg[A1(ME_SZ_ARG)];
    casadi_real *res[A1(ME_SZ_RES)];
    casadi_int iw[A1(ME_SZ_IW)];
    casadi_real w[A1(ME_SZ_W)];
} me_instance;

static const char ME_MAGIC[8] = {'c', 's', 'm', 'e', 'I', 'N', 'S', 'T'};

static int me_valid(const me_instance *m) { return m && memcmp(m->magic, ME_MAGIC, sizeof ME_MAGIC) == 0; }

static void me_emit(me_instance *m, int status, const char *cat, const char *fn, const char *fmt, va_list ap) {
    char text[768], msg[1024];
    size_t i;
    if (!m->log) return;
    vsnprintf(text, sizeof text, fmt, ap);
    snprintf(msg, sizeof msg, "%s%s: %s", m->fmi, fn, text);
    for (i = 0; msg[i]; i++)
        if (msg[i] == '%') msg[i] = '#';
    m->log(m->env, status, cat, msg);
}

/* log an error, enter the error state, return 3 (fmi2Error = fmi3Error) */
static int me_fail(me_instance *m, const char *fn, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;
static int me_fail(me_instance *m, const char *fn, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    me_emit(m, 3, "logStatusError", fn, fmt, ap);
    va_end(ap);
    m->mode = M_ERROR;
    return 3;
}

static void me_debug(me_instance *m, const char *fn, const char *fmt, ...) {
    va_list ap;
    if (!m->logging_on) return;
    va_start(ap, fmt);
    me_emit(m, 0, "logCalls", fn, fmt, ap);
    va_end(ap);
}

static int me_require(me_instance *m, const char *fn, unsigned mask) {
    if (mask & B(m->mode)) return 0;
    return me_fail(m, fn, "not allowed in this state (mode %d)", m->mode);
}

static double me_rel(const me_instance *m) { return m->time - m->t0; }
static double me_tol(const me_instance *m) { return 1e-9 * ME_H + 8.0 * DBL_EPSILON * fabs(m->time); }
static int me_pending_event(const me_instance *m) {
    return ME_HAS_EVENTS && m->t0 + (double)m->k_next * ME_H <= m->time + me_tol(m);
}

static void me_clear(me_instance *m) {
    int i;
    for (i = 0; i < ME_SZ_ARG; i++) m->arg[i] = NULL;
    for (i = 0; i < ME_SZ_RES; i++) m->res[i] = NULL;
}

static int me_finite(me_instance *m, const char *fn, const double *v, int n, int first, const char *what) {
    int i;
    for (i = 0; i < n; i++)
        if (!isfinite(v[i]))
            return me_fail(m, fn, "%s '%s' is %s at t = %.17g", what, ME_NAMES[first + i],
                           isnan(v[i]) ? "NaN" : "infinite", m->time);
    return 0;
}

static int me_outputs(me_instance *m, const char *fn) {
    double t = me_rel(m), k = (double)m->k_next;
    int rc;
    if (m->y_valid) return 0;
    me_clear(m);
    m->arg[1] = m->S;
    m->arg[2] = m->u;
    m->res[0] = m->y;
    if (me_pending_event(m)) {
        m->arg[0] = &k;
        rc = me_pending(m->arg, m->res, m->iw, m->w, 0);
    } else {
        m->arg[0] = &t;
        rc = me_out(m->arg, m->res, m->iw, m->w, 0);
    }
    if (rc != 0) return me_fail(m, fn, "evaluating the outputs failed at t = %.17g", m->time);
    if (me_finite(m, fn, m->y, ME_NY, ME_Y0, "output")) return 3;
    m->y_valid = 1;
    return 0;
}

static int me_derivatives(me_instance *m, const char *fn) {
    double t = me_rel(m);
    if (m->xdot_valid) return 0;
    me_clear(m);
    m->arg[0] = &t;
    m->arg[1] = m->S;
    m->arg[2] = m->u;
    m->res[0] = m->xdot;
    if (me_deriv(m->arg, m->res, m->iw, m->w, 0) != 0)
        return me_fail(m, fn, "evaluating the derivatives failed at t = %.17g", m->time);
    if (me_finite(m, fn, m->xdot, ME_NX, ME_DX0, "derivative")) return 3;
    m->xdot_valid = 1;
    return 0;
}

static void me_reset(me_instance *m) {
    int i;
    for (i = 0; i < ME_NU; i++) m->u[i] = ME_START[ME_U0 + i];
    for (i = 0; i < ME_NS; i++) m->S[i] = ME_START[ME_S0 + i];
    m->t0 = m->time = 0.0;
    m->k_next = 0;
    m->mode = M_INST;
    m->y_valid = m->xdot_valid = 0;
}

static void me_init(me_instance *m, void *env, me_log_fn log, int logging_on, const char *fmi) {
    memset(m, 0, sizeof *m);
    memcpy(m->magic, ME_MAGIC, sizeof ME_MAGIC);
    m->env = env;
    m->log = log;
    m->logging_on = logging_on;
    m->fmi = fmi;
    me_reset(m);
}

static int me_get(me_instance *m, const char *fn, size_t e, double *v) {
    if (e >= (size_t)ME_NEL) return me_fail(m, fn, "unknown value reference (element %zu)", e);
    if (e < ME_U0) {
        if (me_outputs(m, fn)) return 3;
        *v = m->y[e - ME_Y0];
    } else if (e < ME_S0) {
        *v = m->u[e - ME_U0];
    } else if (e < ME_DX0) {
        *v = m->S[e - ME_S0];
    } else {
        if (me_derivatives(m, fn)) return 3;
        *v = m->xdot[e - ME_DX0];
    }
    return 0;
}

static int me_set(me_instance *m, const char *fn, size_t e, double v) {
    if (e >= (size_t)ME_NEL) return me_fail(m, fn, "unknown value reference (element %zu)", e);
    if (e >= ME_U0 && e < ME_S0) {
        m->u[e - ME_U0] = v;
    } else if (e >= ME_S0 && e < ME_DX0 && (m->mode == M_INST || m->mode == M_INIT)) {
        m->S[e - ME_S0] = v;
    } else {
        return me_fail(m, fn, "'%s' cannot be set %s", ME_NAMES[e],
                       e >= ME_S0 && e < ME_DX0 ? "after initialisation (set the continuous states)"
                                                : "(not an input)");
    }
    m->y_valid = m->xdot_valid = 0;
    return 0;
}

/* The sample event at the current time, if one is due; the next event time. */
static int me_update(me_instance *m, const char *fn, int *next_defined, double *next_time) {
    if (me_pending_event(m)) {
        double k = (double)m->k_next, D[A1(ME_NS - ME_NX)];
        int i;
        me_clear(m);
        m->arg[0] = &k;
        m->arg[1] = m->S;
        m->arg[2] = m->u;
        m->res[0] = D;
        if (me_event(m->arg, m->res, m->iw, m->w, 0) != 0)
            return me_fail(m, fn, "the sample event at t = %.17g failed", m->time);
        if (me_finite(m, fn, D, ME_NS - ME_NX, ME_S0 + ME_NX, "discrete state")) return 3;
        for (i = 0; i < ME_NS - ME_NX; i++) m->S[ME_NX + i] = D[i];
        m->k_next++;
        m->y_valid = m->xdot_valid = 0;
        me_debug(m, fn, "sample event %lld at t = %.17g", m->k_next - 1, m->time);
    }
    *next_defined = ME_HAS_EVENTS;
    *next_time = m->t0 + (double)m->k_next * ME_H;
    return 0;
}

/* d(unknown elements) = J * d(known elements); knowns: inputs and continuous states,
 * unknowns: outputs and derivatives (as in continuous-time mode: discrete outputs held). */
static int me_directional(me_instance *m, const char *fn, const size_t *known, const double *seed, size_t nk,
                          const size_t *unknown, double *out, size_t nu) {
    double dx[A1(ME_NX)], du[A1(ME_NU)], dxdot[A1(ME_NX)], dy[A1(ME_NY)], t;
    size_t i;
    memset(dx, 0, sizeof dx);
    memset(du, 0, sizeof du);
    for (i = 0; i < nk; i++) {
        size_t e = known[i];
        if (e >= ME_U0 && e < ME_S0) du[e - ME_U0] += seed[i];
        else if (e >= ME_S0 && e < ME_S0 + ME_NX) dx[e - ME_S0] += seed[i];
        else return me_fail(m, fn, "known '%s' is neither an input nor a continuous state",
                            e < (size_t)ME_NEL ? ME_NAMES[e] : "?");
    }
    t = me_rel(m);
    me_clear(m);
    m->arg[0] = &t;
    m->arg[1] = m->S;
    m->arg[2] = m->u;
    m->arg[3] = dx;
    m->arg[4] = du;
    m->res[0] = dxdot;
    m->res[1] = dy;
    if (me_fwd(m->arg, m->res, m->iw, m->w, 0) != 0) return me_fail(m, fn, "evaluating the directional derivative failed");
    for (i = 0; i < nu; i++) {
        size_t e = unknown[i];
        if (e < ME_U0) out[i] = dy[e - ME_Y0];
        else if (e >= ME_DX0 && e < (size_t)ME_NEL) out[i] = dxdot[e - ME_DX0];
        else return me_fail(m, fn, "unknown '%s' is neither an output nor a derivative",
                            e < (size_t)ME_NEL ? ME_NAMES[e] : "?");
    }
    return 0;
}

#endif
