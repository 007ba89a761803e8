/* The FMU's linux64 binary: every fmi2 function forwards to pythonfmu's exporter (the same
 * folder, <modelIdentifier>_pythonfmu.so), and a failure the Python slave reports becomes
 * the status FMI 2.0 prescribes, with its message sent to the host's logger.
 *
 * Why: pythonfmu 0.7's exporter maps a Python exception to fmi2Fatal (and releases the
 * slave, which a later fmi2FreeInstance releases again) and a refused doStep to fmi2Discard;
 * it has no way for a slave to return fmi2Error, and it forwards log messages only when the
 * instance was created with loggingOn.  An invalid parameter at fmi2ExitInitializationMode,
 * a fixed parameter set after initialisation or an invalid communication step must be
 * fmi2Error with a message (fmpy then raises).  The slave (airspeed_fdi_fmu_support.py)
 * calls airspeed_fdi_report() through ctypes while pythonfmu is inside one of the calls
 * below; the report lives in thread-local storage for the duration of that call.
 *
 * Build (build_fmu.py): cc -shared -fPIC -O2 -o <id>.so fmi2_status_shim.c -ldl
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef int fmi2StatusKind;
typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                                   fmi2String, ...);
typedef struct {
    fmi2CallbackLogger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

/* one instance: pythonfmu's component and what logging needs */
typedef struct {
    fmi2Component inner;
    const fmi2CallbackFunctions *callbacks;
    char *name;
} Shim;

static void *lib; /* pythonfmu's exporter, loaded at the first fmi2Instantiate, never closed */
static __thread Shim *current;       /* the instance inside the current call */
static __thread fmi2Status reported; /* the worst status the slave reported in that call */

/* Called by the slave (ctypes) during an FMI call: raise that call's status to ``status``
 * and send ``message`` to the host's logger.  Returns 0, or -1 outside an FMI call. */
EXPORT int airspeed_fdi_report(int status, const char *message) {
    Shim *s = current;
    if (s == NULL) return -1;
    if (status > (int)reported) reported = (fmi2Status)status;
    if (message != NULL && s->callbacks != NULL && s->callbacks->logger != NULL) {
        static const char *categories[] = {"logAll", "logStatusWarning", "logStatusDiscard",
                                           "logStatusError", "logStatusFatal", "logAll"};
        const char *category = status >= 0 && status <= 5 ? categories[status] : "logAll";
        s->callbacks->logger(s->callbacks->componentEnvironment, s->name, (fmi2Status)status,
                             category, "%s", message);
    }
    return 0;
}

/* The exit abort (``corrupted double-linked list``, SIGABRT at exit of the host).
 * pythonfmu 0.7's exporter holds its interpreter state in a static std::shared_ptr
 * (``pyState``) and resets it from an ``__attribute__((destructor))`` (onLibraryUnload ->
 * finalizePythonInterpreter).  At process exit glibc runs the atexit-registered C++ static
 * destructors first (the shared_ptr frees its 128-byte control block) and the ELF destructors
 * after (_dl_fini): onLibraryUnload then releases the already destroyed shared_ptr again,
 * reading and atomically decrementing a use count inside the freed block (valgrind: "Invalid
 * read ... in finalizePythonInterpreter, 8 bytes inside a block of size 128 free'd ... by
 * __run_exit_handlers").  When that freed chunk sits in an unsorted bin (tcache full) the
 * decrement hits its ``bk`` pointer and the next free (libgfortran's exit handler, ...) aborts;
 * when it went to the tcache, nothing shows: hence an abort in some runs only, and more often
 * when numba changed the heap's history.  The cure: reset pyState while it is alive, from a
 * handler registered after pythonfmu's library was loaded (atexit handlers run in reverse
 * order, so before its static destructor); the static destructor and onLibraryUnload then
 * find an empty shared_ptr.  In a Python host pythonfmu did not start the interpreter, so this
 * only joins its idle thread; in a C host it finalises the interpreter pythonfmu started, as
 * the static destructor would have (a host that called finalizePythonInterpreter itself: no-op).
 * That interpreter must be finalised before the C++ static destructors of the libraries it
 * loaded (llvmlite's LLVM, numpy's and scipy's): they registered theirs after the exporter was
 * loaded, so they would run first and Py_Finalize would then call into destroyed LLVM state
 * (measured: SIGSEGV at exit of a C host after AirframeSim).  The handler is therefore
 * registered again after fmi2Instantiate (the slave's imports and kernel warm-up are done by
 * then) and in fmi2FreeInstance: the latest registration runs first, the others find nothing
 * left to do. */
