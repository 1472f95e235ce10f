#include <math.h>
#include <string.h>

#include "fmi2Functions.h"

#include "container.h"
#include "logger.h"

/*
 * FMI-2.0 implementation
 */

/*----------------------------------------------------------------------------
                               U T I L I T I E S
----------------------------------------------------------------------------*/

/* unimplemented fmi2 functions */
#define __NOT_IMPLEMENTED__                                                                                 \
    logger_message(&((container_t *)c)->logger, LOGGER_LEVEL_ERROR, "Function '%s' is not implemented", __func__);  \
    return fmi2Error;

#define ASSERT_CONTAINER_STATE(_container, _state)                                  \
    if (_container->state != _state) {                                              \
    	logger_message(&(_container)->logger, LOGGER_LEVEL_ERROR, "Must be in state %s to call %s", #_state, __func__); \
        return fmi2Error;                                                           \
    }

/*----------------------------------------------------------------------------
               F M I 2   F U N C T I O N S   ( G E N E R A L )
----------------------------------------------------------------------------*/

const char* fmi2GetTypesPlatform(void) {
    return fmi2TypesPlatform;
}


const char* fmi2GetVersion(void) {
    return fmi2Version;
}


fmi2Status  fmi2SetDebugLogging(fmi2Component c,
    fmi2Boolean loggingOn,
    size_t nCategories,
    const fmi2String categories[]) {

    container_t* container = (container_t*)c;

    (void)nCategories; /* unused parameter */
    (void)categories; /* unused parameter */

    container->logger.debug = loggingOn;

    return fmi2OK;
}


fmi2Component fmi2Instantiate(fmi2String instanceName,
    fmi2Type fmuType,
    fmi2String fmuGUID,
    fmi2String fmuResourceLocation,
    const fmi2CallbackFunctions* functions,
    fmi2Boolean visible,
    fmi2Boolean loggingOn) {
    (void)visible; /* unused parameter */

    if (!functions)
        return NULL;

    /* NULL on an allocation failure: no logger yet to report it */
    container_t *container = container_new(instanceName, fmuGUID, 2);
    if (!container)
        return NULL;

    const logger_t *logger = &container->logger;
    logger_function_t container_logger;
    container_logger.logger_fmi2 = functions->logger;
    if (functions->allocateMemory) {
        container->allocate_memory = functions->allocateMemory;
        container->free_memory = functions->freeMemory;
    }
    logger_init(&container->logger, FMU_2, container_logger, functions->componentEnvironment,
                container->instance_name, loggingOn);
    /* logging is available starting this point ! */

    if (fmuType != fmi2CoSimulation) {
        LOGGER_ERROR("Only CoSimulation mode is supported.");
        container_free(container);
        return NULL;
    }

    LOGGER_DEBUG("Container model loading...");

    if (container_configure(container, fmuResourceLocation)) {
        LOGGER_ERROR("Cannot read container configuration.");
        container_free(container);
        return NULL;
    }
    LOGGER_DEBUG("Container configuration read.");

    container->state = CONTAINER_STATE_INSTANTIATED;
    
    return container;
}


void fmi2FreeInstance(fmi2Component c) {
    container_t* container = (container_t*)c;
    if (!container)
        return;     /* FMI-2.0: the call is ignored */
    const logger_t *logger = &container->logger;

    LOGGER_DEBUG("Container instance '%s' release", container->instance_name);
    container_free(container);

    return;
}


fmi2Status fmi2SetupExperiment(fmi2Component c,
    fmi2Boolean toleranceDefined,
    fmi2Real tolerance,
    fmi2Real startTime,
    fmi2Boolean stopTimeDefined,
    fmi2Real stopTime) {
    container_t* container = (container_t*)c;

    ASSERT_CONTAINER_STATE(container, CONTAINER_STATE_INSTANTIATED);

    if (container_setup_experiment(container, toleranceDefined, tolerance,  startTime, stopTimeDefined, stopTime) != FMU_STATUS_OK)
        return fmi2Error;

    return fmi2OK;
}


fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    container_t* container = (container_t*)c;

    ASSERT_CONTAINER_STATE(container, CONTAINER_STATE_INSTANTIATED);

    if (container_enter_initialization_mode(container) != FMU_STATUS_OK) 
        return fmi2Error;
    
    container->state = CONTAINER_STATE_INITIALIZATION_MODE;

    return fmi2OK;
}


fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    container_t* container = (container_t*)c;

    ASSERT_CONTAINER_STATE(container, CONTAINER_STATE_INITIALIZATION_MODE);

    if (container_exit_initialization_mode(container) != FMU_STATUS_OK)
        return fmi2Error;

    container->state = CONTAINER_STATE_STEP_MODE; /* event mode is already handled */

    return fmi2OK;
}


