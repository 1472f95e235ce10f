#include <stdarg.h>
#include <string.h>

#include "config.h" /* for STRLCAT/STRLCPY */
#include "convert.h"
#include "container.h"
#include "fmu.h"
#include "logger.h"
#include "profile.h"

//#define DEBUG

/*
 * FMI-importer supporting FMI-2.0 and FMI-3.0. FMUs are handled through fmu_t pointers.
 */

/* Shared per-type IO translation loops. Defined at file scope so the plain and
   the continuous-only exchange functions share one implementation. */
#define SET_INPUT(variable, fmi_type, c_type)                                                       \
    for (unsigned long i = 0; i < fmu_io-> variable .in.nb; i += 1) {                               \
        const unsigned int fmu_vr = fmu_io->   variable .in.translations[i].fmu_vr;                 \
        const unsigned int local_vr = fmu_io-> variable .in.translations[i].vr;                     \
        const unsigned int dimension = fmu_io->variable .in.translations[i].dimension;              \
        status = fmuSet ## fmi_type (fmu, &fmu_vr, 1, &container-> variable [local_vr], dimension); \
        if (status != FMU_STATUS_OK)                                                                \
            return status;                                                                          \
    }

#define GET_OUTPUT(variable, fmi_type, c_type)                                                      \
    for (size_t i = 0; i < fmu_io-> variable .out.nb; i += 1) {                                     \
        const fmu_vr_t fmu_vr = fmu_io-> variable .out.translations[i].fmu_vr;                      \
        const fmu_vr_t local_vr = fmu_io-> variable .out.translations[i].vr;                        \
        const unsigned int dimension = fmu_io-> variable .out.translations[i].dimension;            \
        status = fmuGet ## fmi_type (fmu, &fmu_vr, 1, &container-> variable [local_vr], dimension); \
        if (status != FMU_STATUS_OK)                                                                \
            return status;                                                                          \
    }


fmu_status_t fmu_set_inputs(const fmu_t* fmu) {
    fmu_status_t status = FMU_STATUS_OK;
    const container_t* container = fmu->container;
#ifdef DEBUG
    const logger_t *logger = &container->logger;
#endif
    const fmu_io_t* fmu_io = &fmu->fmu_io;
#ifdef DEBUG
        LOGGER_DEBUG("[DEBUG] Time=%e | fmu_set_inputs(%s)", fmu->container->time, fmu->name);
#endif

    FOR_ALL_NUMERIC_TYPES(SET_INPUT)

    /* strings: Need to add a (cast) to avoid a warning */
    for (unsigned long i = 0; i < fmu_io->strings.in.nb; i += 1) {
        const unsigned int fmu_vr = fmu_io->strings.in.translations[i].fmu_vr;
        const unsigned int local_vr = fmu_io->strings.in.translations[i].vr;
        const unsigned int dimension = fmu_io->strings.in.translations[i].dimension;
        status = fmuSetString(fmu, &fmu_vr, 1, (const char *const*)&container->strings[local_vr], dimension);
        if (status != FMU_STATUS_OK)
            return status;
    }

    /* binaries: Need to add size parameter */
    for (unsigned long i = 0; i < fmu_io->binaries.in.nb; i += 1) {
        const unsigned int fmu_vr = fmu_io->binaries.in.translations[i].fmu_vr;
        const unsigned int local_vr = fmu_io->binaries.in.translations[i].vr;
        const unsigned int dimension = fmu_io->binaries.in.translations[i].dimension;
        status = fmuSetBinary(fmu, &fmu_vr, 1, &container->binaries[local_vr].size,
                              (const uint8_t *const*)&container->binaries[local_vr].data, dimension);
        if (status != FMU_STATUS_OK)
            return status;
    }

    return status;
}

fmu_status_t fmu_set_clocks(const fmu_t* fmu) {
    fmu_status_t status = FMU_STATUS_OK;
    const container_t* container = fmu->container;
    const fmu_io_t* fmu_io = &fmu->fmu_io;

    /* clocks: set active clocks only */
    for (unsigned long i = 0; i < fmu_io->clocks.in.nb; i += 1) {
        const unsigned int fmu_vr = fmu_io->clocks.in.translations[i].fmu_vr;
        const unsigned int local_vr = fmu_io->clocks.in.translations[i].vr;
        if (container->clocks[local_vr]) {
            status = fmuSetClock(fmu, &fmu_vr, 1, &container->clocks[local_vr]);
            if (status != FMU_STATUS_OK)
                return status;
        }
    }

    return FMU_STATUS_OK;
}


fmu_status_t fmu_set_clocked_inputs(const fmu_t* fmu) {
    fmu_status_t status = FMU_STATUS_OK;
    const container_t* container = fmu->container;
#ifdef DEBUG
    const logger_t *logger = &container->logger;
#endif
    const fmu_io_t* fmu_io = &fmu->fmu_io;

#ifdef DEBUG
    LOGGER_DEBUG("[DEBUG] time=%e | fmu_set_clocked_inputs(fmu=%s)", fmu->container->time, fmu->name);
#endif


#define SET_CLOCKED_INPUT(variable, fmi_type, c_type)                                                       \
    for (unsigned long i = 0; i < fmu_io->clocked_ ## variable .nb_in; i += 1) {                            \
        fmu_clocked_port_t *clocked_port = &fmu_io->clocked_ ## variable .in[i];                            \
        if (container->clocks[clocked_port->clock_vr]) {                                                    \
            for(unsigned long j=0; j < clocked_port->translations_list.nb; j += 1) {                        \
                const unsigned int fmu_vr = clocked_port->translations_list.translations[j].fmu_vr;         \
                const unsigned int local_vr = clocked_port->translations_list.translations[j].vr;           \
                const unsigned int dimension = clocked_port->translations_list.translations[j].dimension;   \
                status = fmuSet ## fmi_type (fmu, &fmu_vr, 1, &container-> variable [local_vr], dimension); \
                if (status != FMU_STATUS_OK)                                                                \
                    return status;                                                                          \
            }                                                                                               \
        }                                                                                                   \
    }
    /*
     * CLOCKED INPUTs
     */
    FOR_ALL_NUMERIC_TYPES(SET_CLOCKED_INPUT)

    /* strings: Need to add a (cast) to avoid a warning */
    for (unsigned long i = 0; i < fmu_io->clocked_strings.nb_in; i += 1) {
        fmu_clocked_port_t *clocked_port = &fmu_io->clocked_strings.in[i];
        if (container->clocks[clocked_port->clock_vr]) {
            for(unsigned long j=0; j < clocked_port->translations_list.nb; j += 1) {
                const unsigned int fmu_vr = clocked_port->translations_list.translations[j].fmu_vr;
                const unsigned int local_vr = clocked_port->translations_list.translations[j].vr;
                const unsigned int dimension = clocked_port->translations_list.translations[j].dimension;
                status = fmuSetString(fmu, &fmu_vr, 1, (const char *const*)&container->strings[local_vr], dimension);
                if (status != FMU_STATUS_OK)
                    return status;
            }
        }
    }

    /* binaries: Need to add size parameter */
    for (unsigned long i = 0; i < fmu_io->clocked_binaries.nb_in; i += 1) {
        fmu_clocked_port_t *clocked_port = &fmu_io->clocked_binaries.in[i];
        if (container->clocks[clocked_port->clock_vr]) {
            for(unsigned long j=0; j < clocked_port->translations_list.nb; j += 1) {
                const unsigned int fmu_vr = clocked_port->translations_list.translations[j].fmu_vr;
                const unsigned int local_vr = clocked_port->translations_list.translations[j].vr;
                const unsigned int dimension = clocked_port->translations_list.translations[j].dimension;
                status = fmuSetBinary(fmu, &fmu_vr, 1, &container->binaries[local_vr].size,
                        (const uint8_t *const*)&container->binaries[local_vr].data, dimension);
                if (status != FMU_STATUS_OK)
                    return status;
            }
        }
    }

#undef SET_CLOCKED_INPUT

    return status;
}


