/* airspeed-fdi native core: the diagnoser of airspeed_fdi (Hansen & Blanke, with the v2
 * detectors) in C99, one sample at a time.
 *
 * One state struct (adf_state) holds everything: configuration, estimators, detectors,
 * latches.  It contains no pointers, so copying it (memcpy) is a complete FMU state and its
 * bytes are its serialisation.  adf_init() checks the configuration and sizes the
 * detectors from the sample time; adf_step() never allocates; adf_reset() returns to the
 * state after adf_init().  Only libm is used.
 *
 * The numpy library (airspeed_fdi/) is the reference; every function below names the
 * library function or class it mirrors and the paper's equations.  The paper's Cauchy GLRT
 * (39)-(42) is NOT implemented here: the native core runs the v2 detectors (matched Huber
 * step/ramp GLRs, innovation-signature step GLR, persistent jumps of R2 and of the GPS
 * ground speed, gust-intensity floating threshold, variance-drop clog channel, and the
 * optional adaptation drift of the thrust observer's Theta_uu, r2.theta_drift).
 */
#ifndef ADF_CORE_H
#define ADF_CORE_H

#include <stddef.h>

#define ADF_VERSION 10          /* bump when adf_state changes layout (3: turn gate, 4: GLR
                                   sums by base, 5: the turn gate's course ring, 6: its
                                   sliding extremes, 7: the persistent jumps on R2, R3,
                                   8: the step/ramp GLRs by prefix sums, 9: the course
                                   span of a GPS fault's normal period, 10: the adaptation
                                   drift r2.theta_drift and its EKF history's reach) */
#define ADF_MAX_GLR 2048        /* largest matched-GLR window [samples] */
#define ADF_GLR_RING (ADF_MAX_GLR + 64)  /* room of a GLR's running sums */
#define ADF_GLR_REBASE 64      /* largest span of a GLR's prefix sums [samples] */
#define ADF_MAX_VD 1024         /* largest variance-drop window [tested samples] */
#define ADF_MAX_SLOPE 1024      /* largest slope window (47) [samples] */
#define ADF_MAX_JUMP 64         /* largest persist / reference span of the persistent jump
                                   [samples] (v2_channels.MAX_JUMP_SAMPLES) */
#define ADF_MAX_DRIFT 4096      /* largest horizon + reference of the adaptation drift
                                   [samples] (409.6 s at 0.1 s) */
#define ADF_MSG 256

/* a sliding-window extreme (the max, or the min) of the newest `window` samples: the
 * candidates in order of arrival, each dominating those after it (a monotone deque, ring of
 * ADF_MAX_GLR + 1 entries): O(1) amortised per sample instead of a scan of the window */
typedef struct {
    double v[ADF_MAX_GLR + 1];
    long long t[ADF_MAX_GLR + 1];  /* the sample's number */
    int head, size;
} adf_extreme;

enum { ADF_FAULT_NONE = 0, ADF_FAULT_PITOT = 1, ADF_FAULT_GPS_WIND = 2,
       ADF_FAULT_PROPULSION = 3, ADF_FAULT_UNDETERMINED = 9 };
enum { ADF_SCORE_GAUSS = 0, ADF_SCORE_HUBER = 1, ADF_SCORE_CAUCHY = 2 };
enum { ADF_OBSERVER_ONE = 0, ADF_OBSERVER_TWO = 1 };
enum { ADF_RULE_PAPER = 0, ADF_RULE_TWO_OF_THREE = 1, ADF_RULE_ANY = 2 };

/* ------------------------------------------------------------------ configuration */
/* The fields of airspeed_fdi.config.DiagnoserConfig the native core uses (same names and
 * units), plus the v2 detector parameters of the interface contract. */