fmi2Status fmi2Terminate(fmi2Component c) {
    container_t* container = (container_t*)c;

    container->state = CONTAINER_STATE_TERMINATED;

    if (container_terminate(container)!= FMU_STATUS_OK)
        return fmi2Error;
 
    return fmi2OK;
}


fmi2Status fmi2Reset(fmi2Component c) {
    container_t* container = (container_t*)c;

    if (container_reset(container) != FMU_STATUS_OK)
        return fmi2Error;

    container->state = CONTAINER_STATE_INSTANTIATED;

    return fmi2OK;
}


/* Getting and setting variable values */
#define FMI_GETTER(type, fmi_type, function_name)                                                                       \
fmi2Status fmi2Get ## fmi_type (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2 ## fmi_type value[]) { \
    container_t* container = (container_t*)c;                                                                           \
    const logger_t *logger = &container->logger;                                                                        \
                                                                                                                        \
    for (size_t i = 0; i < nvr; i += 1) {                                                                               \
        const uint32_t local_vr = vr[i] & 0xFFFFFF;                                                                     \
        const container_port_t *port = &container->port_ ##type [local_vr];                                             \
        const int fmu_id = port->links[0].fmu_id;                                                                       \
        const fmu_vr_t fmu_vr = port->links[0].fmu_vr;                                                                  \
                                                                                                                        \
        if (fmu_id < 0) {                                                                                               \
            if (fmu_vr >= container->nb_local_ ## type) {                                                               \
                LOGGER_ERROR("Container: failed to get " #fmi_type " vr=%d. Out of bounds access.", fmu_vr);            \
                return fmi2Error;                                                                                       \
            }                                                                                                           \
            value[i] = container-> type [fmu_vr];                                                                       \
        } else {                                                                                                        \
            const fmu_t *fmu = &container->fmu[fmu_id];                                                                 \
                                                                                                                        \
            fmu_status_t status = function_name (fmu, &fmu_vr, 1, &value[i], 1);                                        \
            if (status != FMU_STATUS_OK) {                                                                              \
                LOGGER_ERROR("Container: FMU '%s' failed to get " #fmi_type " vr=%d.", fmu->name, fmu_vr);              \
                return fmi2Error;                                                                                       \
            }                                                                                                           \
        }                                                                                                               \
    }                                                                                                                   \
                                                                                                                        \
    return fmi2OK;                                                                                                      \
}


FMI_GETTER(reals64,     Real,       fmuGetReal64)
FMI_GETTER(integers32,  Integer,    fmuGetInteger32)
FMI_GETTER(booleans,    Boolean,    fmuGetBoolean)
FMI_GETTER(strings,     String,     fmuGetString)
#undef FMI_GETTER

#define FMI_SETTER(type, fmi_type, function_name)                                                                               \
fmi2Status fmi2Set ## fmi_type (fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2 ## fmi_type value[]) {   \
    container_t* container = (container_t*)c;                                                                                   \
    const logger_t *logger = &container->logger;                                                                                \
                                                                                                                                \
    for (size_t i = 0; i < nvr; i += 1) {                                                                                       \
        const uint32_t local_vr = vr[i] & 0xFFFFFF;                                                                             \
        container_port_t *port = &container->port_ ##type [local_vr];                                                           \
        for(unsigned long j = 0; j < port->nb; j += 1) {                                                                        \
            if (container->step_pending) {      /* a step of the container is pending: applied after it */                      \
                port->deferred = true;                                                                                          \
                break;                                                                                                          \
            }                                                                                                                   \
            const int fmu_id = port->links[j].fmu_id;                                                                           \
            const fmu_vr_t fmu_vr = port->links[j].fmu_vr;                                                                      \
                                                                                                                                \
            if (fmu_id < 0) {                                                                                                   \
                if (fmu_vr >= container->nb_local_ ## type) {                                                                   \
                    LOGGER_ERROR("Container: failed to set " #fmi_type " vr=%d. Out of bounds access.", fmu_vr);                \
                    return fmi2Error;                                                                                           \
                }                                                                                                               \
                container-> type [fmu_vr] = value[i];                                                                           \
            } else {                                                                                                            \
                const fmu_t* fmu = &container->fmu[fmu_id];                                                                     \
                                                                                                                                \
                fmu_status_t status = function_name (fmu, &fmu_vr, 1, &value[i], 1);                                            \
                if (status != FMU_STATUS_OK) {                                                                                  \
                    LOGGER_ERROR("Container: FMU '%s' failed to set " #fmi_type " vr=%d.", fmu->name, fmu_vr);                  \
                    return fmi2Error;                                                                                           \
                }                                                                                                               \
            }                                                                                                                   \
        }                                                                                                                       \
        if (container_cache_ ## type(container, port, &value[i], 1) < 0)                                                        \
            return fmi2Error;                                                                                                   \
    }                                                                                                                           \
                                                                                                                                \
    return fmi2OK;                                                                                                              \
}


FMI_SETTER(reals64,     Real,       fmuSetReal64)
FMI_SETTER(integers32,  Integer,    fmuSetInteger32)
FMI_SETTER(booleans,    Boolean,    fmuSetBoolean)

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
    container_t* container = (container_t*)c;
    const logger_t *logger = &container->logger;
 
    for(size_t i = 0; i < nvr; i += 1) {
        const uint32_t local_vr = vr[i] & 0xFFFFFF;
        container_port_t* port = &container->port_strings[local_vr];
        for(unsigned long j = 0; j < port->nb; j += 1) {
            if (container->step_pending) {      /* a step of the container is pending: applied after it */
                port->deferred = true;
                break;
            }
            const int fmu_id = port->links[j].fmu_id;

            if (fmu_id < 0) {
                free(container->strings[local_vr]);
                container->strings[local_vr] = strdup(value[i]);
            } else {
                const fmu_t* fmu = &container->fmu[fmu_id];
                const fmi2ValueReference fmu_vr = port->links[j].fmu_vr;
                
                fmu_status_t status = fmuSetString(fmu, &fmu_vr, 1, &value[i], 1);
                if (status != FMU_STATUS_OK) {
                    LOGGER_ERROR("Container: FMU '%s' failed to set string vr=%d.", fmu->name, fmu_vr);
                    return fmi2Error;
                }
            }
        }
        if (container_cache_strings(container, port, &value[i], 1) < 0)
            return fmi2Error;
    }
    return fmi2OK;
}

#undef FMI_SETTER


/* Getting and setting the internal FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    (void)c; /* unused parameter */
    (void)FMUstate; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate  FMUstate) {
    (void)c; /* unused parameter */
    (void)FMUstate; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* FMUstate) {
    (void)c; /* unused parameter */
    (void)FMUstate; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate  FMUstate, size_t* size) {
    (void)c; /* unused parameter */
    (void)FMUstate; /* unused parameter */
    (void)size; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate  FMUstate, fmi2Byte serializedState[], size_t size) {
    (void)c; /* unused parameter */
    (void)FMUstate; /* unused parameter */
    (void)serializedState; /* unused parameter */
    (void)size; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size, fmi2FMUstate* FMUstate) {
    (void)c; /* unused parameter */
    (void)serializedState; /* unused parameter */
    (void)size; /* unused parameter */
    (void)FMUstate; /* unused parameter */

    __NOT_IMPLEMENTED__
}


/* Getting partial derivatives */
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
    const fmi2ValueReference vUnknown_ref[], size_t nUnknown,
    const fmi2ValueReference vKnown_ref[], size_t nKnown,
    const fmi2Real dvKnown[],
    fmi2Real dvUnknown[]) {
    (void)c; /* unused parameter */
    (void)vUnknown_ref; /* unused parameter */
    (void)nUnknown; /* unused parameter */
    (void)vKnown_ref; /* unused parameter */
    (void)nKnown; /* unused parameter */
    (void)dvKnown; /* unused parameter */
    (void)dvUnknown; /* unused parameter */
    
    __NOT_IMPLEMENTED__
}


