/* FMI 3.0 model-exchange interface of a coordsim diagram (or block) FMU, over the core
 * me_core.h (see there for the model functions and the semantics).
 *
 * Value reference 0 is the independent variable "time"; value references 1..ME3_NVARS are the
 * (array) variables, mapped onto core elements by the generated tables ME3_FIRST/ME3_COUNT.
 * fmi3GetDirectionalDerivative: exact forward derivatives (CasADi AD) of outputs and
 * derivatives with respect to inputs and continuous states. Not provided: co-simulation,
 * scheduled execution, FMU state, clocks, adjoint derivatives.
 */
#include <stdlib.h>

#include "fmi3Functions.h"
#include "me_core.h"

typedef struct {
    me_instance core; /* first member */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logMessage;
} Instance;

static void log_fmi3(void *env, int status, const char *category, const char *message) {
    Instance *inst = (Instance *)env;
    if (inst->logMessage) inst->logMessage(inst->env, (fmi3Status)status, category, message);
}

#define GET(fn)                                                                                \
    Instance *inst = (Instance *)instance;                                                     \
    me_instance *m = (me_instance *)instance;                                                  \
    static const char *FN = fn;                                                                \
    if (!me_valid(m)) return fmi3Error;                                                        \
    (void)FN; (void)inst;
#define FAIL(...) ((fmi3Status)me_fail(m, FN, __VA_ARGS__))
#define REQUIRE(mask) if (me_require(m, FN, (mask))) return fmi3Error;
#define ANY_BUT_INST (B(M_INIT) | B(M_EVENT) | B(M_CONT) | B(M_TERM))

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    size_t i;
    GET("SetDebugLogging");
    for (i = 0; i < nCategories; i++)
        if (!categories[i] ||
            (strcmp(categories[i], "logStatusError") != 0 && strcmp(categories[i], "logCalls") != 0))
            return FAIL("unknown log category '%s'", categories[i] ? categories[i] : "(null)");
    m->logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