typedef struct {
    /* airframe and propeller (Section VI) */
    double mass, wing_area, prop_diameter, k_t0, k_t1;
    /* thrust observer (28)-(37) */
    int observer_model;
    double observer_gain, theta_uu0, theta_uualpha0, adaptation_gain;
    double n_max, u_max, theta_uu_max, theta_uualpha_max, alpha_max, observer_gate;
    /* wind EKF (5)-(17) and gates */
    double ekf_gate, gate_timeout;
    double ekf_q_wind_speed, ekf_q_wind_dir, ekf_q_scale, ekf_r;
    double wind_speed0, wind_dir0, pitot_scale0;
    double ekf_p0_wind_speed, ekf_p0_wind_dir, ekf_p0_scale;
    /* detection */
    double settle_time;
    double ar[3][2];            /* r<i>_ar1, r<i>_ar2: whitening (Fig. 8) */
    double gamma[3];            /* gamma1..3: on the normalised g_i (v2: 1 = calibrated) */
    double hold_fraction;
    double isolation_time;
    /* return to normal (47)-(48) */
    int slope_window;
    double r4_r_axis, r4_rdot_axis, reset_confirm_time;
    double v_max;
    /* v2 detectors (docs/v2-design.md section 4) */
    double v2_step_window_s, v2_ramp_window_s, v2_huber_c;
    double v2_turn_gate_rad;    /* turn gate of the long-window GLRs on R1, R3 [rad] */
    double v2_gust_tau_s, v2_gust_clip, v2_gust_p_ref;
    double sigma[3];            /* r<i>_sigma [m/s] */
    double thr_step_huber[3], thr_ramp_huber[3], thr_step_kf[2];  /* [nats] */
    double clog_ratio, clog_block_s, clog_min_window_s, clog_max_window_s;
    double thr_clog;            /* threshold_clog_variance_drop [nats] */
    double gamma_clog;          /* alarm threshold on g_clog */
    double v2_sample_time;      /* [s] windows -> samples, K2 = L dt */
    int alarm_rule;             /* ADF_RULE_* */
    double min_cos;             /* isolation: undetermined below this |cos| */
    /* persistent jumps on R2 and R3 (airspeed_fdi.detectors.persistent_jump) */
    double v2_jump_persist_s, v2_jump_reference_s;  /* p, n [s] */
    double thr_jump;            /* threshold_r2_jump [nats] */
    double thr_gps_jump;        /* threshold_r3_gps_jump [nats] */
    double v2_gps_return_turn_rad;  /* a GPS fault's normal period must span this turn */
    /* the optional adaptation drift r2.theta_drift of the observer's Theta_uu
     * (airspeed_fdi.detectors.adaptation_drift; docs/v2-design.md section 9) */
    double v2_drift_horizon_s;  /* [s] 0 = off */
    double v2_drift_reference_s, v2_drift_average_s;  /* [s] */
    double v2_drift_sigma;      /* H0 standard deviation of the difference d [1] */
    double thr_drift;           /* threshold_r2_theta_drift [nats] */
} adf_config;

/* ------------------------------------------------------------------ components */
typedef struct {  /* airspeed_fdi.wind_ekf.WindEKF */
    double q_vw, q_psiw, q_a, r;
    double v_w, psi_w, a;
    double p00, p01, p02, p11, p12, p22;
    double innovation, innovation_var, v_gps2air;
    int last_update_skipped, gated;
} adf_ekf;

typedef struct {  /* airspeed_fdi.thrust_observer.ThrustObserver */
    double mass, wing_area, gain, adaptation_gain, sqrt_ga;
    double tnn_per_rho, tnu_per_rho;
    int model, initialised, last_substeps;
    double u_hat, theta_uu, theta_uualpha, v_thrust, innovation;
} adf_observer;

typedef struct {  /* airspeed_fdi.whitening.ARWhitener, order 2 */
    double a[2], past[2];
    int count;
} adf_whitener;

typedef struct {  /* airspeed_fdi.reset.SlopeEstimator */
    int window, head, n, since;
    double slope, level, t_ref, st, stt, sr, str_;
    double t[ADF_MAX_SLOPE], r[ADF_MAX_SLOPE];
} adf_slope;

