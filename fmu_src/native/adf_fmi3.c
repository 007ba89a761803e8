/* FMI 3.0 co-simulation interface of the native diagnoser (over adf_fmu.c).
 * Compiled against the FMI 3.0 headers that fmpy ships (fmpy/c-code); the Model Exchange,
 * Scheduled Execution and unused functions are generated stubs (adf_fmi3_stubs.c) that
 * return fmi3Error.  Value reference 0 is the independent variable ``time``. */
#include <stdlib.h>
#include <string.h>

#include "adf_fmu.h"
#include "fmi3Functions.h"

typedef struct {
    adf_fmu *f;  /* first member: the stubs cast the instance to adf_fmu ** */
    fmi3LogMessageCallback log;
    fmi3InstanceEnvironment env;
} fmi3_instance;

#define INST ((fmi3_instance *)instance)
#define F (INST->f)
#define CHUNK 64

static void log3(void *env, const char *name, int status, const char *category,
                 const char *message) {
    fmi3_instance *i = (fmi3_instance *)env;
    (void)name;
    if (i && i->log) i->log(i->env, (fmi3Status)status, category, message);
}

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t n,
                               const fmi3String categories[]) {
    (void)n; (void)categories;
    if (!instance) return fmi3Error;
    F->logging = loggingOn;
    return fmi3OK;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
    const fmi3ValueReference required[], size_t nRequired, fmi3InstanceEnvironment env,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
    fmi3_instance *i;
    (void)resources; (void)visible; (void)earlyReturnAllowed; (void)required;
    (void)nRequired; (void)intermediateUpdate;
    i = (fmi3_instance *)calloc(1, sizeof *i);
    if (!i) return NULL;
    i->log = logMessage;
    i->env = env;
    if (eventModeUsed) {
        if (logMessage) logMessage(env, fmi3Error, "logStatusError", "instantiate: this FMU "
                                   "has no event mode (hasEventMode=\"false\")");
        free(i);
        return NULL;
    }
    i->f = adf_fmu_new(name, token, log3, i, loggingOn);
    if (!i->f) { free(i); return NULL; }
    return i;
}

void fmi3FreeInstance(fmi3Instance instance) {
    if (!instance) return;
    adf_fmu_free(F);
    free(instance);
}

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!instance) return fmi3Error;
    F->s.time = startTime;
    return (fmi3Status)adf_fmu_enter_init(F);
}
fmi3Status fmi3ExitInitializationMode(fmi3Instance instance) {
    return instance ? (fmi3Status)adf_fmu_exit_init(F) : fmi3Error;
}
fmi3Status fmi3EnterStepMode(fmi3Instance instance) {
    return instance ? fmi3OK : fmi3Error;  /* no event mode: already stepping */
}
fmi3Status fmi3Terminate(fmi3Instance instance) {
    return instance ? (fmi3Status)adf_fmu_terminate(F) : fmi3Error;
}
fmi3Status fmi3Reset(fmi3Instance instance) {
    if (!instance) return fmi3Error;
    adf_fmu_reset(F);
    return fmi3OK;
}

