/* FMI 2.0 model-exchange interface of a coordsim diagram (or block) FMU.
 *
 * Parametrised by the generated header "me_model.h" (sizes, start values, names, work sizes)
 * and the CasADi-generated functions of "me_funcs.h" (times are relative to startTime):
 *     me_deriv(t, S, u)          -> xdot       continuous right-hand side, discrete part held
 *     me_out(t, S, u)            -> y          outputs between events (discrete outputs held)
 *     me_pending(k, S, u)        -> y          outputs at the sample instant k*h before its event
 *     me_event(k, S, u)          -> D          discrete part [z; held outputs] after the event
 *     me_fwd(t, S, u, dx, du)    -> (dxdot, dy) forward derivative (CasADi AD): J * [dx; du]
 * S = [x (ME_NX continuous states); z; held outputs]. Time events at startTime + k*h
 * (ME_H, the diagram's base tick) when the model has discrete blocks: at each one the discrete
 * blocks at their hits compute their outputs from the inputs at that instant (held until their
 * next hit) and update their states -- the engine's tick without the integration, which the
 * importer's integrator does. Value references: outputs | inputs | S | derivatives.
 * Not provided: FMU state get/set (canGetAndSetFMUstate="false"), co-simulation.
 */
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "me_model.h"
#include "me_funcs.h"

#define A1(n) ((n) > 0 ? (n) : 1)
#define Y0 0
#define U0 (ME_NY)
#define S0 (ME_NY + ME_NU)
#define DX0 (ME_NY + ME_NU + ME_NS)
#define NVR (ME_NY + ME_NU + ME_NS + ME_NX)

enum { M_INST = 1, M_INIT, M_EVENT, M_CONT, M_TERM, M_ERROR };
static const char MAGIC[8] = {'c', 's', 'm', 'e', 'I', 'N', 'S', '2'};

typedef struct {
    char magic[8];
    fmi2CallbackFunctions cb;
    char name[128];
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
} Instance;

static void logf_(Instance *m, fmi2Status st, const char *cat, const char *fn, const char *fmt, ...) {
    char text[768], msg[1024];
    size_t i;
    va_list ap;
    if (!m->cb.logger) return;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    snprintf(msg, sizeof msg, "fmi2%s: %s", fn, text);
    for (i = 0; msg[i]; i++)
        if (msg[i] == '%') msg[i] = '#';
    m->cb.logger(m->cb.componentEnvironment, m->name, st, cat, msg);
}

#define FAIL(...) (logf_(m, fmi2Error, "logStatusError", FN, __VA_ARGS__), m->mode = M_ERROR, fmi2Error)
#define GET(fn)                                                                                \
    Instance *m = (Instance *)c;                                                               \
    static const char *FN = fn;                                                                \
    if (!m || memcmp(m->magic, MAGIC, sizeof MAGIC) != 0) return fmi2Error;                    \
    (void)FN;
#define REQUIRE(mask)                                                                          \
    if (!((mask) & (1u << m->mode))) return FAIL("not allowed in this state (mode %d)", m->mode);
#define B(x) (1u << (x))

static double rel(const Instance *m) { return m->time - m->t0; }
static double tol(const Instance *m) { return 1e-9 * ME_H + 8.0 * DBL_EPSILON * fabs(m->time); }
static int pending(const Instance *m) {
    return ME_HAS_EVENTS && m->t0 + (double)m->k_next * ME_H <= m->time + tol(m);
}

static void clear_args(Instance *m) {
    int i;
    for (i = 0; i < ME_SZ_ARG; i++) m->arg[i] = NULL;
    for (i = 0; i < ME_SZ_RES; i++) m->res[i] = NULL;
}

static int finite_or_fail(Instance *m, const char *FN, const double *v, int n, int first_vr, const char *what) {
    int i;
    for (i = 0; i < n; i++) {
        if (!isfinite(v[i])) {
            FAIL("%s '%s' is %s at t = %.17g", what, ME_NAMES[first_vr + i], isnan(v[i]) ? "NaN" : "infinite",
                 m->time);
            return 0;
        }
    }
    return 1;
}

static int eval_outputs(Instance *m, const char *FN) {
    double t = rel(m), k = (double)m->k_next;
    if (m->y_valid) return 1;
    clear_args(m);
    m->arg[1] = m->S;
    m->arg[2] = m->u;
    m->res[0] = m->y;
    if (pending(m)) {
        m->arg[0] = &k;
        if (me_pending(m->arg, m->res, m->iw, m->w, 0) != 0) return FAIL("evaluating the outputs failed"), 0;
    } else {
        m->arg[0] = &t;
        if (me_out(m->arg, m->res, m->iw, m->w, 0) != 0) return FAIL("evaluating the outputs failed"), 0;
    }
    if (!finite_or_fail(m, FN, m->y, ME_NY, Y0, "output")) return 0;
    m->y_valid = 1;
    return 1;
}

