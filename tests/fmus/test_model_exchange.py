"""Model-exchange FMUs in the ``fmu`` block: integrated inside the block over each sample with
their time, state and step events handled.

The test FMU is a bouncing ball written here in C against the FMI 2.0 and 3.0 model-exchange
APIs (fmpy's headers), compiled with the system C compiler and zipped at test time:
h' = v, v' = -g + a (a: an input, held over each sample), a state event when h reaches 0
falling (v <- -e v), a time event at t_kick (v <- v + dv). It is compared with an exact
event-driven solution written independently below (the motion is piecewise quadratic) and
with fmpy's own ``simulate_fmu``; the OpenModelica FMUs of gemseo-fmu (also model-exchange
capable) are compared with ``simulate_fmu`` too.
"""
from __future__ import annotations

import math
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import numpy as np
import pytest

from coordsim.blocks.fmu import FmuBlock
from coordsim.engine.block import Context
from coordsim.engine.errors import ParameterError
from coordsim.fmus import FmuArchiveError, FmuError

G, E, H0, V0, T_KICK, DV = 9.81, 0.7, 1.0, 0.0, 0.55, 2.0

C_MODEL = r"""
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { H, DER_H, V, DER_V, GRAV, REST, ACC_IN, T_KICK, DV, ACC, NREAL };
enum { M_INSTANTIATED, M_INIT, M_EVENT, M_CONT, M_TERMINATED };

typedef struct {
    double r[NREAL];
    double time;
    int bounces, kicked, mode;
    int fail_at_kick;  /* test hook: 1 makes the event update fail at the kick, 2 request termination there */
    int terminate;
    void *env;
    void (*log)(void *env, int status, const char *message);
} Model;

static const double START[NREAL] = {1.0, 0.0, 0.0, 0.0, 9.81, 0.7, 0.0, 0.55, 2.0, 0.0};

static void reset_model(Model *m) {
    memcpy(m->r, START, sizeof START);
    m->time = 0.0;
    m->bounces = 0;
    m->kicked = 0;
    m->terminate = 0;
    m->mode = M_INSTANTIATED;
}

static void calc(Model *m) {
    m->r[DER_H] = m->r[V];
    m->r[ACC] = -m->r[GRAV] + m->r[ACC_IN];
    m->r[DER_V] = m->r[ACC];
}

static double indicator(const Model *m) { return m->r[H]; }

static int fail(Model *m, const char *fmt, ...) {
    char buf[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    if (m->log) m->log(m->env, 3, buf);
    return 3;
}

/* one pass of the event update: time event (kick) and state event (bounce) */
static int event_update(Model *m, int *cont_changed, int *next_defined, double *next_time) {
    *cont_changed = 0;
    if (!m->kicked && m->time >= m->r[T_KICK] - 1e-12 * (1.0 + fabs(m->time))) {
        if (m->fail_at_kick == 1) return fail(m, "event update failed at t = %g", m->time);
        if (m->fail_at_kick == 2) m->terminate = 1;
        m->r[V] += m->r[DV];
        m->kicked = 1;
        *cont_changed = 1;
    }
    if (m->r[H] <= 0.0 && m->r[V] < 0.0) {
        m->r[H] = 0.0;
        m->r[V] = -m->r[REST] * m->r[V];
        m->bounces++;
        *cont_changed = 1;
    }
    *next_defined = !m->kicked;
    *next_time = m->r[T_KICK];
    calc(m);
    return 0;
}

static int set_real(Model *m, unsigned int vr, double value) {
    if (vr >= NREAL) return fail(m, "no Real variable with value reference %u", vr);
    if (vr == ACC_IN) { m->r[vr] = value; calc(m); return 0; }
    if (vr == REST) {
        if (m->mode == M_CONT) return fail(m, "e is tunable in event mode only");
        m->r[vr] = value; return 0;
    }
    if (vr == GRAV || vr == T_KICK || vr == DV || vr == H || vr == V) {
        if (m->mode != M_INSTANTIATED && m->mode != M_INIT)
            return fail(m, "variable %u can only be set before the end of initialisation", vr);
        m->r[vr] = value; calc(m); return 0;
    }
    return fail(m, "variable %u cannot be set", vr);
}
"""

