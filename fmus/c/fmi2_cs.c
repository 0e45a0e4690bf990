/* FMI 2.0 co-simulation interface of a coordsim FMU, over the generic core (csfmu_core.h).
 *
 * Implemented: instantiation (GUID and fmuType checked), experiment setup, initialisation,
 * Real get/set, doStep (any communication step), terminate/reset/free, get/set/free and
 * (de)serialize FMU state, fmi2GetRealStatus(fmi2LastSuccessfulTime). The model has no
 * Integer/Boolean/String variables; every other function is present and returns fmi2Error
 * with a logged message.
 */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "csfmu_core.h"

typedef struct {
    cs_instance core; /* first member: a cs_instance* is also an Instance* */
    fmi2CallbackFunctions cb;
    char name[128];
} Instance;

static void log_fmi2(void *env, int status, const char *category, const char *message) {
    Instance *inst = (Instance *)env;
    if (inst->cb.logger)
        inst->cb.logger(inst->cb.componentEnvironment, inst->name, (fmi2Status)status, category, message);
}

/* Check the instance pointer; the FMI function name is used in messages. */
#define GET(fn)                                                                                \
    Instance *inst = (Instance *)c;                                                            \
    static const char *FN = fn;                                                                \
    if (!cs_valid((cs_instance *)inst)) return fmi2Error;                                      \
    (void)FN;

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    size_t i;
    GET("SetDebugLogging");
    for (i = 0; i < nCategories; i++) {
        if (!categories[i] ||
            (strcmp(categories[i], "logStatusError") != 0 && strcmp(categories[i], "logCalls") != 0))
            return (fmi2Status)cs_fail(&inst->core, FN, "unknown log category '%s'",
                                       categories[i] ? categories[i] : "(null)");
    }
    inst->core.logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    Instance *inst;
    const char *name = instanceName ? instanceName : "";
    (void)fmuResourceLocation;
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) {
        if (functions && functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fmi2Instantiate: allocateMemory and freeMemory callbacks are required");
        return NULL;
    }
    if (!instanceName || !instanceName[0]) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fmi2Instantiate: instanceName must be a non-empty string");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fmi2Instantiate: this FMU supports fmi2CoSimulation only (fmuType != 1)");
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, CS_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fmi2Instantiate: GUID mismatch: the modelDescription.xml does not "
                              "belong to this binary (expected " CS_GUID ")");
        return NULL;
    }
    inst = (Instance *)functions->allocateMemory(1, sizeof(Instance));
    if (!inst) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fmi2Instantiate: out of memory");
        return NULL;
    }
    inst->cb = *functions;
    strncpy(inst->name, name, sizeof inst->name - 1);
    inst->name[sizeof inst->name - 1] = '\0';
    cs_init(&inst->core, inst, log_fmi2, loggingOn ? 1 : 0, "fmi2");
    cs_debug(&inst->core, "Instantiate", "model " CS_MODEL_IDENTIFIER ", sample time %.17g s",
             (double)CS_SAMPLE_TIME);
    return inst;
}

void fmi2FreeInstance(fmi2Component c) {
    Instance *inst = (Instance *)c;
    fmi2CallbackFreeMemory freeMemory;
    if (!cs_valid((cs_instance *)inst)) return;
    freeMemory = inst->cb.freeMemory;
    cs_release(&inst->core);
    freeMemory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    GET("SetupExperiment");
    (void)toleranceDefined;
    (void)tolerance;
    return (fmi2Status)cs_setup_experiment(&inst->core, FN, startTime, stopTimeDefined ? 1 : 0, stopTime);
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    GET("EnterInitializationMode");
    return (fmi2Status)cs_enter_init(&inst->core, FN);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    GET("ExitInitializationMode");
    return (fmi2Status)cs_exit_init(&inst->core, FN);
}

fmi2Status fmi2Terminate(fmi2Component c) {
    GET("Terminate");
    return (fmi2Status)cs_terminate(&inst->core, FN);
}