fmu_status_t fmu_get_outputs(const fmu_t* fmu) {
    container_t* container = fmu->container;
    const logger_t *logger = &container->logger;
    const fmu_io_t* fmu_io = &fmu->fmu_io;
    fmu_status_t status = FMU_STATUS_OK;

#ifdef DEBUG
    LOGGER_DEBUG("[DEBUG] time=%e | fmu_get_outputs(fmu=%s)", fmu->container->time, fmu->name);
#endif

    FOR_ALL_NUMERIC_TYPES(GET_OUTPUT)

    /* strings */
    for (size_t i = 0; i < fmu_io->strings.out.nb; i += 1) {
            const fmu_vr_t fmu_vr = fmu_io->strings.out.translations[i].fmu_vr;
            const fmu_vr_t local_vr = fmu_io->strings.out.translations[i].vr;
            const unsigned int dimension = fmu_io->strings.out.translations[i].dimension;

            status = fmuGetString(fmu, &fmu_vr, 1, container->strings_tmp, dimension);
            if (status != FMU_STATUS_OK)
                return status;

            for(unsigned int j = 0; j < dimension; j += 1) {
                free(container->strings[local_vr + j]);
                container->strings[local_vr + j] = strdup(container->strings_tmp[j]);
            }
    }

    /* binaries */
    for (size_t i = 0; i < fmu_io->binaries.out.nb; i += 1) {
            const fmu_vr_t fmu_vr = fmu_io->binaries.out.translations[i].fmu_vr;
            const fmu_vr_t local_vr = fmu_io->binaries.out.translations[i].vr;
            const unsigned int dimension = fmu_io->binaries.out.translations[i].dimension;
            status = fmuGetBinary(fmu, &fmu_vr, 1, container->binaries_size_tmp, container->binaries_tmp, dimension);
            if (status != FMU_STATUS_OK)
                return status;
            for(unsigned int j=0; j < dimension; j += 1) {
                size_t size = container->binaries_size_tmp[j];
                if (container->binaries[local_vr + j].max_size < size) {
                    free(container->binaries[local_vr + j].data);
                    container->binaries[local_vr + j].data = malloc(size * sizeof(*container->binaries[local_vr + j].data));
                    if (! container->binaries[local_vr + j].data) {
                        LOGGER_ERROR("Cannot allocate memory for get output.");
                        return FMU_STATUS_ERROR;
                    }
                    container->binaries[local_vr + j].max_size = size;
                }
                memcpy(container->binaries[local_vr + j].data, container->binaries_tmp[j], size);
                container->binaries[local_vr + j].size = size;
            }
        }

    /* cast conversion between local variables */
    convert_proceed(fmu->container, fmu->conversions);

    return status;
}


/*
 * Continuous Time Mode variants: exchange ONLY the continuous (real) couplings.
 * Per FMI-2.0 2.1.3, discrete variables (booleans/integers) may only be set/get
 * in Event or Initialization Mode; exchanging them in Continuous Time Mode is
 * illegal and corrupts the target FMU (e.g. a bounce "reset" edge detector).
 */
fmu_status_t fmu_set_continuous_inputs(const fmu_t* fmu) {
    fmu_status_t status = FMU_STATUS_OK;
    const container_t* container = fmu->container;
    const fmu_io_t* fmu_io = &fmu->fmu_io;

    SET_INPUT(reals64, Real64, double)
    SET_INPUT(reals32, Real32, float)

    return status;
}


fmu_status_t fmu_get_continuous_outputs(const fmu_t* fmu) {
    container_t* container = fmu->container;
    const fmu_io_t* fmu_io = &fmu->fmu_io;
    fmu_status_t status = FMU_STATUS_OK;

    GET_OUTPUT(reals64, Real64, double)
    GET_OUTPUT(reals32, Real32, float)

    /* cast conversion between local variables */
    convert_proceed(fmu->container, fmu->conversions);

    return status;
}

#undef SET_INPUT
#undef GET_OUTPUT

    
fmu_status_t fmu_get_clocked_outputs(const fmu_t* fmu) {
    container_t* container = fmu->container;
    const logger_t *logger = &container->logger;
    const fmu_io_t* fmu_io = &fmu->fmu_io;
    fmu_status_t status = FMU_STATUS_OK;

#ifdef DEBUG
    LOGGER_DEBUG("[DEBUG] time=%e | fmu_get_clocked_outputs(fmu=%s)", fmu->container->time, fmu->name);
#endif

    for (size_t i = 0; i < fmu_io->clocks.out.nb; i += 1) {
        const fmu_vr_t fmu_vr = fmu_io->clocks.out.translations[i].fmu_vr;
        const fmu_vr_t local_vr = fmu_io->clocks.out.translations[i].vr;
        status = fmuGetClock(fmu, &fmu_vr, 1, &container->clocks[local_vr]);
        if (status != FMU_STATUS_OK)
            return status;
    }

    /*
     * CLOCKED OUTPUTs
     */

#define GET_CLOCKED_OUTPUT(variable, fmi_type, c_type)                                                      \
    for (unsigned long i = 0; i < fmu_io->clocked_ ## variable .nb_out; i += 1) {                           \
        fmu_clocked_port_t *clocked_port = &fmu_io->clocked_ ## variable .out[i];                           \
        if (container->clocks[clocked_port->clock_vr]) {                                                    \
            for(unsigned long j=0; j < clocked_port->translations_list.nb; j += 1) {                        \
                const unsigned int fmu_vr = clocked_port->translations_list.translations[j].fmu_vr;         \
                const unsigned int local_vr = clocked_port->translations_list.translations[j].vr;           \
                const unsigned int dimension = clocked_port->translations_list.translations[j].dimension;   \
                status = fmuGet ## fmi_type (fmu, &fmu_vr, 1, &container-> variable [local_vr], dimension); \
                if (status != FMU_STATUS_OK)                                                                \
                    return status;                                                                          \
            }                                                                                               \
        }                                                                                                   \
    }

    FOR_ALL_NUMERIC_TYPES(GET_CLOCKED_OUTPUT)

    /* strings: Need to add a (cast) to avoid a warning */
    for (unsigned long i = 0; i < fmu_io->clocked_strings.nb_out; i += 1) {
        fmu_clocked_port_t *clocked_port = &fmu_io->clocked_strings.out[i];
        if (container->clocks[clocked_port->clock_vr]) {
            for(unsigned long j=0; j < clocked_port->translations_list.nb; j += 1) {
                const unsigned int fmu_vr = clocked_port->translations_list.translations[j].fmu_vr;
                const unsigned int local_vr = clocked_port->translations_list.translations[j].vr;
                const unsigned int dimension = clocked_port->translations_list.translations[j].dimension;
                const char* str;
                status = fmuGetString(fmu, &fmu_vr, 1, &str, dimension);
                if (status != FMU_STATUS_OK)
                    return status;
                free(container->strings[local_vr]);
                container->strings[local_vr] = strdup(str);
            } 
        }
    }

    /* binaries: Need to add size parameter */
    for (unsigned long i = 0; i < fmu_io->clocked_binaries.nb_out; i += 1) {
        fmu_clocked_port_t *clocked_port = &fmu_io->clocked_binaries.out[i];
        if (container->clocks[clocked_port->clock_vr]) {
            for(unsigned long j=0; j < clocked_port->translations_list.nb; j += 1) {
                const unsigned int fmu_vr = clocked_port->translations_list.translations[j].fmu_vr;
                const unsigned int local_vr = clocked_port->translations_list.translations[j].vr;
                const unsigned int dimension = clocked_port->translations_list.translations[j].dimension;
                const uint8_t *data;
                size_t size;
                status = fmuGetBinary(fmu, &fmu_vr, 1, &size, &data, dimension);
                if (status != FMU_STATUS_OK)
                    return status;
                if (container->binaries[local_vr].max_size < size) {
                    free(container->binaries[local_vr].data);
                    container->binaries[local_vr].data = malloc(size * sizeof(*container->binaries[local_vr].data));
                    if (! container->binaries[local_vr].data) {
                        LOGGER_ERROR("Cannot allocate memory for get output.");
                        return FMU_STATUS_ERROR;
                    }
                    container->binaries[local_vr].max_size = size;
                }
                memcpy(container->binaries[local_vr].data, data, size);
                container->binaries[local_vr].size = size;
            }
        }
    }

#undef GET_CLOCKED_OUTPUT

    /* cast conversion between local variables */
    convert_proceed(fmu->container, fmu->conversions);

    return status;
}


