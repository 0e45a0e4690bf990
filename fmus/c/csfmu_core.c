/* Generic core of a coordsim co-simulation FMU (see csfmu_core.h). */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "csfmu_core.h"

static const char CS_INSTANCE_MAGIC[8] = {'c', 's', 'f', 'm', 'u', 'I', 'N', 'S'};
static const char CS_STATE_MAGIC[8] = {'c', 's', 'f', 'm', 'u', 'S', 'T', '1'};
#define CS_STATE_VERSION 1u

static const char *cs_mode_name(int mode) {
    switch (mode) {
    case CS_MODE_INSTANTIATED: return "Instantiated";
    case CS_MODE_INIT: return "Initialization Mode";
    case CS_MODE_STEP: return "Step Mode";
    case CS_MODE_TERMINATED: return "Terminated";
    case CS_MODE_ERROR: return "Error (after a failed call; use Reset or set a saved FMU state)";
    default: return "unknown";
    }
}

static void cs_emit(cs_instance *c, int status, const char *category, const char *fn,
                    const char *fmt, va_list ap) {
    char text[768];
    char message[1024];
    size_t i;
    if (!c->log) return;
    vsnprintf(text, sizeof text, fmt, ap);
    snprintf(message, sizeof message, "%s%s: %s", c->fmi, fn, text);
    /* loggers may treat the message as a printf format: never pass a bare '%' */
    for (i = 0; message[i]; i++)
        if (message[i] == '%') message[i] = '#';
    c->log(c->env, status, category, message);
}

int cs_fail(cs_instance *c, const char *fn, const char *fmt, ...) {
    va_list ap;
    va_start(ap, fmt);
    cs_emit(c, CS_ERROR, "logStatusError", fn, fmt, ap);
    va_end(ap);
    c->d.mode = CS_MODE_ERROR;
    return CS_ERROR;
}

void cs_debug(cs_instance *c, const char *fn, const char *fmt, ...) {
    va_list ap;
    if (!c->logging_on) return;
    va_start(ap, fmt);
    cs_emit(c, CS_OK, "logCalls", fn, fmt, ap);
    va_end(ap);
}

int cs_valid(const cs_instance *c) {
    return c != NULL && memcmp(c->magic, CS_INSTANCE_MAGIC, sizeof CS_INSTANCE_MAGIC) == 0;
}

void cs_reset(cs_instance *c) {
    int i;
    for (i = 0; i < CS_NP; i++) c->d.p[i] = CS_START[CS_P0 + i];
    for (i = 0; i < CS_NU; i++) c->d.u[i] = CS_START[CS_U0 + i];
    for (i = 0; i < CS_NZ; i++) c->d.z[i] = CS_START[CS_Z0 + i];
    for (i = 0; i < CS_NY; i++) c->d.z[CS_NZ + i] = CS_START[CS_Y0 + i]; /* held outputs */
    c->d.t0 = 0.0;
    c->d.time = 0.0;
    c->d.stop_time = 0.0;
    c->d.stop_defined = 0;
    c->d.k_next = 0;
    c->d.mode = CS_MODE_INSTANTIATED;
    c->y_valid = 0;
}

void cs_init(cs_instance *c, void *env, cs_log_fn log, int logging_on, const char *fmi) {
    memset(c, 0, sizeof *c);
    memcpy(c->magic, CS_INSTANCE_MAGIC, sizeof CS_INSTANCE_MAGIC);
    c->env = env;
    c->log = log;
    c->logging_on = logging_on;
    c->fmi = fmi;
    csfmu_tick_incref();
    c->mem = csfmu_tick_checkout();
    cs_reset(c);
}

void cs_release(cs_instance *c) {
    csfmu_tick_release(c->mem);
    csfmu_tick_decref();
    memset(c->magic, 0, sizeof c->magic);
}

int cs_require_mode(cs_instance *c, const char *fn, unsigned allowed_mask) {
    if (allowed_mask & CS_M(c->d.mode)) return CS_OK;
    return cs_fail(c, fn, "not allowed in %s", cs_mode_name(c->d.mode));
}

