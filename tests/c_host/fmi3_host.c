/* A minimal FMI 3.0 co-simulation host in C (the FMI 3.0 twin of fmi2_host.c): dlopen the
 * binary, fmi3InstantiateCoSimulation, set inputs by value reference, fmi3DoStep, get
 * outputs.  No Python anywhere in the process.
 *
 *   fmi3_host LIBRARY RESOURCE_PATH TOKEN INPUT OUTPUT NR NB RO IO BO VR...
 *
 * as fmi2_host (IO: Int32 outputs).  Exit code 0 on success; 1 when an FMI call fails or the
 * FMU logs an error; 2 on usage errors.  The FMI 3.0 types below are written out here. */
#include <dlfcn.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void *fmi3Instance;
typedef void *fmi3InstanceEnvironment;
typedef const char *fmi3String;
typedef bool fmi3Boolean;
typedef double fmi3Float64;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3ValueReference;
typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef void (*LogMessage)(fmi3InstanceEnvironment, fmi3Status, fmi3String, fmi3String);
typedef fmi3Instance (*Instantiate)(fmi3String, fmi3String, fmi3String, fmi3Boolean,
                                    fmi3Boolean, fmi3Boolean, fmi3Boolean,
                                    const fmi3ValueReference *, size_t,
                                    fmi3InstanceEnvironment, LogMessage, void *);
typedef fmi3Status (*EnterInit)(fmi3Instance, fmi3Boolean, fmi3Float64, fmi3Float64,
                                fmi3Boolean, fmi3Float64);
typedef fmi3Status (*InstanceCall)(fmi3Instance);
typedef fmi3Status (*SetFloat64)(fmi3Instance, const fmi3ValueReference *, size_t,
                                 const fmi3Float64 *, size_t);
typedef fmi3Status (*SetBoolean)(fmi3Instance, const fmi3ValueReference *, size_t,
                                 const fmi3Boolean *, size_t);
typedef fmi3Status (*GetFloat64)(fmi3Instance, const fmi3ValueReference *, size_t,
                                 fmi3Float64 *, size_t);
typedef fmi3Status (*GetInt32)(fmi3Instance, const fmi3ValueReference *, size_t,
                               fmi3Int32 *, size_t);
typedef fmi3Status (*GetBoolean)(fmi3Instance, const fmi3ValueReference *, size_t,
                                 fmi3Boolean *, size_t);
typedef fmi3Status (*DoStep)(fmi3Instance, fmi3Float64, fmi3Float64, fmi3Boolean,
                             fmi3Boolean *, fmi3Boolean *, fmi3Boolean *, fmi3Float64 *);
typedef void (*FreeInstance)(fmi3Instance);

static int errors_logged = 0;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    static const char *labels[] = {"ok", "warning", "discard", "error", "fatal"};
    (void)env;
    if (status >= fmi3Error) errors_logged++;
    fprintf(stderr, "[%s] host: %s (%s)\n", status <= fmi3Fatal ? labels[status] : "?", message,
            category ? category : "");
}

static void *symbol(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) {
        fprintf(stderr, "fmi3_host: %s not found: %s\n", name, dlerror());
        exit(2);
    }
    return f;
}