static void *fmu_do_step_thread(fmu_t* fmu) {
    container_t* container =fmu->container;
    const logger_t *logger = &container->logger;

    /* barriers_ready is set before the gate is opened: false if the threads could not all be started */
    thread_gate_wait(&container->threads_gate);
    if (!container->barriers_ready)
        return NULL;

    while (true) {
        thread_barrier_wait(&container->barrier_start);   /* WAIT 1st SYNC */

        fmu->status = FMU_STATUS_ERROR;

        if (container->cancel)
            break;

        fmu->status = fmuDoStep(fmu, 
                                container->time,
                                container->next_step);
        
        if (fmu->status != FMU_STATUS_OK)
            LOGGER_ERROR("Container: FMU '%s' failed doing step. %d", fmu->name, fmu->status);

        thread_barrier_wait(&container->barrier_end);   /* WAIT 2nd SYNC */
    }

    return NULL;
}


static int fmu_map_functions(fmu_t *fmu, fmu_version_t fmi_version, fmu_kind_t kind){
    const logger_t *logger = &fmu->container->logger;
    int status = 0;

    if (fmi_version == 2) {
#define OPT_MAP(x) fmu->fmi_functions.version_2.x = (x ## TYPE*)library_symbol(fmu->library, #x)
#define REQ_MAP(x) OPT_MAP(x); if (!fmu->fmi_functions.version_2.x) {   \
    LOGGER_ERROR("Missing API '" #x "'.");                              \
    status = -1;                                                        \
}
/* kind specific API: mapped for both kinds, only required for the matching one */
#define CS_MAP(x) if (kind == FMU_KIND_CS) { REQ_MAP(x); } else { OPT_MAP(x); }
#define ME_MAP(x) if (kind == FMU_KIND_ME) { REQ_MAP(x); } else { OPT_MAP(x); }
        OPT_MAP(fmi2GetTypesPlatform);
        OPT_MAP(fmi2GetVersion);
        OPT_MAP(fmi2SetDebugLogging);
        REQ_MAP(fmi2Instantiate);
        REQ_MAP(fmi2FreeInstance);
        REQ_MAP(fmi2SetupExperiment);
        REQ_MAP(fmi2EnterInitializationMode);
        REQ_MAP(fmi2ExitInitializationMode);
        REQ_MAP(fmi2Terminate);
        REQ_MAP(fmi2Reset);
        REQ_MAP(fmi2GetReal);
        REQ_MAP(fmi2GetInteger);
        REQ_MAP(fmi2GetBoolean);
        REQ_MAP(fmi2GetString);
        REQ_MAP(fmi2SetReal);
        REQ_MAP(fmi2SetInteger);
        REQ_MAP(fmi2SetBoolean);
        REQ_MAP(fmi2SetString);
        OPT_MAP(fmi2GetFMUstate);
        OPT_MAP(fmi2SetFMUstate);
        OPT_MAP(fmi2FreeFMUstate);
        OPT_MAP(fmi2SerializedFMUstateSize);
        OPT_MAP(fmi2SerializeFMUstate);
        OPT_MAP(fmi2DeSerializeFMUstate);
        OPT_MAP(fmi2GetDirectionalDerivative);
        OPT_MAP(fmi2SetRealInputDerivatives);
        OPT_MAP(fmi2GetRealOutputDerivatives);

        CS_MAP(fmi2DoStep);
        OPT_MAP(fmi2CancelStep);
        OPT_MAP(fmi2GetStatus);
        CS_MAP(fmi2GetRealStatus);
        OPT_MAP(fmi2GetIntegerStatus);
        CS_MAP(fmi2GetBooleanStatus);
        OPT_MAP(fmi2GetStringStatus);

        ME_MAP(fmi2EnterEventMode);
        ME_MAP(fmi2NewDiscreteStates);
        ME_MAP(fmi2EnterContinuousTimeMode);
        ME_MAP(fmi2CompletedIntegratorStep);
        ME_MAP(fmi2SetTime);
        ME_MAP(fmi2SetContinuousStates);
        ME_MAP(fmi2GetDerivatives);
        ME_MAP(fmi2GetEventIndicators);
        ME_MAP(fmi2GetContinuousStates);
        OPT_MAP(fmi2GetNominalsOfContinuousStates);
#undef OPT_MAP
#undef REQ_MAP
#undef CS_MAP
#undef ME_MAP
    }

    if (fmi_version == 3) {
#define OPT_MAP(x) fmu->fmi_functions.version_3.x = (x ## TYPE*)library_symbol(fmu->library, #x)
#define REQ_MAP(x) OPT_MAP(x); if (!fmu->fmi_functions.version_3.x) {   \
    LOGGER_ERROR("Missing API '" #x "'.");                              \
    status = -1;                                                        \
}
/* kind specific API: mapped for both kinds, only required for the matching one */
#define CS_MAP(x) if (kind == FMU_KIND_CS) { REQ_MAP(x); } else { OPT_MAP(x); }
#define ME_MAP(x) if (kind == FMU_KIND_ME) { REQ_MAP(x); } else { OPT_MAP(x); }
        OPT_MAP(fmi3GetVersion);
        OPT_MAP(fmi3SetDebugLogging);
        CS_MAP(fmi3InstantiateCoSimulation);
        ME_MAP(fmi3InstantiateModelExchange);
        REQ_MAP(fmi3FreeInstance);
        REQ_MAP(fmi3EnterInitializationMode);
        REQ_MAP(fmi3ExitInitializationMode);
        REQ_MAP(fmi3EnterEventMode);
        REQ_MAP(fmi3Terminate);
        REQ_MAP(fmi3Reset);
        REQ_MAP(fmi3GetFloat32);
        REQ_MAP(fmi3GetFloat64);
        REQ_MAP(fmi3GetInt8);
        REQ_MAP(fmi3GetUInt8);
        REQ_MAP(fmi3GetInt16);
        REQ_MAP(fmi3GetUInt16);
        REQ_MAP(fmi3GetInt32);
        REQ_MAP(fmi3GetUInt32);
        REQ_MAP(fmi3GetInt64);
        REQ_MAP(fmi3GetUInt64);
        REQ_MAP(fmi3GetBoolean);
        REQ_MAP(fmi3GetString);
        REQ_MAP(fmi3GetBinary);
        REQ_MAP(fmi3GetClock);
        REQ_MAP(fmi3SetFloat32);
        REQ_MAP(fmi3SetFloat64);
        REQ_MAP(fmi3SetInt8);
        REQ_MAP(fmi3SetUInt8);
        REQ_MAP(fmi3SetInt16);
        REQ_MAP(fmi3SetUInt16);
        REQ_MAP(fmi3SetInt32);
        REQ_MAP(fmi3SetUInt32);
        REQ_MAP(fmi3SetInt64);
        REQ_MAP(fmi3SetUInt64);
        REQ_MAP(fmi3SetBoolean);
        REQ_MAP(fmi3SetString);
        REQ_MAP(fmi3SetBinary);
        REQ_MAP(fmi3SetClock);
        OPT_MAP(fmi3GetNumberOfVariableDependencies);
        OPT_MAP(fmi3GetVariableDependencies);
        OPT_MAP(fmi3GetFMUState);
        OPT_MAP(fmi3SetFMUState);
        OPT_MAP(fmi3FreeFMUState);
        OPT_MAP(fmi3SerializedFMUStateSize);
        OPT_MAP(fmi3SerializeFMUState);
        OPT_MAP(fmi3DeserializeFMUState);
        OPT_MAP(fmi3GetDirectionalDerivative);
        OPT_MAP(fmi3GetAdjointDerivative);
        OPT_MAP(fmi3EnterConfigurationMode);
        OPT_MAP(fmi3ExitConfigurationMode);
        REQ_MAP(fmi3GetIntervalDecimal);
        OPT_MAP(fmi3GetIntervalFraction);
        OPT_MAP(fmi3GetShiftDecimal);
        OPT_MAP(fmi3GetShiftFraction);
        OPT_MAP(fmi3SetIntervalDecimal);
        OPT_MAP(fmi3SetIntervalFraction);
        OPT_MAP(fmi3SetShiftDecimal);
        OPT_MAP(fmi3SetShiftFraction);
        OPT_MAP(fmi3EvaluateDiscreteStates);
        REQ_MAP(fmi3UpdateDiscreteStates);

        CS_MAP(fmi3EnterStepMode);
        OPT_MAP(fmi3GetOutputDerivatives);
        CS_MAP(fmi3DoStep);

        /* Scheduled Execution is not supported by the container */
        OPT_MAP(fmi3InstantiateScheduledExecution);
        OPT_MAP(fmi3ActivateModelPartition);

        ME_MAP(fmi3EnterContinuousTimeMode);
        ME_MAP(fmi3CompletedIntegratorStep);
        ME_MAP(fmi3SetTime);
        ME_MAP(fmi3SetContinuousStates);
        ME_MAP(fmi3GetContinuousStateDerivatives);
        ME_MAP(fmi3GetEventIndicators);
        ME_MAP(fmi3GetContinuousStates);
        OPT_MAP(fmi3GetNominalsOfContinuousStates);
        OPT_MAP(fmi3GetNumberOfContinuousStates);
        OPT_MAP(fmi3GetNumberOfEventIndicators);
#undef OPT_MAP
#undef REQ_MAP
#undef CS_MAP
#undef ME_MAP
    }

    return status;
}


