/* FMI 2.0 model-exchange interface of a coordsim diagram (or block) FMU, over the core
 * me_core.h (see there for the model functions and the semantics).
 * Not provided: FMU state get/set (canGetAndSetFMUstate="false"), co-simulation.
 */
#include "fmi2Functions.h"
#include "me_core.h"

typedef struct {
    me_instance core; /* first member */
    fmi2CallbackFunctions cb;
    char name[128];
} Instance;

static void log_fmi2(void *env, int status, const char *category, const char *message) {
    Instance *inst = (Instance *)env;
    if (inst->cb.logger)
        inst->cb.logger(inst->cb.componentEnvironment, inst->name, (fmi2Status)status, category, message);
}

#define GET(fn)                                                                                \
    Instance *I = (Instance *)c;                                                               \
    me_instance *m = (me_instance *)c;                                                         \
    static const char *FN = fn;                                                                \
    if (!me_valid(m)) return fmi2Error;                                                        \
    (void)FN; (void)I;
#define FAIL(...) ((fmi2Status)me_fail(m, FN, __VA_ARGS__))
#define REQUIRE(mask) if (me_require(m, FN, (mask))) return fmi2Error;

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
    Instance *inst;
    const char *name = instanceName ? instanceName : "";
    (void)loc;
    (void)visible;
    if (!f || !f->allocateMemory || !f->freeMemory) return NULL;
#define EARLY(msg) do { if (f->logger) f->logger(f->componentEnvironment, name, fmi2Error, "logStatusError", msg); return NULL; } while (0)
    if (!instanceName || !instanceName[0]) EARLY("fmi2Instantiate: instanceName must be a non-empty string");
    if (fmuType != fmi2ModelExchange) EARLY("fmi2Instantiate: this FMU supports fmi2ModelExchange only (fmuType != 0)");
    if (!guid || strcmp(guid, ME_GUID) != 0)
        EARLY("fmi2Instantiate: GUID mismatch: the modelDescription.xml does not belong to this binary");
    inst = (Instance *)f->allocateMemory(1, sizeof(Instance));
    if (!inst) EARLY("fmi2Instantiate: out of memory");
#undef EARLY
    inst->cb = *f;
    strncpy(inst->name, name, sizeof inst->name - 1);
    inst->name[sizeof inst->name - 1] = '\0';
    me_init(&inst->core, inst, log_fmi2, loggingOn ? 1 : 0, "fmi2");
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    fmi2CallbackFreeMemory fr;
    if (!me_valid((me_instance *)inst)) return;
    fr = inst->cb.freeMemory;
    memset(inst->core.magic, 0, sizeof inst->core.magic);
    fr(inst);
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
    me_reset(m);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    size_t i;
    GET("GetReal");
    if (n == 0) return fmi2OK;
    REQUIRE(B(M_INIT) | B(M_EVENT) | B(M_CONT) | B(M_TERM));
    if (!vr || !v) return FAIL("NULL argument");
    for (i = 0; i < n; i++)
        if (me_get(m, FN, vr[i], &v[i])) return fmi2Error;
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    size_t i;
    GET("SetReal");
    if (n == 0) return fmi2OK;
    REQUIRE(B(M_INST) | B(M_INIT) | B(M_EVENT) | B(M_CONT));
    if (!vr || !v) return FAIL("NULL argument");
    for (i = 0; i < n; i++)
        if (me_set(m, FN, vr[i], v[i])) return fmi2Error;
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

/* Directional derivative (see me_directional): value references are element indices. */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                        const fmi2ValueReference vKnown[], size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    size_t known[A1(ME_NEL)], unknown[A1(ME_NEL)], i;
    GET("GetDirectionalDerivative");
    REQUIRE(B(M_INIT) | B(M_EVENT) | B(M_CONT) | B(M_TERM));
    if ((nKnown && (!vKnown || !dvKnown)) || (nUnknown && (!vUnknown || !dvUnknown))) return FAIL("NULL argument");
    if (nKnown > (size_t)ME_NEL || nUnknown > (size_t)ME_NEL) return FAIL("too many value references");
    for (i = 0; i < nKnown; i++) known[i] = vKnown[i];
    for (i = 0; i < nUnknown; i++) unknown[i] = vUnknown[i];
    return me_directional(m, FN, known, dvKnown, nKnown, unknown, dvUnknown, nUnknown) ? fmi2Error : fmi2OK;
}

/* ---- model exchange -------------------------------------------------------------------- */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    GET("EnterEventMode");
    REQUIRE(B(M_EVENT) | B(M_CONT));
    m->mode = M_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    int defined;
    double next;
    GET("NewDiscreteStates");
    REQUIRE(B(M_EVENT));
    if (!info) return FAIL("NULL argument");
    if (me_update(m, FN, &defined, &next)) return fmi2Error;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = fmi2False;
    info->nextEventTimeDefined = defined ? fmi2True : fmi2False;
    info->nextEventTime = next;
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
    if (me_derivatives(m, FN)) return fmi2Error;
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
