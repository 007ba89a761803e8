/* FMI-version-neutral layer of the native diagnoser FMUs (see adf_fmu.h). */
#include "adf_fmu.h"

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SNAP_MAGIC 0x41444653u  /* "ADFS" */

/* ------------------------------------------------------------------ names -> slots */
static const char *const INPUTS[8] = {"v_pitot", "v_gps", "psi_gps", "theta", "n_prop",
                                      "alpha", "h_p", "gps_valid"};
typedef struct { const char *name; size_t offset; int is_int; } out_field;
#define OD(n) {#n, offsetof(adf_outputs, n), 0}
#define OI(n) {#n, offsetof(adf_outputs, n), 1}
static const out_field OUTPUTS[] = {
    OD(r1), OD(r2), OD(r3), OD(g1), OD(g2), OD(g3), OD(r4), OI(alarm), OI(fault_code),
    OI(adaptation_hold), OI(normal_restored), OD(wind_speed), OD(wind_dir), OD(pitot_scale),
    OD(u_hat), OD(theta_uu), OD(v_gps2air), OD(v_thrust), OI(d1), OI(d2), OI(d3),
    OI(input_ok), OD(turbulence_factor), OD(isolation_confidence), OD(g_clog), OI(d_clog),
    OD(fault_size_r1), OD(fault_size_r2), OD(fault_size_r3),
};
#define NOUT (sizeof OUTPUTS / sizeof OUTPUTS[0])
/* String parameters of the Python diagnoser that the native core reads: their choices */
static const char *const OBSERVER_MODELS[2] = {"one", "two"};

/* each input and output variable's index in the core's inputs / outputs (per instance:
 * no shared mutable state between instances or threads) */
static int resolve_slots(adf_fmu *f, char *msg, size_t len) {
    int *slot = f->slot, i, k;
    for (k = 0; k < 8; k++) f->input_var[k] = -1;
    f->n_out = 0;
    for (i = 0; i < ADF_NVARS; i++) {
        const adf_var *v = &ADF_VARS[i];
        int found = -1;
        slot[i] = -1;
        if (v->causality == ADF_C_INPUT) {
            for (k = 0; k < 8; k++)
                if (strcmp(INPUTS[k], v->name) == 0) found = k;
        } else if (v->causality == ADF_C_OUTPUT) {
            for (k = 0; k < (int)NOUT; k++)
                if (strcmp(OUTPUTS[k].name, v->name) == 0) found = k;
        } else {
            continue;
        }
        if (found < 0) {
            snprintf(msg, len, "variable '%s': the native core has no such %s", v->name,
                     v->causality == ADF_C_INPUT ? "input" : "output");
            return -1;
        }
        slot[i] = found;
        if (v->causality == ADF_C_INPUT) {
            f->input_var[found] = i;
        } else {
            f->out_var[f->n_out] = i;
            f->out_slot[f->n_out++] = found;
        }
    }
    return 0;
}

/* ------------------------------------------------------------------ logging */
int adf_fmu_error(adf_fmu *f, int status, const char *fmt, ...) {
    char text[8 * ADF_MSG];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(text, sizeof text, fmt, ap);
    va_end(ap);
    /* errors are always logged (the FMI error contract), other messages with loggingOn */
    if (f->log && (status >= ADF_S_ERROR || f->logging))
        f->log(f->env, f->name, status, status >= ADF_S_ERROR ? "logStatusError" : "logAll",
               text);
    return status;
}

static void load_start(adf_fmu *f) {
    int i;
    for (i = 0; i < ADF_NVARS; i++) {
        const adf_var *v = &ADF_VARS[i];
        if (v->kind == ADF_K_STRING) {
            snprintf(f->s.str[v->str_slot], ADF_STRLEN, "%s", v->start_str);
            f->s.val[i] = 0.0;
        } else {
            f->s.val[i] = v->start;
        }
    }
}

adf_fmu *adf_fmu_new(const char *name, const char *token, adf_log_fn log, void *env,
                     int logging) {
    adf_fmu *f;
    char msg[ADF_MSG];
    f = (adf_fmu *)calloc(1, sizeof *f);
    if (!f) {
        if (log) log(env, name ? name : "", ADF_S_ERROR, "logStatusError",
                     "instantiate: out of memory");
        return NULL;
    }
    f->log = log; f->env = env; f->logging = logging;
    snprintf(f->name, sizeof f->name, "%s", name ? name : "");
    if (token && strcmp(token, ADF_GUID) != 0) {
        adf_fmu_error(f, ADF_S_ERROR, "instantiate: the GUID / instantiation token '%s' is "
                      "not this FMU's '%s' (a modelDescription.xml from another build?)",
                      token, ADF_GUID);
        free(f);
        return NULL;
    }
    f->h_last = NAN;
    if (resolve_slots(f, msg, sizeof msg) != 0) {
        adf_fmu_error(f, ADF_S_ERROR, "instantiate: %s", msg);
        free(f);
        return NULL;
    }
    adf_fmu_reset(f);
    return f;
}

