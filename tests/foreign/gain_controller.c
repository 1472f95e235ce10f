/*
 * gain_controller.c -- a minimal FMI 2.0 Co-Simulation FMU written by hand in C
 * (not made by pythonfmu): modelIdentifier GainController.
 *
 *   vr  name    causality  variability  start
 *   0   k       parameter  fixed        0.0   gain, V per m (no unit declared)
 *   1   offset  parameter  fixed        0.0
 *   2   x_cw    input      continuous   0.0
 *   3   spare   input      continuous   0.0   meant to be left unconnected; unused
 *   4   u_v     output     continuous   -     u_v = k * x_cw + offset (initial="calculated")
 *
 * Stateless: u_v is recomputed whenever an input or parameter is set and in
 * fmi2DoStep, so it depends directly on x_cw (ModelStructure/Outputs).
 * The description is tests/foreign/GainController_modelDescription.xml; its guid
 * must equal GAIN_GUID below (build.py checks this before zipping).
 *
 * Every function of FMI 2.0 CS is exported; the ones this FMU does not support
 * (FMU state, directional derivatives, input/output derivatives, asynchronous
 * steps) return fmi2Error and log why.  Messages go through the host's logger;
 * each format argument is a string literal without conversion specifications (so
 * a printf-style host and a print-as-text host show the same text, and no user
 * text is ever a format).  Errors are always logged, life-cycle calls only while
 * debug logging is on (category logCalls).
 *
 * Build (see build.py):
 *   cc -std=c99 -Wall -Wextra -pedantic -O2 -shared -fPIC -I<fmpy>/c-code \
 *      gain_controller.c -o GainController.so
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define GAIN_GUID "{3f6d2b8e-9c41-4e7a-b5d2-0a8c6e1f4b27}"

enum { VR_K = 0, VR_OFFSET = 1, VR_X_CW = 2, VR_SPARE = 3, VR_U_V = 4, N_VARS = 5 };

typedef enum {
    ST_INSTANTIATED,
    ST_INIT_MODE,
    ST_STEP_COMPLETE, /* slaveInitialized */
    ST_TERMINATED
} ModelState;

typedef struct {
    fmi2CallbackFunctions cb; /* a copy: the host's struct need not outlive the call */
    char *name;
    fmi2Boolean logging_on;
    ModelState state;
    fmi2Real v[N_VARS];
    fmi2Real time;
} Instance;

static void *alloc_mem(const fmi2CallbackFunctions *cb, size_t n, size_t size)
{
    return cb->allocateMemory ? cb->allocateMemory(n, size) : calloc(n, size);
}

static void free_mem(const fmi2CallbackFunctions *cb, void *p)
{
    if (p == NULL) return;
    if (cb->freeMemory) cb->freeMemory(p);
    else free(p);
}

/* Logging: the message is always a string literal with no conversion specification,
   so it reads the same in a host that formats it (printf-style, as fmpy does) and in
   one that prints it as text (tests/foreign/host.c); user text never becomes a format. */
#define LOG(m, status, category, literal)                                                  \
    do {                                                                                   \
        if ((m)->cb.logger)                                                                \
            (m)->cb.logger((m)->cb.componentEnvironment, (m)->name, (status), (category),  \
                           "" literal);                                                    \
    } while (0)
#define FAIL(m, literal)                                   \
    do {                                                   \
        LOG((m), fmi2Error, "logStatusError", literal);    \
        return fmi2Error;                                  \
    } while (0)
#define INFO(m, literal)                                              \
    do {                                                              \
        if ((m)->logging_on) LOG((m), fmi2OK, "logCalls", literal);   \
    } while (0)

#define S(x) (1u << (x))
#define ANY_STATE (S(ST_INSTANTIATED) | S(ST_INIT_MODE) | S(ST_STEP_COMPLETE) | S(ST_TERMINATED))

/* m = the instance c, which must be in one of the states of the mask `allowed`. */
#define ENTER(m, c, function, allowed)                                                   \
    do {                                                                                 \
        (m) = (Instance *)(c);                                                           \
        if ((m) == NULL) return fmi2Error;                                               \
        if (!((allowed) & S((m)->state)))                                                \
            FAIL((m), function ": not allowed in the current state of the instance");    \
    } while (0)

#define BAD_VR(m, function)                                                                 \
    FAIL((m), function ": unknown value reference (GainController has only the Real "       \
                       "value references 0 to 4)")