#define CHECK(call)                                                                   \
    do {                                                                              \
        fmi3Status s_ = (call);                                                       \
        if (s_ > fmi3Warning || errors_logged) {                                      \
            fprintf(stderr, "fmi3_host: %s failed (status %d, %d error(s) logged)\n",  \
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
        fprintf(stderr, "fmi3_host: expected %d value references, got %d\n", nvr, argc - 11);
        return 2;
    }
    fmi3ValueReference *vr = calloc((size_t)nvr, sizeof *vr);
    for (int i = 0; i < nvr; i++) vr[i] = (fmi3ValueReference)strtoul(argv[11 + i], NULL, 10);
    const fmi3ValueReference *vr_r = vr, *vr_b = vr + nr, *vr_ro = vr + nr + nb,
                             *vr_io = vr_ro + ro, *vr_bo = vr_io + io;

    void *lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "fmi3_host: cannot load %s: %s\n", argv[1], dlerror());
        return 2;
    }
    Instantiate instantiate = (Instantiate)symbol(lib, "fmi3InstantiateCoSimulation");
    EnterInit enter = (EnterInit)symbol(lib, "fmi3EnterInitializationMode");
    InstanceCall exit_init = (InstanceCall)symbol(lib, "fmi3ExitInitializationMode");
    InstanceCall terminate = (InstanceCall)symbol(lib, "fmi3Terminate");
    SetFloat64 set_real = (SetFloat64)symbol(lib, "fmi3SetFloat64");
    SetBoolean set_boolean = (SetBoolean)symbol(lib, "fmi3SetBoolean");
    GetFloat64 get_real = (GetFloat64)symbol(lib, "fmi3GetFloat64");
    GetInt32 get_integer = (GetInt32)symbol(lib, "fmi3GetInt32");
    GetBoolean get_boolean = (GetBoolean)symbol(lib, "fmi3GetBoolean");
    DoStep do_step = (DoStep)symbol(lib, "fmi3DoStep");
    FreeInstance free_instance = (FreeInstance)symbol(lib, "fmi3FreeInstance");

    FILE *in = fopen(argv[4], "r"), *out = fopen(argv[5], "w");
    if (!in || !out) {
        fprintf(stderr, "fmi3_host: cannot open %s or %s\n", argv[4], argv[5]);
        return 2;
    }
    int rc = 0;
    fmi3Instance c = instantiate("host", argv[3], argv[2], 0, 1, 0, 0, NULL, 0, NULL, logger,
                                 NULL);
    fmi3Boolean event = 0, term = 0, early = 0;
    fmi3Float64 last = 0.0;
    if (!c) {
        fprintf(stderr, "fmi3_host: fmi3InstantiateCoSimulation returned NULL\n");
        rc = 1;
        goto done;
    }
    CHECK(enter(c, 0, 0.0, 0.0, 0, 0.0));
    CHECK(exit_init(c));

    fmi3Float64 *r_in = calloc((size_t)nr + 1, sizeof *r_in);
    int *b_read = calloc((size_t)nb + 1, sizeof *b_read);
    fmi3Boolean *b_in = calloc((size_t)nb + 1, sizeof *b_in);
    fmi3Float64 *r_out = calloc((size_t)ro + 1, sizeof *r_out);
    fmi3Int32 *i_out = calloc((size_t)io + 1, sizeof *i_out);
    fmi3Boolean *b_out = calloc((size_t)bo + 1, sizeof *b_out);
    double t, t_next, h = 0.1;
    int have = fscanf(in, "%lf", &t) == 1, steps = 0;
    while (have) {
        for (int i = 0; i < nr && rc == 0; i++) {
            if (fscanf(in, "%lf", &r_in[i]) != 1) rc = 2;
        }
        for (int i = 0; i < nb && rc == 0; i++) {
            if (fscanf(in, "%d", &b_read[i]) != 1) rc = 2;
            b_in[i] = b_read[i] != 0;
        }
        if (rc) {
            fprintf(stderr, "fmi3_host: malformed input row %d\n", steps + 1);
            goto done;
        }
        have = fscanf(in, "%lf", &t_next) == 1;
        if (have) h = t_next - t;  /* the last row repeats the previous step */
        CHECK(set_real(c, vr_r, (size_t)nr, r_in, (size_t)nr));
        CHECK(set_boolean(c, vr_b, (size_t)nb, b_in, (size_t)nb));
        CHECK(do_step(c, t, h, 1, &event, &term, &early, &last));
        CHECK(get_real(c, vr_ro, (size_t)ro, r_out, (size_t)ro));
        CHECK(get_integer(c, vr_io, (size_t)io, i_out, (size_t)io));
        CHECK(get_boolean(c, vr_bo, (size_t)bo, b_out, (size_t)bo));
        fprintf(out, "%.17g", t + h);
        for (int i = 0; i < ro; i++) fprintf(out, " %.17g", r_out[i]);
        for (int i = 0; i < io; i++) fprintf(out, " %d", i_out[i]);
        for (int i = 0; i < bo; i++) fprintf(out, " %d", b_out[i] != 0);
        fprintf(out, "\n");
        t = t_next;
        steps++;
    }
    CHECK(terminate(c));
    fprintf(stderr, "fmi3_host: %d steps\n", steps);
done:
    fclose(in);
    fclose(out);
    if (c) free_instance(c);
    return rc;
}