void adf_fmu_free(adf_fmu *f) { free(f); }

void adf_fmu_reset(adf_fmu *f) {
    memset(&f->s, 0, sizeof f->s);
    f->s.magic = SNAP_MAGIC;
    f->s.nbytes = (unsigned)sizeof f->s;
    f->s.phase = PH_INSTANTIATED;
    load_start(f);
}

/* ------------------------------------------------------------------ configuration */
static const adf_var *var(int i) { return &ADF_VARS[i]; }

/* The core configuration from the parameter values; ADF_BAD_CONFIG with msg. */
static int build_config(adf_fmu *f, adf_config *cfg, char *msg, size_t len) {
    int i;
    adf_config_default(cfg);
    for (i = 0; i < ADF_NVARS; i++) {
        const adf_var *v = var(i);
        if (v->causality != ADF_C_PARAMETER) continue;
        if (v->kind == ADF_K_STRING) {
            const char *s = f->s.str[v->str_slot];
            if (strcmp(v->name, "observer_model") == 0) {
                int k, code = -1;
                for (k = 0; k < 2; k++)
                    if (strcmp(s, OBSERVER_MODELS[k]) == 0) code = k;
                if (code < 0) {
                    snprintf(msg, len, "DiagnoserConfig.observer_model: must be one of one, "
                             "two, got '%s'", s);
                    return ADF_BAD_CONFIG;
                }
                cfg->observer_model = code;
            } else if (strcmp(v->name, "alarm_rule") == 0) {
                static const char *const rules[3] = {"paper", "two_of_three", "any"};
                int k, code = -1;
                for (k = 0; k < 3; k++)
                    if (strcmp(s, rules[k]) == 0) code = k;
                if (code < 0) {
                    snprintf(msg, len, "DiagnoserConfig.alarm_rule: must be one of paper, "
                             "two_of_three, any, got '%s'", s);
                    return ADF_BAD_CONFIG;
                }
                cfg->alarm_rule = code;
            } else if (strcmp(v->name, "detection") == 0 && strcmp(s, "v2") != 0) {
                snprintf(msg, len, "DiagnoserConfig.detection: the native FMU implements "
                         "'v2' only (the paper's Cauchy GLRT is in the pythonfmu "
                         "AirspeedDiagnoser.fmu), got '%s'", s);
                return ADF_BAD_CONFIG;
            }
            continue;  /* the other String parameters select Python-only variants */
        }
        adf_config_set(cfg, v->name, f->s.val[i]);  /* -1: a Python-only parameter */
    }
    return adf_config_check(cfg, msg, len);
}

int adf_fmu_enter_init(adf_fmu *f) {
    if (f->s.phase != PH_INSTANTIATED)
        return adf_fmu_error(f, ADF_S_ERROR, "enterInitializationMode: only allowed after "
                             "instantiate or reset");
    f->s.phase = PH_INIT;
    return ADF_S_OK;
}

int adf_fmu_exit_init(adf_fmu *f) {
    adf_config cfg;
    char msg[ADF_MSG];
    if (f->s.phase != PH_INIT)
        return adf_fmu_error(f, ADF_S_ERROR, "exitInitializationMode: not in initialization "
                             "mode");
    f->s.phase = PH_STEP;
    if (build_config(f, &cfg, msg, sizeof msg) != ADF_OK ||
        adf_init(&f->s.core, &cfg, msg, sizeof msg) != ADF_OK) {
        f->s.broken = 1;
        snprintf(f->s.broken_msg, sizeof f->s.broken_msg, "invalid parameter: %s", msg);
        return adf_fmu_error(f, ADF_S_ERROR, "exitInitializationMode: %s", f->s.broken_msg);
    }
    f->s.broken = 0;
    return ADF_S_OK;
}

int adf_fmu_terminate(adf_fmu *f) {
    f->s.phase = PH_TERMINATED;
    return ADF_S_OK;
}

/* ------------------------------------------------------------------ stepping */
static void publish(adf_fmu *f, const adf_outputs *out) {
    int k;
    for (k = 0; k < f->n_out; k++) {
        const out_field *o = &OUTPUTS[f->out_slot[k]];
        const char *base = (const char *)out + o->offset;
        f->s.val[f->out_var[k]] = o->is_int ? (double)*(const int *)base
                                            : *(const double *)base;
    }
}

/* the sample time: the communication step rounded to 12 significant digits, as the
 * pythonfmu slave does (a master counting integer nanoseconds hands over 1e8 * 1e-9 =
 * 0.10000000000000002 s); the last step's result is kept (printing costs ~0.2 us a step) */