static void compute(Instance *m)
{
    m->v[VR_U_V] = m->v[VR_K] * m->v[VR_X_CW] + m->v[VR_OFFSET];
}

/* ---------------------------------------------------------------- common */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    size_t i;
    Instance *m;
    ENTER(m, c, "fmi2SetDebugLogging", ANY_STATE);
    for (i = 0; i < nCategories; ++i) {
        if (categories == NULL || categories[i] == NULL ||
            (strcmp(categories[i], "logCalls") != 0 && strcmp(categories[i], "logStatusError") != 0))
            FAIL(m, "fmi2SetDebugLogging: unknown log category (known: logCalls, logStatusError)");
    }
    m->logging_on = loggingOn ? fmi2True : fmi2False;
    return fmi2OK;
}

static void reset_values(Instance *m)
{
    m->v[VR_K] = 0.0;
    m->v[VR_OFFSET] = 0.0;
    m->v[VR_X_CW] = 0.0;
    m->v[VR_SPARE] = 0.0;
    m->time = 0.0;
    compute(m);
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn)
{
    Instance *m;
    const char *name = instanceName ? instanceName : "";
    (void)fmuResourceLocation; /* this FMU has no resources */
    (void)visible;
    if (functions == NULL) return NULL;
#define REFUSE(literal)                                                                    \
    do {                                                                                   \
        if (functions->logger)                                                             \
            functions->logger(functions->componentEnvironment, name, fmi2Error,            \
                              "logStatusError", "fmi2Instantiate: " literal);              \
        return NULL;                                                                       \
    } while (0)
    if (instanceName == NULL || instanceName[0] == '\0') REFUSE("missing instance name");
    if (fmuType != fmi2CoSimulation) REFUSE("GainController supports Co-Simulation only");
    if (fmuGUID == NULL || strcmp(fmuGUID, GAIN_GUID) != 0)
        REFUSE("the GUID does not match this binary, which is " GAIN_GUID);
    m = (Instance *)alloc_mem(functions, 1, sizeof *m);
    if (m == NULL) REFUSE("out of memory");
    m->cb = *functions;
    m->name = (char *)alloc_mem(functions, strlen(instanceName) + 1, 1);
    if (m->name == NULL) {
        free_mem(functions, m);
        REFUSE("out of memory");
    }
#undef REFUSE
    strcpy(m->name, instanceName);
    m->logging_on = loggingOn ? fmi2True : fmi2False;
    m->state = ST_INSTANTIATED;
    reset_values(m);
    INFO(m, "fmi2Instantiate");
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *m = (Instance *)c;
    fmi2CallbackFunctions cb;
    if (m == NULL) return;
    INFO(m, "fmi2FreeInstance");
    cb = m->cb;
    free_mem(&cb, m->name);
    free_mem(&cb, m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *m;
    (void)toleranceDefined;
    (void)tolerance;
    ENTER(m, c, "fmi2SetupExperiment", S(ST_INSTANTIATED));
    if (!isfinite(startTime)) FAIL(m, "fmi2SetupExperiment: startTime is not finite");
    if (stopTimeDefined && !(stopTime >= startTime)) FAIL(m, "fmi2SetupExperiment: stopTime is before startTime");
    m->time = startTime;
    INFO(m, "fmi2SetupExperiment");
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *m;
    ENTER(m, c, "fmi2EnterInitializationMode", S(ST_INSTANTIATED));
    m->state = ST_INIT_MODE;
    INFO(m, "fmi2EnterInitializationMode");
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *m;
    ENTER(m, c, "fmi2ExitInitializationMode", S(ST_INIT_MODE));
    compute(m);
    m->state = ST_STEP_COMPLETE;
    INFO(m, "fmi2ExitInitializationMode");
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *m;
    ENTER(m, c, "fmi2Terminate", S(ST_STEP_COMPLETE));
    m->state = ST_TERMINATED;
    INFO(m, "fmi2Terminate");
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *m;
    ENTER(m, c, "fmi2Reset", ANY_STATE);
    m->state = ST_INSTANTIATED;
    reset_values(m);
    INFO(m, "fmi2Reset");
    return fmi2OK;
}

/* ---------------------------------------------------------------- values */

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    size_t i;
    Instance *m;
    ENTER(m, c, "fmi2GetReal", ANY_STATE);
    if (nvr > 0 && (vr == NULL || value == NULL)) FAIL(m, "fmi2GetReal: NULL array");
    for (i = 0; i < nvr; ++i)
        if (vr[i] >= N_VARS) BAD_VR(m, "fmi2GetReal");
    for (i = 0; i < nvr; ++i) value[i] = m->v[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    size_t i;
    Instance *m;
    ENTER(m, c, "fmi2SetReal", S(ST_INSTANTIATED) | S(ST_INIT_MODE) | S(ST_STEP_COMPLETE));
    if (nvr > 0 && (vr == NULL || value == NULL)) FAIL(m, "fmi2SetReal: NULL array");
    /* check everything first so that a refused call changes nothing */
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= N_VARS) BAD_VR(m, "fmi2SetReal");
        if (vr[i] == VR_U_V) FAIL(m, "fmi2SetReal: u_v is an output and cannot be set");
        if ((vr[i] == VR_K || vr[i] == VR_OFFSET) && m->state == ST_STEP_COMPLETE)
            FAIL(m, "fmi2SetReal: k and offset are fixed parameters, set them before fmi2ExitInitializationMode");
    }
    for (i = 0; i < nvr; ++i) m->v[vr[i]] = value[i];
    compute(m);
    return fmi2OK;
}

