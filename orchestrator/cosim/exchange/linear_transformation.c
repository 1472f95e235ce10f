/*
 * linear_transformation.c -- y = k * u + b as an FMI 2.0 Co-Simulation FMU (modelIdentifier
 * LinearTransformation), the connection of a system that converts a value, inside a container FMU:
 * a placed controller's force into the actuator's voltage (k = 1 / DC gain), or a unit conversion.
 * orchestrator/cosim/exchange/linear_transformation.py writes its model description (the units of
 * the connection's two ends) and compiles this file at export time.
 *
 *   vr  name  causality  variability  start
 *   0   k     parameter  fixed        LT_K   factor
 *   1   b     parameter  fixed        LT_B   offset
 *   2   u     input      continuous   0      the source's value
 *   3   y     output     continuous   0      k * u + b
 *
 * The output follows the input at once (direct feedthrough: fmi2GetReal computes k * u + b from the
 * input set last), so that, stepped between the connection's two FMUs, the target gets what our
 * master's connection gives it: a * v + b of the source's newest value, the same double (compiled
 * with -ffp-contract=off: no fused multiply-add). Every FMI 2.0 CS function is exported; those it
 * does not support return fmi2Error and log why. Log messages are string literals.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

/* the GUID and the start values of k and b (exact hexadecimal literals): -D of linear_transformation.py */
#if !defined(LT_GUID) || !defined(LT_K) || !defined(LT_B)
#error "compile with -DLT_GUID='\"{...}\"' -DLT_K=... -DLT_B=... (linear_transformation.py does)"
#endif

#pragma STDC FP_CONTRACT OFF

enum { VR_K = 0, VR_B = 1, VR_U = 2, VR_Y = 3, N_VARS = 4 };
typedef enum { ST_INSTANTIATED, ST_INIT_MODE, ST_STEP_COMPLETE, ST_TERMINATED } State;

typedef struct {
    fmi2CallbackFunctions cb;
    char *name;
    State state;
    fmi2Real v[N_VARS];
    fmi2Real time;
} Instance;

#define LOG(m, status, literal)                                                                  \
    do {                                                                                         \
        if ((m)->cb.logger)                                                                      \
            (m)->cb.logger((m)->cb.componentEnvironment, (m)->name, (status), "logStatusError",  \
                           "" literal);                                                          \
    } while (0)
#define FAIL(m, literal)                  \
    do {                                  \
        LOG((m), fmi2Error, literal);     \
        return fmi2Error;                 \
    } while (0)
#define S(x) (1u << (x))
#define ANY_STATE (S(ST_INSTANTIATED) | S(ST_INIT_MODE) | S(ST_STEP_COMPLETE) | S(ST_TERMINATED))
#define ENTER(m, c, function, allowed)                                                 \
    do {                                                                               \
        (m) = (Instance *)(c);                                                         \
        if ((m) == NULL) return fmi2Error;                                             \
        if (!((allowed) & S((m)->state)))                                              \
            FAIL((m), function ": not allowed in the current state of the instance"); \
    } while (0)
#define UNSUPPORTED(c, function)                                                  \
    do {                                                                          \
        Instance *m_;                                                             \
        ENTER(m_, (c), function, ANY_STATE);                                      \
        FAIL(m_, function ": not supported by LinearTransformation");             \
    } while (0)

static void defaults(Instance *m)
{
    m->v[VR_K] = LT_K;
    m->v[VR_B] = LT_B;
    m->v[VR_U] = 0.0;
    m->time = 0.0;
}