static double cs_tol(const cs_instance *c) {
    return 1e-9 * CS_SAMPLE_TIME + 8.0 * DBL_EPSILON * fabs(c->d.time);
}

static double cs_sample_time_k(const cs_instance *c, long long k) {
    return c->d.t0 + (double)k * CS_SAMPLE_TIME;
}

/* The sample instant at the current communication point has not been ticked yet. */
static int cs_pending(const cs_instance *c) {
    return c->d.mode != CS_MODE_INSTANTIATED &&
           cs_sample_time_k(c, c->d.k_next) <= c->d.time + cs_tol(c);
}

/* Name of a value that must be finite, for messages. */
static const char *cs_nonfinite(double v) { return isnan(v) ? "NaN" : "infinite"; }

static void cs_inputs_text(const cs_instance *c, char *buf, size_t size) {
    size_t used = 0;
    int i;
    buf[0] = '\0';
    for (i = 0; i < CS_NU && used + 48 < size; i++) {
        int n = snprintf(buf + used, size - used, "%s%s = %.6g", i ? ", " : "", CS_NAMES[CS_U0 + i], c->d.u[i]);
        if (n < 0) break;
        used += (size_t)n;
        if (i == 7 && CS_NU > 8) {
            snprintf(buf + used, size - used, ", ...");
            break;
        }
    }
}

static int cs_tick(cs_instance *c, const char *fn, double tk, double *znext, double *y) {
    int i;
    char inputs[256];
    for (i = 0; i < csfmu_tick_SZ_ARG; i++) c->arg[i] = NULL;
    for (i = 0; i < csfmu_tick_SZ_RES; i++) c->res[i] = NULL;
    c->arg[0] = c->d.z;
    c->arg[1] = c->d.u;
    c->arg[2] = &tk;
    c->arg[3] = c->d.p;
    c->res[0] = znext;
    c->res[1] = y;
    if (csfmu_tick(c->arg, c->res, c->iw, c->w, c->mem) != 0)
        return cs_fail(c, fn, "evaluation of the model's sample tick failed at t = %.17g", tk);
    /* a non-finite output or state is an error, never a value returned with status OK */
    for (i = 0; i < CS_NY; i++) {
        if (!isfinite(y[i])) {
            cs_inputs_text(c, inputs, sizeof inputs);
            return cs_fail(c, fn, "output '%s' is %s at t = %.17g (inputs: %s)", CS_NAMES[CS_Y0 + i],
                           cs_nonfinite(y[i]), tk, CS_NU ? inputs : "none");
        }
    }
    for (i = 0; i < CS_NZ; i++) {
        if (!isfinite(znext[i])) {
            cs_inputs_text(c, inputs, sizeof inputs);
            return cs_fail(c, fn, "state '%s' becomes %s in the sample at t = %.17g (inputs: %s)",
                           CS_NAMES[CS_Z0 + i], cs_nonfinite(znext[i]), tk, CS_NU ? inputs : "none");
        }
    }
    return CS_OK;
}

static int cs_outputs(cs_instance *c, const char *fn) {
    int i;
    if (c->y_valid) return CS_OK;
    if (CS_DIRECT && c->d.mode != CS_MODE_INSTANTIATED) {
        /* stateless model: its outputs at the current time for the current inputs */
        if (cs_tick(c, fn, c->d.time, c->znext, c->y) != CS_OK) return CS_ERROR;
    } else if (cs_pending(c)) {
        if (cs_tick(c, fn, cs_sample_time_k(c, c->d.k_next), c->znext, c->y) != CS_OK) return CS_ERROR;
    } else {
        for (i = 0; i < CS_NY; i++) c->y[i] = c->d.z[CS_NZ + i];
    }
    c->y_valid = 1;
    return CS_OK;
}

int cs_setup_experiment(cs_instance *c, const char *fn, double start, int stop_defined, double stop) {
    if (cs_require_mode(c, fn, CS_M(CS_MODE_INSTANTIATED)) != CS_OK) return CS_ERROR;
    if (!isfinite(start)) return cs_fail(c, fn, "startTime = %g is not finite", start);
    if (stop_defined && !(stop >= start))
        return cs_fail(c, fn, "stopTime = %.17g is before startTime = %.17g", stop, start);
    c->d.t0 = start;
    c->d.time = start;
    c->d.stop_defined = stop_defined;
    c->d.stop_time = stop;
    c->d.k_next = 0;
    c->y_valid = 0;
    cs_debug(c, fn, "startTime = %.17g", start);
    return CS_OK;
}