C_FMI2 = r"""
#include "fmi2Functions.h"

typedef struct { Model m; fmi2CallbackFunctions cb; char name[64]; } Inst;

static void log_fmi2(void *env, int status, const char *message) {
    Inst *in = (Inst *)env;
    if (in->cb.logger) in->cb.logger(in->cb.componentEnvironment, in->name, (fmi2Status)status, "logStatusError",
                                     "%s", message);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }
fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid, fmi2String res,
                              const fmi2CallbackFunctions *cb, fmi2Boolean visible, fmi2Boolean logging) {
    Inst *in;
    (void)res; (void)visible; (void)logging;
    if (type != fmi2ModelExchange || strcmp(guid, GUID) != 0) {
        if (cb && cb->logger) cb->logger(cb->componentEnvironment, name, fmi2Error, "logStatusError",
                                         "model exchange with GUID %s only", GUID);
        return NULL;
    }
    in = (Inst *)calloc(1, sizeof(Inst));
    in->cb = *cb;
    strncpy(in->name, name, sizeof in->name - 1);
    reset_model(&in->m);
    in->m.env = in;
    in->m.log = log_fmi2;
    calc(&in->m);
    return in;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }
fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDef, fmi2Real tol, fmi2Real t0,
                               fmi2Boolean stopDef, fmi2Real stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    ((Inst *)c)->m.time = t0;
    return fmi2OK;
}
fmi2Status fmi2EnterInitializationMode(fmi2Component c) { ((Inst *)c)->m.mode = M_INIT; return fmi2OK; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { ((Inst *)c)->m.mode = M_EVENT; return fmi2OK; }
fmi2Status fmi2Terminate(fmi2Component c) { ((Inst *)c)->m.mode = M_TERMINATED; return fmi2OK; }
fmi2Status fmi2Reset(fmi2Component c) { reset_model(&((Inst *)c)->m); calc(&((Inst *)c)->m); return fmi2OK; }

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Real v[]) {
    Model *m = &((Inst *)c)->m;
    size_t i;
    if (m->mode == M_INSTANTIATED) return (fmi2Status)fail(m, "fmi2GetReal: not allowed before initialisation");
    calc(m);
    for (i = 0; i < n; i++) {
        if (vr[i] >= NREAL) return (fmi2Status)fail(m, "fmi2GetReal: bad value reference %u", vr[i]);
        v[i] = m->r[vr[i]];
    }
    return fmi2OK;
}
fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[]) {
    Model *m = &((Inst *)c)->m;
    size_t i;
    for (i = 0; i < n; i++) {
        if (vr[i] != 0) return (fmi2Status)fail(m, "fmi2GetInteger: bad value reference %u", vr[i]);
        v[i] = m->bounces;
    }
    return fmi2OK;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Real v[]) {
    Model *m = &((Inst *)c)->m;
    size_t i;
    for (i = 0; i < n; i++)
        if (set_real(m, vr[i], v[i])) return fmi2Error;
    return fmi2OK;
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[]) {
    (void)vr; (void)n; (void)v;
    if (n && vr[0] == 99) {  /* test hook: fail the event update at the kick */
        ((Inst *)c)->m.fail_at_kick = v[0];
        return fmi2OK;
    }
    return (fmi2Status)fail(&((Inst *)c)->m, "no settable Integer variables");
}

fmi2Status fmi2EnterEventMode(fmi2Component c) { ((Inst *)c)->m.mode = M_EVENT; return fmi2OK; }
fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *info) {
    Model *m = &((Inst *)c)->m;
    int changed, defined;
    double next;
    if (m->mode != M_EVENT) return (fmi2Status)fail(m, "fmi2NewDiscreteStates: not in event mode");
    if (event_update(m, &changed, &defined, &next)) return fmi2Error;
    info->newDiscreteStatesNeeded = fmi2False;
    info->terminateSimulation = m->terminate ? fmi2True : fmi2False;
    info->nominalsOfContinuousStatesChanged = fmi2False;
    info->valuesOfContinuousStatesChanged = changed ? fmi2True : fmi2False;
    info->nextEventTimeDefined = defined ? fmi2True : fmi2False;
    info->nextEventTime = next;
    return fmi2OK;
}
fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) { ((Inst *)c)->m.mode = M_CONT; return fmi2OK; }
fmi2Status fmi2CompletedIntegratorStep(fmi2Component c, fmi2Boolean noSet, fmi2Boolean *enter, fmi2Boolean *term) {
    (void)c; (void)noSet;
    *enter = fmi2False;
    *term = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2SetTime(fmi2Component c, fmi2Real t) { ((Inst *)c)->m.time = t; return fmi2OK; }
fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    Model *m = &((Inst *)c)->m;
    if (nx != 2) return (fmi2Status)fail(m, "fmi2SetContinuousStates: nx = %d, expected 2", (int)nx);
    if (m->mode != M_CONT) return (fmi2Status)fail(m, "fmi2SetContinuousStates: not in continuous-time mode");
    m->r[H] = x[0];
    m->r[V] = x[1];
    calc(m);
    return fmi2OK;
}
fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real dx[], size_t nx) {
    Model *m = &((Inst *)c)->m;
    if (nx != 2) return (fmi2Status)fail(m, "fmi2GetDerivatives: nx = %d, expected 2", (int)nx);
    calc(m);
    dx[0] = m->r[DER_H];
    dx[1] = m->r[DER_V];
    return fmi2OK;
}
fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real z[], size_t nz) {
    Model *m = &((Inst *)c)->m;
    if (nz != 1) return (fmi2Status)fail(m, "fmi2GetEventIndicators: nz = %d, expected 1", (int)nz);
    z[0] = indicator(m);
    return fmi2OK;
}
fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    Model *m = &((Inst *)c)->m;
    if (nx != 2) return (fmi2Status)fail(m, "fmi2GetContinuousStates: nx = %d, expected 2", (int)nx);
    x[0] = m->r[H];
    x[1] = m->r[V];
    return fmi2OK;
}
fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    size_t i;
    (void)c;
    for (i = 0; i < nx; i++) x[i] = 1.0;
    return fmi2OK;
}
"""