/* This FMU has no Integer, Boolean or String variables: only empty calls succeed. */
#define NO_VARIABLES(function)                         \
    Instance *m;                                       \
    (void)vr;                                          \
    (void)value;                                       \
    ENTER(m, c, function, ANY_STATE);                  \
    if (nvr == 0) return fmi2OK;                       \
    BAD_VR(m, function)

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    NO_VARIABLES("fmi2GetInteger");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    NO_VARIABLES("fmi2GetBoolean");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    NO_VARIABLES("fmi2GetString");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    NO_VARIABLES("fmi2SetInteger");
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    NO_VARIABLES("fmi2SetBoolean");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    NO_VARIABLES("fmi2SetString");
}

/* ---------------------------------------------------------------- unsupported: FMU state, derivatives */

#define UNSUPPORTED(function)                                                                   \
    do {                                                                                        \
        Instance *m_ = (Instance *)c;                                                           \
        if (m_ == NULL) return fmi2Error;                                                       \
        FAIL(m_, function ": not supported by GainController (see the capability flags of its " \
                          "modelDescription.xml)");                                             \
    } while (0)

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    UNSUPPORTED("fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    UNSUPPORTED("fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    UNSUPPORTED("fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    UNSUPPORTED("fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[], size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    UNSUPPORTED("fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    UNSUPPORTED("fmi2DeSerializeFMUstate");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
                                        const fmi2ValueReference vKnown_ref[], size_t nKnown,
                                        const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    UNSUPPORTED("fmi2GetDirectionalDerivative");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    UNSUPPORTED("fmi2SetRealInputDerivatives");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    UNSUPPORTED("fmi2GetRealOutputDerivatives");
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *m;
    (void)noSetFMUStatePriorToCurrentPoint;
    ENTER(m, c, "fmi2DoStep", S(ST_STEP_COMPLETE));
    if (!isfinite(currentCommunicationPoint) || !isfinite(communicationStepSize) || !(communicationStepSize > 0))
        FAIL(m, "fmi2DoStep: the communication point must be finite and the step positive");
    compute(m);
    m->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    Instance *m;
    ENTER(m, c, "fmi2CancelStep", ANY_STATE);
    FAIL(m, "fmi2CancelStep: fmi2DoStep never returns fmi2Pending here, so there is nothing to cancel");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED("fmi2GetStatus");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *m;
    ENTER(m, c, "fmi2GetRealStatus", ANY_STATE);
    if (s != fmi2LastSuccessfulTime || value == NULL)
        FAIL(m, "fmi2GetRealStatus: only fmi2LastSuccessfulTime is available");
    *value = m->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED("fmi2GetIntegerStatus");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *m;
    ENTER(m, c, "fmi2GetBooleanStatus", ANY_STATE);
    if (s != fmi2Terminated || value == NULL) FAIL(m, "fmi2GetBooleanStatus: only fmi2Terminated is available");
    *value = fmi2False; /* the slave never asks to end the simulation */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    UNSUPPORTED("fmi2GetStringStatus");
}