static double sample_time(adf_fmu *f, double h) {
    char text[32];
    if (h != f->h_last) {
        snprintf(text, sizeof text, "%.12g", h);
        f->dt_last = strtod(text, NULL);
        f->h_last = h;
    }
    return f->dt_last;
}

int adf_fmu_do_step(adf_fmu *f, double t, double h) {
    adf_inputs in;
    adf_outputs out;
    double x[8] = {0};
    char msg[ADF_MSG];
    int k, rc;
    if (f->s.phase != PH_STEP)
        return adf_fmu_error(f, ADF_S_ERROR, "doStep: not in step mode (call "
                             "exitInitializationMode first)");
    if (f->s.broken)
        return adf_fmu_error(f, ADF_S_ERROR, "doStep: refused: %s", f->s.broken_msg);
    if (!(h > 0.0 && isfinite(h)))
        return adf_fmu_error(f, ADF_S_ERROR, "doStep: the communication step must be a "
                             "positive number of seconds (the sample time), got %g", h);
    if (f->s.retune) {
        adf_config cfg;
        if (build_config(f, &cfg, msg, sizeof msg) != ADF_OK)  /* checked at set already */
            return adf_fmu_error(f, ADF_S_ERROR, "doStep: invalid parameter: %s", msg);
        adf_retune(&f->s.core, &cfg, msg, sizeof msg);
        f->s.retune = 0;
    }
    for (k = 0; k < 8; k++)
        if (f->input_var[k] >= 0) x[k] = f->s.val[f->input_var[k]];
    in.v_pitot = x[0]; in.v_gps = x[1]; in.psi_gps = x[2]; in.theta = x[3];
    in.n_prop = x[4]; in.alpha = x[5]; in.h_p = x[6]; in.gps_valid = x[7] != 0.0;
    rc = adf_step(&f->s.core, &in, sample_time(f, h), &out, msg, sizeof msg);
    if (rc == ADF_BAD_DT || rc == ADF_BAD_CONFIG)
        return adf_fmu_error(f, ADF_S_ERROR, "doStep: %s", msg);
    publish(f, &out);
    f->s.time = t + h;
    return ADF_S_OK;
}

/* ------------------------------------------------------------------ values */
static const char *const KIND_NAMES[4] = {"Real/Float64", "Integer/Int32", "Boolean",
                                          "String"};

static int check_vr(adf_fmu *f, const char *fn, unsigned vr, int kind) {
    if (vr < 1 || vr > ADF_NVARS)
        return adf_fmu_error(f, ADF_S_ERROR, "%s: unknown value reference %u", fn, vr);
    if (var((int)vr - 1)->kind != kind)
        return adf_fmu_error(f, ADF_S_ERROR, "%s: variable '%s' (value reference %u) is a %s, "
                             "not a %s", fn, var((int)vr - 1)->name, vr,
                             KIND_NAMES[var((int)vr - 1)->kind], KIND_NAMES[kind]);
    return ADF_S_OK;
}

int adf_fmu_get(adf_fmu *f, const char *fn, const unsigned *vr, size_t n, int kind,
                double *out) {
    size_t k;
    for (k = 0; k < n; k++) {
        if (check_vr(f, fn, vr[k], kind) != ADF_S_OK) return ADF_S_ERROR;
        out[k] = f->s.val[vr[k] - 1];
    }
    return ADF_S_OK;
}

static int tunable_list_error(adf_fmu *f, const char *fn, const adf_var *v) {
    char list[4 * ADF_MSG] = "";
    int i;
    for (i = 0; i < ADF_NVARS; i++) {
        if (!var(i)->tunable) continue;
        if (list[0]) strncat(list, ", ", sizeof list - strlen(list) - 1);
        strncat(list, var(i)->name, sizeof list - strlen(list) - 1);
    }
    return adf_fmu_error(f, ADF_S_ERROR, "%s: parameter '%s' is fixed (FMI variability "
                         "'fixed'): it cannot change after exitInitializationMode; tunable: "
                         "%s", fn, v->name, list);
}

/* May variable v be set now?  (inputs always; fixed parameters before exitInit only) */
static int settable(adf_fmu *f, const char *fn, const adf_var *v) {
    if (v->causality == ADF_C_OUTPUT)
        return adf_fmu_error(f, ADF_S_ERROR, "%s: '%s' is an output and cannot be set", fn,
                             v->name);
    if (v->causality == ADF_C_PARAMETER && f->s.phase >= PH_STEP && !v->tunable)
        return tunable_list_error(f, fn, v);
    return ADF_S_OK;
}