int cs_enter_init(cs_instance *c, const char *fn) {
    if (cs_require_mode(c, fn, CS_M(CS_MODE_INSTANTIATED)) != CS_OK) return CS_ERROR;
    c->d.mode = CS_MODE_INIT;
    c->y_valid = 0;
    return CS_OK;
}

int cs_exit_init(cs_instance *c, const char *fn) {
    if (cs_require_mode(c, fn, CS_M(CS_MODE_INIT)) != CS_OK) return CS_ERROR;
    c->d.mode = CS_MODE_STEP;
    c->y_valid = 0;
    return CS_OK;
}

int cs_terminate(cs_instance *c, const char *fn) {
    if (cs_require_mode(c, fn, CS_M(CS_MODE_STEP)) != CS_OK) return CS_ERROR;
    c->d.mode = CS_MODE_TERMINATED;
    return CS_OK;
}

int cs_get_elements(cs_instance *c, const char *fn, const size_t idx[], size_t n, double out[]) {
    size_t i;
    if (n == 0) return CS_OK;
    if (cs_require_mode(c, fn, CS_M(CS_MODE_INIT) | CS_M(CS_MODE_STEP) | CS_M(CS_MODE_TERMINATED) |
                                    CS_M(CS_MODE_ERROR)) != CS_OK)
        return CS_ERROR;
    for (i = 0; i < n; i++) {
        size_t e = idx[i];
        if (e >= (size_t)CS_NELEM) return cs_fail(c, fn, "unknown value reference (element %zu)", e);
        if (e < (size_t)CS_U0) {
            if (c->d.mode == CS_MODE_ERROR) {
                out[i] = c->d.z[CS_NZ + (e - CS_Y0)];
            } else {
                if (cs_outputs(c, fn) != CS_OK) return CS_ERROR;
                out[i] = c->y[e - CS_Y0];
            }
        } else if (e < (size_t)CS_Z0) {
            out[i] = c->d.u[e - CS_U0];
        } else if (e < (size_t)CS_P0) {
            out[i] = c->d.z[e - CS_Z0];
        } else {
            out[i] = c->d.p[e - CS_P0];
        }
    }
    return CS_OK;
}

int cs_set_element(cs_instance *c, const char *fn, size_t e, double value) {
    int mode = c->d.mode;
    if (e >= (size_t)CS_NELEM) return cs_fail(c, fn, "unknown value reference (element %zu)", e);
    if (mode == CS_MODE_TERMINATED || mode == CS_MODE_ERROR)
        return cs_fail(c, fn, "cannot set '%s' in %s", CS_NAMES[e], cs_mode_name(mode));
    if (e < (size_t)CS_U0) {
        return cs_fail(c, fn, "'%s' is an output and cannot be set", CS_NAMES[e]);
    } else if (e < (size_t)CS_Z0) {
        c->d.u[e - CS_U0] = value;
    } else if (e < (size_t)CS_P0) {
        if (mode == CS_MODE_STEP)
            return cs_fail(c, fn, "state '%s' can only be set before the end of initialisation "
                                  "(use the FMU state functions to restore a state)", CS_NAMES[e]);
        c->d.z[e - CS_Z0] = value;
    } else {
        size_t j = e - CS_P0;
        if (mode == CS_MODE_STEP && !CS_TUNABLE[j])
            return cs_fail(c, fn, "parameter '%s' is fixed and cannot be set after initialisation",
                           CS_NAMES[e]);
        c->d.p[j] = value;
    }
    c->y_valid = 0;
    return CS_OK;
}