fmi2Status fmi2SetRealInputDerivatives(fmi2Component c,
    const fmi2ValueReference vr[], size_t nvr,
    const fmi2Integer order[],
    const fmi2Real value[]) {
    (void)c; /* unused parameter */
    (void)vr; /* unused parameter */
    (void)nvr; /* unused parameter */
    (void)order; /* unused parameter */
    (void)value; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c,
    const fmi2ValueReference vr[], size_t nvr,
    const fmi2Integer order[],
    fmi2Real value[]) {
    (void)c; /* unused parameter */
    (void)vr; /* unused parameter */
    (void)nvr; /* unused parameter */
    (void)order; /* unused parameter */
    (void)value; /* unused parameter */

        __NOT_IMPLEMENTED__
}


/*----------------------------------------------------------------------------
          F M I 2   F U N C T I O N S   ( C O S I M U L A T I O N )
----------------------------------------------------------------------------*/

fmi2Status fmi2DoStep(fmi2Component c,
    fmi2Real currentCommunicationPoint,
    fmi2Real communicationStepSize,
    fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    
    (void)noSetFMUStatePriorToCurrentPoint; /* unused parameter */
    
    container_t *container = (container_t*)c;

    ASSERT_CONTAINER_STATE(container, CONTAINER_STATE_STEP_MODE);

    if (container_step_refused(container, currentCommunicationPoint, communicationStepSize))
        return fmi2Error;       /* adaptive-suspension: nothing computed, the container stays where it is */

    if (container_do_step(container, currentCommunicationPoint, communicationStepSize) != FMU_STATUS_OK)
        return fmi2Error;

    return fmi2OK;
}