typedef struct {  /* airspeed_fdi.detectors.matched_glr.MatchedGLR (step/ramp/explicit) */
    int window, robust, count, onset;
    int base;                   /* num, ls: age a at [base + a] (see adf_glr_update) */
    int tail;                   /* the signature from age 2 on: 1 affine, s_k = tail_c k +
                                   tail_d (step, ramp); 2 geometric, s_k = tail_c r^(k-2)
                                   (the innovation signatures), tail_d = 1 / r; num and ls
                                   hold each onset's part before the prefix sums
                                   (adf_glr_update); 0: the running sums themselves */
    int rebase;                 /* tail: restart the prefix sums every rebase samples */
    int since;                  /* tail: samples since the prefix sums' origin */
    int zeros;                  /* newest samples in a row with psi = 0 */
    double sigma, huber_c, statistic, estimate;
    double tail_c, tail_d;      /* the signature's tail (see tail) */
    double sp, st, sx, stx;     /* tail: prefix sums since the origin: affine, of psi, i psi,
                                   x, i x; geometric, sp and sx of psi and x by r^(i - n) */
    double num0, ls0;           /* tail: the previous sample's age-0 num and ls */
    double sig[ADF_MAX_GLR], den[ADF_MAX_GLR], scale[ADF_MAX_GLR];  /* by age */
    double w[ADF_MAX_GLR];      /* tail: the prefix sums' weight by age (a, or r^(a-2)) */
    double num[ADF_GLR_RING], ls[ADF_GLR_RING];  /* by onset (see tail) */
} adf_glr;

typedef struct {  /* airspeed_fdi.detectors.persistent_jump.PersistentJump */
    int persist, reference, count, onset;  /* p, n [samples]; samples held (<= p + n) */
    double sigma, statistic, estimate;
    double window[2 * ADF_MAX_JUMP];       /* the newest p + n samples, oldest first */
} adf_jump;

typedef struct {  /* airspeed_fdi.detectors.adaptation_drift.AdaptationDrift */
    int average, horizon, reference, count, onset;  /* [samples]; count <= horizon + ref. */
    int head;                   /* the newest sample's index in window */
    double sigma, statistic, estimate;
    /* the newest n = horizon + reference samples, newest first from window[head], each
     * stored twice (at i and i + n), so that any span of them is contiguous */
    double window[2 * ADF_MAX_DRIFT];
} adf_drift;

typedef struct {  /* airspeed_fdi.detectors.gust_intensity.GustIntensity */
    double tau, sigma_ref, clip, power, last, statistic, estimate;
    int difference, has_last;
} adf_gust;

typedef struct {  /* airspeed_fdi.detectors.variance_drop.VarianceDrop */
    int window, min_samples, block, difference, external, count, n_acc, onset;
    int has_last, has_ref_last;
    double sigma_ref, reference_tau, freeze_llr, reference_gain, reference_clip;
    double acc, ref_acc, last, ref_last, reference_power, statistic, estimate;
    double sq[ADF_MAX_VD], ref_sq[ADF_MAX_VD];
} adf_vdrop;

typedef struct {  /* airspeed_fdi.decision.InnovationGates */
    double timeout, gated_time;
    int released;
} adf_gates;

/* ------------------------------------------------------------------ the diagnoser */
typedef struct {
    double v_pitot, v_gps, psi_gps, theta, n_prop, alpha, h_p;
    int gps_valid;
} adf_inputs;

typedef struct {  /* airspeed_fdi.signals.DIAGNOSER_OUTPUTS (+ the v2 outputs) */
    double r1, r2, r3, g1, g2, g3, r4;
    int alarm, fault_code, adaptation_hold, normal_restored;
    double wind_speed, wind_dir, pitot_scale, u_hat, theta_uu, v_gps2air, v_thrust;
    int d1, d2, d3, input_ok;
    double turbulence_factor, isolation_confidence, g_clog;
    int d_clog;
    double fault_size_r1, fault_size_r2, fault_size_r3;
} adf_outputs;