static void fs_make_path(char* buffer, size_t len, ...) {
	va_list params;
	va_start(params, len);
	const char* folder;
	int i = 0;
	while ((folder = va_arg(params, const char*))) {
		if (i > 0) {
#ifdef _WIN32
            STRLCAT(buffer, "\\", len);
#else
            STRLCAT(buffer, "/", len);
#endif
		}
        STRLCAT(buffer, folder, len);
		i += 1;
	}
	va_end(params);

	return;
}


int fmu_load_from_directory(container_t *container, int i, const char *directory, const char *name,
                            const char *identifier, const char *guid, fmu_version_t fmi_version, int support_event,
                            fmu_kind_t kind) {
    const logger_t *logger = &container->logger;

    LOGGER_DEBUG("FMU#%d: loading '%s" FMU_BIN_SUFFIXE "' from directory '%s' (FMI-%d, %s)",
                 i, identifier, directory, fmi_version, (kind == FMU_KIND_ME) ? "ME" : "CS");

    fmu_t *fmu = &container->fmu[i];

    fmu->container = container;
    fmu->conversions = NULL;
    fmu->name = strdup(name);
    fmu->instance_name = NULL;  /* set when the container instantiates the FMU */
    fmu->guid = strdup(guid);
    fmu->index = i;
    fmu->fmi_version = fmi_version;
    fmu->kind = kind;
    fmu->reset_trigger = -1; /* read with the I/O of the FMU */
    fmu->reset_pending = false;
    fmu->component = NULL;  /* will be set by fmuInstantiateCoSimulation/ModelExchange() */

#define INIT_FMU_DATA(variable, fmi_type, c_type)       \
    fmu->fmu_io. variable .in.translations = NULL;      \
    fmu->fmu_io. variable .out.translations = NULL;     \
    fmu->fmu_io.start_ ## variable .nb = 0;             \
    fmu->fmu_io.start_ ## variable .start_values = NULL;

    FOR_ALL_NUMERIC_TYPES(INIT_FMU_DATA)
    INIT_FMU_DATA(strings, String, const char *)
#undef INIT_FMU_DATA

    char library_filename[FMU_PATH_MAX_LEN];
    library_filename[0] = '\0';
    switch(fmi_version) {
        case 2:
           STRLCPY(fmu->resource_dir, "file:///", FMU_PATH_MAX_LEN);
           fs_make_path(library_filename, FMU_PATH_MAX_LEN, directory, "binaries", FMU2_BINDIR, identifier, NULL);
            break;
        case 3:
            fmu->resource_dir[0] = '\0';
            fs_make_path(library_filename, FMU_PATH_MAX_LEN, directory, "binaries", FMU3_BINDIR, identifier, NULL);
            break;
        default:
            LOGGER_ERROR("Unsupported FMI-%d version.", fmi_version);
            return -1;
    }
    STRLCAT(library_filename, FMU_BIN_SUFFIXE, FMU_PATH_MAX_LEN);
 	fs_make_path(fmu->resource_dir, FMU_PATH_MAX_LEN, directory, "resources", NULL);

    fmu->library = library_load(logger, library_filename);
    if (!fmu->library)
        return -2;
    
    if (fmu_map_functions(fmu, fmi_version, kind)) {
        LOGGER_ERROR("missing API in %s", library_filename);
        return -3;
    }

    fmu->support_event = support_event;
    fmu->need_event_udpate = false;

    if (container->profiling)
        fmu->profile = profile_new(logger);
    else
        fmu->profile = NULL;

    fmu->thread = NULL;

    return 0;
}


int fmu_launch_thread(fmu_t *fmu) {
    const logger_t *logger = &fmu->container->logger;
    LOGGER_DEBUG("FMU '%s' thread launched.", fmu->name);
    fmu->thread = thread_new((thread_function_t)fmu_do_step_thread, fmu);

    return fmu->thread ? 0 : -1;
}


