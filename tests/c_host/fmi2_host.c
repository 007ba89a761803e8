/* A minimal FMI 2.0 co-simulation host in C, as a Modelica tool or any non-Python master
 * loads an FMU: dlopen the binary, fmi2Instantiate with the resources URI, set inputs by
 * value reference, fmi2DoStep, get outputs.
 *
 *   fmi2_host LIBRARY RESOURCES_URI GUID INPUT OUTPUT NR NB RO IO BO VR...
 *
 * LIBRARY        binaries/linux64/<modelIdentifier>.so of the unzipped FMU
 * RESOURCES_URI  file:///.../resources
 * INPUT          text table, no header: time, NR real inputs, NB Boolean inputs (0/1)
 * OUTPUT         written: time (end of step), RO reals, IO integers, BO Booleans
 * VR...          NR + NB input value references, then RO + IO + BO output ones
 *
 * Exit code 0 on success; 1 when an FMI call fails or the FMU logs an error; 2 on usage
 * errors.  The FMI 2.0 types below are written out here (only what this host needs).
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef const char *fmi2String;
typedef int fmi2Boolean;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef unsigned int fmi2ValueReference;
typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;

typedef struct {
    void (*logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String,
                   ...);
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void (*stepFinished)(fmi2ComponentEnvironment, fmi2Status);
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

typedef fmi2Component (*Instantiate)(fmi2String, fmi2Type, fmi2String, fmi2String,
                                     const fmi2CallbackFunctions *, fmi2Boolean, fmi2Boolean);
typedef fmi2Status (*SetupExperiment)(fmi2Component, fmi2Boolean, fmi2Real, fmi2Real,
                                      fmi2Boolean, fmi2Real);
typedef fmi2Status (*ComponentCall)(fmi2Component);
typedef fmi2Status (*SetReal)(fmi2Component, const fmi2ValueReference *, size_t,
                              const fmi2Real *);
typedef fmi2Status (*SetBoolean)(fmi2Component, const fmi2ValueReference *, size_t,
                                 const fmi2Boolean *);
typedef fmi2Status (*GetReal)(fmi2Component, const fmi2ValueReference *, size_t, fmi2Real *);
typedef fmi2Status (*GetInteger)(fmi2Component, const fmi2ValueReference *, size_t,
                                 fmi2Integer *);
typedef fmi2Status (*GetBoolean)(fmi2Component, const fmi2ValueReference *, size_t,
                                 fmi2Boolean *);
typedef fmi2Status (*DoStep)(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean);
typedef void (*FreeInstance)(fmi2Component);

static int errors_logged = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    static const char *labels[] = {"ok", "warning", "discard", "error", "fatal", "pending"};
    va_list args;
    (void)env;
    if (status >= fmi2Error) errors_logged++;
    fprintf(stderr, "[%s] %s: ", status <= fmi2Pending ? labels[status] : "?", instance);
    va_start(args, message);
    vfprintf(stderr, message, args);
    va_end(args);
    fprintf(stderr, " (%s)\n", category ? category : "");
}

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "fmi2_host: %s not found: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

#define CHECK(call)                                                                   \
    do {                                                                              \
        fmi2Status s_ = (call);                                                       \
        if (s_ > fmi2Warning || errors_logged) {                                      \
            fprintf(stderr, "fmi2_host: %s failed (status %d, %d error(s) logged)\n",  \
                    #call, (int)s_, errors_logged);                                   \
            rc = 1;                                                                   \
            goto done;                                                                \
        }                                                                             \
    } while (0)

int main(int argc, char **argv) {
    if (argc < 11) {
        fprintf(stderr, "usage: %s LIBRARY RESOURCES_URI GUID INPUT OUTPUT NR NB RO IO BO "
                        "VR...\n", argv[0]);
        return 2;
    }
    int nr = atoi(argv[6]), nb = atoi(argv[7]), ro = atoi(argv[8]), io = atoi(argv[9]),
        bo = atoi(argv[10]);
    int nvr = nr + nb + ro + io + bo;
    if (argc != 11 + nvr) {
        fprintf(stderr, "fmi2_host: expected %d value references, got %d\n", nvr, argc - 11);
        return 2;
    }
    fmi2ValueReference *vr = calloc((size_t)nvr, sizeof *vr);
    for (int i = 0; i < nvr; i++) vr[i] = (fmi2ValueReference)strtoul(argv[11 + i], NULL, 10);
    const fmi2ValueReference *vr_r = vr, *vr_b = vr + nr, *vr_ro = vr + nr + nb,
                             *vr_io = vr_ro + ro, *vr_bo = vr_io + io;

    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi2_host: cannot load %s: %s\n", argv[1], dlerror());
        return 2;
    }
    Instantiate instantiate = (Instantiate)symbol(lib, "fmi2Instantiate");
    SetupExperiment setup = (SetupExperiment)symbol(lib, "fmi2SetupExperiment");
    ComponentCall enter = (ComponentCall)symbol(lib, "fmi2EnterInitializationMode");
    ComponentCall exit_init = (ComponentCall)symbol(lib, "fmi2ExitInitializationMode");
    ComponentCall terminate = (ComponentCall)symbol(lib, "fmi2Terminate");
    SetReal set_real = (SetReal)symbol(lib, "fmi2SetReal");
    SetBoolean set_boolean = (SetBoolean)symbol(lib, "fmi2SetBoolean");
    GetReal get_real = (GetReal)symbol(lib, "fmi2GetReal");
    GetInteger get_integer = (GetInteger)symbol(lib, "fmi2GetInteger");
    GetBoolean get_boolean = (GetBoolean)symbol(lib, "fmi2GetBoolean");
    DoStep do_step = (DoStep)symbol(lib, "fmi2DoStep");
    FreeInstance free_instance = (FreeInstance)symbol(lib, "fmi2FreeInstance");
    /* pythonfmu 0.7 only: releases its interpreter state before exit (see README) */
    void (*finalize_python)(void) = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");

    FILE *in = fopen(argv[4], "r"), *out = fopen(argv[5], "w");
    if (!in || !out) {
        fprintf(stderr, "fmi2_host: cannot open %s or %s\n", argv[4], argv[5]);
        return 2;
    }
    int rc = 0;
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("host", fmi2CoSimulation, argv[3], argv[2], &callbacks, 0, 1);
    if (!c) {
        fprintf(stderr, "fmi2_host: fmi2Instantiate returned NULL\n");
        rc = 1;
        goto done;
    }
    CHECK(setup(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK(enter(c));
    CHECK(exit_init(c));

    fmi2Real *r_in = calloc((size_t)nr + 1, sizeof *r_in);
    fmi2Boolean *b_in = calloc((size_t)nb + 1, sizeof *b_in);
    fmi2Real *r_out = calloc((size_t)ro + 1, sizeof *r_out);
    fmi2Integer *i_out = calloc((size_t)io + 1, sizeof *i_out);
    fmi2Boolean *b_out = calloc((size_t)bo + 1, sizeof *b_out);
    double t, t_next, h = 0.1;
    int have = fscanf(in, "%lf", &t) == 1, steps = 0;
    while (have) {
        for (int i = 0; i < nr && rc == 0; i++) {
            if (fscanf(in, "%lf", &r_in[i]) != 1) rc = 2;
        }
        for (int i = 0; i < nb && rc == 0; i++) {
            if (fscanf(in, "%d", &b_in[i]) != 1) rc = 2;
        }
        if (rc) {
            fprintf(stderr, "fmi2_host: malformed input row %d\n", steps + 1);
            goto done;
        }
        have = fscanf(in, "%lf", &t_next) == 1;
        if (have) h = t_next - t;  /* the last row repeats the previous step */
        CHECK(set_real(c, vr_r, (size_t)nr, r_in));
        CHECK(set_boolean(c, vr_b, (size_t)nb, b_in));
        CHECK(do_step(c, t, h, 1));
        CHECK(get_real(c, vr_ro, (size_t)ro, r_out));
        CHECK(get_integer(c, vr_io, (size_t)io, i_out));
        CHECK(get_boolean(c, vr_bo, (size_t)bo, b_out));
        fprintf(out, "%.17g", t + h);
        for (int i = 0; i < ro; i++) fprintf(out, " %.17g", r_out[i]);
        for (int i = 0; i < io; i++) fprintf(out, " %d", i_out[i]);
        for (int i = 0; i < bo; i++) fprintf(out, " %d", b_out[i] != 0);
        fprintf(out, "\n");
        t = t_next;
        steps++;
    }
    CHECK(terminate(c));
    fprintf(stderr, "fmi2_host: %d steps\n", steps);
done:
    fclose(in);
    fclose(out);
    if (c) free_instance(c);
    /* FMI2_HOST_NO_FINALIZE=1: a host that knows nothing of pythonfmu (benchmarks/bench_exits.py) */
    const char *no_finalize = getenv("FMI2_HOST_NO_FINALIZE");
    if (finalize_python && !(no_finalize && strcmp(no_finalize, "1") == 0)) finalize_python();
    return rc;
}