typedef struct {
    unsigned magic, version, nbytes, built;   /* built: detectors sized (first step) */
    adf_config cfg;
    double dt0;                  /* sample time the detector windows were sized with [s] */
    double gain_k[2];            /* K1 (EKF Riccati gain), K2 = L dt: innovation signatures */
    double rays[4][3];           /* isolation rays, unit length */
    int ray_code[4];
    adf_ekf ekf;
    adf_observer obs;
    adf_whitener white[3];
    adf_slope slope[3];
    adf_glr step[3], ramp[3], step_kf[2];
    adf_jump jump;               /* on R2's raw residual (v2_channels.INPUTS "raw") */
    adf_jump gps_jump;           /* R3's: on the GPS ground speed ("gps_speed") */
    adf_gust gust;
    adf_vdrop clog;
    adf_drift drift;             /* r2.theta_drift, used when drift_on */
    int drift_on;                /* v2_drift_horizon_s > 0 */
    adf_gates gates;
    /* decision (airspeed_fdi.decision.DecisionLogic, v2 combination) */
    int alarm, fault_code, hold_ekf, hold_observer, normal_restored, alarm_count;
    int fired;                   /* channels fired in the suspicion episode: bits 1..4 */
    double normal_time, alarm_time, confidence;
    /* the unwrapped course's extremes over the normal period [rad] (NaN: none yet) */
    double normal_course_lo, normal_course_hi;
    double size[3];
    double fault_sum[3], fault_count;  /* residuals summed since the alarm onset (isolation) */
    int onset[3];                /* onset (samples ago) of each channel's strongest detector */
    /* the wind EKF's recent states (v_w, psi_w, a), ring, newest at hist_head: the
     * roll-back at the alarm onset (V2Channels.remember / recall) */
    int hist_len, hist_head, hist_count;  /* hist_len: max(ramp window, drift horizon) + 2 */
    double hist[ADF_MAX_DRIFT + 2][3];
    /* the turn gate (V2Channels.feed_course): the unwrapped GPS course of the samples fed to
     * R1/R3 and its sliding extremes over the step [0] and ramp [1] window */
    double course_last, course_u;
    double span_step, span_ramp;  /* course span over the step / ramp window [rad] */
    int course_has;
    long long course_t;           /* samples fed to the turn gate */
    adf_extreme course_max[2], course_min[2];
    double time, pending_dt;
    adf_outputs last;
} adf_state;

/* status codes of adf_init / adf_step */
enum { ADF_OK = 0, ADF_BAD_CONFIG = 1, ADF_BAD_DT = 2, ADF_REJECTED = 3 };

/* Defaults: models/diagnoser_banshee.toml's values for the fields it has. */
void adf_config_default(adf_config *cfg);
/* Check every field (bounds as DiagnoserConfig's metadata); msg names the field. */
int adf_config_check(const adf_config *cfg, char *msg, size_t len);
/* Check cfg and return to the initial state; the detectors are sized at the first step. */
int adf_init(adf_state *s, const adf_config *cfg, char *msg, size_t len);
void adf_reset(adf_state *s);
/* Change the tunable fields (gamma1..3, gamma_clog, hold_fraction, the v2 detector
 * thresholds, the persistent jumps' included) between steps. */
int adf_retune(adf_state *s, const adf_config *cfg, char *msg, size_t len);
/* One telemetry sample over dt seconds; out receives the record.  ADF_BAD_DT (nothing
 * changed) when dt is not positive and finite or differs from the sizing step too much. */
int adf_step(adf_state *s, const adf_inputs *in, double dt, adf_outputs *out,
             char *msg, size_t len);

/* A whole trace: x signal-major (7 x n, adf_inputs order), records n outputs; returns the
 * samples done (n unless one was refused). */
