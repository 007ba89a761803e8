/* Throughput of a native diagnoser FMU in a C host (no Python in the process): per step
 * set the 7 real inputs and gps_valid, doStep, get 4 real outputs (the FMI_NOTES
 * measurement), on a synthetic steady flight with a wobble (a table of WOBBLE samples,
 * repeated: the host's own work per step is a few loads).
 *
 *   bench_host 2|3 LIBRARY RESOURCES TOKEN STEPS VR_IN(7) VR_GPS VR_OUT(4)
 *
 * RESOURCES: the FMI 2.0 resources URI (file:///...) or the FMI 3.0 resource path.
 *
 * Prints "steps N seconds S steps_per_s R cpu_seconds C cpu_steps_per_s Q checksum X": wall
 * clock, and this process's CPU time (not counting the time other processes on a shared
 * core took).  Exit 0 on success, 1 on an FMI error. */
#define _POSIX_C_SOURCE 199309L
#include <dlfcn.h>
#include <math.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

typedef void (*Logger2)(void *, const char *, int, const char *, const char *, ...);
typedef struct {
    Logger2 logger;
    void *(*allocate)(size_t, size_t);
    void (*freemem)(void *);
    void *step_finished;
    void *env;
} Callbacks2;
typedef void *(*Inst2)(const char *, int, const char *, const char *, const Callbacks2 *, int,
                       int);
typedef int (*Setup2)(void *, int, double, double, int, double);
typedef int (*Call)(void *);
typedef int (*SetR2)(void *, const unsigned *, size_t, const double *);
typedef int (*SetB2)(void *, const unsigned *, size_t, const int *);
typedef int (*GetR2)(void *, const unsigned *, size_t, double *);
typedef int (*Step2)(void *, double, double, int);
typedef void (*Log3)(void *, int, const char *, const char *);
typedef void *(*Inst3)(const char *, const char *, const char *, bool, bool, bool, bool,
                       const uint32_t *, size_t, void *, Log3, void *);
typedef int (*Enter3)(void *, bool, double, double, bool, double);
typedef int (*SetR3)(void *, const uint32_t *, size_t, const double *, size_t);
typedef int (*SetB3)(void *, const uint32_t *, size_t, const bool *, size_t);
typedef int (*GetR3)(void *, const uint32_t *, size_t, double *, size_t);
typedef int (*Step3)(void *, double, double, bool, bool *, bool *, bool *, double *);
typedef void (*Free)(void *);

static void log2_(void *e, const char *i, int s, const char *c, const char *m, ...) {
    (void)e; (void)c;
    fprintf(stderr, "[%d] %s: %s\n", s, i, m);
}
static void log3_(void *e, int s, const char *c, const char *m) {
    (void)e; (void)c;
    fprintf(stderr, "[%d] %s\n", s, m);
}
#define WOBBLE 4096
static double wobble[WOBBLE];

static void *sym(void *lib, const char *name) {
    void *f = dlsym(lib, name);
    if (!f) { fprintf(stderr, "bench_host: %s missing\n", name); exit(2); }
    return f;
}