static int eval_derivatives(Instance *m, const char *FN) {
    double t = rel(m);
    if (m->xdot_valid) return 1;
    clear_args(m);
    m->arg[0] = &t;
    m->arg[1] = m->S;
    m->arg[2] = m->u;
    m->res[0] = m->xdot;
    if (me_deriv(m->arg, m->res, m->iw, m->w, 0) != 0) return FAIL("evaluating the derivatives failed"), 0;
    if (!finite_or_fail(m, FN, m->xdot, ME_NX, DX0, "derivative")) return 0;
    m->xdot_valid = 1;
    return 1;
}

static void reset(Instance *m) {
    int i;
    for (i = 0; i < ME_NU; i++) m->u[i] = ME_START[U0 + i];
    for (i = 0; i < ME_NS; i++) m->S[i] = ME_START[S0 + i];
    m->t0 = m->time = 0.0;
    m->k_next = 0;
    m->mode = M_INST;
    m->y_valid = m->xdot_valid = 0;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String cats[]) {
    size_t i;
    GET("SetDebugLogging");
    for (i = 0; i < n; i++)
        if (!cats[i] || (strcmp(cats[i], "logStatusError") != 0 && strcmp(cats[i], "logCalls") != 0))
            return FAIL("unknown log category '%s'", cats[i] ? cats[i] : "(null)");
    m->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String guid, fmi2String loc,
                              const fmi2CallbackFunctions *f, fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *m;
    const char *name = instanceName ? instanceName : "";
    (void)loc;
    (void)visible;
    if (!f || !f->allocateMemory || !f->freeMemory) return NULL;
#define EARLY(msg) do { if (f->logger) f->logger(f->componentEnvironment, name, fmi2Error, "logStatusError", msg); return NULL; } while (0)
    if (!instanceName || !instanceName[0]) EARLY("fmi2Instantiate: instanceName must be a non-empty string");
    if (fmuType != fmi2ModelExchange) EARLY("fmi2Instantiate: this FMU supports fmi2ModelExchange only (fmuType != 0)");
    if (!guid || strcmp(guid, ME_GUID) != 0)
        EARLY("fmi2Instantiate: GUID mismatch: the modelDescription.xml does not belong to this binary");
    m = (Instance *)f->allocateMemory(1, sizeof(Instance));
    if (!m) EARLY("fmi2Instantiate: out of memory");
#undef EARLY
    memset(m, 0, sizeof *m);
    memcpy(m->magic, MAGIC, sizeof MAGIC);
    m->cb = *f;
    strncpy(m->name, name, sizeof m->name - 1);
    m->logging_on = loggingOn ? 1 : 0;
    reset(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *m = (Instance *)c;
    fmi2CallbackFreeMemory fr;
    if (!m || memcmp(m->magic, MAGIC, sizeof MAGIC) != 0) return;
    fr = m->cb.freeMemory;
    memset(m->magic, 0, sizeof m->magic);
    fr(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tolerance, fmi2Real start,
                               fmi2Boolean stopDef, fmi2Real stop) {
    GET("SetupExperiment");
    (void)tolDef; (void)tolerance; (void)stopDef; (void)stop;
    REQUIRE(B(M_INST));
    if (!isfinite(start)) return FAIL("startTime = %g is not finite", start);
    m->t0 = m->time = start;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GET("EnterInitializationMode");
    REQUIRE(B(M_INST));
    m->mode = M_INIT;
    m->y_valid = m->xdot_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    GET("ExitInitializationMode");
    REQUIRE(B(M_INIT));
    m->mode = M_EVENT;
    m->y_valid = m->xdot_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GET("Terminate");
    REQUIRE(B(M_EVENT) | B(M_CONT));
    m->mode = M_TERM;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    GET("Reset");
    reset(m);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    size_t i;
    GET("GetReal");
    if (n == 0) return fmi2OK;
    REQUIRE(B(M_INIT) | B(M_EVENT) | B(M_CONT) | B(M_TERM));
    if (!vr || !v) return FAIL("NULL argument");
    for (i = 0; i < n; i++) {
        fmi2ValueReference r = vr[i];
        if (r >= (fmi2ValueReference)NVR) return FAIL("unknown value reference %u", (unsigned)r);
        if (r < U0) {
            if (!eval_outputs(m, FN)) return fmi2Error;
            v[i] = m->y[r - Y0];
        } else if (r < S0) {
            v[i] = m->u[r - U0];
        } else if (r < DX0) {
            v[i] = m->S[r - S0];
        } else {
            if (!eval_derivatives(m, FN)) return fmi2Error;
            v[i] = m->xdot[r - DX0];
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    size_t i;
    GET("SetReal");
    if (n == 0) return fmi2OK;
    REQUIRE(B(M_INST) | B(M_INIT) | B(M_EVENT) | B(M_CONT));
    if (!vr || !v) return FAIL("NULL argument");
    for (i = 0; i < n; i++) {
        fmi2ValueReference r = vr[i];
        if (r >= (fmi2ValueReference)NVR) return FAIL("unknown value reference %u", (unsigned)r);
        if (r >= U0 && r < S0) {
            m->u[r - U0] = v[i];
        } else if (r >= S0 && r < DX0 && (m->mode == M_INST || m->mode == M_INIT)) {
            m->S[r - S0] = v[i];
        } else {
            return FAIL("'%s' cannot be set %s", ME_NAMES[r],
                        r >= S0 && r < DX0 ? "after initialisation (use fmi2SetContinuousStates)" : "(not an input)");
        }
    }
    m->y_valid = m->xdot_valid = 0;
    return fmi2OK;
}

#define NOVARS(NAME, T, CONST)                                                                 \
    fmi2Status fmi2##NAME(fmi2Component c, const fmi2ValueReference vr[], size_t n, CONST T v[]) { \
        GET(#NAME);                                                                            \
        (void)vr; (void)v;                                                                     \
        if (n == 0) return fmi2OK;                                                             \
        return FAIL("this FMU has no variables of this type");                                 \
    }
NOVARS(GetInteger, fmi2Integer, )
NOVARS(GetBoolean, fmi2Boolean, )
NOVARS(GetString, fmi2String, )
NOVARS(SetInteger, fmi2Integer, const)
NOVARS(SetBoolean, fmi2Boolean, const)
NOVARS(SetString, fmi2String, const)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) {
    GET("GetFMUstate");
    (void)s;
    return FAIL("not provided (canGetAndSetFMUstate=\"false\")");
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) {
    GET("SetFMUstate");
    (void)s;
    return FAIL("not provided (canGetAndSetFMUstate=\"false\")");
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) {
    GET("FreeFMUstate");
    (void)s;
    return FAIL("not provided (canGetAndSetFMUstate=\"false\")");
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size) {
    GET("SerializedFMUstateSize");
    (void)s; (void)size;
    return FAIL("not provided (canSerializeFMUstate=\"false\")");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t size) {
    GET("SerializeFMUstate");
    (void)s; (void)b; (void)size;
    return FAIL("not provided (canSerializeFMUstate=\"false\")");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t size, fmi2FMUstate *s) {
    GET("DeSerializeFMUstate");
    (void)s; (void)b; (void)size;
    return FAIL("not provided (canSerializeFMUstate=\"false\")");
}

/* Directional derivative d(unknowns) = J * d(knowns), knowns: continuous states and inputs,
 * unknowns: derivatives and outputs (as in continuous-time mode: discrete outputs held). */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    double dx[A1(ME_NX)], du[A1(ME_NU)], dxdot[A1(ME_NX)], dy[A1(ME_NY)], t;
    size_t i;
    GET("GetDirectionalDerivative");
    REQUIRE(B(M_INIT) | B(M_EVENT) | B(M_CONT) | B(M_TERM));
    if ((nKnown && (!vKnown || !dvKnown)) || (nUnknown && (!vUnknown || !dvUnknown))) return FAIL("NULL argument");
    memset(dx, 0, sizeof dx);
    memset(du, 0, sizeof du);
    for (i = 0; i < nKnown; i++) {
        fmi2ValueReference r = vKnown[i];
        if (r >= U0 && r < S0) du[r - U0] += dvKnown[i];
        else if (r >= S0 && r < S0 + ME_NX) dx[r - S0] += dvKnown[i];
        else return FAIL("known value reference %u is neither an input nor a continuous state", (unsigned)r);
    }
    t = rel(m);
    clear_args(m);
    m->arg[0] = &t;
    m->arg[1] = m->S;
    m->arg[2] = m->u;
    m->arg[3] = dx;
    m->arg[4] = du;
    m->res[0] = dxdot;
    m->res[1] = dy;
    if (me_fwd(m->arg, m->res, m->iw, m->w, 0) != 0) return FAIL("evaluating the directional derivative failed");
    for (i = 0; i < nUnknown; i++) {
        fmi2ValueReference r = vUnknown[i];
        if (r < U0) dvUnknown[i] = dy[r - Y0];
        else if (r >= DX0 && r < (fmi2ValueReference)NVR) dvUnknown[i] = dxdot[r - DX0];
        else return FAIL("unknown value reference %u is neither an output nor a derivative", (unsigned)r);
    }
    return fmi2OK;
}

/* ---- model exchange -------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    GET("EnterEventMode");
    REQUIRE(B(M_EVENT) | B(M_CONT));
    m->mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    GET("NewDiscreteStates");
    REQUIRE(B(M_EVENT));
    if (!info) return FAIL("NULL argument");
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    if (pending(m)) {
        double k = (double)m->k_next, D[A1(ME_NS - ME_NX)];
        int i;
        clear_args(m);
        m->arg[0] = &k;
        m->arg[1] = m->S;
        m->arg[2] = m->u;
        m->res[0] = D;
        if (me_event(m->arg, m->res, m->iw, m->w, 0) != 0) return FAIL("the event at t = %.17g failed", m->time);
        if (!finite_or_fail(m, FN, D, ME_NS - ME_NX, S0 + ME_NX, "discrete state")) return fmi2Error;
        for (i = 0; i < ME_NS - ME_NX; i++) m->S[ME_NX + i] = D[i];
        m->k_next++;
        m->y_valid = m->xdot_valid = 0;
        if (m->logging_on)
            logf_(m, fmi2OK, "logCalls", FN, "sample event %lld at t = %.17g", m->k_next - 1, m->time);
    }
    info->nextEventTimeDefined = ME_HAS_EVENTS ? fmi2True : fmi2False;
    info->nextEventTime = m->t0 + (double)m->k_next * ME_H;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    GET("EnterContinuousTimeMode");
    REQUIRE(B(M_EVENT));
    m->mode = M_CONT;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSetPrior, fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation) {
    GET("CompletedIntegratorStep");
    (void)noSetPrior;
    REQUIRE(B(M_CONT));
    if (enterEventMode) *enterEventMode = fmi2False;
    if (terminateSimulation) *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    GET("SetTime");
    REQUIRE(B(M_EVENT) | B(M_CONT));
    if (!isfinite(time)) return FAIL("time = %g is not finite", time);
    m->time = time;
    m->y_valid = m->xdot_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    GET("SetContinuousStates");
    REQUIRE(B(M_CONT) | B(M_EVENT));
    if (nx != (size_t)ME_NX) return FAIL("nx = %zu, the model has %d continuous states", nx, ME_NX);
    if (nx) memcpy(m->S, x, nx * sizeof(double));
    m->y_valid = m->xdot_valid = 0;
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    GET("GetContinuousStates");
    REQUIRE(B(M_INIT) | B(M_EVENT) | B(M_CONT) | B(M_TERM));
    if (nx != (size_t)ME_NX) return FAIL("nx = %zu, the model has %d continuous states", nx, ME_NX);
    if (nx) memcpy(x, m->S, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    GET("GetDerivatives");
    REQUIRE(B(M_INIT) | B(M_EVENT) | B(M_CONT) | B(M_TERM));
    if (nx != (size_t)ME_NX) return FAIL("nx = %zu, the model has %d continuous states", nx, ME_NX);
    if (!eval_derivatives(m, FN)) return fmi2Error;
    if (nx) memcpy(dx, m->xdot, nx * sizeof(double));
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t n) {
    GET("GetEventIndicators");
    (void)z;
    if (n != 0) return FAIL("this FMU has no event indicators (n = %zu)", n);
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real nominal[], size_t nx) {
    size_t i;
    GET("GetNominalsOfContinuousStates");
    if (nx != (size_t)ME_NX) return FAIL("nx = %zu, the model has %d continuous states", nx, ME_NX);
    for (i = 0; i < nx; i++) nominal[i] = 1.0;
    return fmi2OK;
}

/* ---- co-simulation functions: this is a model-exchange FMU ------------------------------ */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    GET("SetRealInputDerivatives");
    (void)vr; (void)n; (void)order; (void)value;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                        const fmi2Integer order[], fmi2Real value[]) {
    GET("GetRealOutputDerivatives");
    (void)vr; (void)n; (void)order; (void)value;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSet) {
    GET("DoStep");
    (void)t; (void)h; (void)noSet;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}
fmi2Status fmi2CancelStep(fmi2Component c) {
    GET("CancelStep");
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v) {
    GET("GetStatus");
    (void)s; (void)v;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v) {
    GET("GetRealStatus");
    (void)s; (void)v;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    GET("GetIntegerStatus");
    (void)s; (void)v;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    GET("GetBooleanStatus");
    (void)s; (void)v;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    GET("GetStringStatus");
    (void)s; (void)v;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}