long adf_run_trace(adf_state *s, const double *x, const int *gps, long n, double dt,
                   adf_outputs *records, char *msg, size_t len);

/* ---- components, exported for the equality tests (ctypes) */
double adf_isa_density(double h_p);
int adf_inputs_ok(const adf_inputs *in, double v_max, double n_max);
void adf_ekf_init(adf_ekf *e, const double q[3], double r, const double x0[3],
                  const double p0[3]);
double adf_ekf_update(adf_ekf *e, double v_pitot, double v_gps, double psi_gps, int hold,
                      int gps_valid, double gate);
void adf_observer_init(adf_observer *o, double mass, double wing_area, double diameter,
                       double k_t0, double k_t1, double gain, int model, double theta_uu0,
                       double theta_uualpha0, double adaptation_gain);
int adf_observer_update(adf_observer *o, double v_pitot, double theta, double n, double dt,
                        double rho, double alpha, int hold, double *innov);
void adf_whitener_init(adf_whitener *w, double a1, double a2);
double adf_whitener_update(adf_whitener *w, double r);
void adf_slope_init(adf_slope *sl, int window);
double adf_slope_update(adf_slope *sl, double t, double r);
/* shape: 0 step, 1 ramp, 2 explicit signature (sig, window entries, before whitening
 * only when whiten is true) */
int adf_glr_init(adf_glr *g, int window, double sigma, const double ar[2], int robust,
                 double huber_c, int shape, const double *sig);
double adf_glr_update(adf_glr *g, double x);
void adf_glr_reset(adf_glr *g);
/* returns 0, or -1 when persist or reference is outside 1..ADF_MAX_JUMP or sigma <= 0 */
int adf_jump_init(adf_jump *j, int persist, int reference, double sigma);
void adf_jump_reset(adf_jump *j);
double adf_jump_update(adf_jump *j, double x);
/* returns 0, or -1 unless 1 <= average <= horizon, reference >= 1, horizon + reference <=
 * ADF_MAX_DRIFT and sigma > 0 */
int adf_drift_init(adf_drift *d, int average, int horizon, int reference, double sigma);
void adf_drift_reset(adf_drift *d);
double adf_drift_update(adf_drift *d, double x);
/* the mean of the reference span (the samples horizon .. horizon + reference - 1 ago) */
double adf_drift_reference(const adf_drift *d);
/* the sum of n doubles in numpy's order (pairwise, as np.add.reduce of a contiguous
 * float64 array): the same bits as the library's means */
double adf_pairwise_sum(const double *a, long n);
/* every v2 detector's statistic over the turbulence factor [nats], in the order of
 * airspeed_fdi.v2_detector_names (V2Channels.statistics: 0 for a detector under the closed
 * turn gate), r2.theta_drift last when the drift is on; writes at most n, returns how many
 * there are (11, or 12 with the drift) */
int adf_detector_statistics(const adf_state *s, double *out, int n);
void adf_gust_init(adf_gust *g, double tau, double sigma_ref, double clip, int difference);
double adf_gust_update(adf_gust *g, double x);
double adf_gust_factor(const adf_gust *g);
int adf_vdrop_init(adf_vdrop *v, int window, int min_samples, double sigma_ref,
                   double reference_tau, double freeze_llr, int difference, int block,
                   int external, double reference_gain, double reference_clip);
double adf_vdrop_update(adf_vdrop *v, double x, double y);
double adf_huber_information(double c);
double adf_wrap_angle(double a);
size_t adf_state_size(void);
size_t adf_config_size(void);
/* a field by its DiagnoserConfig / FMU parameter name (-1: not a field of the core) */
int adf_config_set(adf_config *cfg, const char *name, double value);
int adf_config_get(const adf_config *cfg, const char *name, double *value);
const char *adf_config_field(int i);  /* the i-th field name, NULL past the end */

#endif