C_FMI3 = r"""
#include "fmi3Functions.h"

/* value references: 0 time, 1 + index of the Real table, 11 bounces (Int32), 12 z (Float64) */
typedef struct { Model m; fmi3InstanceEnvironment env; fmi3LogMessageCallback logMessage; } Inst;

static void log_fmi3(void *env, int status, const char *message) {
    Inst *in = (Inst *)env;
    if (in->logMessage) in->logMessage(in->env, (fmi3Status)status, "logStatusError", message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }
fmi3Status fmi3SetDebugLogging(fmi3Instance c, fmi3Boolean on, size_t n, const fmi3String cat[]) {
    (void)c; (void)on; (void)n; (void)cat; return fmi3OK;
}
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token, fmi3String res, fmi3Boolean visible,
                                          fmi3Boolean logging, fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback logMessage) {
    Inst *in;
    (void)name; (void)res; (void)visible; (void)logging;
    if (strcmp(token, GUID) != 0) {
        if (logMessage) logMessage(env, fmi3Error, "logStatusError", "instantiation token mismatch");
        return NULL;
    }
    in = (Inst *)calloc(1, sizeof(Inst));
    in->env = env;
    in->logMessage = logMessage;
    reset_model(&in->m);
    in->m.env = in;
    in->m.log = log_fmi3;
    calc(&in->m);
    return in;
}
void fmi3FreeInstance(fmi3Instance c) { free(c); }
fmi3Status fmi3EnterInitializationMode(fmi3Instance c, fmi3Boolean tolDef, fmi3Float64 tol, fmi3Float64 t0,
                                       fmi3Boolean stopDef, fmi3Float64 stop) {
    (void)tolDef; (void)tol; (void)stopDef; (void)stop;
    ((Inst *)c)->m.time = t0;
    ((Inst *)c)->m.mode = M_INIT;
    return fmi3OK;
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance c) { ((Inst *)c)->m.mode = M_EVENT; return fmi3OK; }
fmi3Status fmi3EnterEventMode(fmi3Instance c) { ((Inst *)c)->m.mode = M_EVENT; return fmi3OK; }
fmi3Status fmi3Terminate(fmi3Instance c) { ((Inst *)c)->m.mode = M_TERMINATED; return fmi3OK; }
fmi3Status fmi3Reset(fmi3Instance c) { reset_model(&((Inst *)c)->m); calc(&((Inst *)c)->m); return fmi3OK; }

fmi3Status fmi3GetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Float64 v[], size_t nv) {
    Model *m = &((Inst *)c)->m;
    size_t i;
    if (nv != n) return (fmi3Status)fail(m, "fmi3GetFloat64: scalar variables only");
    calc(m);
    for (i = 0; i < n; i++) {
        if (vr[i] == 0) v[i] = m->time;
        else if (vr[i] <= NREAL) v[i] = m->r[vr[i] - 1];
        else if (vr[i] == 12) v[i] = indicator(m);
        else return (fmi3Status)fail(m, "fmi3GetFloat64: bad value reference %u", vr[i]);
    }
    return fmi3OK;
}
fmi3Status fmi3GetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, fmi3Int32 v[], size_t nv) {
    Model *m = &((Inst *)c)->m;
    size_t i;
    (void)nv;
    for (i = 0; i < n; i++) {
        if (vr[i] != 11) return (fmi3Status)fail(m, "fmi3GetInt32: bad value reference %u", vr[i]);
        v[i] = m->bounces;
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Float64 v[], size_t nv) {
    Model *m = &((Inst *)c)->m;
    size_t i;
    (void)nv;
    for (i = 0; i < n; i++) {
        if (vr[i] == 0 || vr[i] > NREAL) return (fmi3Status)fail(m, "fmi3SetFloat64: bad value reference %u", vr[i]);
        if (set_real(m, vr[i] - 1, v[i])) return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance c, const fmi3ValueReference vr[], size_t n, const fmi3Int32 v[], size_t nv) {
    (void)nv;
    if (n && vr[0] == 99) { ((Inst *)c)->m.fail_at_kick = v[0]; return fmi3OK; }  /* the test hook */
    return (fmi3Status)fail(&((Inst *)c)->m, "no settable Int32 variables");
}
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance c, fmi3Boolean *needed, fmi3Boolean *term, fmi3Boolean *nominals,
                                    fmi3Boolean *values, fmi3Boolean *defined, fmi3Float64 *next) {
    Model *m = &((Inst *)c)->m;
    int changed, def;
    double nt;
    if (m->mode != M_EVENT) return (fmi3Status)fail(m, "fmi3UpdateDiscreteStates: not in event mode");
    if (event_update(m, &changed, &def, &nt)) return fmi3Error;
    *needed = fmi3False;
    *term = m->terminate ? fmi3True : fmi3False;
    *nominals = fmi3False;
    *values = changed ? fmi3True : fmi3False;
    *defined = def ? fmi3True : fmi3False;
    *next = nt;
    return fmi3OK;
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance c) { ((Inst *)c)->m.mode = M_CONT; return fmi3OK; }
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance c, fmi3Boolean noSet, fmi3Boolean *enter, fmi3Boolean *term) {
    (void)c; (void)noSet;
    *enter = fmi3False;
    *term = fmi3False;
    return fmi3OK;
}
fmi3Status fmi3SetTime(fmi3Instance c, fmi3Float64 t) { ((Inst *)c)->m.time = t; return fmi3OK; }
fmi3Status fmi3SetContinuousStates(fmi3Instance c, const fmi3Float64 x[], size_t nx) {
    Model *m = &((Inst *)c)->m;
    if (nx != 2) return (fmi3Status)fail(m, "fmi3SetContinuousStates: nx = %d, expected 2", (int)nx);
    if (m->mode != M_CONT) return (fmi3Status)fail(m, "fmi3SetContinuousStates: not in continuous-time mode");
    m->r[H] = x[0];
    m->r[V] = x[1];
    calc(m);
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance c, fmi3Float64 dx[], size_t nx) {
    Model *m = &((Inst *)c)->m;
    if (nx != 2) return (fmi3Status)fail(m, "fmi3GetContinuousStateDerivatives: nx = %d", (int)nx);
    calc(m);
    dx[0] = m->r[DER_H];
    dx[1] = m->r[DER_V];
    return fmi3OK;
}
fmi3Status fmi3GetEventIndicators(fmi3Instance c, fmi3Float64 z[], size_t nz) {
    Model *m = &((Inst *)c)->m;
    if (nz != 1) return (fmi3Status)fail(m, "fmi3GetEventIndicators: nz = %d, expected 1", (int)nz);
    z[0] = indicator(m);
    return fmi3OK;
}
fmi3Status fmi3GetContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    Model *m = &((Inst *)c)->m;
    if (nx != 2) return (fmi3Status)fail(m, "fmi3GetContinuousStates: nx = %d, expected 2", (int)nx);
    x[0] = m->r[H];
    x[1] = m->r[V];
    return fmi3OK;
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance c, fmi3Float64 x[], size_t nx) {
    size_t i;
    (void)c;
    for (i = 0; i < nx; i++) x[i] = 1.0;
    return fmi3OK;
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance c, size_t *n) { (void)c; *n = 1; return fmi3OK; }
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance c, size_t *n) { (void)c; *n = 2; return fmi3OK; }
"""