/* Float64: value reference 0 is time */
fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Float64 values[], size_t nValues) {
    size_t k;
    if (!instance) return fmi3Error;
    if (nValues != nvr)
        return (fmi3Status)adf_fmu_error(F, ADF_S_ERROR, "getFloat64: %lu values for %lu value "
                                         "references (scalars only)", (unsigned long)nValues,
                                         (unsigned long)nvr);
    for (k = 0; k < nvr; k++) {
        if (vr[k] == 0) { values[k] = F->s.time; continue; }
        if (adf_fmu_get(F, "getFloat64", &vr[k], 1, ADF_K_REAL, &values[k]) != ADF_S_OK)
            return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Float64 values[], size_t nValues) {
    if (!instance) return fmi3Error;
    if (nValues != nvr)
        return (fmi3Status)adf_fmu_error(F, ADF_S_ERROR, "setFloat64: %lu values for %lu value "
                                         "references (scalars only)", (unsigned long)nValues,
                                         (unsigned long)nvr);
    if (nvr && vr[0] == 0)
        return (fmi3Status)adf_fmu_error(F, ADF_S_ERROR, "setFloat64: 'time' is the independent "
                                         "variable and cannot be set");
    return (fmi3Status)adf_fmu_set(F, "setFloat64", vr, nvr, ADF_K_REAL, values);
}

fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        fmi3Int32 values[], size_t nValues) {
    double buf[CHUNK];
    size_t k, j;
    if (!instance || nValues != nvr) return instance ? (fmi3Status)adf_fmu_error(
        F, ADF_S_ERROR, "getInt32: value count differs from value references") : fmi3Error;
    for (k = 0; k < nvr; k += CHUNK) {
        size_t m = nvr - k < CHUNK ? nvr - k : CHUNK;
        if (adf_fmu_get(F, "getInt32", vr + k, m, ADF_K_INTEGER, buf) != ADF_S_OK)
            return fmi3Error;
        for (j = 0; j < m; j++) values[k + j] = (fmi3Int32)buf[j];
    }
    return fmi3OK;
}
fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                        const fmi3Int32 values[], size_t nValues) {
    double buf[CHUNK];
    size_t k, j;
    if (!instance || nValues != nvr) return instance ? (fmi3Status)adf_fmu_error(
        F, ADF_S_ERROR, "setInt32: value count differs from value references") : fmi3Error;
    for (k = 0; k < nvr; k += CHUNK) {
        size_t m = nvr - k < CHUNK ? nvr - k : CHUNK;
        for (j = 0; j < m; j++) buf[j] = values[k + j];
        if (adf_fmu_set(F, "setInt32", vr + k, m, ADF_K_INTEGER, buf) != ADF_S_OK)
            return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          fmi3Boolean values[], size_t nValues) {
    double buf[CHUNK];
    size_t k, j;
    if (!instance || nValues != nvr) return instance ? (fmi3Status)adf_fmu_error(
        F, ADF_S_ERROR, "getBoolean: value count differs from value references") : fmi3Error;
    for (k = 0; k < nvr; k += CHUNK) {
        size_t m = nvr - k < CHUNK ? nvr - k : CHUNK;
        if (adf_fmu_get(F, "getBoolean", vr + k, m, ADF_K_BOOLEAN, buf) != ADF_S_OK)
            return fmi3Error;
        for (j = 0; j < m; j++) values[k + j] = buf[j] != 0.0;
    }
    return fmi3OK;
}
fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                          const fmi3Boolean values[], size_t nValues) {
    double buf[CHUNK];
    size_t k, j;
    if (!instance || nValues != nvr) return instance ? (fmi3Status)adf_fmu_error(
        F, ADF_S_ERROR, "setBoolean: value count differs from value references") : fmi3Error;
    for (k = 0; k < nvr; k += CHUNK) {
        size_t m = nvr - k < CHUNK ? nvr - k : CHUNK;
        for (j = 0; j < m; j++) buf[j] = values[k + j] ? 1.0 : 0.0;
        if (adf_fmu_set(F, "setBoolean", vr + k, m, ADF_K_BOOLEAN, buf) != ADF_S_OK)
            return fmi3Error;
    }
    return fmi3OK;
}
fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         fmi3String values[], size_t nValues) {
    if (!instance || nValues != nvr) return fmi3Error;
    return (fmi3Status)adf_fmu_get_string(F, vr, nvr, values);
}
fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                         const fmi3String values[], size_t nValues) {
    if (!instance || nValues != nvr) return fmi3Error;
    return (fmi3Status)adf_fmu_set_string(F, vr, nvr, values);
}

fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 t, fmi3Float64 h,
                      fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
    fmi3Status status;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!instance) return fmi3Error;
    status = (fmi3Status)adf_fmu_do_step(F, t, h);
    if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
    if (terminateSimulation) *terminateSimulation = fmi3False;
    if (earlyReturn) *earlyReturn = fmi3False;
    if (lastSuccessfulTime) *lastSuccessfulTime = status == fmi3OK ? t + h : t;
    return status;
}

/* FMU state */
fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState *state) {
    adf_snapshot *s;
    if (!instance || !state) return fmi3Error;
    s = adf_fmu_get_state(F, (adf_snapshot *)*state);
    if (!s) return fmi3Error;
    *state = s;
    return fmi3OK;
}
fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState state) {
    return instance ? (fmi3Status)adf_fmu_set_state(F, (const adf_snapshot *)state) : fmi3Error;
}
fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState *state) {
    if (!instance || !state) return fmi3Error;
    free(*state);
    *state = NULL;
    return fmi3OK;
}
fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState state,
                                      size_t *size) {
    (void)state;
    if (!instance) return fmi3Error;
    *size = adf_fmu_state_size();
    return fmi3OK;
}
fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState state,
                                 fmi3Byte serializedState[], size_t size) {
    if (!instance || !state) return fmi3Error;
    if (size < adf_fmu_state_size())
        return (fmi3Status)adf_fmu_error(F, ADF_S_ERROR, "serializeFMUState: buffer of %lu "
                                         "bytes, the state needs %lu", (unsigned long)size,
                                         (unsigned long)adf_fmu_state_size());
    memcpy(serializedState, state, adf_fmu_state_size());
    return fmi3OK;
}
fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *state) {
    if (!instance || !state) return fmi3Error;
    return (fmi3Status)adf_fmu_deserialize(F, serializedState, size, (adf_snapshot **)state);
}

/* only co-simulation */
fmi3Instance fmi3InstantiateModelExchange(fmi3String name, fmi3String token,
                                          fmi3String resources, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment env,
                                          fmi3LogMessageCallback logMessage) {
    (void)name; (void)token; (void)resources; (void)visible; (void)loggingOn;
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", "instantiate: this FMU "
                               "supports co-simulation only");
    return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String name, fmi3String token, fmi3String resources, fmi3Boolean visible,
    fmi3Boolean loggingOn, fmi3InstanceEnvironment env, fmi3LogMessageCallback logMessage,
    fmi3ClockUpdateCallback clockUpdate, fmi3LockPreemptionCallback lockPreemption,
    fmi3UnlockPreemptionCallback unlockPreemption) {
    (void)name; (void)token; (void)resources; (void)visible; (void)loggingOn;
    (void)clockUpdate; (void)lockPreemption; (void)unlockPreemption;
    if (logMessage) logMessage(env, fmi3Error, "logStatusError", "instantiate: this FMU "
                               "supports co-simulation only");
    return NULL;
}