fmi2Status fmi2Reset(fmi2Component c) {
    GET("Reset");
    cs_reset(&inst->core);
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
    size_t i;
    GET("GetReal");
    if (nvr > 0 && (!vr || !value)) return (fmi2Status)cs_fail(&inst->core, FN, "NULL argument");
    for (i = 0; i < nvr; i++) {
        size_t e = vr[i];
        if (cs_get_elements(&inst->core, FN, &e, 1, &value[i]) != CS_OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
    size_t i;
    GET("SetReal");
    if (nvr > 0 && (!vr || !value)) return (fmi2Status)cs_fail(&inst->core, FN, "NULL argument");
    for (i = 0; i < nvr; i++)
        if (cs_set_element(&inst->core, FN, vr[i], value[i]) != CS_OK) return fmi2Error;
    return fmi2OK;
}

static fmi2Status no_variables(Instance *inst, const char *fn, const char *type, size_t nvr,
                               const fmi2ValueReference vr[]) {
    if (nvr == 0) return fmi2OK;
    return (fmi2Status)cs_fail(&inst->core, fn, "this FMU has no %s variables (value reference %u)",
                               type, vr ? vr[0] : 0u);
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
    GET("GetInteger");
    (void)value;
    return no_variables(inst, FN, "Integer", nvr, vr);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
    GET("GetBoolean");
    (void)value;
    return no_variables(inst, FN, "Boolean", nvr, vr);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
    GET("GetString");
    (void)value;
    return no_variables(inst, FN, "String", nvr, vr);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[]) {
    GET("SetInteger");
    (void)value;
    return no_variables(inst, FN, "Integer", nvr, vr);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[]) {
    GET("SetBoolean");
    (void)value;
    return no_variables(inst, FN, "Boolean", nvr, vr);
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    GET("SetString");
    (void)value;
    return no_variables(inst, FN, "String", nvr, vr);
}

/* ---- FMU state ------------------------------------------------------------------------- */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    cs_state *s;
    GET("GetFMUstate");
    if (!FMUstate) return (fmi2Status)cs_fail(&inst->core, FN, "NULL argument");
    s = (cs_state *)*FMUstate;
    if (s == NULL) {
        s = (cs_state *)inst->cb.allocateMemory(1, sizeof(cs_state));
        if (!s) return (fmi2Status)cs_fail(&inst->core, FN, "out of memory");
    } else if (cs_state_check(&inst->core, FN, s, sizeof(cs_state)) != CS_OK) {
        return fmi2Error;
    }
    cs_state_fill(&inst->core, s);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    GET("SetFMUstate");
    if (cs_state_check(&inst->core, FN, (const cs_state *)FMUstate, sizeof(cs_state)) != CS_OK)
        return fmi2Error;
    cs_state_apply(&inst->core, (const cs_state *)FMUstate);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    GET("FreeFMUstate");
    if (!FMUstate || !*FMUstate) return fmi2OK;
    if (cs_state_check(&inst->core, FN, (const cs_state *)*FMUstate, sizeof(cs_state)) != CS_OK)
        return fmi2Error;
    memset(*FMUstate, 0, sizeof(cs_state));
    inst->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    GET("SerializedFMUstateSize");
    if (!size) return (fmi2Status)cs_fail(&inst->core, FN, "NULL argument");
    if (cs_state_check(&inst->core, FN, (const cs_state *)FMUstate, sizeof(cs_state)) != CS_OK)
        return fmi2Error;
    *size = sizeof(cs_state);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
    GET("SerializeFMUstate");
    if (!serializedState) return (fmi2Status)cs_fail(&inst->core, FN, "NULL argument");
    if (cs_state_check(&inst->core, FN, (const cs_state *)FMUstate, sizeof(cs_state)) != CS_OK)
        return fmi2Error;
    if (size < sizeof(cs_state))
        return (fmi2Status)cs_fail(&inst->core, FN, "buffer of %zu bytes is too small (need %zu)", size,
                                   sizeof(cs_state));
    memcpy(serializedState, FMUstate, sizeof(cs_state));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
    cs_state tmp;
    cs_state *s;
    GET("DeSerializeFMUstate");
    if (!serializedState || !FMUstate) return (fmi2Status)cs_fail(&inst->core, FN, "NULL argument");
    if (size != sizeof(cs_state))
        return (fmi2Status)cs_fail(&inst->core, FN, "serialized FMU state has %zu bytes, expected %zu",
                                   size, sizeof(cs_state));
    memcpy(&tmp, serializedState, sizeof tmp);
    if (cs_state_check(&inst->core, FN, &tmp, size) != CS_OK) return fmi2Error;
    s = (cs_state *)*FMUstate;
    if (s == NULL) {
        s = (cs_state *)inst->cb.allocateMemory(1, sizeof(cs_state));
        if (!s) return (fmi2Status)cs_fail(&inst->core, FN, "out of memory");
    } else if (cs_state_check(&inst->core, FN, s, sizeof(cs_state)) != CS_OK) {
        return fmi2Error;
    }
    *s = tmp;
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
    GET("GetDirectionalDerivative");
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    return (fmi2Status)cs_fail(&inst->core, FN, "not provided (providesDirectionalDerivative=\"false\")");
}

/* ---- co-simulation ---------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
    GET("SetRealInputDerivatives");
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)cs_fail(&inst->core, FN, "not supported (canInterpolateInputs=\"false\"): "
                                                "inputs are sampled, not interpolated");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
    GET("GetRealOutputDerivatives");
    (void)vr; (void)nvr; (void)order; (void)value;
    return (fmi2Status)cs_fail(&inst->core, FN, "not supported (maxOutputDerivativeOrder=\"0\")");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    GET("DoStep");
    (void)noSetFMUStatePriorToCurrentPoint;
    return (fmi2Status)cs_do_step(&inst->core, FN, currentCommunicationPoint, communicationStepSize);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    GET("CancelStep");
    return (fmi2Status)cs_fail(&inst->core, FN, "not supported: doStep never returns fmi2Pending");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    GET("GetStatus");
    (void)s; (void)value;
    return (fmi2Status)cs_fail(&inst->core, FN, "not supported: doStep is synchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    GET("GetRealStatus");
    if (s == fmi2LastSuccessfulTime && value) {
        *value = inst->core.d.time;
        return fmi2OK;
    }
    return (fmi2Status)cs_fail(&inst->core, FN, "only fmi2LastSuccessfulTime is supported");
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    GET("GetIntegerStatus");
    (void)s; (void)value;
    return (fmi2Status)cs_fail(&inst->core, FN, "no integer status is defined");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    GET("GetBooleanStatus");
    (void)s; (void)value;
    return (fmi2Status)cs_fail(&inst->core, FN, "not supported: doStep never returns fmi2Discard");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    GET("GetStringStatus");
    (void)s; (void)value;
    return (fmi2Status)cs_fail(&inst->core, FN, "not supported: doStep is synchronous");
}