MD2 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="BouncingBall" guid="{guid}" variableNamingConvention="flat"
    numberOfEventIndicators="1">
  <ModelExchange modelIdentifier="{mid}" completedIntegratorStepNotNeeded="{no_cis}"/>
  <UnitDefinitions><Unit name="m"/><Unit name="m/s"/></UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="h" valueReference="0" causality="output" variability="continuous" initial="exact">
      <Real unit="m" start="1"/></ScalarVariable>
    <ScalarVariable name="der(h)" valueReference="1" causality="local" variability="continuous">
      <Real derivative="1"/></ScalarVariable>
    <ScalarVariable name="v" valueReference="2" causality="output" variability="continuous" initial="exact">
      <Real unit="m/s" start="0"/></ScalarVariable>
    <ScalarVariable name="der(v)" valueReference="3" causality="local" variability="continuous">
      <Real derivative="3"/></ScalarVariable>
    <ScalarVariable name="g" valueReference="4" causality="parameter" variability="fixed"><Real start="9.81"/>
      </ScalarVariable>
    <ScalarVariable name="e" valueReference="5" causality="parameter" variability="tunable"><Real start="0.7"/>
      </ScalarVariable>
    <ScalarVariable name="a" valueReference="6" causality="input" variability="continuous"><Real start="0"/>
      </ScalarVariable>
    <ScalarVariable name="t_kick" valueReference="7" causality="parameter" variability="fixed">
      <Real start="0.55"/></ScalarVariable>
    <ScalarVariable name="dv" valueReference="8" causality="parameter" variability="fixed"><Real start="2"/>
      </ScalarVariable>
    <ScalarVariable name="acc" valueReference="9" causality="output" variability="continuous"><Real/>
      </ScalarVariable>
    <ScalarVariable name="bounces" valueReference="0" causality="output" variability="discrete"><Integer/>
      </ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="1" dependencies="1"/>
      <Unknown index="3" dependencies="3"/>
      <Unknown index="10" dependencies="7"/>
      <Unknown index="11" dependencies=""/>
    </Outputs>
    <Derivatives>
      <Unknown index="2" dependencies="3"/>
      <Unknown index="4" dependencies="7"/>
    </Derivatives>
    <InitialUnknowns>
      <Unknown index="2"/>
      <Unknown index="4"/>
      <Unknown index="10"/>
      <Unknown index="11"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"""

MD3 = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="BouncingBall" instantiationToken="{guid}"
    variableNamingConvention="flat">
  <ModelExchange modelIdentifier="{mid}" needsCompletedIntegratorStep="{cis}"/>
  <UnitDefinitions><Unit name="m"/><Unit name="m/s"/></UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.01"/>
  <ModelVariables>
    <Float64 name="time" valueReference="0" causality="independent" variability="continuous"/>
    <Float64 name="h" valueReference="1" causality="output" variability="continuous" initial="exact" unit="m"
             start="1"/>
    <Float64 name="der(h)" valueReference="2" causality="local" variability="continuous" derivative="1"/>
    <Float64 name="v" valueReference="3" causality="output" variability="continuous" initial="exact" unit="m/s"
             start="0"/>
    <Float64 name="der(v)" valueReference="4" causality="local" variability="continuous" derivative="3"/>
    <Float64 name="g" valueReference="5" causality="parameter" variability="fixed" start="9.81"/>
    <Float64 name="e" valueReference="6" causality="parameter" variability="tunable" start="0.7"/>
    <Float64 name="a" valueReference="7" causality="input" variability="continuous" start="0"/>
    <Float64 name="t_kick" valueReference="8" causality="parameter" variability="fixed" start="0.55"/>
    <Float64 name="dv" valueReference="9" causality="parameter" variability="fixed" start="2"/>
    <Float64 name="acc" valueReference="10" causality="output" variability="continuous"/>
    <Int32 name="bounces" valueReference="11" causality="output" variability="discrete"/>
    <Float64 name="z" valueReference="12" causality="local" variability="continuous"/>
  </ModelVariables>
  <ModelStructure>
    <Output valueReference="1" dependencies="1"/>
    <Output valueReference="3" dependencies="3"/>
    <Output valueReference="10" dependencies="7"/>
    <Output valueReference="11" dependencies=""/>
    <ContinuousStateDerivative valueReference="2" dependencies="3"/>
    <ContinuousStateDerivative valueReference="4" dependencies="7"/>
    <InitialUnknown valueReference="2"/>
    <InitialUnknown valueReference="4"/>
    <InitialUnknown valueReference="10"/>
    <InitialUnknown valueReference="11"/>
    <EventIndicator valueReference="12" dependencies="1"/>
  </ModelStructure>
</fmiModelDescription>
"""