int adf_fmu_set(adf_fmu *f, const char *fn, const unsigned *vr, size_t n, int kind,
                const double *values) {
    size_t k;
    for (k = 0; k < n; k++) {
        const adf_var *v;
        if (check_vr(f, fn, vr[k], kind) != ADF_S_OK) return ADF_S_ERROR;
        v = var((int)vr[k] - 1);
        if (settable(f, fn, v) != ADF_S_OK) return ADF_S_ERROR;
        if (v->causality == ADF_C_PARAMETER && f->s.phase >= PH_STEP) {
            /* a tunable parameter while stepping: checked with the whole configuration */
            adf_config cfg;
            char msg[ADF_MSG];
            double old = f->s.val[vr[k] - 1];
            f->s.val[vr[k] - 1] = values[k];
            if (!f->s.broken && build_config(f, &cfg, msg, sizeof msg) != ADF_OK) {
                f->s.val[vr[k] - 1] = old;
                return adf_fmu_error(f, ADF_S_ERROR, "%s: invalid parameter: %s", fn, msg);
            }
            f->s.retune = 1;
            continue;
        }
        f->s.val[vr[k] - 1] = values[k];
    }
    return ADF_S_OK;
}

int adf_fmu_get_string(adf_fmu *f, const unsigned *vr, size_t n, const char **out) {
    size_t k;
    for (k = 0; k < n; k++) {
        if (check_vr(f, "getString", vr[k], ADF_K_STRING) != ADF_S_OK) return ADF_S_ERROR;
        out[k] = f->s.str[var((int)vr[k] - 1)->str_slot];
    }
    return ADF_S_OK;
}

int adf_fmu_set_string(adf_fmu *f, const unsigned *vr, size_t n, const char *const *values) {
    size_t k;
    for (k = 0; k < n; k++) {
        const adf_var *v;
        if (check_vr(f, "setString", vr[k], ADF_K_STRING) != ADF_S_OK) return ADF_S_ERROR;
        v = var((int)vr[k] - 1);
        if (settable(f, "setString", v) != ADF_S_OK) return ADF_S_ERROR;
        if (!values[k] || strlen(values[k]) >= ADF_STRLEN)
            return adf_fmu_error(f, ADF_S_ERROR, "setString: '%s': the value must be a "
                                 "string of at most %d bytes", v->name, ADF_STRLEN - 1);
        snprintf(f->s.str[v->str_slot], ADF_STRLEN, "%s", values[k]);
    }
    return ADF_S_OK;
}

/* ------------------------------------------------------------------ FMU state */
adf_snapshot *adf_fmu_get_state(adf_fmu *f, adf_snapshot *reuse) {
    adf_snapshot *s = reuse ? reuse : (adf_snapshot *)malloc(sizeof *s);
    if (!s) {
        adf_fmu_error(f, ADF_S_ERROR, "getFMUState: out of memory (%lu bytes)",
                      (unsigned long)sizeof *s);
        return NULL;
    }
    memcpy(s, &f->s, sizeof *s);
    return s;
}

int adf_fmu_set_state(adf_fmu *f, const adf_snapshot *state) {
    if (!state || state->magic != SNAP_MAGIC || state->nbytes != sizeof *state)
        return adf_fmu_error(f, ADF_S_ERROR, "setFMUState: not a state of this FMU");
    memcpy(&f->s, state, sizeof *state);
    return ADF_S_OK;
}

size_t adf_fmu_state_size(void) { return sizeof(adf_snapshot); }

int adf_fmu_deserialize(adf_fmu *f, const unsigned char *bytes, size_t size,
                        adf_snapshot **state) {
    adf_snapshot *probe;
    if (size != sizeof *probe)
        return adf_fmu_error(f, ADF_S_ERROR, "deserializeFMUState: %lu bytes, a state of this "
                             "FMU has %lu", (unsigned long)size, (unsigned long)sizeof *probe);
    probe = *state ? *state : (adf_snapshot *)malloc(sizeof *probe);
    if (!probe) return adf_fmu_error(f, ADF_S_ERROR, "deserializeFMUState: out of memory");
    memcpy(probe, bytes, sizeof *probe);
    if (probe->magic != SNAP_MAGIC || probe->nbytes != sizeof *probe ||
        (probe->phase >= PH_STEP && !probe->broken && probe->core.version != ADF_VERSION)) {
        if (!*state) free(probe);
        return adf_fmu_error(f, ADF_S_ERROR, "deserializeFMUState: not a state of this FMU "
                             "version");
    }
    *state = probe;
    return ADF_S_OK;
}

int adf_fmu_unsupported(adf_fmu *f, const char *fn) {
    if (!f) return ADF_S_ERROR;
    return adf_fmu_error(f, ADF_S_ERROR, "%s: not supported by this co-simulation FMU", fn);
}