int cs_do_step(cs_instance *c, const char *fn, double t, double h) {
    double tend, tol;
    long long nticks = 0;
    if (cs_require_mode(c, fn, CS_M(CS_MODE_STEP)) != CS_OK) return CS_ERROR;
    tol = cs_tol(c);
    if (!isfinite(t) || !isfinite(h))
        return cs_fail(c, fn, "currentCommunicationPoint = %g, communicationStepSize = %g: not finite", t, h);
    if (fabs(t - c->d.time) > tol)
        return cs_fail(c, fn, "currentCommunicationPoint = %.17g but the FMU is at t = %.17g "
                              "(stepping from the wrong time)", t, c->d.time);
    if (!(h > 0.0)) return cs_fail(c, fn, "communicationStepSize = %.17g must be > 0", h);
    tend = t + h;
    if (c->d.stop_defined && tend > c->d.stop_time + tol)
        return cs_fail(c, fn, "step to t = %.17g passes stopTime = %.17g", tend, c->d.stop_time);
    if ((tend - cs_sample_time_k(c, c->d.k_next)) / CS_SAMPLE_TIME > 1e9)
        return cs_fail(c, fn, "communicationStepSize = %.17g spans more than 1e9 samples of %.17g s",
                       h, CS_SAMPLE_TIME);
    if (CS_GRID_ONLY) {
        double n = (tend - c->d.t0) / CS_SAMPLE_TIME;
        if (fabs(n - floor(n + 0.5)) * CS_SAMPLE_TIME > tol)
            return cs_fail(c, fn, "communicationStepSize = %.17g ends at t = %.17g, not on the grid "
                                  "startTime + k*%.17g s: this FMU integrates its continuous states with "
                                  "the fixed step %.17g s and steps only to multiples of it",
                           h, tend, CS_SAMPLE_TIME, CS_SAMPLE_TIME);
    }
    if (CS_DIRECT) {
        c->d.time = tend;
        c->y_valid = 0;
        cs_debug(c, fn, "t = %.17g, h = %.17g (stateless)", t, h);
        return CS_OK;
    }
    while (cs_sample_time_k(c, c->d.k_next) < tend - tol) {
        int i;
        if (cs_tick(c, fn, cs_sample_time_k(c, c->d.k_next), c->znext, c->y) != CS_OK) return CS_ERROR;
        for (i = 0; i < CS_NAUG; i++) c->d.z[i] = c->znext[i];
        c->d.k_next++;
        nticks++;
    }
    c->d.time = tend;
    c->y_valid = 0;
    cs_debug(c, fn, "t = %.17g, h = %.17g: %lld sample(s)", t, h, nticks);
    return CS_OK;
}

void cs_state_fill(const cs_instance *c, cs_state *s) {
    memset(s, 0, sizeof *s);
    memcpy(s->magic, CS_STATE_MAGIC, sizeof CS_STATE_MAGIC);
    s->version = CS_STATE_VERSION;
    s->data_size = (unsigned int)sizeof(cs_data);
    strncpy(s->guid, CS_GUID, sizeof s->guid - 1);
    s->d = c->d;
}

int cs_state_check(cs_instance *c, const char *fn, const cs_state *s, size_t size) {
    if (s == NULL) return cs_fail(c, fn, "FMU state is NULL");
    if (size != sizeof(cs_state))
        return cs_fail(c, fn, "FMU state has %zu bytes, expected %zu", size, sizeof(cs_state));
    if (memcmp(s->magic, CS_STATE_MAGIC, sizeof CS_STATE_MAGIC) != 0 || s->version != CS_STATE_VERSION)
        return cs_fail(c, fn, "not an FMU state of this FMU (bad header)");
    if (s->data_size != sizeof(cs_data) || strncmp(s->guid, CS_GUID, sizeof s->guid) != 0)
        return cs_fail(c, fn, "FMU state belongs to another model (GUID %.40s)", s->guid);
    if (s->d.mode < CS_MODE_INSTANTIATED || s->d.mode > CS_MODE_ERROR || s->d.k_next < 0 ||
        !isfinite(s->d.t0) || !isfinite(s->d.time))
        return cs_fail(c, fn, "FMU state is corrupt");
    return CS_OK;
}

void cs_state_apply(cs_instance *c, const cs_state *s) {
    c->d = s->d;
    c->y_valid = 0;
}