static void early_log(fmi3LogMessageCallback logMessage, fmi3InstanceEnvironment env, const char *msg) {
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", msg);
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    Instance *inst;
    (void)resourcePath; (void)visible;
    if (!instanceName || !instanceName[0]) {
        early_log(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange: instanceName must be a non-empty string");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, ME_GUID) != 0) {
        early_log(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange: instantiationToken mismatch: "
                                                   "the modelDescription.xml does not belong to this binary");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) {
        early_log(logMessage, instanceEnvironment, "fmi3InstantiateModelExchange: out of memory");
        return NULL;
    }
    inst->env = instanceEnvironment;
    inst->logMessage = logMessage;
    me_init(&inst->core, inst, log_fmi3, loggingOn ? 1 : 0, "fmi3");
    return inst;
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                         fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)eventModeUsed; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables; (void)intermediateUpdate;
    early_log(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: this FMU supports model exchange only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    early_log(logMessage, instanceEnvironment, "fmi3InstantiateScheduledExecution: this FMU supports model exchange only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (!me_valid((me_instance *)inst)) return;
    memset(inst->core.magic, 0, sizeof inst->core.magic);
    free(inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined, fmi3Float64 tolerance,
                                       fmi3Float64 startTime, fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    GET("EnterInitializationMode");
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    REQUIRE(B(M_INST));
    if (!isfinite(startTime)) return FAIL("startTime = %g is not finite", startTime);
    m->t0 = m->time = startTime;
    m->mode = M_INIT;
    m->y_valid = m->xdot_valid = 0;
    return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    GET("ExitInitializationMode");
    REQUIRE(B(M_INIT));
    m->mode = M_EVENT;
    m->y_valid = m->xdot_valid = 0;
    return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    GET("EnterEventMode");
    REQUIRE(B(M_EVENT) | B(M_CONT));
    m->mode = M_EVENT;
    return fmi3OK;
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    GET("Terminate");
    REQUIRE(B(M_EVENT) | B(M_CONT));
    m->mode = M_TERM;
    return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    GET("Reset");
    me_reset(m);
    return fmi3OK;
}

/* element indices of value references; returns the count or -1 after a logged error */
static long expand(me_instance *m, const char *FN, const fmi3ValueReference vrs[], size_t n, size_t out[], size_t cap) {
    size_t i, j, k = 0;
    for (i = 0; i < n; i++) {
        fmi3ValueReference vr = vrs[i];
        if (vr == 0 || vr > ME3_NVARS) {
            me_fail(m, FN, "value reference %u is not a variable of this model%s", (unsigned)vr,
                    vr == 0 ? " (time)" : "");
            return -1;
        }
        for (j = 0; j < ME3_COUNT[vr - 1]; j++) {
            if (k >= cap) {
                me_fail(m, FN, "too many values");
                return -1;
            }
            out[k++] = ME3_FIRST[vr - 1] + j;
        }
    }
    return (long)k;
}

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    size_t i, k = 0;
    GET("GetFloat64");
    if (nValueReferences == 0) return fmi3OK;
    REQUIRE(ANY_BUT_INST);
    if (!valueReferences || !values) return FAIL("NULL argument");
    for (i = 0; i < nValueReferences; i++) {
        fmi3ValueReference vr = valueReferences[i];
        size_t j;
        if (vr == 0) {
            if (k + 1 > nValues) return FAIL("nValues = %zu is too small", nValues);
            values[k++] = m->time;
            continue;
        }
        if (vr > ME3_NVARS) return FAIL("unknown value reference %u", (unsigned)vr);
        if (k + ME3_COUNT[vr - 1] > nValues) return FAIL("nValues = %zu is too small for the variables", nValues);
        for (j = 0; j < ME3_COUNT[vr - 1]; j++)
            if (me_get(m, FN, ME3_FIRST[vr - 1] + j, &values[k++])) return fmi3Error;
    }
    if (k != nValues) return FAIL("nValues = %zu, but the variables have %zu values", nValues, k);
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    size_t i, k = 0;
    GET("SetFloat64");
    if (nValueReferences == 0) return fmi3OK;
    REQUIRE(B(M_INST) | B(M_INIT) | B(M_EVENT) | B(M_CONT));
    if (!valueReferences || !values) return FAIL("NULL argument");
    for (i = 0; i < nValueReferences; i++) {
        fmi3ValueReference vr = valueReferences[i];
        size_t j;
        if (vr == 0) return FAIL("the independent variable 'time' cannot be set (use fmi3SetTime)");
        if (vr > ME3_NVARS) return FAIL("unknown value reference %u", (unsigned)vr);
        if (k + ME3_COUNT[vr - 1] > nValues) return FAIL("nValues = %zu is too small for the variables", nValues);
        for (j = 0; j < ME3_COUNT[vr - 1]; j++)
            if (me_set(m, FN, ME3_FIRST[vr - 1] + j, values[k++])) return fmi3Error;
    }
    if (k != nValues) return FAIL("nValues = %zu, but the variables have %zu values", nValues, k);
    return fmi3OK;
}

/* types this FMU has no variables of */
#define NO_VARS_GET(NAME, TYPE)                                                                \
    fmi3Status fmi3Get##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                             size_t nValueReferences, TYPE values[], size_t nValues) {         \
        GET("Get" #NAME);                                                                      \
        (void)values; (void)nValues;                                                           \
        if (nValueReferences == 0) return fmi3OK;                                              \
        return FAIL("this FMU has no " #NAME " variables (value reference %u)",                \
                    valueReferences ? (unsigned)valueReferences[0] : 0u);                      \
    }
#define NO_VARS_SET(NAME, TYPE)                                                                \
    fmi3Status fmi3Set##NAME(fmi3Instance instance, const fmi3ValueReference valueReferences[], \
                             size_t nValueReferences, const TYPE values[], size_t nValues) {   \
        GET("Set" #NAME);                                                                      \
        (void)values; (void)nValues;                                                           \
        if (nValueReferences == 0) return fmi3OK;                                              \
        return FAIL("this FMU has no " #NAME " variables (value reference %u)",                \
                    valueReferences ? (unsigned)valueReferences[0] : 0u);                      \
    }
#define NO_VARS(NAME, TYPE) NO_VARS_GET(NAME, TYPE) NO_VARS_SET(NAME, TYPE)

NO_VARS(Float32, fmi3Float32)
NO_VARS(Int8, fmi3Int8)
NO_VARS(UInt8, fmi3UInt8)
NO_VARS(Int16, fmi3Int16)
NO_VARS(UInt16, fmi3UInt16)
NO_VARS(Int32, fmi3Int32)
NO_VARS(UInt32, fmi3UInt32)
NO_VARS(Int64, fmi3Int64)
NO_VARS(UInt64, fmi3UInt64)
NO_VARS(Boolean, fmi3Boolean)
NO_VARS(String, fmi3String)

fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, size_t valueSizes[], fmi3Binary values[], size_t nValues) {
    GET("GetBinary");
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    if (nValueReferences == 0) return fmi3OK;
    return FAIL("this FMU has no Binary variables");
}

fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                         size_t nValueReferences, const size_t valueSizes[], const fmi3Binary values[],
                         size_t nValues) {
    GET("SetBinary");
    (void)valueReferences; (void)valueSizes; (void)values; (void)nValues;
    if (nValueReferences == 0) return fmi3OK;
    return FAIL("this FMU has no Binary variables");
}

fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, fmi3Clock values[]) {
    GET("GetClock");
    (void)valueReferences; (void)values;
    if (nValueReferences == 0) return fmi3OK;
    return FAIL("this FMU has no clocks");
}

fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                        size_t nValueReferences, const fmi3Clock values[]) {
    GET("SetClock");
    (void)valueReferences; (void)values;
    if (nValueReferences == 0) return fmi3OK;
    return FAIL("this FMU has no clocks");
}

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
    GET("GetNumberOfVariableDependencies");
    (void)valueReference; (void)nDependencies;
    return FAIL("not provided: read ModelStructure in modelDescription.xml");
}

fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
    GET("GetVariableDependencies");
    (void)dependent; (void)elementIndicesOfDependent; (void)independents;
    (void)elementIndicesOfIndependents; (void)dependencyKinds; (void)nDependencies;
    return FAIL("not provided: read ModelStructure in modelDescription.xml");
}

/* ---- FMU state: not provided ------------------------------------------------------------ */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *s) {
    GET("GetFMUState");
    (void)s;
    return FAIL("not provided (canGetAndSetFMUState=\"false\")");
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState s) {
    GET("SetFMUState");
    (void)s;
    return FAIL("not provided (canGetAndSetFMUState=\"false\")");
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *s) {
    GET("FreeFMUState");
    (void)s;
    return FAIL("not provided (canGetAndSetFMUState=\"false\")");
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState s, size_t *size) {
    GET("SerializedFMUStateSize");
    (void)s; (void)size;
    return FAIL("not provided (canSerializeFMUState=\"false\")");
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState s, fmi3Byte b[], size_t size) {
    GET("SerializeFMUState");
    (void)s; (void)b; (void)size;
    return FAIL("not provided (canSerializeFMUState=\"false\")");
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte b[], size_t size, fmi3FMUState *s) {
    GET("DeserializeFMUState");
    (void)s; (void)b; (void)size;
    return FAIL("not provided (canSerializeFMUState=\"false\")");
}

/* ---- derivatives -------------------------------------------------------------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    size_t ke[A1(ME_NEL)], ue[A1(ME_NEL)];
    long nk, nu;
    GET("GetDirectionalDerivative");
    REQUIRE(ANY_BUT_INST);
    if ((nKnowns && (!knowns || !seed)) || (nUnknowns && (!unknowns || !sensitivity))) return FAIL("NULL argument");
    nk = expand(m, FN, knowns, nKnowns, ke, ME_NEL);
    nu = expand(m, FN, unknowns, nUnknowns, ue, ME_NEL);
    if (nk < 0 || nu < 0) return fmi3Error;
    if ((size_t)nk != nSeed) return FAIL("nSeed = %zu, but the knowns have %ld values", nSeed, nk);
    if ((size_t)nu != nSensitivity) return FAIL("nSensitivity = %zu, but the unknowns have %ld values", nSensitivity, nu);
    return me_directional(m, FN, ke, seed, (size_t)nk, ue, sensitivity, (size_t)nu) ? fmi3Error : fmi3OK;
}

fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity) {
    GET("GetAdjointDerivative");
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return FAIL("not provided (providesAdjointDerivatives=\"false\")");
}

#define UNSUPPORTED0(NAME, WHY)                                                                 \
    fmi3Status fmi3##NAME(fmi3Instance instance) {                                              \
        GET(#NAME);                                                                             \
        return FAIL(WHY);                                                                       \
    }

#define UNSUPPORTED0(NAME, WHY)                                                                 \
    fmi3Status fmi3##NAME(fmi3Instance instance) {                                              \
        GET(#NAME);                                                                             \
        return FAIL(WHY);                                                                       \
    }

UNSUPPORTED0(EnterConfigurationMode, "this FMU has no structural parameters")
UNSUPPORTED0(ExitConfigurationMode, "this FMU has no structural parameters")
UNSUPPORTED0(EnterStepMode, "this is a model-exchange FMU")

fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance) {
    GET("EvaluateDiscreteStates");
    return FAIL("not provided: discrete states change at the sample events only");
}

fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, fmi3Float64 intervals[],
                                  fmi3IntervalQualifier qualifiers[]) {
    GET("GetIntervalDecimal");
    (void)valueReferences; (void)nValueReferences; (void)intervals; (void)qualifiers;
    return FAIL("this FMU has no clocks");
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
    GET("GetIntervalFraction");
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions; (void)qualifiers;
    return FAIL("this FMU has no clocks");
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, fmi3Float64 shifts[]) {
    GET("GetShiftDecimal");
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return FAIL("this FMU has no clocks");
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
    GET("GetShiftFraction");
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return FAIL("this FMU has no clocks");
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                  size_t nValueReferences, const fmi3Float64 intervals[]) {
    GET("SetIntervalDecimal");
    (void)valueReferences; (void)nValueReferences; (void)intervals;
    return FAIL("this FMU has no clocks");
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                   size_t nValueReferences, const fmi3UInt64 counters[],
                                   const fmi3UInt64 resolutions[]) {
    GET("SetIntervalFraction");
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return FAIL("this FMU has no clocks");
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                               size_t nValueReferences, const fmi3Float64 shifts[]) {
    GET("SetShiftDecimal");
    (void)valueReferences; (void)nValueReferences; (void)shifts;
    return FAIL("this FMU has no clocks");
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                size_t nValueReferences, const fmi3UInt64 counters[],
                                const fmi3UInt64 resolutions[]) {
    GET("SetShiftFraction");
    (void)valueReferences; (void)nValueReferences; (void)counters; (void)resolutions;
    return FAIL("this FMU has no clocks");
}

/* ---- model exchange ------------------------------------------------------------------------ */

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation, fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged, fmi3Boolean *nextEventTimeDefined,
                                    fmi3Float64 *nextEventTime) {
    int defined;
    double next;
    GET("UpdateDiscreteStates");
    REQUIRE(B(M_EVENT));
    if (me_update(m, FN, &defined, &next)) return fmi3Error;
    if (discreteStatesNeedUpdate) *discreteStatesNeedUpdate = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (nominalsOfContinuousStatesChanged) *nominalsOfContinuousStatesChanged = fmi3False;
    if (valuesOfContinuousStatesChanged) *valuesOfContinuousStatesChanged = fmi3False;
    if (nextEventTimeDefined) *nextEventTimeDefined = defined ? fmi3True : fmi3False;
    if (nextEventTime) *nextEventTime = next;
    return fmi3OK;
}

fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance) {
    GET("EnterContinuousTimeMode");
    REQUIRE(B(M_EVENT));
    m->mode = M_CONT;
    return fmi3OK;
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    GET("CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    REQUIRE(B(M_CONT));
    if (enterEventMode) *enterEventMode = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    return fmi3OK;
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    GET("SetTime");
    REQUIRE(B(M_EVENT) | B(M_CONT));
    if (!isfinite(time)) return FAIL("time = %g is not finite", time);
    m->time = time;
    m->y_valid = m->xdot_valid = 0;
    return fmi3OK;
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 x[], size_t nx) {
    GET("SetContinuousStates");
    REQUIRE(B(M_CONT) | B(M_EVENT));
    if (nx != (size_t)ME_NX) return FAIL("nContinuousStates = %zu, the model has %d", nx, ME_NX);
    if (nx) memcpy(m->S, x, nx * sizeof(double));
    m->y_valid = m->xdot_valid = 0;
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 x[], size_t nx) {
    GET("GetContinuousStates");
    REQUIRE(ANY_BUT_INST);
    if (nx != (size_t)ME_NX) return FAIL("nContinuousStates = %zu, the model has %d", nx, ME_NX);
    if (nx) memcpy(x, m->S, nx * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 dx[], size_t nx) {
    GET("GetContinuousStateDerivatives");
    REQUIRE(ANY_BUT_INST);
    if (nx != (size_t)ME_NX) return FAIL("nContinuousStates = %zu, the model has %d", nx, ME_NX);
    if (me_derivatives(m, FN)) return fmi3Error;
    if (nx) memcpy(dx, m->xdot, nx * sizeof(double));
    return fmi3OK;
}

fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 z[], size_t n) {
    GET("GetEventIndicators");
    (void)z;
    if (n != 0) return FAIL("this FMU has no event indicators (n = %zu)", n);
    return fmi3OK;
}

fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[], size_t nx) {
    size_t i;
    GET("GetNominalsOfContinuousStates");
    if (nx != (size_t)ME_NX) return FAIL("nContinuousStates = %zu, the model has %d", nx, ME_NX);
    for (i = 0; i < nx; i++) nominals[i] = 1.0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *n) {
    GET("GetNumberOfEventIndicators");
    if (!n) return FAIL("NULL argument");
    *n = 0;
    return fmi3OK;
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *n) {
    GET("GetNumberOfContinuousStates");
    if (!n) return FAIL("NULL argument");
    *n = ME_NX;
    return fmi3OK;
}

/* ---- co-simulation and scheduled execution: not this FMU ---------------------------------- */

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    GET("GetOutputDerivatives");
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    GET("DoStep");
    (void)currentCommunicationPoint; (void)communicationStepSize; (void)noSetFMUStatePriorToCurrentPoint;
    (void)eventHandlingNeeded; (void)terminateSimulation; (void)earlyReturn; (void)lastSuccessfulTime;
    return FAIL("co-simulation is not supported by this model-exchange FMU");
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    GET("ActivateModelPartition");
    (void)clockReference; (void)activationTime;
    return FAIL("scheduled execution is not supported");
}