static void finalize_at_exit_later(void);

static void *load(void) {
    if (lib != NULL) return lib;
    Dl_info info;
    if (dladdr((void *)&airspeed_fdi_report, &info) == 0 || info.dli_fname == NULL) return NULL;
    size_t n = strlen(info.dli_fname);
    char *path = malloc(n + sizeof("_pythonfmu.so"));
    if (path == NULL) return NULL;
    memcpy(path, info.dli_fname, n + 1);
    char *dot = strrchr(path, '.');
    if (dot != NULL && strcmp(dot, ".so") == 0) *dot = '\0';
    strcat(path, "_pythonfmu.so");
    lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    free(path);
    if (lib != NULL) {
        /* this library stays loaded too (as the exporter does): its exit handlers must run at
         * process exit, not when a host unloads the FMU and may load it again */
        dlopen(info.dli_fname, RTLD_NOW | RTLD_NOLOAD | RTLD_NODELETE);
        finalize_at_exit_later();
    }
    return lib;
}

static void *sym(const char *name) { return load() ? dlsym(lib, name) : NULL; }

/* call pythonfmu's function ``name`` for instance ``c`` and merge the slave's report */
#define FORWARD(name, type, c, ...)                                                           \
    do {                                                                                      \
        static __typeof__((type)0) fn;                                                        \
        Shim *s_ = (Shim *)(c);                                                               \
        if (fn == NULL) fn = (type)sym(#name);                                                \
        if (fn == NULL || s_ == NULL) return fmi2Error;                                       \
        Shim *outer_ = current;                                                               \
        fmi2Status saved_ = reported;                                                         \
        current = s_;                                                                         \
        reported = fmi2OK;                                                                    \
        fmi2Status st_ = fn(s_->inner, ##__VA_ARGS__);                                        \
        if (reported > st_ && st_ != fmi2Fatal) st_ = reported;                               \
        current = outer_;                                                                     \
        reported = saved_;                                                                    \
        return st_;                                                                           \
    } while (0)

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType,
                                     fmi2String fmuGUID, fmi2String fmuResourceLocation,
                                     const fmi2CallbackFunctions *functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn) {
    typedef fmi2Component (*F)(fmi2String, fmi2Type, fmi2String, fmi2String,
                               const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
    F fn = (F)sym("fmi2Instantiate");
    if (fn == NULL) {
        if (functions != NULL && functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Fatal,
                              "logStatusFatal", "cannot load pythonfmu's exporter: %s",
                              dlerror());
        return NULL;
    }
    Shim *s = calloc(1, sizeof(Shim));
    if (s == NULL) return NULL;
    s->callbacks = functions;
    s->name = strdup(instanceName != NULL ? instanceName : "");
    Shim *outer = current;
    fmi2Status saved = reported;
    current = s;
    reported = fmi2OK;
    s->inner = fn(instanceName, fmuType, fmuGUID, fmuResourceLocation, functions, visible,
                  loggingOn);
    int failed = s->inner == NULL || reported >= fmi2Error;
    current = outer;
    reported = saved;
    finalize_at_exit_later(); /* after the slave's imports (see finalize_at_exit_later) */
    if (failed) {
        if (s->inner != NULL) {
            void (*free_inner)(fmi2Component) = (void (*)(fmi2Component))sym("fmi2FreeInstance");
            if (free_inner != NULL) free_inner(s->inner);
        }
        free(s->name);
        free(s);
        return NULL;
    }
    return s;
}

EXPORT void fmi2FreeInstance(fmi2Component c) {
    Shim *s = (Shim *)c;
    if (s == NULL) return;
    void (*fn)(fmi2Component) = (void (*)(fmi2Component))sym("fmi2FreeInstance");
    Shim *outer = current;
    current = s;
    if (fn != NULL) fn(s->inner);
    current = outer;
    free(s->name);
    free(s);
    finalize_at_exit_later();
}

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String categories[]) {
    FORWARD(fmi2SetDebugLogging,
            fmi2Status (*)(fmi2Component, fmi2Boolean, size_t, const fmi2String *), c, on, n,
            categories);
}

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                                      fmi2Real tolerance, fmi2Real startTime,
                                      fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    FORWARD(fmi2SetupExperiment,
            fmi2Status (*)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real, fmi2Boolean,
                           fmi2Real),
            c, toleranceDefined, tolerance, startTime, stopTimeDefined, stopTime);
}

#define NO_ARGS(name)                                                                         \
    EXPORT fmi2Status name(fmi2Component c) { FORWARD(name, fmi2Status (*)(fmi2Component), c); }