void fmu_unload(fmu_t *fmu) {
    const logger_t *logger = &fmu->container->logger;
    LOGGER_DEBUG("Unload FMU %s", fmu->name);
    /* and finally unload the library */
    if (library_unload(fmu->library)) {
        LOGGER_ERROR("Cannot unload library for FMU '%s'.", fmu->name);
    }
    free(fmu->guid);
    free(fmu->name);
    free(fmu->instance_name);
    convert_free(fmu->conversions);
    profile_free(fmu->profile);

/* Free a plain translation port (in + out) and the associated start values  */
#define FREE_FMU_DATA(variable, fmi_type, c_type)                       \
    free(fmu->fmu_io. variable .in.translations);                       \
    free(fmu->fmu_io. variable .out.translations);                      \
    free(fmu->fmu_io.start_ ## variable .start_values);                 \
    free(fmu->fmu_io.start_values_ ## variable);  /* flat values array */

/* Free a clocked port list: the per-entry translations arrays, then the
   array of port descriptors itself */
#define FREE_CLOCKED_DATA(variable, fmi_type, c_type) {                             \
    for (unsigned long _i = 0; _i < fmu->fmu_io.clocked_ ## variable .nb_in; _i++)  \
        free(fmu->fmu_io.clocked_ ## variable .in[_i].translations_list.translations);\
    free(fmu->fmu_io.clocked_ ## variable .in);                                     \
    for (unsigned long _i = 0; _i < fmu->fmu_io.clocked_ ## variable .nb_out; _i++) \
        free(fmu->fmu_io.clocked_ ## variable .out[_i].translations_list.translations);\
    free(fmu->fmu_io.clocked_ ## variable .out);                                    \
}

    FOR_ALL_NUMERIC_TYPES(FREE_FMU_DATA)

    /* strings: free each strdup'd value (every value of an array; NULL if not read, after a configuration
       error) then the struct and flat array */
    for (unsigned long i = 0; i < fmu->fmu_io.nb_start_values_strings; i += 1)
        free((char*)fmu->fmu_io.start_values_strings[i]);
    FREE_FMU_DATA(strings, String, const char *)

    free(fmu->fmu_io.binaries.in.translations);
    free(fmu->fmu_io.binaries.out.translations);

    free(fmu->fmu_io.clocks.in.translations);
    free(fmu->fmu_io.clocks.out.translations);

    FOR_ALL_NUMERIC_TYPES(FREE_CLOCKED_DATA)
    FREE_CLOCKED_DATA(strings, String, const char *)
    FREE_CLOCKED_DATA(binaries, Binary, fmu_binary_t)

#undef FREE_FMU_DATA
#undef FREE_CLOCKED_DATA

    return;
}


#define GETTER_BOTH(type, fmi_type, fmi2_function, fmi3_function)                                                   \
fmu_status_t fmuGet ## fmi_type(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, type value[], size_t nvalues) {  \
    const logger_t *logger = &fmu->container->logger;                                                               \
    fmu_status_t status = FMU_STATUS_OK;                                                                            \
                                                                                                                    \
    if (fmu->fmi_version == FMU_2) {                                                                                \
        fmi2Status status2 = fmu->fmi_functions.version_2. fmi2_function (fmu->component, vr, nvr, value);          \
        if (status2 != fmi2OK) {                                                                                    \
            LOGGER_ERROR("%s: fmuGet" #fmi_type " status=%d", fmu->name, status2);                                  \
            status = FMU_STATUS_ERROR;                                                                              \
        }                                                                                                           \
    } else {                                                                                                        \
        fmi3Status status3 = fmu->fmi_functions.version_3. fmi3_function (fmu->component, vr, nvr, value, nvalues); \
        if (status3 != fmi3OK) {                                                                                    \
            LOGGER_ERROR("%s: fmuGet" #fmi_type " status=%d", fmu->name, status3);                                  \
            status = FMU_STATUS_ERROR;                                                                              \
        }                                                                                                           \
    }                                                                                                               \
                                                                                                                    \
    return status;                                                                                                  \
}


#define GETTER_3(type, fmi_type, fmi3_function)                                                                     \
fmu_status_t fmuGet ## fmi_type(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, type value[], size_t nvalues) {  \
    const logger_t *logger = &fmu->container->logger;                                                               \
    fmu_status_t status = FMU_STATUS_OK;                                                                            \
                                                                                                                    \
    if (fmu->fmi_version == FMU_2) {                                                                                \
        LOGGER_ERROR("%s: fmuGet" #fmi_type " not supported.", fmu->name);                                          \
        status = FMU_STATUS_ERROR;                                                                                  \
    } else {                                                                                                        \
        fmi3Status status3 = fmu->fmi_functions.version_3. fmi3_function (fmu->component, vr, nvr, value, nvalues); \
        if (status3 != fmi3OK) {                                                                                    \
            LOGGER_ERROR("%s: fmuGet" #fmi_type " status=%d", fmu->name, status3);                                  \
            status = FMU_STATUS_ERROR;                                                                              \
        }                                                                                                           \
    }                                                                                                               \
                                                                                                                    \
    return status;                                                                                                  \
}


#define GETTER_2(type, fmi_type, fmi2_function)                                                                     \
fmu_status_t fmuGet ## fmi_type(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, type value[], size_t nvalues) {  \
    const logger_t *logger = &fmu->container->logger;                                                               \
    (void)nvalues; /* unused parameter */                                                                           \
    fmu_status_t status = FMU_STATUS_OK;                                                                            \
                                                                                                                    \
    if (fmu->fmi_version == FMU_2) {                                                                                \
        fmi2Status status2 = fmu->fmi_functions.version_2. fmi2_function (fmu->component, vr, nvr, value);          \
        if (status2 != fmi2OK) {                                                                                    \
            LOGGER_ERROR("%s: fmuGet" #fmi_type " status=%d", fmu->name, status2);                                  \
            status = FMU_STATUS_ERROR;                                                                              \
        }                                                                                                           \
    } else {                                                                                                        \
        LOGGER_ERROR("%s: fmuGet" #fmi_type " not supported.", fmu->name);                                          \
        status = FMU_STATUS_ERROR;                                                                                  \
    }                                                                                                               \
                                                                                                                    \
    return status;                                                                                                  \
}


GETTER_BOTH(double,        Real64,      fmi2GetReal,    fmi3GetFloat64)

GETTER_3   (float,         Real32,                      fmi3GetFloat32)
GETTER_3   (int8_t,        Integer8,                    fmi3GetInt8)
GETTER_3   (uint8_t,       UInteger8,                   fmi3GetUInt8)
GETTER_3   (int16_t,       Integer16,                   fmi3GetInt16)
GETTER_3   (uint16_t,      UInteger16,                  fmi3GetUInt16)
GETTER_BOTH(int32_t,       Integer32,  fmi2GetInteger,  fmi3GetInt32)
GETTER_3   (uint32_t,      UInteger32,                  fmi3GetUInt32)
GETTER_3   (int64_t,       Integer64,                   fmi3GetInt64)
GETTER_3   (uint64_t,      UInteger64,                  fmi3GetUInt64)
GETTER_2   (int,           Boolean,    fmi2GetBoolean)
GETTER_3   (bool,          Boolean1,                    fmi3GetBoolean)
GETTER_BOTH(const char *,  String,     fmi2GetString,   fmi3GetString)

#undef GETTER_BOTH
#undef GETTER_3
#undef GETTER_2


fmu_status_t fmuGetBinary(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, size_t size[],
    const uint8_t *value[], size_t nvalues) {
    const logger_t *logger = &fmu->container->logger;
    fmu_status_t status = FMU_STATUS_OK;

    if (fmu->fmi_version == FMU_2) {
        LOGGER_ERROR("%s: fmuGetBinary not supported.", fmu->name);
        status = FMU_STATUS_ERROR;
    } else {
        fmi3Status status3 = fmu->fmi_functions.version_3.fmi3GetBinary(fmu->component, vr, nvr, size, value, nvalues);
        if (status3 != fmi3OK) {
            LOGGER_ERROR("%s: fmuGetBinary status=%d", fmu->name, status3);
            status = FMU_STATUS_ERROR;
        }
    }
    return status;
}


fmu_status_t fmuGetClock(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, bool value[]) {
    const logger_t *logger = &fmu->container->logger;
    fmu_status_t status = FMU_STATUS_OK;

    if (fmu->fmi_version == FMU_2) {
        LOGGER_ERROR("%s: fmuGetClock not supported.", fmu->name);
        status = FMU_STATUS_ERROR;
    } else {
        fmi3Status status3 = fmu->fmi_functions.version_3.fmi3GetClock(fmu->component, vr, nvr, value);
        if (status3 != fmi3OK) {
            LOGGER_ERROR("%s: fmuGetClock status=%d", fmu->name, status3);
            status = FMU_STATUS_ERROR;
        }
    }
    return status;
}


#define SETTER_BOTH(type, fmi_type, fmi2_function, fmi3_function)                                                           \
fmu_status_t fmuSet ## fmi_type(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, const type value[], size_t nvalues) {    \
    const logger_t *logger = &fmu->container->logger;                                                                       \
    fmu_status_t status = FMU_STATUS_OK;                                                                                    \
                                                                                                                            \
    if (fmu->fmi_version == FMU_2) {                                                                                        \
        fmi2Status status2 = fmu->fmi_functions.version_2. fmi2_function (fmu->component, vr, nvr, value);                  \
        if (status2 != fmi2OK) {                                                                                            \
            LOGGER_ERROR("%s: fmuSet" #fmi_type " status=%d", fmu->name, status2);                                          \
            status = FMU_STATUS_ERROR;                                                                                      \
        }                                                                                                                   \
    } else {                                                                                                                \
        fmi3Status status3 = fmu->fmi_functions.version_3. fmi3_function (fmu->component, vr, nvr, value, nvalues);         \
        if (status3 != fmi3OK) {                                                                                            \
            LOGGER_ERROR("%s: fmuSet" #fmi_type " status=%d", fmu->name, status3);                                          \
            status = FMU_STATUS_ERROR;                                                                                      \
        }                                                                                                                   \
    }                                                                                                                       \
                                                                                                                            \
    return status;                                                                                                          \
} 


#define SETTER_3(type, fmi_type, fmi3_function)                                                                             \
fmu_status_t fmuSet ## fmi_type(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, const type value[], size_t nvalues) {    \
    const logger_t *logger = &fmu->container->logger;                                                                       \
    fmu_status_t status = FMU_STATUS_OK;                                                                                    \
                                                                                                                            \
    if (fmu->fmi_version == FMU_2) {                                                                                        \
        LOGGER_ERROR("%s: fmuSet" #fmi_type " not supported.", fmu->name);                                                  \
        status = FMU_STATUS_ERROR;                                                                                          \
    } else {                                                                                                                \
        fmi3Status status3 = fmu->fmi_functions.version_3. fmi3_function (fmu->component, vr, nvr, value, nvalues);         \
        if (status3 != fmi3OK) {                                                                                            \
            LOGGER_ERROR("%s: fmuSet" #fmi_type " tatus=%d", fmu->name, status3);                                           \
            status = FMU_STATUS_ERROR;                                                                                      \
        }                                                                                                                   \
    }                                                                                                                       \
                                                                                                                            \
    return status;                                                                                                          \
}


#define SETTER_2(type, fmi_type, fmi2_function)                                                                             \
fmu_status_t fmuSet ## fmi_type(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, const type value[], size_t nvalues) {    \
    const logger_t *logger = &fmu->container->logger;                                                                       \
    (void)nvalues; /* unused parameter */                                                                                   \
    fmu_status_t status = FMU_STATUS_OK;                                                                                    \
                                                                                                                            \
    if (fmu->fmi_version == FMU_2) {                                                                                        \
        fmi2Status status2 = fmu->fmi_functions.version_2. fmi2_function (fmu->component, vr, nvr, value);                  \
        if (status2 != fmi2OK) {                                                                                            \
            LOGGER_ERROR("%s: fmuSet" #fmi_type " status=%d", fmu->name, status2);                                          \
            status = FMU_STATUS_ERROR;                                                                                      \
        }                                                                                                                   \
    } else {                                                                                                                \
        LOGGER_ERROR("%s: fmuSet" #fmi_type " not supported.", fmu->name);                                                  \
        status = FMU_STATUS_ERROR;                                                                                          \
    }                                                                                                                       \
                                                                                                                            \
    return status;                                                                                                          \
}


SETTER_BOTH(double,        Real64,      fmi2SetReal,    fmi3SetFloat64)
SETTER_3   (float,         Real32,                      fmi3SetFloat32)
SETTER_3   (int8_t,        Integer8,                    fmi3SetInt8)
SETTER_3   (uint8_t,       UInteger8,                   fmi3SetUInt8)
SETTER_3   (int16_t,       Integer16,                   fmi3SetInt16)
SETTER_3   (uint16_t,      UInteger16,                  fmi3SetUInt16)
SETTER_BOTH(int32_t,       Integer32,  fmi2SetInteger,  fmi3SetInt32)
SETTER_3   (uint32_t,      UInteger32,                  fmi3SetUInt32)
SETTER_3   (int64_t,       Integer64,                   fmi3SetInt64)
SETTER_3   (uint64_t,      UInteger64,                  fmi3SetUInt64)
SETTER_2   (int,           Boolean,                     fmi2SetBoolean)
SETTER_3   (bool,          Boolean1,                    fmi3SetBoolean)
SETTER_BOTH(char * const,  String,     fmi2SetString,   fmi3SetString)

#undef SETTER_BOTH
#undef SETTER_3
#undef SETTER_2


fmu_status_t fmuSetBinary(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, const size_t size[],
    const uint8_t *const value[], size_t nvalues) {
    const logger_t *logger = &fmu->container->logger;
    fmu_status_t status = FMU_STATUS_OK;

    if (fmu->fmi_version == FMU_2) {
        LOGGER_ERROR("%s: fmuSetBinary not supported.", fmu->name);
        status = FMU_STATUS_ERROR;
    } else {
        fmi3Status status3 = fmu->fmi_functions.version_3.fmi3SetBinary(fmu->component, vr, nvr, size, value, nvalues);
        if (status3 != fmi3OK) {
            LOGGER_ERROR("%s: fmuSetBinary status=%d", fmu->name, status3);
            status = FMU_STATUS_ERROR;
        }
    }
    return status;
}


fmu_status_t fmuSetClock(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, const bool value[]) {
    const logger_t *logger = &fmu->container->logger;
    fmu_status_t status = FMU_STATUS_OK;

#ifdef DEBUG
    for (size_t i = 0; i < nvr; i += 1)
        LOGGER_DEBUG("[DEBUG] time=%e | fmuSetClock(fmu=%s, vr=%u, value=%d)", fmu->container->time, fmu->name, vr[i],
                     value[i]);
#endif
    if (fmu->fmi_version == FMU_2) {
        LOGGER_ERROR("%s: fmuSetClock not supported.", fmu->name);
        status = FMU_STATUS_ERROR;
    } else {
        fmi3Status status3 = fmu->fmi_functions.version_3.fmi3SetClock(fmu->component, vr, nvr, value);
        if (status3 != fmi3OK) {
            LOGGER_ERROR("%s: fmuSetClock status=%d", fmu->name, status3);
            status = FMU_STATUS_ERROR;
        }
    }
    return status;
}


/* Closes the current super-dense time instant. The announced next event time is
   stored in the FMU and consumed later by container_bound_next_step(). */
fmu_status_t fmuUpdateDiscreteStates(fmu_t *fmu, bool *discreteStatesNeedUpdate) {
    const logger_t *logger = &fmu->container->logger;
    fmi3Boolean terminateSimulation;
    fmi3Boolean nominalsOfContinuousStatesChanged;
    fmi3Boolean valuesOfContinuousStatesChanged;
    fmi3Boolean nextEventTimeDefined;
    fmi3Float64 nextEventTime;
    fmi3Status status;

    *discreteStatesNeedUpdate = false;

    /* A CS FMU only has an Event Mode when it was instantiated with it. */
    if ((fmu->kind == FMU_KIND_CS) && (! fmu->support_event))
        return FMU_STATUS_OK;

    /* Only ME is supported in FMI-2.0, where the function is named differently. */
    if ((fmu->kind == FMU_KIND_ME) && (fmu->fmi_version == 2)) {
        fmi2EventInfo info;
        fmi2Status status2 = fmu->fmi_functions.version_2.fmi2NewDiscreteStates(fmu->component, &info);

        if (status2 != fmi2OK) {
            LOGGER_ERROR("Cannot update discrete states for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
        if (info.terminateSimulation) {
            LOGGER_WARNING("FMU '%s' requested to stop simulation.", fmu->name);
            return FMU_STATUS_ERROR;
        }

        *discreteStatesNeedUpdate = info.newDiscreteStatesNeeded ? true : false;
        fmu->have_next_event_time = info.nextEventTimeDefined ? true : false;
        if (fmu->have_next_event_time)
            fmu->next_event_time = info.nextEventTime;

        return FMU_STATUS_OK;
    }

#ifdef DEBUG
    LOGGER_DEBUG("[DEBUG] time=%e | fmi3UpdateDiscreteStates(%s)", fmu->container->time, fmu->name);
#endif
    status = fmu->fmi_functions.version_3.fmi3UpdateDiscreteStates(fmu->component,
            discreteStatesNeedUpdate,
            &terminateSimulation,
            &nominalsOfContinuousStatesChanged,
            &valuesOfContinuousStatesChanged,
            &nextEventTimeDefined,
            &nextEventTime);

#ifdef DEBUG
    LOGGER_DEBUG("[DEBUG] time=%e | fmuUpdateDiscreteStates(%s): discreteStatesNeedUpdate=%d, terminateSimulation=%d, nominalsOfContinuousStatesChanged=%d, valuesOfContinuousStatesChanged=%d nextEventTimeDefined=%d", 
        fmu->container->time, fmu->name,
        *discreteStatesNeedUpdate, terminateSimulation, nominalsOfContinuousStatesChanged, valuesOfContinuousStatesChanged, nextEventTimeDefined);
#endif
    if (status != fmi3OK) {
        LOGGER_ERROR("Cannot update discrete states for '%s'", fmu->name);
        return FMU_STATUS_ERROR;
    }

    if (terminateSimulation) {
        LOGGER_WARNING("FMU '%s' requested to stop simulation.", fmu->name);
        return FMU_STATUS_ERROR;
    }

    fmu->have_next_event_time = nextEventTimeDefined ? true : false;
    if (fmu->have_next_event_time)
        fmu->next_event_time = nextEventTime;

    return FMU_STATUS_OK;
}


/*----------------------------------------------------------------------------
                       M O D E L   E X C H A N G E
----------------------------------------------------------------------------*/

/* Thin FMI-2/3 dispatchers used by the ME solver in solver.c. */

fmu_status_t fmuSetTime(fmu_t *fmu, double t) {
    const logger_t *logger = &fmu->container->logger;
    if (fmu->fmi_version == 2) {
        fmi2Status status = fmu->fmi_functions.version_2.fmi2SetTime(fmu->component, t);
        if (status != fmi2OK) {
            LOGGER_ERROR("Cannot set time for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    } else {
        fmi3Status status = fmu->fmi_functions.version_3.fmi3SetTime(fmu->component, t);
        if (status != fmi3OK) {
            LOGGER_ERROR("Cannot set time for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    }
    return FMU_STATUS_OK;
}


fmu_status_t fmuSetContinuousStates(fmu_t *fmu, const double *x, size_t nx) {
    const logger_t *logger = &fmu->container->logger;
    if (!nx)
        return FMU_STATUS_OK;

    if (fmu->fmi_version == 2) {
        fmi2Status status = fmu->fmi_functions.version_2.fmi2SetContinuousStates(fmu->component, x, nx);
        if (status != fmi2OK) {
            LOGGER_ERROR("Cannot set continuous states for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    } else {
        fmi3Status status = fmu->fmi_functions.version_3.fmi3SetContinuousStates(fmu->component, x, nx);
        if (status != fmi3OK) {
            LOGGER_ERROR("Cannot set continuous states for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    }

    return FMU_STATUS_OK;
}


fmu_status_t fmuGetContinuousStates(fmu_t *fmu, double *x, size_t nx) {
    const logger_t *logger = &fmu->container->logger;
    if (!nx)
        return FMU_STATUS_OK;

    if (fmu->fmi_version == 2) {
        fmi2Status status = fmu->fmi_functions.version_2.fmi2GetContinuousStates(fmu->component, x, nx);
        if (status != fmi2OK) {
            LOGGER_ERROR("Cannot get continuous states for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    } else {
        fmi3Status status = fmu->fmi_functions.version_3.fmi3GetContinuousStates(fmu->component, x, nx);
        if (status != fmi3OK) {
            LOGGER_ERROR("Cannot get continuous states for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    }

    return FMU_STATUS_OK;
}


fmu_status_t fmuGetContinuousStateDerivatives(fmu_t *fmu, double *dx, size_t nx) {
    const logger_t *logger = &fmu->container->logger;
    if (!nx)
        return FMU_STATUS_OK;

    if (fmu->fmi_version == 2) {
        fmi2Status status = fmu->fmi_functions.version_2.fmi2GetDerivatives(fmu->component, dx, nx);
        if (status != fmi2OK) {
            LOGGER_ERROR("Cannot get continuous state derivatives for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    } else {
        fmi3Status status = fmu->fmi_functions.version_3.fmi3GetContinuousStateDerivatives(fmu->component, dx, nx);
        if (status != fmi3OK) {
            LOGGER_ERROR("Cannot get continuous state derivatives for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    }
    return FMU_STATUS_OK;
}


fmu_status_t fmuGetEventIndicators(fmu_t *fmu, double *z, size_t nz) {
    const logger_t *logger = &fmu->container->logger;
    if (!nz)
        return FMU_STATUS_OK;

    if (fmu->fmi_version == 2) {
        fmi2Status status = fmu->fmi_functions.version_2.fmi2GetEventIndicators(fmu->component, z, nz);
        if (status != fmi2OK) {
            LOGGER_ERROR("Cannot get event indicators for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    } else {
        fmi3Status status = fmu->fmi_functions.version_3.fmi3GetEventIndicators(fmu->component, z, nz);
        if (status != fmi3OK) {
            LOGGER_ERROR("Cannot get event indicators for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    }

    return FMU_STATUS_OK;
}


fmu_status_t fmuCompletedIntegratorStep(fmu_t *fmu, bool *enter_event_mode) {
    const logger_t *logger = &fmu->container->logger;
    if (fmu->fmi_version == 2) {
        fmi2Boolean enter = fmi2False;
        fmi2Boolean terminate = fmi2False;

        fmi2Status status = fmu->fmi_functions.version_2.fmi2CompletedIntegratorStep(
            fmu->component, fmi2True, &enter, &terminate);

        if (status != fmi2OK) {
            LOGGER_ERROR("Cannot complete integrator step for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }

        if (terminate) {
            LOGGER_WARNING("ME FMU '%s' requested to end the simulation.", fmu->name);
            return FMU_STATUS_ERROR;
        }

        *enter_event_mode = enter ? true : false;

        return FMU_STATUS_OK;
    } else {
        fmi3Boolean enter = fmi3False;
        fmi3Boolean terminate = fmi3False;

        fmi3Status status = fmu->fmi_functions.version_3.fmi3CompletedIntegratorStep(
            fmu->component, fmi3True, &enter, &terminate);
        if (status != fmi3OK) {
            LOGGER_ERROR("Cannot complete integrator step for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        } 
    
        if (terminate) {
            LOGGER_WARNING("ME FMU '%s' requested to end the simulation.", fmu->name);
            return FMU_STATUS_ERROR;
        }
        *enter_event_mode = enter ? true : false;
    }

    return FMU_STATUS_OK;
}


fmu_status_t fmuEnterContinuousTimeMode(fmu_t *fmu) {
    const logger_t *logger = &fmu->container->logger;
    if (fmu->fmi_version == 2) {
        fmi2Status status = fmu->fmi_functions.version_2.fmi2EnterContinuousTimeMode(fmu->component);
        if (status != fmi2OK) {
            LOGGER_ERROR("Cannot enter continuous time mode for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    } else {
        fmi3Status status = fmu->fmi_functions.version_3.fmi3EnterContinuousTimeMode(fmu->component);
        if (status != fmi3OK) {
            LOGGER_ERROR("Cannot enter continuous time mode for '%s'", fmu->name);
            return FMU_STATUS_ERROR;
        }
    }

    return FMU_STATUS_OK;
}


/*----------------------------------------------------------------------------
                         C O - S I M U L A T I O N
----------------------------------------------------------------------------*/

fmu_status_t fmuDoStep(fmu_t *fmu,
                       double currentCommunicationPoint,
                       double communicationStepSize) {
    const logger_t *logger = &fmu->container->logger;
    fmu_status_t status = FMU_STATUS_ERROR;

    fmu->need_event_udpate = false;

    if (fmu->profile)
        profile_tic(fmu->profile);

    if (fmu->fmi_version == 2) {
        fmi2Status status2;
        status2 = fmu->fmi_functions.version_2.fmi2DoStep(fmu->component,
                                                          currentCommunicationPoint,
                                                          communicationStepSize,
                                                          fmi2True); /* noSetFMUStatePriorToCurrentPoint */
        if ((status2 == fmi2OK) || (status2 == fmi2Warning))
            status = FMU_STATUS_OK;
    } else {
        fmi3Status status3;
        fmi3Boolean terminateSimulation = false;
        fmi3Boolean earlyReturn = false;
        fmi3Float64 lastSuccessfulTime; /* not used */
        status3 = fmu->fmi_functions.version_3.fmi3DoStep(fmu->component,
                                                          currentCommunicationPoint,
                                                          communicationStepSize,
                                                          fmi3True, /* noSetFMUStatePriorToCurrentPoint */
                                                          &fmu->need_event_udpate, 
                                                          &terminateSimulation, 
                                                          &earlyReturn, 
                                                          &lastSuccessfulTime);
        if (terminateSimulation) {
            LOGGER_WARNING("FMU '%s' requested to end the simulation.", fmu->name);
            status = FMU_STATUS_ERROR;
        }

        if (earlyReturn) {
            LOGGER_ERROR("FMU '%s' made an early return which is not supported.", fmu->name);
            status = FMU_STATUS_ERROR;
        }
            
        if ((status3 == fmi3OK) || (status3 == fmi3Warning))
            status = FMU_STATUS_OK;
    }
      
    if (fmu->profile) {
        fmu->container->reals64[fmu->index+1] = profile_toc(fmu->profile, currentCommunicationPoint+communicationStepSize);
    }

    return status;
}


/* start_time: the container start time, or the current time when an embedded FMU is reset. */
fmu_status_t fmuEnterInitializationMode(const fmu_t *fmu, double start_time) {
    if (fmu->fmi_version == 2) {
        fmi2Status status2 = fmu->fmi_functions.version_2.fmi2EnterInitializationMode(fmu->component);
        if (status2 == fmi2OK)
            return FMU_STATUS_OK;
        else
            return FMU_STATUS_ERROR;
    } else {
        fmi3Status status3 = fmu->fmi_functions.version_3.fmi3EnterInitializationMode(fmu->component,
                                                                                      (fmi3Boolean)fmu->container->tolerance_defined, fmu->container->importer_tolerance,
                                                                                      start_time,
                                                                                      (fmi3Boolean)fmu->container->stop_time_defined, fmu->container->stop_time);
        if (status3 == fmi3OK)
            return FMU_STATUS_OK;
        else
            return FMU_STATUS_ERROR;
    }
}


fmu_status_t fmuExitInitializationMode(const fmu_t *fmu) {
    if (fmu->fmi_version == 2) {
        fmi2Status status2 = fmu->fmi_functions.version_2.fmi2ExitInitializationMode(fmu->component);
        if (status2 == fmi2OK)
            return FMU_STATUS_OK;
        else
            return FMU_STATUS_ERROR;
    } else {
        fmi3Status status3 = fmu->fmi_functions.version_3.fmi3ExitInitializationMode(fmu->component);

        if (status3 == fmi3OK)
            return FMU_STATUS_OK;
        else
            return FMU_STATUS_ERROR;
    }
}


/* start_time: the container start time, or the current time when an embedded FMU is reset. */
fmu_status_t fmuSetupExperiment(const fmu_t *fmu, double start_time) {
    fmu_status_t status = FMU_STATUS_ERROR;

    if (fmu->fmi_version == 2) {
        fmi2Status status2 = fmu->fmi_functions.version_2.fmi2SetupExperiment(fmu->component,
                                                                              fmu->container->tolerance_defined, fmu->container->importer_tolerance,
                                                                              start_time,
                                                                              fmu->container->stop_time_defined, fmu->container->stop_time);
        if ((status2 == fmi2OK) || (status2 == fmi2Warning))
            status = FMU_STATUS_OK;
    } else {
        /* No such API in FMI-3.0 */
        status = FMU_STATUS_OK;
    }

    return status;
}


/* fmi2Instantiate needs the callback struct to outlive the call: Simulink reads
   it during the whole simulation, despite what the FMI spec says. */
static void fmu_setup_fmi2_callbacks(fmu_t *fmu) {
    fmu->fmi2_callback_functions.componentEnvironment = fmu;
    fmu->fmi2_callback_functions.logger = logger_embedded_fmu2;
    fmu->fmi2_callback_functions.allocateMemory = fmu->container->allocate_memory;
    fmu->fmi2_callback_functions.freeMemory = fmu->container->free_memory;
    fmu->fmi2_callback_functions.stepFinished = NULL;
}


fmu_status_t fmuInstantiateCoSimulation(fmu_t *fmu, const char *instanceName) {
    if (fmu->fmi_version == 2) {
        fmu_setup_fmi2_callbacks(fmu);
        fmu->component = fmu->fmi_functions.version_2.fmi2Instantiate(instanceName,
                                                                      fmi2CoSimulation,
                                                                      fmu->guid,
                                                                      fmu->resource_dir,
                                                                      &fmu->fmi2_callback_functions,
                                                                      fmi2False,    /* visible */
                                                                      fmu->container->logger.debug);
    } else {
        fmu->component = fmu->fmi_functions.version_3.fmi3InstantiateCoSimulation(
            instanceName,
            fmu->guid,
            fmu->resource_dir,
            fmi3False,  /* visible */
            fmu->container->logger.debug,
            (fmu->support_event)?fmi3True:fmi3False, /* eventModeUsed */
            fmi3False, /* earlyReturnAllowed */
            NULL, /* requiredIntermediateVariables[] */
            0, /*  nRequiredIntermediateVariables */
            fmu, /* fmi3InstanceEnvironment */
            logger_embedded_fmu3,
            NULL /* intermediateUpdateCallback */
        );
    }

    if (!fmu->component)
        return FMU_STATUS_ERROR;

    return FMU_STATUS_OK;
}


fmu_status_t fmuInstantiateModelExchange(fmu_t *fmu, const char *instanceName) {
    if (fmu->fmi_version == 2) {
        fmu_setup_fmi2_callbacks(fmu);
        fmu->component = fmu->fmi_functions.version_2.fmi2Instantiate(instanceName,
                                                                      fmi2ModelExchange,
                                                                      fmu->guid,
                                                                      fmu->resource_dir,
                                                                      &fmu->fmi2_callback_functions,
                                                                      fmi2False,    /* visible */
                                                                      fmu->container->logger.debug);
    } else {
        fmu->component = fmu->fmi_functions.version_3.fmi3InstantiateModelExchange(
            instanceName,
            fmu->guid,
            fmu->resource_dir,
            fmi3False,  /* visible */
            fmu->container->logger.debug,
            fmu,        /* fmi3InstanceEnvironment */
            logger_embedded_fmu3
        );
    }

    if (!fmu->component)
        return FMU_STATUS_ERROR;

    return FMU_STATUS_OK;
}


void fmuFreeInstance(const fmu_t *fmu) {
    if (fmu && fmu->component) { /* if embedded FMU is not well initialized */
        if (fmu->fmi_version == 2)
            fmu->fmi_functions.version_2.fmi2FreeInstance(fmu->component);
        else
            fmu->fmi_functions.version_3.fmi3FreeInstance(fmu->component);
    }
}


fmu_status_t fmuTerminate(const fmu_t *fmu) {
    fmu_status_t status = FMU_STATUS_ERROR;

    if (fmu->fmi_version == 2) {
        fmi2Status status2 = fmu->fmi_functions.version_2.fmi2Terminate(fmu->component);
        if (status2 == fmi2OK)
            status = FMU_STATUS_OK;
    } else {
        fmi3Status status3 = fmu->fmi_functions.version_3.fmi3Terminate(fmu->component);
        if (status3 == fmi3OK)
            status = FMU_STATUS_OK;
    } 
    return status;
}


fmu_status_t fmuReset(const fmu_t *fmu) {
    fmu_status_t status = FMU_STATUS_ERROR;

    if (fmu->fmi_version == 2) {
        fmi2Status status2 = fmu->fmi_functions.version_2.fmi2Reset(fmu->component);
        if (status2 == fmi2OK)
            status = FMU_STATUS_OK;
    } else {
        fmi3Status status3 = fmu->fmi_functions.version_3.fmi3Reset(fmu->component);
        if (status3 == fmi3OK)
            status = FMU_STATUS_OK;
    } 
    return status;
}


fmu_status_t fmuGetBooleanStatus(const fmu_t *fmu, const fmi2StatusKind s, fmi2Boolean* value) {
    fmu_status_t status = FMU_STATUS_ERROR;

    if (fmu->fmi_version == 2) {
        fmi2Status status2 = fmu->fmi_functions.version_2.fmi2GetBooleanStatus(fmu->component, s, value);
        if (status2 == fmi2OK)
            status = FMU_STATUS_OK;
    }

    return status;
}


fmu_status_t fmuGetRealStatus(const fmu_t *fmu, const fmi2StatusKind s, fmi2Real* value) {
    fmu_status_t status = FMU_STATUS_ERROR;
    if (fmu->fmi_version == 2) {
        fmi2Status status2 = fmu->fmi_functions.version_2.fmi2GetRealStatus(fmu->component, s, value);
        if (status2 == fmi2OK)
            status = FMU_STATUS_OK;
    }
    
    return status;
}


fmu_status_t fmuEnterEventMode(const fmu_t *fmu) {
    const logger_t *logger = &fmu->container->logger;
    if (fmu->kind == FMU_KIND_ME) {
        const bool ok = (fmu->fmi_version == 2)
            ? (fmu->fmi_functions.version_2.fmi2EnterEventMode(fmu->component) == fmi2OK)
            : (fmu->fmi_functions.version_3.fmi3EnterEventMode(fmu->component) == fmi3OK);

        if (! ok) {
            LOGGER_ERROR("Cannot enter in Event mode for fmu %s", fmu->name);
            return FMU_STATUS_ERROR;
        }
        return FMU_STATUS_OK;
    }

    if (fmu->support_event) {
        fmi3Status status = fmu->fmi_functions.version_3.fmi3EnterEventMode(fmu->component);
        if (status != fmi3OK) {
            LOGGER_ERROR("Cannot enter in Event mode for fmu %s", fmu->name);
            return FMU_STATUS_ERROR;
        }
    }

    return FMU_STATUS_OK;
}


fmu_status_t fmuEnterStepMode(const fmu_t *fmu) {
    const logger_t *logger = &fmu->container->logger;
    if (fmu->support_event) {
        fmi3Status status = fmu->fmi_functions.version_3.fmi3EnterStepMode(fmu->component);
        if (status != fmi3OK) {
            LOGGER_ERROR("Cannot enter step mode for %s", fmu->name);
            return FMU_STATUS_ERROR;
        }
    }

    return FMU_STATUS_OK;
}


fmu_status_t fmuGetIntervalDecimal(const fmu_t *fmu, const fmu_vr_t vr[], size_t nvr, 
                                   double *interval, int *qualifier) {
    const logger_t *logger = &fmu->container->logger;
    fmi3Status status = fmu->fmi_functions.version_3.fmi3GetIntervalDecimal(fmu->component,
        vr, nvr, interval, (fmi3IntervalQualifier *)qualifier);

    if (status != fmi3OK) {
        LOGGER_ERROR("Cannot GetIntervalDecimal for FMU  '%s'", fmu->name);
        return FMU_STATUS_ERROR;
    }
    
    return FMU_STATUS_OK;
}
