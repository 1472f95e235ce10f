/*
 * skyhook.c -- a skyhook controller as an FMI 2.0 Co-Simulation FMU written in C
 * (modelIdentifier CSkyhook; its description is CSkyhook_modelDescription.xml).
 *
 *   vr  name   causality  variability  unit    start
 *   0   d_sky  parameter  fixed        N.s/m   2000   skyhook damping
 *   1   F_max  parameter  fixed        N       4000   force limit (the actuator's peak)
 *   2   xd_c   input      continuous   m/s     0      chassis velocity
 *   3   F_cmd  output     continuous   N       0      F_cmd = sat(-d_sky * xd_c, F_max)
 *
 * A sampled-data block like the bundle's controller: fmi2DoStep computes the demand from the
 * inputs set before it, and that is the output until the next step (no direct feedthrough; the
 * output keeps its start value 0 until the first step). The demand is a force in N: the map
 * (c_skyhook.map.json) says so and the master turns it into the actuator's voltage.
 *
 * Every FMI 2.0 CS function is exported; those it does not support (FMU state, derivatives,
 * asynchronous steps) return fmi2Error and log why. Log messages are string literals without
 * conversion specifications, so that hosts which format them and hosts which print them agree.
 *
 * Build: python examples/own-controller/build.py (cc -std=c99 -shared -fPIC against fmpy's
 * FMI 2 headers, zipped with the model description into CSkyhook.fmu).
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define SKYHOOK_GUID "{8d1c5f2a-4b7e-4c39-9e61-2f0a7b3c5d94}"

enum { VR_D_SKY = 0, VR_F_MAX = 1, VR_XD_C = 2, VR_F_CMD = 3, N_VARS = 4 };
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
        FAIL(m_, function ": not supported by CSkyhook");                        \
    } while (0)

static void defaults(Instance *m)
{
    m->v[VR_D_SKY] = 2000.0;
    m->v[VR_F_MAX] = 4000.0;
    m->v[VR_XD_C] = 0.0;
    m->v[VR_F_CMD] = 0.0;
    m->time = 0.0;
}

/* The control law: skyhook damping of the chassis velocity, saturated at F_max. */
static fmi2Real skyhook(const Instance *m)
{
    fmi2Real f = -m->v[VR_D_SKY] * m->v[VR_XD_C];
    if (f > m->v[VR_F_MAX]) return m->v[VR_F_MAX];
    if (f < -m->v[VR_F_MAX]) return -m->v[VR_F_MAX];
    return f;
}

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
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, SKYHOOK_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                              "fmi2Instantiate: CSkyhook is a co-simulation FMU and the GUID must be its own");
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
    if (!(m->v[VR_D_SKY] >= 0.0) || !isfinite(m->v[VR_D_SKY]))
        FAIL(m, "fmi2ExitInitializationMode: d_sky must be a finite number >= 0 N.s/m");
    if (!(m->v[VR_F_MAX] > 0.0) || !isfinite(m->v[VR_F_MAX]))
        FAIL(m, "fmi2ExitInitializationMode: F_max must be a finite number > 0 N");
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
        if (vr[i] >= N_VARS) FAIL(m, "fmi2GetReal: unknown value reference (CSkyhook has 0 to 3)");
        value[i] = m->v[vr[i]];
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
        if (vr[i] >= N_VARS) FAIL(m, "fmi2SetReal: unknown value reference (CSkyhook has 0 to 3)");
        if (vr[i] == VR_F_CMD) FAIL(m, "fmi2SetReal: F_cmd is an output");
        if ((vr[i] == VR_D_SKY || vr[i] == VR_F_MAX) && m->state == ST_STEP_COMPLETE)
            FAIL(m, "fmi2SetReal: d_sky and F_max are fixed after initialisation");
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
        if (nvr > 0) FAIL(m, #function ": CSkyhook has Real variables only");                            \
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
    if (!isfinite(m->v[VR_XD_C])) {
        LOG(m, fmi2Discard, "fmi2DoStep: the input xd_c is not a finite number");
        return fmi2Discard;
    }
    m->v[VR_F_CMD] = skyhook(m);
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
    (void)s;
    (void)value;
    UNSUPPORTED(c, "fmi2GetBooleanStatus");
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED(c, "fmi2GetStringStatus");
}