NO_ARGS(fmi2EnterInitializationMode)
NO_ARGS(fmi2ExitInitializationMode)
NO_ARGS(fmi2Terminate)
NO_ARGS(fmi2Reset)
NO_ARGS(fmi2CancelStep)

#define GET_SET(name, qual, T)                                                                \
    EXPORT fmi2Status name(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,       \
                           qual T value[]) {                                                  \
        FORWARD(name, fmi2Status (*)(fmi2Component, const fmi2ValueReference *, size_t,      \
                                     qual T *),                                              \
                c, vr, nvr, value);                                                           \
    }
GET_SET(fmi2GetReal, , fmi2Real)
GET_SET(fmi2GetInteger, , fmi2Integer)
GET_SET(fmi2GetBoolean, , fmi2Boolean)
GET_SET(fmi2GetString, , fmi2String)
GET_SET(fmi2SetReal, const, fmi2Real)
GET_SET(fmi2SetInteger, const, fmi2Integer)
GET_SET(fmi2SetBoolean, const, fmi2Boolean)
GET_SET(fmi2SetString, const, fmi2String)

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    FORWARD(fmi2GetFMUstate, fmi2Status (*)(fmi2Component, fmi2FMUstate *), c, state);
}
EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    FORWARD(fmi2SetFMUstate, fmi2Status (*)(fmi2Component, fmi2FMUstate), c, state);
}
EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    FORWARD(fmi2FreeFMUstate, fmi2Status (*)(fmi2Component, fmi2FMUstate *), c, state);
}
EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state,
                                             size_t *size) {
    FORWARD(fmi2SerializedFMUstateSize, fmi2Status (*)(fmi2Component, fmi2FMUstate, size_t *),
            c, state, size);
}
EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte bytes[],
                                        size_t size) {
    FORWARD(fmi2SerializeFMUstate,
            fmi2Status (*)(fmi2Component, fmi2FMUstate, fmi2Byte *, size_t), c, state, bytes,
            size);
}
EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size,
                                          fmi2FMUstate *state) {
    FORWARD(fmi2DeSerializeFMUstate,
            fmi2Status (*)(fmi2Component, const fmi2Byte *, size_t, fmi2FMUstate *), c, bytes,
            size, state);
}
EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference z[],
                                               size_t nz, const fmi2Real dv[], fmi2Real dz[]) {
    FORWARD(fmi2GetDirectionalDerivative,
            fmi2Status (*)(fmi2Component, const fmi2ValueReference *, size_t,
                           const fmi2ValueReference *, size_t, const fmi2Real *, fmi2Real *),
            c, u, nu, z, nz, dv, dz);
}
EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t nvr, const fmi2Integer order[],
                                              const fmi2Real value[]) {
    FORWARD(fmi2SetRealInputDerivatives,
            fmi2Status (*)(fmi2Component, const fmi2ValueReference *, size_t,
                           const fmi2Integer *, const fmi2Real *),
            c, vr, nvr, order, value);
}
EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t nvr, const fmi2Integer order[],
                                               fmi2Real value[]) {
    FORWARD(fmi2GetRealOutputDerivatives,
            fmi2Status (*)(fmi2Component, const fmi2ValueReference *, size_t,
                           const fmi2Integer *, fmi2Real *),
            c, vr, nvr, order, value);
}
EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    FORWARD(fmi2DoStep, fmi2Status (*)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean), c, t,
            h, noSetPrior);
}

#define STATUS(name, T)                                                                       \
    EXPORT fmi2Status name(fmi2Component c, fmi2StatusKind kind, T *value) {                 \
        FORWARD(name, fmi2Status (*)(fmi2Component, fmi2StatusKind, T *), c, kind, value);   \
    }
STATUS(fmi2GetStatus, fmi2Status)
STATUS(fmi2GetRealStatus, fmi2Real)
STATUS(fmi2GetIntegerStatus, fmi2Integer)
STATUS(fmi2GetBooleanStatus, fmi2Boolean)
STATUS(fmi2GetStringStatus, fmi2String)

/* pythonfmu's own export: a non-Python host calls it after fmi2FreeInstance so that the
 * interpreter pythonfmu started is finalised before the process exits */
EXPORT void finalizePythonInterpreter(void) {
    void (*fn)(void) = (void (*)(void))sym("finalizePythonInterpreter");
    if (fn != NULL) fn();
}

static void finalize_at_exit(void) {
    void (*fn)(void) = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
    if (fn != NULL) fn();
}

static void finalize_at_exit_later(void) { atexit(finalize_at_exit); }