fmi2Status fmi2CancelStep(fmi2Component c) {
    (void)c; /* unused parameter */

    __NOT_IMPLEMENTED__
}


/*
 *  Can be called when the fmi2DoStep function returned 
 * fmi2Pending. The function delivers fmi2Pending if 
 * the computation is not finished. Otherwise the function 
 * returns the result of the asynchronously executed 
 * fmi2DoStep call.
 */
fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value) {
    (void)c; /* unused parameter */
    (void)s; /* unused parameter */
    (void)value; /* unused parameter */

    __NOT_IMPLEMENTED__
}


/*
 * Returns the end time of the last successfully completed 
 * communication step. Can be called after 
 * fmi2DoStep(..) returned fmi2Discard.
 */
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value) {
    container_t *container = (container_t*)c;

    if (s == fmi2LastSuccessfulTime) {
        /* adaptive-suspension: where the container is (its FMUs are all there); it asked the embedded FMUs, and
           used an unset value when one of them does not answer */
        *value = container->start_time + container->time_step * (double)container->nb_steps;
        return fmi2OK;
    }

    return fmi2Error;
}


fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value) {
    (void)c; /* unused parameter */
    (void)s; /* unused parameter */
    (void)value; /* unused parameter */

    __NOT_IMPLEMENTED__
}


/*
 * Returns fmi2True, if the slave wants to terminate the 
 * simulation. Can be called after fmi2DoStep(..)
 * returned fmi2Discard. Use 
 * fmi2LastSuccessfulTime to determine the time 
 * instant at which the slave terminated.
 */
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value) {

    container_t *container = (container_t*)c;

    if (s == fmi2Terminated) {
        for(int i = 0; i < container->nb_fmu; i += 1) {
            fmuGetBooleanStatus(&container->fmu[i], s, value);
            if (*value != fmi2True)
                break;
        }
        return fmi2OK;
    }

    return fmi2Error;
}


/*
 * Can be called when the fmi2DoStep function returned 
 * fmi2Pending. The function delivers a string which 
 * informs about the status of the currently running 
 * asynchronous fmi2DoStep computation.
 */
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value) {
    (void)c; /* unused parameter */
    (void)s; /* unused parameter */
    (void)value; /* unused parameter */

    __NOT_IMPLEMENTED__
}


/*----------------------------------------------------------------------------
        F M I 2   F U N C T I O N S   ( M O D E L   E X C H A N G E )
----------------------------------------------------------------------------*/

/* The container only exposes a Co-Simulation interface. */

fmi2Status fmi2EnterEventMode(fmi2Component c) {
    (void)c; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo* fmi2eventInfo) {
    (void)c; /* unused parameter */
    (void)fmi2eventInfo; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c) {
    (void)c; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2CompletedIntegratorStep(fmi2Component c,
    fmi2Boolean noSetFMUStatePriorToCurrentPoint,
    fmi2Boolean* enterEventMode,
    fmi2Boolean* terminateSimulation) {
    (void)c; /* unused parameter */
    (void)noSetFMUStatePriorToCurrentPoint; /* unused parameter */
    (void)enterEventMode; /* unused parameter */
    (void)terminateSimulation; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time) {
    (void)c; /* unused parameter */
    (void)time; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx) {
    (void)c; /* unused parameter */
    (void)x; /* unused parameter */
    (void)nx; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx) {
    (void)c; /* unused parameter */
    (void)derivatives; /* unused parameter */
    (void)nx; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni) {
    (void)c; /* unused parameter */
    (void)eventIndicators; /* unused parameter */
    (void)ni; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx) {
    (void)c; /* unused parameter */
    (void)x; /* unused parameter */
    (void)nx; /* unused parameter */

    __NOT_IMPLEMENTED__
}


fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx) {
    (void)c; /* unused parameter */
    (void)x_nominal; /* unused parameter */
    (void)nx; /* unused parameter */

    __NOT_IMPLEMENTED__
}