def _stubs(header: Path, prefix: str, implemented: str) -> str:
    """Every FMI function of the header not defined in ``implemented``: present, returning Error."""
    names = re.findall(rf"{prefix}_Export\s+{prefix.lower()}(\w+)TYPE\s+{prefix.lower()}\w+;", header.read_text())
    have = set(re.findall(rf"\b({prefix.lower()}\w+)\s*\(", implemented))
    out = []
    for n in names:
        fn = f"{prefix.lower()}{n}"
        if fn not in have:
            out.append(f'__attribute__((visibility("default"))) int {fn}(void) {{ return 3; }}')
    return "\n".join(out) + "\n"


def build_ball(folder: Path, version: str, mid: str = "bball", completed_step: bool = False) -> Path:
    """Compile and zip the bouncing-ball FMU (FMI ``version`` "2.0" or "3.0", model exchange)."""
    import fmpy

    cc = shutil.which("gcc") or shutil.which("cc")
    if not cc:
        pytest.skip("no C compiler")
    headers = Path(fmpy.__file__).parent / "c-code"
    guid = "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"
    three = version.startswith("3")
    src = C_MODEL + (C_FMI3 if three else C_FMI2)
    work = folder / f"build_{mid}"
    work.mkdir(parents=True, exist_ok=True)
    (work / "model.c").write_text(f'#define GUID "{guid}"\n' + src)
    header = headers / ("fmi3Functions.h" if three else "fmi2Functions.h")
    (work / "stubs.c").write_text(_stubs(header, "FMI3" if three else "FMI2", src))
    so = work / f"{mid}.so"
    proc = subprocess.run([cc, "-O1", "-shared", "-fPIC", "-I", str(headers), str(work / "model.c"),
                           str(work / "stubs.c"), "-o", str(so), "-lm"], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    plat = fmpy.platform_tuple if three else fmpy.platform
    md = (MD3 if three else MD2).format(guid=guid, mid=mid, no_cis=str(not completed_step).lower(),
                                        cis=str(completed_step).lower())
    path = folder / f"{mid}.fmu"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("modelDescription.xml", md)
        zf.write(so, f"binaries/{plat}/{mid}.so")
    return path


@pytest.fixture(scope="module")
def balls(tmp_path_factory):
    d = tmp_path_factory.mktemp("me_fmus")
    return {"2.0": build_ball(d, "2.0", "bball2"), "3.0": build_ball(d, "3.0", "bball3"),
            "2.0-cis": build_ball(d, "2.0", "bball2c", completed_step=True)}


# --------------------------------------------------------------------------------------------
# the exact solution: piecewise quadratic motion, events located by solving the quadratic


def exact_ball(t_grid, a_held, g=G, e=E, h0=H0, v0=V0, t_kick=T_KICK, dv=DV):
    """Outputs (h, v, acc, bounces) at each t_grid[k] (after the events at t_k), with the input
    a_held[k] held over [t_k, t_{k+1})."""
    h, v, bounces, kicked = h0, v0, 0, False
    t = t_grid[0]
    out = []
    for k, tk in enumerate(t_grid):
        # advance from t to tk with the input of the previous sample
        acc = -g + (a_held[k - 1] if k else a_held[0])
        while t < tk - 1e-15:
            t_end = tk if (kicked or t_kick >= tk or t_kick < t) else t_kick
            # first time h reaches 0 while falling within (t, t_end]
            tau = t_end - t
            hit = None
            if acc != 0:
                disc = v * v - 2 * acc * h
                if disc >= 0:
                    roots = sorted(((-v - s * math.sqrt(disc)) / acc for s in (1, -1)))
                    cands = [r for r in roots if 1e-13 < r <= tau and v + acc * r < 0]
                    hit = cands[0] if cands else None
            if hit is not None:
                v = v + acc * hit
                h = 0.0
                t = t + hit
                v = -e * v
                bounces += 1
                continue
            h, v, t = h + v * tau + 0.5 * acc * tau * tau, v + acc * tau, t_end
            if not kicked and abs(t - t_kick) < 1e-15:
                v += dv
                kicked = True
        if not kicked and abs(tk - t_kick) < 1e-12:
            v += dv
            kicked = True
        out.append((h, v, -g + a_held[k], bounces))
    return np.array(out)


def run_block(block, a_values, t0=0.0):
    ts = block.sample_time
    block.start(t0)
    try:
        rows = []
        for k, a in enumerate(a_values):
            ctx = Context(t0 + k * ts, float(k), None, np.zeros(0), {"a": np.array([a])}, None, ts)
            y = block.outputs(ctx)
            rows.append([y["h"][0], y["v"][0], y["acc"][0], y["bounces"][0]])
            block.update(ctx)
        return np.array(rows)
    finally:
        block.stop()


TS = 0.05
N = 61  # 3 s


def a_sequence(seed=5):
    return np.random.default_rng(seed).uniform(-2.0, 2.0, N)


def test_exact_reference_is_sane():
    a = np.zeros(N)
    ref = exact_ball(np.arange(N) * TS, a)
    t1 = math.sqrt(2 * H0 / G)  # first impact
    k = int(t1 // TS)
    assert ref[k, 3] == 0 and ref[k + 1, 3] == 1
    # between the first impact and the kick: free flight from h = 0 with v = e g t1
    t = (k + 1) * TS
    v1 = E * G * t1
    assert ref[k + 1, 0] == pytest.approx(v1 * (t - t1) - 0.5 * G * (t - t1) ** 2, abs=1e-12)
    kk = int(round(T_KICK / TS))  # the kick falls on a sample: outputs there are after it
    assert ref[kk, 1] == pytest.approx(v1 - G * (T_KICK - t1) + DV, abs=1e-12)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_ports_and_feedthrough_from_model_description(balls, version):
    b = FmuBlock.from_params("ball", {"path": str(balls[version])})
    assert b.info.interface == "model-exchange"  # auto: the FMU has no co-simulation interface
    assert (b.info.n_states, b.info.n_event_indicators) == (2, 1)
    assert b.sample_time == 0.01  # DefaultExperiment stepSize
    assert [(p.name, p.size, p.unit) for p in b.input_ports()] == [("a", 1, "")]
    assert [(p.name, p.unit) for p in b.output_ports()] == [("h", "m"), ("v", "m/s"), ("acc", ""), ("bounces", "")]
    assert b.feedthrough() == {("a", "acc")}


@pytest.mark.parametrize("solver, tol", [("cvode", 2e-7), ("rk4", 1e-9)])
@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_bouncing_ball_matches_exact_solution(balls, version, solver, tol):
    a = a_sequence()
    params = {"path": str(balls[version]), "solver": solver, "rel_tol": 1e-10}
    got = run_block(FmuBlock.from_params("ball", params, TS), a)
    want = exact_ball(np.arange(N) * TS, a)
    assert want[-1, 3] >= 3  # several state events, and the time event, inside the run
    np.testing.assert_array_equal(got[:, 3], want[:, 3])
    np.testing.assert_allclose(got[:, :3], want[:, :3], rtol=0, atol=tol)


def test_communication_step_and_fixed_step_inside_a_sample(balls):
    a = a_sequence(9)
    want = exact_ball(np.arange(N) * TS, a)
    for step, max_step in ((TS / 5, 0.0), (0.0, TS / 7)):
        b = FmuBlock.from_params("ball", {"path": str(balls["2.0"]), "solver": "rk4", "step": step,
                                          "max_step": max_step}, TS)
        np.testing.assert_allclose(run_block(b, a), want, rtol=0, atol=1e-9)


def test_completed_integrator_step_is_called_when_needed(balls):
    a = a_sequence(2)
    b = FmuBlock.from_params("ball", {"path": str(balls["2.0-cis"]), "solver": "rk4"}, TS)
    assert b.info.needs_completed_integrator_step
    np.testing.assert_allclose(run_block(b, a), exact_ball(np.arange(N) * TS, a), rtol=0, atol=1e-9)


def test_start_values_and_start_time(balls):
    b = FmuBlock.from_params("ball", {"path": str(balls["3.0"]), "solver": "rk4",
                                      "start_values": {"h": 2.0, "e": 0.85, "t_kick": 10.6}}, TS)
    a = np.zeros(N)
    got = run_block(b, a, t0=10.0)
    want = exact_ball(10.0 + np.arange(N) * TS, a, h0=2.0, e=0.85, t_kick=10.6)
    assert 2 <= want[-1, 3] <= 10
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_matches_fmpy_simulate_fmu(balls, version):
    """fmpy's own model-exchange loop with the same piecewise-constant input (an input event at
    every sample) and CVode settings."""
    import fmpy

    a = a_sequence(3)
    t = np.arange(N) * TS
    rows = [(0.0, a[0])]
    for k in range(1, N):
        rows += [(t[k], a[k - 1]), (t[k], a[k])]
    table = np.array(rows + [(t[-1] + TS, a[-1])], dtype=[("time", float), ("a", float)])
    ref = fmpy.simulate_fmu(str(balls[version]), fmi_type="ModelExchange", stop_time=t[-1], output_interval=TS,
                            input=table, output=["h", "v", "acc", "bounces"], relative_tolerance=1e-10,
                            record_events=False)
    # fmpy records at the regular points and caps CVode's step at (stop - start) / 50
    b = FmuBlock.from_params("ball", {"path": str(balls[version]), "rel_tol": 1e-10, "max_step": t[-1] / 50}, TS)
    got = run_block(b, a)
    want = np.array([[r["h"], r["v"], r["acc"], r["bounces"]] for r in ref])
    assert len(want) == N
    np.testing.assert_array_equal(got[:, 3], want[:, 3])
    # both runs restart CVode at every sample (an input event); they differ within the tolerance
    np.testing.assert_allclose(got[:, :3], want[:, :3], rtol=0, atol=1e-7)


def test_validates_with_fmpy(balls):
    from fmpy.validation import validate_fmu

    for key in ("2.0", "3.0"):
        assert validate_fmu(str(balls[key])) == []


def test_in_a_diagram_with_native_blocks(balls, tmp_path):
    from coordsim.engine.simulate import simulate

    (tmp_path / "ball.fmu").write_bytes(balls["2.0"].read_bytes())
    path = tmp_path / "d.yaml"
    path.write_text(
        "name: ball_loop\n"
        "simulation: {duration: 2.0}\n"
        "blocks:\n"
        "  push: {type: gain, k: -1.5}\n"
        "  ball: {type: fmu, path: ball.fmu, sample_time: 0.05, solver: rk4}\n"
        "  wave: {type: sine, amplitude: 2.0, frequency: 0.7}\n"
        "  ball2: {type: fmu, path: ball.fmu, sample_time: 0.05, rel_tol: 1.0e-10}\n"
        "connections:\n  - ball.v -> push.u\n  - push.y -> ball.a\n  - wave.y -> ball2.a\n"
        "log: [ball.h, ball.v, ball.bounces, push.y, wave.y, ball2.h, ball2.acc]\n")
    res = simulate(path)
    assert res.info["path"] == "interpreted"
    t = np.arange(41) * 0.05
    # a feedback loop through an output without feedthrough (v): a = -1.5 v(t_k), held;
    # replay the loop on the exact solution sample by sample
    a = -1.5 * res["ball.v"][:, 0]
    want = exact_ball(t, a)
    np.testing.assert_allclose(res["ball.h"][:, 0], want[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(res["ball.v"][:, 0], want[:, 1], rtol=0, atol=1e-9)
    assert res["ball.bounces"][-1, 0] == want[-1, 3] >= 3
    # an output with feedthrough (acc = -g + a) sees the input of its own instant when the
    # block's inputs are known before its first output is needed (here: fed by a source)
    a2 = res["wave.y"][:, 0]
    np.testing.assert_allclose(a2, 2.0 * np.sin(2 * np.pi * 0.7 * t), rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["ball2.acc"][:, 0], -G + a2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res["ball2.h"][:, 0], exact_ball(t, a2)[:, 0], rtol=0, atol=1e-6)


def test_failed_event_update_names_function_and_time(balls):
    b = FmuBlock.from_params("ball", {"path": str(balls["2.0"]), "solver": "rk4"}, TS)
    b.start(0.0)
    try:
        b.runner._call("setInteger", [99], [1])  # the test hook: the event update at the kick fails
        with pytest.raises(FmuError) as info:
            for k in range(N):
                ctx = Context(k * TS, float(k), None, np.zeros(0), {"a": np.zeros(1)}, None, TS)
                b.outputs(ctx)
                b.update(ctx)
        msg = str(info.value)
        assert "fmi2NewDiscreteStates returned fmi2Error" in msg and "event update failed at t = 0.55" in msg
    finally:
        b.stop()


@pytest.mark.parametrize("version, setter", [("2.0", "setInteger"), ("3.0", "setInt32")])
def test_termination_request_in_the_event_iteration_ends_the_run(balls, version, setter):
    """The ball requests termination at its kick (t = 0.55 s, a time event that ends the step from 0.5 s): the
    block raises RunEnded at that time, not an FMI error."""
    from coordsim.engine.errors import RunEnded

    b = FmuBlock.from_params("ball", {"path": str(balls[version]), "solver": "rk4"}, TS)
    b.start(0.0)
    try:
        b.runner._call(setter, [99], [2])  # the test hook: request termination at the kick
        with pytest.raises(RunEnded) as info:
            for k in range(N):
                ctx = Context(k * TS, float(k), None, np.zeros(0), {"a": np.zeros(1)}, None, TS)
                b.outputs(ctx)
                b.update(ctx)
        assert k == int(round(T_KICK / TS)) - 1  # ended in the update of the sample before the kick
        assert info.value.time == pytest.approx(T_KICK, abs=1e-9) and info.value.block == "ball"
        assert info.value.status == "terminated by FMU" and "terminateSimulation = true" in info.value.reason
    finally:
        b.stop()


def test_interface_choice(balls):
    with pytest.raises(FmuArchiveError, match="has no CoSimulation interface \\(it offers ModelExchange\\)"):
        FmuBlock.from_params("ball", {"path": str(balls["2.0"]), "interface": "co-simulation"})
    with pytest.raises(ParameterError, match="'solver' expects one of cvode, rk4"):
        FmuBlock.from_params("ball", {"path": str(balls["2.0"]), "solver": "euler"})


# --------------------------------------------------------------------------------------------
# third-party model-exchange FMUs (OpenModelica, from gemseo-fmu), against fmpy's simulate_fmu


@pytest.mark.parametrize("name, inputs", [("Mass_Damper", {"f": 1.0}), ("MassSpringSystem", {}), ("ramp", {})])
def test_third_party_me_fmu_matches_fmpy_simulate(third_party, name, inputs, fmu_against_fmpy):
    path = str(third_party / f"{name}.fmu")
    b = FmuBlock.from_params("x", {"path": path, "interface": "model-exchange", "rel_tol": 1e-8, "max_step": 0.02},
                             0.01)
    assert b.info.interface == "model-exchange"
    fmu_against_fmpy(b, inputs, rtol=1e-9, fmi_type="ModelExchange", relative_tolerance=1e-8)
