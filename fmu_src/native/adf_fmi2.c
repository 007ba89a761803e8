/* FMI 2.0 co-simulation interface of the native diagnoser (over adf_fmu.c).
 * Compiled against the FMI 2.0 headers that fmpy ships (fmpy/c-code); the Model Exchange
 * and unused functions are generated stubs (adf_fmi2_stubs.c) that return fmi2Error. */
#include <stdlib.h>
#include <string.h>

#include "adf_fmu.h"
#include "fmi2Functions.h"

typedef struct {
    adf_fmu *f;  /* first member: the stubs cast the component to adf_fmu ** */
    fmi2CallbackFunctions cb;
} fmi2_instance;

#define INST ((fmi2_instance *)c)
#define F (INST->f)

static void log_fmi2(void *env, const char *instance, int status, const char *category,
                 const char *message) {
    fmi2_instance *i = (fmi2_instance *)env;
    char text[16 * ADF_MSG];
    size_t k = 0;
    if (!i || !i->cb.logger) return;
    /* the message is the format (no arguments): hosts that do not format (fmpy's ctypes
     * logger) and hosts that do both see the text; a '%' is doubled */
    for (; *message && k + 2 < sizeof text; message++) {
        if (*message == '%') text[k++] = '%';
        text[k++] = *message;
    }
    text[k] = '\0';
    i->cb.logger(i->cb.componentEnvironment, instance, (fmi2Status)status, category, text);
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t n,
                               const fmi2String categories[]) {
    (void)n; (void)categories;
    if (!c) return fmi2Error;
    F->logging = loggingOn != 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    fmi2_instance *i;
    (void)resources; (void)visible;
    if (!functions || !functions->logger) return NULL;
    i = (fmi2_instance *)calloc(1, sizeof *i);
    if (!i) return NULL;
    i->cb = *functions;
    if (type != fmi2CoSimulation) {
        functions->logger(functions->componentEnvironment, name, fmi2Error, "logStatusError",
                          "instantiate: this FMU supports co-simulation only");
        free(i);
        return NULL;
    }
    i->f = adf_fmu_new(name, guid, log_fmi2, i, loggingOn);
    if (!i->f) { free(i); return NULL; }
    return i;
}

void fmi2FreeInstance(fmi2Component c) {
    if (!c) return;
    adf_fmu_free(F);
    free(c);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (!c) return fmi2Error;
    F->s.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    return c ? (fmi2Status)adf_fmu_enter_init(F) : fmi2Error;
}
fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    return c ? (fmi2Status)adf_fmu_exit_init(F) : fmi2Error;
}
fmi2Status fmi2Terminate(fmi2Component c) {
    return c ? (fmi2Status)adf_fmu_terminate(F) : fmi2Error;
}
fmi2Status fmi2Reset(fmi2Component c) {
    if (!c) return fmi2Error;
    adf_fmu_reset(F);
    return fmi2OK;
}

/* values: FMI 2.0 Integer and Boolean are int; carried as double inside */
#define CHUNK 64
fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       fmi2Real value[]) {
    return c ? (fmi2Status)adf_fmu_get(F, "getReal", vr, n, ADF_K_REAL, value) : fmi2Error;
}
fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                       const fmi2Real value[]) {
    return c ? (fmi2Status)adf_fmu_set(F, "setReal", vr, n, ADF_K_REAL, value) : fmi2Error;
}

static fmi2Status get_ints(fmi2Component c, const char *fn, const fmi2ValueReference vr[],
                           size_t n, int kind, int value[]) {
    double buf[CHUNK];
    size_t k, j;
    if (!c) return fmi2Error;
    for (k = 0; k < n; k += CHUNK) {
        size_t m = n - k < CHUNK ? n - k : CHUNK;
        if (adf_fmu_get(F, fn, vr + k, m, kind, buf) != ADF_S_OK) return fmi2Error;
        for (j = 0; j < m; j++) value[k + j] = (int)buf[j];
    }
    return fmi2OK;
}

static fmi2Status set_ints(fmi2Component c, const char *fn, const fmi2ValueReference vr[],
                           size_t n, int kind, const int value[]) {
    double buf[CHUNK];
    size_t k, j;
    if (!c) return fmi2Error;
    for (k = 0; k < n; k += CHUNK) {
        size_t m = n - k < CHUNK ? n - k : CHUNK;
        for (j = 0; j < m; j++)
            buf[j] = kind == ADF_K_BOOLEAN ? (value[k + j] != 0) : (double)value[k + j];
        if (adf_fmu_set(F, fn, vr + k, m, kind, buf) != ADF_S_OK) return fmi2Error;
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Integer value[]) {
    return get_ints(c, "getInteger", vr, n, ADF_K_INTEGER, value);
}
fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Integer value[]) {
    return set_ints(c, "setInteger", vr, n, ADF_K_INTEGER, value);
}
fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          fmi2Boolean value[]) {
    return get_ints(c, "getBoolean", vr, n, ADF_K_BOOLEAN, value);
}
fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                          const fmi2Boolean value[]) {
    return set_ints(c, "setBoolean", vr, n, ADF_K_BOOLEAN, value);
}
fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         fmi2String value[]) {
    return c ? (fmi2Status)adf_fmu_get_string(F, vr, n, value) : fmi2Error;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                         const fmi2String value[]) {
    return c ? (fmi2Status)adf_fmu_set_string(F, vr, n, value) : fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    (void)noSetPrior;
    return c ? (fmi2Status)adf_fmu_do_step(F, t, h) : fmi2Error;
}
fmi2Status fmi2CancelStep(fmi2Component c) { return adf_fmu_unsupported(c ? F : NULL, "cancelStep"); }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s;
    if (!c) return fmi2Error;
    *value = fmi2OK;
    return fmi2OK;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    if (!c) return fmi2Error;
    if (s == fmi2LastSuccessfulTime) { *value = F->s.time; return fmi2OK; }
    return adf_fmu_unsupported(F, "getRealStatus");
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v) {
    (void)s; (void)v;
    return adf_fmu_unsupported(c ? F : NULL, "getIntegerStatus");
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v) {
    (void)s;
    if (!c) return fmi2Error;
    *v = fmi2False;
    return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v) {
    (void)s; (void)v;
    return adf_fmu_unsupported(c ? F : NULL, "getStringStatus");
}

/* FMU state */
fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    adf_snapshot *s;
    if (!c || !state) return fmi2Error;
    s = adf_fmu_get_state(F, (adf_snapshot *)*state);
    if (!s) return fmi2Error;
    *state = s;
    return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    return c ? (fmi2Status)adf_fmu_set_state(F, (const adf_snapshot *)state) : fmi2Error;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    if (!c || !state) return fmi2Error;
    free(*state);
    *state = NULL;
    return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)state;
    if (!c) return fmi2Error;
    *size = adf_fmu_state_size();
    return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                 size_t size) {
    if (!c || !state) return fmi2Error;
    if (size < adf_fmu_state_size())
        return (fmi2Status)adf_fmu_error(F, ADF_S_ERROR, "serializeFMUstate: buffer of %lu "
                                         "bytes, the state needs %lu", (unsigned long)size,
                                         (unsigned long)adf_fmu_state_size());
    memcpy(bytes, state, adf_fmu_state_size());
    return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                   fmi2FMUstate *state) {
    if (!c || !state) return fmi2Error;
    return (fmi2Status)adf_fmu_deserialize(F, (const unsigned char *)bytes, size,
                                           (adf_snapshot **)state);
}
