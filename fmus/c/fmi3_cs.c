/* FMI 3.0 co-simulation interface of a coordsim FMU, over the generic core (csfmu_core.h).
 *
 * Value reference 0 is the independent variable "time"; value references 1..CS3_NVARS are
 * the (array) variables outputs | inputs | states | parameters, mapped to core elements by
 * the generated tables CS3_FIRST / CS3_COUNT. Implemented: co-simulation instantiation
 * (instantiation token checked), initialisation, Float64 get/set, doStep, terminate/reset/
 * free, FMU state functions. Model exchange, scheduled execution, event mode, clocks and
 * derivatives are present and return fmi3Error with a logged message.
 */
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "csfmu_core.h"

typedef struct {
    cs_instance core; /* first member */
    fmi3InstanceEnvironment env;
    fmi3LogMessageCallback logMessage;
} Instance;

static void log_fmi3(void *env, int status, const char *category, const char *message) {
    Instance *inst = (Instance *)env;
    if (inst->logMessage) inst->logMessage(inst->env, (fmi3Status)status, category, message);
}

#define GET(fn)                                                                                \
    Instance *inst = (Instance *)instance;                                                     \
    static const char *FN = fn;                                                                \
    if (!cs_valid((cs_instance *)inst)) return fmi3Error;                                      \
    (void)FN;

#define FAIL(...) ((fmi3Status)cs_fail(&inst->core, FN, __VA_ARGS__))

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
    size_t i;
    GET("SetDebugLogging");
    for (i = 0; i < nCategories; i++) {
        if (!categories[i] ||
            (strcmp(categories[i], "logStatusError") != 0 && strcmp(categories[i], "logCalls") != 0))
            return FAIL("unknown log category '%s'", categories[i] ? categories[i] : "(null)");
    }
    inst->core.logging_on = loggingOn ? 1 : 0;
    return fmi3OK;
}

static void early_log(fmi3LogMessageCallback logMessage, fmi3InstanceEnvironment env, const char *msg) {
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", msg);
}

fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                         fmi3String resourcePath, fmi3Boolean visible,
                                         fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
                                         fmi3Boolean earlyReturnAllowed,
                                         const fmi3ValueReference requiredIntermediateVariables[],
                                         size_t nRequiredIntermediateVariables,
                                         fmi3InstanceEnvironment instanceEnvironment,
                                         fmi3LogMessageCallback logMessage,
                                         fmi3IntermediateUpdateCallback intermediateUpdate) {
    Instance *inst;
    (void)resourcePath; (void)visible; (void)earlyReturnAllowed; (void)requiredIntermediateVariables;
    (void)intermediateUpdate;
    if (!instanceName || !instanceName[0]) {
        early_log(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: instanceName must be a non-empty string");
        return NULL;
    }
    if (!instantiationToken || strcmp(instantiationToken, CS_GUID) != 0) {
        early_log(logMessage, instanceEnvironment,
                  "fmi3InstantiateCoSimulation: instantiationToken mismatch: the modelDescription.xml "
                  "does not belong to this binary (expected " CS_GUID ")");
        return NULL;
    }
    if (eventModeUsed) {
        early_log(logMessage, instanceEnvironment,
                  "fmi3InstantiateCoSimulation: event mode is not supported (hasEventMode=\"false\")");
        return NULL;
    }
    if (nRequiredIntermediateVariables > 0) {
        early_log(logMessage, instanceEnvironment,
                  "fmi3InstantiateCoSimulation: intermediate variables are not provided");
        return NULL;
    }
    inst = (Instance *)calloc(1, sizeof(Instance));
    if (!inst) {
        early_log(logMessage, instanceEnvironment, "fmi3InstantiateCoSimulation: out of memory");
        return NULL;
    }
    inst->env = instanceEnvironment;
    inst->logMessage = logMessage;
    cs_init(&inst->core, inst, log_fmi3, loggingOn ? 1 : 0, "fmi3");
    return inst;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    early_log(logMessage, instanceEnvironment,
              "fmi3InstantiateModelExchange: this FMU supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                               fmi3String resourcePath, fmi3Boolean visible,
                                               fmi3Boolean loggingOn,
                                               fmi3InstanceEnvironment instanceEnvironment,
                                               fmi3LogMessageCallback logMessage,
                                               fmi3ClockUpdateCallback clockUpdate,
                                               fmi3LockPreemptionCallback lockPreemption,
                                               fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)instanceName; (void)instantiationToken; (void)resourcePath; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    early_log(logMessage, instanceEnvironment,
              "fmi3InstantiateScheduledExecution: this FMU supports co-simulation only");
    return NULL;
}

void fmi3FreeInstance(fmi3Instance instance) {
    Instance *inst = (Instance *)instance;
    if (!cs_valid((cs_instance *)inst)) return;
    cs_release(&inst->core);
    free(inst);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    GET("EnterInitializationMode");
    (void)toleranceDefined; (void)tolerance;
    if (cs_setup_experiment(&inst->core, FN, startTime, stopTimeDefined ? 1 : 0, stopTime) != CS_OK)
        return fmi3Error;
    return (fmi3Status)cs_enter_init(&inst->core, FN);
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    GET("ExitInitializationMode");
    return (fmi3Status)cs_exit_init(&inst->core, FN);
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance) {
    GET("EnterEventMode");
    return FAIL("not supported (hasEventMode=\"false\")");
}

fmi3Status fmi3Terminate(fmi3Instance instance) {
    GET("Terminate");
    return (fmi3Status)cs_terminate(&inst->core, FN);
}

fmi3Status fmi3Reset(fmi3Instance instance) {
    GET("Reset");
    cs_reset(&inst->core);
    return fmi3OK;
}

/* ---- Float64 values ---------------------------------------------------------------------- */

fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, fmi3Float64 values[], size_t nValues) {
    size_t i, k = 0;
    GET("GetFloat64");
    if (nValueReferences > 0 && (!valueReferences || !values)) return FAIL("NULL argument");
    for (i = 0; i < nValueReferences; i++) {
        fmi3ValueReference vr = valueReferences[i];
        size_t j, first, count;
        if (vr == 0) {
            if (k + 1 > nValues) return FAIL("nValues = %zu is too small", nValues);
            values[k++] = inst->core.d.time;
            continue;
        }
        if (vr > CS3_NVARS) return FAIL("unknown value reference %u", (unsigned)vr);
        first = CS3_FIRST[vr - 1];
        count = CS3_COUNT[vr - 1];
        if (k + count > nValues)
            return FAIL("nValues = %zu is too small for the requested variables", nValues);
        for (j = 0; j < count; j++) {
            size_t e = first + j;
            if (cs_get_elements(&inst->core, FN, &e, 1, &values[k + j]) != CS_OK) return fmi3Error;
        }
        k += count;
    }
    if (k != nValues) return FAIL("nValues = %zu, but the variables have %zu values", nValues, k);
    return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                          size_t nValueReferences, const fmi3Float64 values[], size_t nValues) {
    size_t i, k = 0;
    GET("SetFloat64");
    if (nValueReferences > 0 && (!valueReferences || !values)) return FAIL("NULL argument");
    for (i = 0; i < nValueReferences; i++) {
        fmi3ValueReference vr = valueReferences[i];
        size_t j, first, count;
        if (vr == 0) return FAIL("the independent variable 'time' cannot be set");
        if (vr > CS3_NVARS) return FAIL("unknown value reference %u", (unsigned)vr);
        first = CS3_FIRST[vr - 1];
        count = CS3_COUNT[vr - 1];
        if (k + count > nValues)
            return FAIL("nValues = %zu is too small for the given variables", nValues);
        for (j = 0; j < count; j++)
            if (cs_set_element(&inst->core, FN, first + j, values[k + j]) != CS_OK) return fmi3Error;
        k += count;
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

/* ---- FMU state ---------------------------------------------------------------------------- */

fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    cs_state *s;
    GET("GetFMUState");
    if (!FMUState) return FAIL("NULL argument");
    s = (cs_state *)*FMUState;
    if (s == NULL) {
        s = (cs_state *)calloc(1, sizeof(cs_state));
        if (!s) return FAIL("out of memory");
    } else if (cs_state_check(&inst->core, FN, s, sizeof(cs_state)) != CS_OK) {
        return fmi3Error;
    }
    cs_state_fill(&inst->core, s);
    *FMUState = s;
    return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState) {
    GET("SetFMUState");
    if (cs_state_check(&inst->core, FN, (const cs_state *)FMUState, sizeof(cs_state)) != CS_OK)
        return fmi3Error;
    cs_state_apply(&inst->core, (const cs_state *)FMUState);
    return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *FMUState) {
    GET("FreeFMUState");
    if (!FMUState || !*FMUState) return fmi3OK;
    if (cs_state_check(&inst->core, FN, (const cs_state *)*FMUState, sizeof(cs_state)) != CS_OK)
        return fmi3Error;
    memset(*FMUState, 0, sizeof(cs_state));
    free(*FMUState);
    *FMUState = NULL;
    return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t *size) {
    GET("SerializedFMUStateSize");
    if (!size) return FAIL("NULL argument");
    if (cs_state_check(&inst->core, FN, (const cs_state *)FMUState, sizeof(cs_state)) != CS_OK)
        return fmi3Error;
    *size = sizeof(cs_state);
    return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                 size_t size) {
    GET("SerializeFMUState");
    if (!serializedState) return FAIL("NULL argument");
    if (cs_state_check(&inst->core, FN, (const cs_state *)FMUState, sizeof(cs_state)) != CS_OK)
        return fmi3Error;
    if (size < sizeof(cs_state))
        return FAIL("buffer of %zu bytes is too small (need %zu)", size, sizeof(cs_state));
    memcpy(serializedState, FMUState, sizeof(cs_state));
    return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                   fmi3FMUState *FMUState) {
    cs_state tmp;
    cs_state *s;
    GET("DeserializeFMUState");
    if (!serializedState || !FMUState) return FAIL("NULL argument");
    if (size != sizeof(cs_state))
        return FAIL("serialized FMU state has %zu bytes, expected %zu", size, sizeof(cs_state));
    memcpy(&tmp, serializedState, sizeof tmp);
    if (cs_state_check(&inst->core, FN, &tmp, size) != CS_OK) return fmi3Error;
    s = (cs_state *)*FMUState;
    if (s == NULL) {
        s = (cs_state *)calloc(1, sizeof(cs_state));
        if (!s) return FAIL("out of memory");
    } else if (cs_state_check(&inst->core, FN, s, sizeof(cs_state)) != CS_OK) {
        return fmi3Error;
    }
    *s = tmp;
    *FMUState = s;
    return fmi3OK;
}

/* ---- derivatives, configuration, clocks, model exchange: not provided --------------------- */

fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
    GET("GetDirectionalDerivative");
    (void)unknowns; (void)nUnknowns; (void)knowns; (void)nKnowns; (void)seed; (void)nSeed;
    (void)sensitivity; (void)nSensitivity;
    return FAIL("not provided (providesDirectionalDerivatives=\"false\")");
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

UNSUPPORTED0(EnterConfigurationMode, "this FMU has no structural parameters")
UNSUPPORTED0(ExitConfigurationMode, "this FMU has no structural parameters")
UNSUPPORTED0(EvaluateDiscreteStates, "model exchange / event mode is not supported")
UNSUPPORTED0(EnterContinuousTimeMode, "model exchange is not supported")
UNSUPPORTED0(EnterStepMode, "event mode is not supported: the FMU enters step mode at the end of initialisation")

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

fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
    GET("UpdateDiscreteStates");
    (void)discreteStatesNeedUpdate; (void)terminateSimulation; (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged; (void)nextEventTimeDefined; (void)nextEventTime;
    return FAIL("event mode is not supported (hasEventMode=\"false\")");
}

fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
    GET("CompletedIntegratorStep");
    (void)noSetFMUStatePriorToCurrentPoint; (void)enterEventMode; (void)terminateSimulation;
    return FAIL("model exchange is not supported");
}

fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time) {
    GET("SetTime");
    (void)time;
    return FAIL("model exchange is not supported");
}

fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                   size_t nContinuousStates) {
    GET("SetContinuousStates");
    (void)continuousStates; (void)nContinuousStates;
    return FAIL("model exchange is not supported");
}

#define ME_ARRAY(NAME)                                                                          \
    fmi3Status fmi3##NAME(fmi3Instance instance, fmi3Float64 values[], size_t n) {              \
        GET(#NAME);                                                                             \
        (void)values; (void)n;                                                                  \
        return FAIL("model exchange is not supported");                                        \
    }
ME_ARRAY(GetContinuousStateDerivatives)
ME_ARRAY(GetEventIndicators)
ME_ARRAY(GetContinuousStates)
ME_ARRAY(GetNominalsOfContinuousStates)

fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t *nEventIndicators) {
    GET("GetNumberOfEventIndicators");
    (void)nEventIndicators;
    return FAIL("model exchange is not supported");
}

fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t *nContinuousStates) {
    GET("GetNumberOfContinuousStates");
    (void)nContinuousStates;
    return FAIL("model exchange is not supported");
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference valueReferences[],
                                    size_t nValueReferences, const fmi3Int32 orders[], fmi3Float64 values[],
                                    size_t nValues) {
    GET("GetOutputDerivatives");
    (void)valueReferences; (void)nValueReferences; (void)orders; (void)values; (void)nValues;
    return FAIL("not supported (maxOutputDerivativeOrder=\"0\")");
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    int status;
    GET("DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    status = cs_do_step(&inst->core, FN, currentCommunicationPoint, communicationStepSize);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = inst->core.d.time;
    return (fmi3Status)status;
}

fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
    GET("ActivateModelPartition");
    (void)clockReference; (void)activationTime;
    return FAIL("scheduled execution is not supported");
}