/* the one equation: the master's a * v + b */
static fmi2Real output(const Instance *m) { return m->v[VR_K] * m->v[VR_U] + m->v[VR_B]; }

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n, const fmi2String categories[])
{
    Instance *m;
    (void)loggingOn;
    (void)n;
    (void)categories;
    ENTER(m, c, "fmi2SetDebugLogging", ANY_STATE);
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *m;
    const char *name = instanceName ? instanceName : "";
    (void)fmuResourceLocation;
    (void)visible;
    (void)loggingOn;
    if (functions == NULL) return NULL;
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, LT_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fmi2Instantiate: LinearTransformation is a co-simulation FMU and the GUID must be its "
                              "own");
        return NULL;
    }
    m = functions->allocateMemory ? functions->allocateMemory(1, sizeof(Instance)) : calloc(1, sizeof(Instance));
    if (m == NULL) return NULL;
    m->cb = *functions;
    m->name = functions->allocateMemory ? functions->allocateMemory(strlen(name) + 1, 1) : calloc(strlen(name) + 1, 1);
    if (m->name == NULL) {
        if (functions->freeMemory) functions->freeMemory(m);
        else free(m);
        return NULL;
    }
    strcpy(m->name, name);
    m->state = ST_INSTANTIATED;
    defaults(m);
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *m = (Instance *)c;
    fmi2CallbackFreeMemory release;
    if (m == NULL) return;
    release = m->cb.freeMemory;
    if (release) {
        release(m->name);
        release(m);
    } else {
        free(m->name);
        free(m);
    }
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *m;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    ENTER(m, c, "fmi2SetupExperiment", S(ST_INSTANTIATED));
    m->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *m;
    ENTER(m, c, "fmi2EnterInitializationMode", S(ST_INSTANTIATED));
    m->state = ST_INIT_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *m;
    ENTER(m, c, "fmi2ExitInitializationMode", S(ST_INIT_MODE));
    if (!isfinite(m->v[VR_K]) || !isfinite(m->v[VR_B]))
        FAIL(m, "fmi2ExitInitializationMode: k and b must be finite numbers");
    m->state = ST_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *m;
    ENTER(m, c, "fmi2Terminate", S(ST_STEP_COMPLETE));
    m->state = ST_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *m;
    ENTER(m, c, "fmi2Reset", ANY_STATE);
    defaults(m);
    m->state = ST_INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    Instance *m;
    size_t i;
    ENTER(m, c, "fmi2GetReal", ANY_STATE);
    if (nvr > 0 && (vr == NULL || value == NULL)) FAIL(m, "fmi2GetReal: NULL array");
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= N_VARS) FAIL(m, "fmi2GetReal: unknown value reference (LinearTransformation has 0 to 3)");
        value[i] = vr[i] == VR_Y ? output(m) : m->v[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    Instance *m;
    size_t i;
    ENTER(m, c, "fmi2SetReal", S(ST_INSTANTIATED) | S(ST_INIT_MODE) | S(ST_STEP_COMPLETE));
    if (nvr > 0 && (vr == NULL || value == NULL)) FAIL(m, "fmi2SetReal: NULL array");
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= N_VARS) FAIL(m, "fmi2SetReal: unknown value reference (LinearTransformation has 0 to 3)");
        if (vr[i] == VR_Y) FAIL(m, "fmi2SetReal: y is an output");
        if ((vr[i] == VR_K || vr[i] == VR_B) && m->state == ST_STEP_COMPLETE)
            FAIL(m, "fmi2SetReal: k and b are fixed after initialisation");
    }
    for (i = 0; i < nvr; ++i) m->v[vr[i]] = value[i];
    return fmi2OK;
}

#define NO_VALUES(function, type, constness)                                                             \
    fmi2Status function(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, constness type value[]) \
    {                                                                                                     \
        Instance *m;                                                                                      \
        (void)vr;                                                                                         \
        (void)value;                                                                                      \
        ENTER(m, c, #function, ANY_STATE);                                                                \
        if (nvr > 0) FAIL(m, #function ": LinearTransformation has Real variables only");                \
        return fmi2OK;                                                                                    \
    }
NO_VALUES(fmi2GetInteger, fmi2Integer, )
NO_VALUES(fmi2GetBoolean, fmi2Boolean, )
NO_VALUES(fmi2GetString, fmi2String, )
NO_VALUES(fmi2SetInteger, fmi2Integer, const)
NO_VALUES(fmi2SetBoolean, fmi2Boolean, const)
NO_VALUES(fmi2SetString, fmi2String, const)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED(c, "fmi2GetFMUstate"); }
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s) { (void)s; UNSUPPORTED(c, "fmi2SetFMUstate"); }
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s) { (void)s; UNSUPPORTED(c, "fmi2FreeFMUstate"); }
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{
    (void)s;
    (void)size;
    UNSUPPORTED(c, "fmi2SerializedFMUstateSize");
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size)
{
    (void)s;
    (void)bytes;
    (void)size;
    UNSUPPORTED(c, "fmi2SerializeFMUstate");
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate *s)
{
    (void)bytes;
    (void)size;
    (void)s;
    UNSUPPORTED(c, "fmi2DeSerializeFMUstate");
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vu[], size_t nu,
                                        const fmi2ValueReference vk[], size_t nk, const fmi2Real dvk[],
                                        fmi2Real dvu[])
{
    (void)vu;
    (void)nu;
    (void)vk;
    (void)nk;
    (void)dvk;
    (void)dvu;
    UNSUPPORTED(c, "fmi2GetDirectionalDerivative");
}
fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    UNSUPPORTED(c, "fmi2SetRealInputDerivatives");
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    UNSUPPORTED(c, "fmi2GetRealOutputDerivatives");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *m;
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER(m, c, "fmi2DoStep", S(ST_STEP_COMPLETE));
    if (!isfinite(t) || !isfinite(h) || !(h > 0)) FAIL(m, "fmi2DoStep: the step must be finite and positive");
    m->time = t + h;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { UNSUPPORTED(c, "fmi2CancelStep"); }
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED(c, "fmi2GetStatus");
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *m;
    ENTER(m, c, "fmi2GetRealStatus", ANY_STATE);
    if (s != fmi2LastSuccessfulTime || value == NULL) FAIL(m, "fmi2GetRealStatus: only fmi2LastSuccessfulTime");
    *value = m->time;
    return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED(c, "fmi2GetIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *m;
    ENTER(m, c, "fmi2GetBooleanStatus", ANY_STATE);
    if (s != fmi2Terminated || value == NULL) FAIL(m, "fmi2GetBooleanStatus: only fmi2Terminated");
    *value = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED(c, "fmi2GetStringStatus");
}