int main(int argc, char **argv) {
    int version, k, rc = 0;
    long steps, n;
    unsigned vr_in[8], vr_out[4];
    double in[7], out[4], t = 0.0, h = 0.1, seconds, cpu, sink = 0.0;
    struct timespec a, b, c0, c1;
    void *lib, *c;
    if (argc != 18) {
        fprintf(stderr, "usage: %s 2|3 LIBRARY RESOURCES TOKEN STEPS VR_IN(7) VR_GPS "
                "VR_OUT(4)\n", argv[0]);
        return 2;
    }
    version = atoi(argv[1]);
    steps = atol(argv[5]);
    for (k = 0; k < 8; k++) vr_in[k] = (unsigned)strtoul(argv[6 + k], NULL, 10);
    for (k = 0; k < 4; k++) vr_out[k] = (unsigned)strtoul(argv[14 + k], NULL, 10);
    for (k = 0; k < WOBBLE; k++) wobble[k] = sin(0.7 * k) + 0.5 * sin(2.3 * k);
    lib = dlopen(argv[2], RTLD_NOW | RTLD_LOCAL);
    if (!lib) { fprintf(stderr, "bench_host: %s\n", dlerror()); return 2; }
    if (version == 2) {
        Callbacks2 cb = {log2_, calloc, free, NULL, NULL};
        int gps = 1;
        SetR2 set_r = (SetR2)sym(lib, "fmi2SetReal");
        SetB2 set_b = (SetB2)sym(lib, "fmi2SetBoolean");
        GetR2 get_r = (GetR2)sym(lib, "fmi2GetReal");
        Step2 step = (Step2)sym(lib, "fmi2DoStep");
        c = ((Inst2)sym(lib, "fmi2Instantiate"))("bench", 1, argv[4], argv[3], &cb, 0, 0);
        if (!c) return 1;
        ((Setup2)sym(lib, "fmi2SetupExperiment"))(c, 0, 0.0, 0.0, 0, 0.0);
        ((Call)sym(lib, "fmi2EnterInitializationMode"))(c);
        if (((Call)sym(lib, "fmi2ExitInitializationMode"))(c) != 0) return 1;
        clock_gettime(CLOCK_MONOTONIC, &a);
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
        for (n = 0; n < steps && rc == 0; n++) {
            double w = wobble[n % WOBBLE];
            in[0] = 50.0 + 0.3 * w; in[1] = 48.0 + 0.2 * w; in[2] = 0.3; in[3] = 0.05;
            in[4] = 75.0 + 0.5 * w; in[5] = 0.05; in[6] = 300.0;
            rc |= set_r(c, vr_in, 7, in);
            rc |= set_b(c, vr_in + 7, 1, &gps);
            rc |= step(c, t, h, 1);
            rc |= get_r(c, vr_out, 4, out);
            sink += out[0];
            t += h;
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
        ((Free)sym(lib, "fmi2FreeInstance"))(c);
        {   /* pythonfmu only (the passthrough baseline): release its interpreter */
            void (*fin)(void) = (void (*)(void))dlsym(lib, "finalizePythonInterpreter");
            if (fin) fin();
        }
    } else {
        bool gps = true, ev, term, early;
        double last;
        SetR3 set_r = (SetR3)sym(lib, "fmi3SetFloat64");
        SetB3 set_b = (SetB3)sym(lib, "fmi3SetBoolean");
        GetR3 get_r = (GetR3)sym(lib, "fmi3GetFloat64");
        Step3 step = (Step3)sym(lib, "fmi3DoStep");
        c = ((Inst3)sym(lib, "fmi3InstantiateCoSimulation"))("bench", argv[4], argv[3], 0, 0, 0, 0,
                                                              NULL, 0, NULL, log3_, NULL);
        if (!c) return 1;
        ((Enter3)sym(lib, "fmi3EnterInitializationMode"))(c, 0, 0.0, 0.0, 0, 0.0);
        if (((Call)sym(lib, "fmi3ExitInitializationMode"))(c) != 0) return 1;
        clock_gettime(CLOCK_MONOTONIC, &a);
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c0);
        for (n = 0; n < steps && rc == 0; n++) {
            double w = wobble[n % WOBBLE];
            in[0] = 50.0 + 0.3 * w; in[1] = 48.0 + 0.2 * w; in[2] = 0.3; in[3] = 0.05;
            in[4] = 75.0 + 0.5 * w; in[5] = 0.05; in[6] = 300.0;
            rc |= set_r(c, vr_in, 7, in, 7);
            rc |= set_b(c, vr_in + 7, 1, &gps, 1);
            rc |= step(c, t, h, 1, &ev, &term, &early, &last);
            rc |= get_r(c, vr_out, 4, out, 4);
            sink += out[0];
            t += h;
        }
        clock_gettime(CLOCK_MONOTONIC, &b);
        clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &c1);
        ((Free)sym(lib, "fmi3FreeInstance"))(c);
    }
    seconds = (double)(b.tv_sec - a.tv_sec) + 1e-9 * (double)(b.tv_nsec - a.tv_nsec);
    cpu = (double)(c1.tv_sec - c0.tv_sec) + 1e-9 * (double)(c1.tv_nsec - c0.tv_nsec);
    printf("steps %ld seconds %.6f steps_per_s %.1f cpu_seconds %.6f cpu_steps_per_s %.1f "
           "checksum %.6g\n", n, seconds, n / seconds, cpu, n / cpu, sink);
    return rc ? 1 : 0;
}
