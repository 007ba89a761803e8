/* airspeed-fdi native core (see adf_core.h).  C99 + libm; no allocation.
 *
 * Each component is written in the same floating-point order as its Python reference, so
 * the results agree to round-off (the equality tests state the tolerances).
 */
#include "adf_core.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define ADF_MAGIC 0x41444631u  /* "ADF1" */
#define PI 3.14159265358979323846
#define TAU (2.0 * PI)
#define HALF_PI (0.5 * PI)
#define G_M_S2 9.80665
#define V_REL_FLOOR 1e-3       /* wind_ekf.V_REL_FLOOR_M_S */
#define RK4_MAX_STEP 1.0       /* thrust_observer.RK4_MAX_STEP */
#define MAX_SUBSTEPS 1000      /* thrust_observer.MAX_SUBSTEPS */
#define MAX_SUBSTEP 0.5        /* diagnoser.MAX_SUBSTEP [s] */
#define H_P_LO (-1000.0)       /* diagnoser.H_P_RANGE [m] */
#define H_P_HI 20000.0

static int fail(char *msg, size_t len, const char *fmt, const char *name, double value) {
    if (msg && len) snprintf(msg, len, fmt, name, value);
    return ADF_BAD_CONFIG;
}

/* ------------------------------------------------------------------ atmosphere */
/* airspeed_fdi.atmosphere.isa_density: ISA (ICAO Doc 7488), rho = p / (R T). */
double adf_isa_density(double h) {
    const double g0 = 9.80665, r_air = 287.05287, t0 = 288.15, p0 = 101325.0,
                 lapse = 0.0065, h_tropo = 11000.0;
    const double t11 = t0 - lapse * h_tropo;
    const double ex = g0 / (r_air * lapse);
    if (h <= h_tropo) {
        double t = t0 - lapse * h;
        return p0 * pow(t / t0, ex) / (r_air * t);
    }
    {
        double p11 = p0 * pow(t11 / t0, ex);
        double hs = r_air * t11 / g0;
        return p11 * exp(-(h - h_tropo) / hs) / (r_air * t11);
    }
}

/* airspeed_fdi.diagnoser.inputs_ok */
int adf_inputs_ok(const adf_inputs *in, double v_max, double n_max) {
    const double v[7] = {in->v_pitot, in->v_gps, in->psi_gps, in->theta, in->n_prop,
                         in->alpha, in->h_p};
    int i;
    for (i = 0; i < 7; i++)
        if (!isfinite(v[i])) return 0;
    return 0.0 <= in->v_pitot && in->v_pitot <= v_max && 0.0 <= in->v_gps &&
           in->v_gps <= v_max && 0.0 <= in->n_prop && in->n_prop <= n_max &&
           fabs(in->theta) <= HALF_PI && fabs(in->alpha) <= HALF_PI && H_P_LO <= in->h_p &&
           in->h_p <= H_P_HI;
}

/* ------------------------------------------------------------------ wind EKF (5)-(17) */
double adf_wrap_angle(double a) {  /* wind_ekf.wrap_angle: to (-pi, pi] */
    double w = remainder(a, TAU);
    return w <= -PI ? w + TAU : w;
}

void adf_ekf_init(adf_ekf *e, const double q[3], double r, const double x0[3],
                  const double p0[3]) {
    memset(e, 0, sizeof *e);
    e->q_vw = q[0]; e->q_psiw = q[1]; e->q_a = q[2]; e->r = r;
    e->v_w = x0[0]; e->psi_w = adf_wrap_angle(x0[1]); e->a = x0[2];
    e->p00 = p0[0]; e->p11 = p0[1]; e->p22 = p0[2];
    e->innovation_var = NAN;
    e->v_gps2air = NAN;
}

/* WindEKF.update: one step (11)-(16); returns R1 (17). */
double adf_ekf_update(adf_ekf *e, double v_pitot, double v_gps, double psi_gps, int hold,
                      int gps_valid, double gate) {
    double v_w, a, d, c, s, r2, root, h, innov, h0, h1, h2;
    double p00, p01, p02, p11, p12, p22, b0, b1, b2, S, k0, k1, k2, psi_w;
    if (!gps_valid) {
        e->innovation = 0.0;
        e->last_update_skipped = 1;
        if (!hold) {  /* (12) */
            e->p00 += e->q_vw; e->p11 += e->q_psiw; e->p22 += e->q_a;
        }
        return 0.0;
    }
    e->last_update_skipped = 0;
    v_w = e->v_w; a = e->a;
    d = e->psi_w - psi_gps;
    c = cos(d); s = sin(d);
    r2 = v_w * v_w + v_gps * v_gps - 2.0 * v_gps * v_w * c;  /* (5) */
    root = r2 > V_REL_FLOOR * V_REL_FLOOR ? sqrt(r2) : V_REL_FLOOR;
    h = a * root;                                              /* (9) */
    innov = v_pitot - h;                                       /* (13), (17) */
    h0 = a * (v_w - v_gps * c) / root;                         /* (10) */
    h1 = a * v_w * v_gps * s / root;
    h2 = root;
    p00 = e->p00; p01 = e->p01; p02 = e->p02; p11 = e->p11; p12 = e->p12; p22 = e->p22;
    if (!hold) { p00 += e->q_vw; p11 += e->q_psiw; p22 += e->q_a; }  /* (11), (12) */
    b0 = p00 * h0 + p01 * h1 + p02 * h2;
    b1 = p01 * h0 + p11 * h1 + p12 * h2;
    b2 = p02 * h0 + p12 * h1 + p22 * h2;
    S = h0 * b0 + h1 * b1 + h2 * b2 + e->r;
    e->innovation = innov;
    e->innovation_var = S;
    e->v_gps2air = h;
    e->gated = gate > 0.0 && innov * innov > gate * gate * S;
    if (hold) return innov;
    if (e->gated) { e->p00 = p00; e->p11 = p11; e->p22 = p22; return innov; }
    k0 = b0 / S; k1 = b1 / S; k2 = b2 / S;                     /* (14) */
    v_w += k0 * innov;                                         /* (15) */
    psi_w = e->psi_w + k1 * innov;
    e->a = a + k2 * innov;
    p00 += (S * k0 - 2.0 * b0) * k0;                           /* (16) Joseph form */
    p11 += (S * k1 - 2.0 * b1) * k1;
    p22 += (S * k2 - 2.0 * b2) * k2;
    p01 += S * k0 * k1 - k0 * b1 - b0 * k1;
    p02 += S * k0 * k2 - k0 * b2 - b0 * k2;
    p12 += S * k1 * k2 - k1 * b2 - b1 * k2;
    if (v_w < 0.0) { v_w = -v_w; psi_w += PI; p01 = -p01; p02 = -p02; }
    if (psi_w > PI || psi_w <= -PI) psi_w = adf_wrap_angle(psi_w);
    e->v_w = v_w; e->psi_w = psi_w;
    e->p00 = p00; e->p01 = p01; e->p02 = p02; e->p11 = p11; e->p12 = p12; e->p22 = p22;
    return innov;
}

/* ------------------------------------------------------------------ thrust observer */
void adf_observer_init(adf_observer *o, double mass, double wing_area, double diameter,
                       double k_t0, double k_t1, double gain, int model, double theta_uu0,
                       double theta_uualpha0, double adaptation_gain) {
    memset(o, 0, sizeof *o);
    o->mass = mass; o->wing_area = wing_area; o->gain = gain; o->model = model;
    o->adaptation_gain = adaptation_gain;
    o->theta_uu = theta_uu0;
    o->theta_uualpha = model == ADF_OBSERVER_TWO ? theta_uualpha0 : 0.0;
    o->u_hat = NAN; o->v_thrust = NAN;
    o->tnn_per_rho = k_t0 * pow(diameter, 4.0);  /* (3) T_nn = k_T0 d^4 rho */
    o->tnu_per_rho = k_t1 * pow(diameter, 3.0);  /*     T_nu = k_T1 d^3 rho */
    o->sqrt_ga = sqrt(adaptation_gain);
}

/* ThrustObserver.update: RK4 of (32)-(34) over dt; *innov = R2 (37).  Returns 0, or -1
 * (state untouched) when the step would make the state non-finite. */
int adf_observer_update(adf_observer *o, double v_pitot, double theta, double n, double dt,
                        double rho, double alpha, int hold, double *innov_out) {
    double m = o->mass, u, t1, t2, innov, L, ga, al, c0, c1, kf, f1, lam, osc, h, v;
    int ns = 1, k;
    if (!(dt > 0.0) || !(rho > 0.0)) return -1;
    if (!o->initialised) { o->u_hat = v_pitot; o->initialised = 1; }
    u = o->u_hat;
    t1 = o->theta_uu; t2 = o->theta_uualpha;
    innov = v_pitot - u;                                       /* (37) */
    if (hold) { L = 0.0; ga = 0.0; } else { L = o->gain; ga = o->adaptation_gain; }
    al = o->model == ADF_OBSERVER_TWO ? alpha : 0.0;
    c0 = -G_M_S2 * sin(theta) + o->tnn_per_rho * rho * n * n / m;
    c1 = o->tnu_per_rho * rho * n / m;
    kf = rho * o->wing_area / (2.0 * m);                       /* (31) */
    f1 = kf * u * u;
    lam = fabs(c1 + 2.0 * kf * u * (t1 + al * t2) - L);
    osc = ga == 0.0 ? 0.0 : o->sqrt_ga * sqrt((1.0 + al * al) * f1 *
                                              (f1 + 2.0 * kf * fabs(u * innov)));
    if ((lam + osc) * dt > RK4_MAX_STEP) {
        double want = ceil((lam + osc) * dt / RK4_MAX_STEP);
        ns = want < MAX_SUBSTEPS ? (int)want : MAX_SUBSTEPS;
    }
    h = dt / ns;
    v = v_pitot;
    for (k = 0; k < ns; k++) {  /* classic RK4 of (32)/(33) */
        double e, du1, du2, du3, du4, g1, g2, g3, g4, ua, t1a, t2a, dth;
        f1 = kf * u * u; e = v - u;
        du1 = c0 + c1 * u + f1 * (t1 + al * t2) + L * e;       /* (32) */
        g1 = ga * f1 * e;                                      /* (33) */
        ua = u + 0.5 * h * du1; t1a = t1 + 0.5 * h * g1; t2a = t2 + 0.5 * h * g1 * al;
        f1 = kf * ua * ua; e = v - ua;
        du2 = c0 + c1 * ua + f1 * (t1a + al * t2a) + L * e;
        g2 = ga * f1 * e;
        ua = u + 0.5 * h * du2; t1a = t1 + 0.5 * h * g2; t2a = t2 + 0.5 * h * g2 * al;
        f1 = kf * ua * ua; e = v - ua;
        du3 = c0 + c1 * ua + f1 * (t1a + al * t2a) + L * e;
        g3 = ga * f1 * e;
        ua = u + h * du3; t1a = t1 + h * g3; t2a = t2 + h * g3 * al;
        f1 = kf * ua * ua; e = v - ua;
        du4 = c0 + c1 * ua + f1 * (t1a + al * t2a) + L * e;
        g4 = ga * f1 * e;
        u += h / 6.0 * (du1 + 2.0 * du2 + 2.0 * du3 + du4);
        dth = h / 6.0 * (g1 + 2.0 * g2 + 2.0 * g3 + g4);
        t1 += dth;
        t2 += dth * al;
    }
    if (!(isfinite(u) && isfinite(t1) && isfinite(t2))) return -1;
    o->innovation = innov;
    o->v_thrust = o->u_hat;
    o->u_hat = u; o->theta_uu = t1; o->theta_uualpha = t2;
    o->last_substeps = ns;
    *innov_out = innov;
    return 0;
}

/* ------------------------------------------------------------------ whitening (Fig. 8) */
void adf_whitener_init(adf_whitener *w, double a1, double a2) {
    memset(w, 0, sizeof *w);
    w->a[0] = a1; w->a[1] = a2;
}

/* ARWhitener.update: e_k = r_k - a_1 r_{k-1} - a_2 r_{k-2} (pass-through for the first 2) */
double adf_whitener_update(adf_whitener *w, double r) {
    double e = r;
    if (w->count >= 2) { e -= w->a[0] * w->past[0]; e -= w->a[1] * w->past[1]; }
    else w->count++;
    w->past[1] = w->past[0];
    w->past[0] = r;
    return e;
}

/* ------------------------------------------------------------------ slope (47) */
void adf_slope_init(adf_slope *sl, int window) {
    memset(sl, 0, sizeof *sl);
    sl->window = window;
}

static void slope_recompute(adf_slope *sl) {
    int oldest = sl->n == sl->window ? sl->head : 0, i;
    double st = 0.0, stt = 0.0, sr = 0.0, s_tr = 0.0;
    sl->t_ref = sl->t[oldest];
    for (i = 0; i < sl->n; i++) {
        double tau = sl->t[i] - sl->t_ref;
        st += tau; stt += tau * tau; sr += sl->r[i]; s_tr += tau * sl->r[i];
    }
    sl->st = st; sl->stt = stt; sl->sr = sr; sl->str_ = s_tr;
    sl->since = 0;
}

/* SlopeEstimator.update: least-squares slope (47) over the last window samples. */
double adf_slope_update(adf_slope *sl, double t, double r) {
    int n;
    double den;
    if (sl->n == sl->window) {
        double tau_old = sl->t[sl->head] - sl->t_ref, r_old = sl->r[sl->head];
        sl->st -= tau_old; sl->stt -= tau_old * tau_old; sl->sr -= r_old;
        sl->str_ -= tau_old * r_old;
    } else {
        sl->n++;
    }
    sl->t[sl->head] = t;
    sl->r[sl->head] = r;
    sl->head = (sl->head + 1) % sl->window;
    sl->since++;
    if (sl->n == 1 || sl->since >= sl->window) {
        slope_recompute(sl);
    } else {
        double tau = t - sl->t_ref;
        sl->st += tau; sl->stt += tau * tau; sl->sr += r; sl->str_ += tau * r;
    }
    n = sl->n;
    den = n * sl->stt - sl->st * sl->st;
    if (n < 2 || !(den > 1e-12 * n * sl->stt)) sl->slope = 0.0;
    else sl->slope = (n * sl->str_ - sl->st * sl->sr) / den;  /* (47) */
    sl->level = (sl->sr + sl->slope * (n * (t - sl->t_ref) - sl->st)) / n;
    return sl->slope;
}

/* ------------------------------------------------------------------ matched GLR */
/* ADF_SIMD: the versions of the GLR loop compiled in (see glr_ages).  The run-time AVX2 and
 * AVX-512 choices only with GCC/clang on x86-64 Linux (the shipped binaries; elsewhere
 * __builtin_cpu_supports and 32/64-byte stack alignment are not always there): SSE2 on
 * other x86-64 systems, scalar on other processors. */
#ifndef ADF_SIMD
#if defined(__x86_64__) && defined(__GNUC__) && defined(__linux__)
#define ADF_SIMD 3
#elif defined(__SSE2__) || defined(_M_X64)
#define ADF_SIMD 1
#else
#define ADF_SIMD 0
#endif
#endif
#if defined(_MSC_VER) && !defined(__clang__)
#define ADF_RESTRICT __restrict  /* MSVC's C has no C99 restrict before C11 mode */
#else
#define ADF_RESTRICT restrict
#endif
/* matched_glr.huber_information: E[clip(z, -c, c)^2], z ~ N(0, 1) */
double adf_huber_information(double c) {
    double phi = exp(-0.5 * c * c) / sqrt(2.0 * PI);
    double upper = 0.5 * erfc(c / sqrt(2.0));
    return (1.0 - 2.0 * upper) - 2.0 * c * phi + 2.0 * c * c * upper;
}

/* whiten_signature in place: s_k = f_k - a_1 f_{k-1} - a_2 f_{k-2} (f before the onset 0) */
static void whiten_signature(const double *f, int n, const double ar[2], double *s) {
    int k, i;
    for (k = 0; k < n; k++) s[k] = f[k];
    for (i = 1; i <= 2; i++) {
        if (i >= n) continue;
        for (k = i; k < n; k++) s[k] -= ar[i - 1] * f[k - i];
    }
}

/* An explicit signature whose tail is geometric, s_k = s_2 r^(k-2) for k >= 2 (the
 * innovation signatures (1 - K)^k, whitened: r^(k-2) (r^2 - a1 r - a2)), to 1e-13 of s_2
 * r^(k-2) (+ 1e-16 s_2) at every age, with 0.59 < r < 1: tail 2, w[a] = r^(a-2) (w[1] =
 * 1/r), and the prefix sums restart every rebase samples, where r^-rebase <= 64 bounds
 * their cancellation.  Otherwise tail 0 (the running sums). */
static void glr_geometric(adf_glr *g) {
    int m = g->window, k, kk = 3;
    double s2, r;
    g->tail = 0;
    if (m < 4 || g->sig[2] == 0.0 || !(g->sig[3] / g->sig[2] > 0.0)) return;
    s2 = g->sig[2];
    for (k = 4; k < m && g->sig[k] / s2 >= 1e-3; k++) kk = k;  /* r from the longest ratio */
    r = pow(g->sig[kk] / s2, 1.0 / (double)(kk - 2));
    if (!(r > 0.59 && r < 1.0)) return;
    g->rebase = (int)floor(6.0 * log(2.0) / -log(r));
    if (g->rebase > ADF_GLR_REBASE) g->rebase = ADF_GLR_REBASE;
    g->w[0] = 0.0;
    g->w[1] = 1.0 / r;
    for (k = 2; k < m; k++) {
        g->w[k] = pow(r, (double)(k - 2));
        if (!(fabs(g->sig[k] - s2 * g->w[k]) <= 1e-13 * fabs(s2) * (g->w[k] + 1e-3))) return;
    }
    g->tail = 2;
    g->tail_c = s2;
    g->tail_d = 1.0 / r;
}

/* MatchedGLR.__post_init__ (StepGLR: shape 0, RampGLR: shape 1, explicit signature: 2).
 * Returns 0, or -1 when the window is out of range or the signature starts with zero. */
int adf_glr_init(adf_glr *g, int window, double sigma, const double ar[2], int robust,
                 double huber_c, int shape, const double *sig) {
    int k;
    double info, acc = 0.0;
    double f[ADF_MAX_GLR];  /* scratch (stack) */
    if (window < 3 || window > ADF_MAX_GLR) return -1;
#if ADF_SIMD >= 2
    __builtin_cpu_init();  /* the CPU's features, for glr_ages (idempotent) */
#endif
    memset(g, 0, sizeof *g);
    g->window = window; g->sigma = sigma; g->robust = robust; g->huber_c = huber_c;
    if (shape == 2) {
        for (k = 0; k < window; k++) g->sig[k] = sig[k];
    } else {
        for (k = 0; k < window; k++) f[k] = shape == 0 ? 1.0 : (double)(k + 1);
        whiten_signature(f, window, ar, g->sig);
    }
    for (k = 0; k < window; k++) {  /* np.cumsum(sig * sig) */
        acc += g->sig[k] * g->sig[k];
        g->den[k] = acc;
        if (!(acc > 0.0)) return -1;
    }
    info = robust == ADF_SCORE_GAUSS ? 1.0 : robust == ADF_SCORE_HUBER
           ? adf_huber_information(huber_c) : 0.5;
    for (k = 0; k < window; k++) g->scale[k] = 1.0 / (2.0 * info * g->den[k]);
    /* the whitened step is 1, 1 - a1, then c = 1 - a1 - a2 from age 2 on (the same bits at
     * every age); the ramp f_k = k + 1 gives s_k = (1 - a1 - a2) k + (1 + a2) from age 1 on */
    if (shape != 2) {
        g->tail = 1;
        g->rebase = ADF_GLR_REBASE;
        g->tail_c = shape == 1 ? (1.0 - ar[0]) - ar[1] : 0.0;
        g->tail_d = shape == 1 ? 1.0 + ar[1] : g->sig[2];
        for (k = 0; k < window; k++) g->w[k] = (double)k;
    } else {
        glr_geometric(g);
    }
    return 0;
}

void adf_glr_reset(adf_glr *g) {
    memset(g->num, 0, sizeof g->num);
    memset(g->ls, 0, sizeof g->ls);
    g->count = 0; g->base = 0; g->statistic = 0.0; g->estimate = 0.0; g->onset = 0;
    g->since = 0; g->zeros = 0;
    g->sp = 0.0; g->st = 0.0; g->sx = 0.0; g->stx = 0.0; g->num0 = 0.0; g->ls0 = 0.0;
}

/* The running sums of the onsets aged lo..hi-1 (num[a + off], ls[a + off]) take the new
 * sample, num += psi sig[a] and ls += x sig[a] (the library's additions
 * "num[1:] = num[:-1] + psi * sig[1:]", in place), and the largest l(a) = num^2 scale[a]
 * among them joins (*best, *arg): a larger l wins, an equal l only at a smaller age
 * (np.argmax keeps the first maximum).
 *
 * Versions of one loop, chosen when compiled (ADF_SIMD: 0 scalar, 1 SSE2 = baseline x86-64,
 * 2 SSE2 and AVX2 chosen at run time by the CPU, 3 also AVX-512F; default 3 with GCC/clang
 * on x86-64 Linux, else 1 or 0; -march is never needed).  Each lane does the scalar sums, no
 * reassociation and no fused multiply-add (the AVX2 version is compiled for "avx2", which
 * has none; the AVX-512 one under -ffp-contract=off, with separate multiplies and adds); the
 * lanes' maxima are exact values, so the maximum and its first age do not depend on the
 * order of comparison: every version gives the scalar numbers bit for bit
 * (tests/test_native_simd.py). */

static int glr_scalar(double *ADF_RESTRICT num, double *ADF_RESTRICT ls,
                      const double *ADF_RESTRICT sig, const double *ADF_RESTRICT scale, int k,
                      int hi, int off, double psi, double x, double *best, int *arg) {
    double b = *best;
    int a = *arg;
    for (; k < hi; k++) {
        double n = num[k + off] + psi * sig[k], l;
        num[k + off] = n;
        ls[k + off] += x * sig[k];
        l = n * n * scale[k];
        if (l > b || (l == b && k < a)) { b = l; a = k; }
    }
    *best = b;
    *arg = a;
    return k;
}

#if ADF_SIMD >= 1
#include <emmintrin.h>
/* The SIMD passes keep, besides the sums, each block's lane maxima of l (a block: one
 * iteration, 4 or 8 ages); when the largest beats *best, its first age is found in the
 * first block that holds it, by recomputing l = num^2 scale[a] there (the same products:
 * equal bits).  Ages before lo are older: on a tie *arg stays. */
static int glr_sse2(double *ADF_RESTRICT num, double *ADF_RESTRICT ls,
                    const double *ADF_RESTRICT sig, const double *ADF_RESTRICT scale, int k,
                    int hi, int off, double psi, double x, double *best, int *arg) {
    const __m128d vpsi = _mm_set1_pd(psi), vx = _mm_set1_pd(x);
    __m128d m = _mm_set1_pd(-1.0), vb;
    __m128d block[ADF_MAX_GLR / 4 + 1];
    double lane[2], b;
    int lo = k, nb = 0, j;
    for (; k + 4 <= hi; k += 4) {
        const __m128d s0 = _mm_loadu_pd(sig + k), s1 = _mm_loadu_pd(sig + k + 2);
        const __m128d n0 = _mm_add_pd(_mm_loadu_pd(num + k + off), _mm_mul_pd(vpsi, s0));
        const __m128d n1 = _mm_add_pd(_mm_loadu_pd(num + k + 2 + off), _mm_mul_pd(vpsi, s1));
        __m128d l;
        _mm_storeu_pd(num + k + off, n0);
        _mm_storeu_pd(num + k + 2 + off, n1);
        _mm_storeu_pd(ls + k + off, _mm_add_pd(_mm_loadu_pd(ls + k + off),
                                               _mm_mul_pd(vx, s0)));
        _mm_storeu_pd(ls + k + 2 + off, _mm_add_pd(_mm_loadu_pd(ls + k + 2 + off),
                                                   _mm_mul_pd(vx, s1)));
        l = _mm_max_pd(_mm_mul_pd(_mm_mul_pd(n0, n0), _mm_loadu_pd(scale + k)),
                       _mm_mul_pd(_mm_mul_pd(n1, n1), _mm_loadu_pd(scale + k + 2)));
        block[nb++] = l;
        m = _mm_max_pd(l, m);
    }
    _mm_storeu_pd(lane, m);
    b = lane[0] > lane[1] ? lane[0] : lane[1];
    if (b > *best) {
        vb = _mm_set1_pd(b);
        for (j = 0; !_mm_movemask_pd(_mm_cmpeq_pd(block[j], vb)); j++) continue;
        for (j = lo + 4 * j;; j++)
            if (num[j + off] * num[j + off] * scale[j] == b) break;
        *best = b;
        *arg = j;
    }
    return k;
}
#endif

#if ADF_SIMD >= 2
#include <immintrin.h>
/* four lanes (AVX2: run only where the CPU has it) */
__attribute__((target("avx2")))
static int glr_avx2(double *ADF_RESTRICT num, double *ADF_RESTRICT ls,
                    const double *ADF_RESTRICT sig, const double *ADF_RESTRICT scale, int k,
                    int hi, int off, double psi, double x, double *best, int *arg) {
    const __m256d vpsi = _mm256_set1_pd(psi), vx = _mm256_set1_pd(x);
    __m256d m = _mm256_set1_pd(-1.0), vb;
    __m256d block[ADF_MAX_GLR / 8 + 1];
    double lane[4], b;
    int lo = k, nb = 0, i, j;
    for (; k + 8 <= hi; k += 8) {
        const __m256d s0 = _mm256_loadu_pd(sig + k), s1 = _mm256_loadu_pd(sig + k + 4);
        const __m256d n0 = _mm256_add_pd(_mm256_loadu_pd(num + k + off),
                                         _mm256_mul_pd(vpsi, s0));
        const __m256d n1 = _mm256_add_pd(_mm256_loadu_pd(num + k + 4 + off),
                                         _mm256_mul_pd(vpsi, s1));
        __m256d l;
        _mm256_storeu_pd(num + k + off, n0);
        _mm256_storeu_pd(num + k + 4 + off, n1);
        _mm256_storeu_pd(ls + k + off, _mm256_add_pd(_mm256_loadu_pd(ls + k + off),
                                                     _mm256_mul_pd(vx, s0)));
        _mm256_storeu_pd(ls + k + 4 + off, _mm256_add_pd(_mm256_loadu_pd(ls + k + 4 + off),
                                                         _mm256_mul_pd(vx, s1)));
        l = _mm256_max_pd(
            _mm256_mul_pd(_mm256_mul_pd(n0, n0), _mm256_loadu_pd(scale + k)),
            _mm256_mul_pd(_mm256_mul_pd(n1, n1), _mm256_loadu_pd(scale + k + 4)));
        block[nb++] = l;
        m = _mm256_max_pd(l, m);
    }
    _mm256_storeu_pd(lane, m);
    b = lane[0];
    for (i = 1; i < 4; i++) b = lane[i] > b ? lane[i] : b;
    if (b > *best) {
        vb = _mm256_set1_pd(b);
        for (j = 0; !_mm256_movemask_pd(_mm256_cmp_pd(block[j], vb, _CMP_EQ_OQ)); j++)
            continue;
        for (j = lo + 8 * j;; j++)
            if (num[j + off] * num[j + off] * scale[j] == b) break;
        *best = b;
        *arg = j;
    }
    return k;
}
#endif

#if ADF_SIMD >= 3
/* eight lanes (AVX-512F: run only where the CPU has it); as glr_avx2, 16 ages a pass */
__attribute__((target("avx512f")))
static int glr_avx512(double *ADF_RESTRICT num, double *ADF_RESTRICT ls,
                      const double *ADF_RESTRICT sig, const double *ADF_RESTRICT scale, int k,
                      int hi, int off, double psi, double x, double *best, int *arg) {
    const __m512d vpsi = _mm512_set1_pd(psi), vx = _mm512_set1_pd(x);
    __m512d m = _mm512_set1_pd(-1.0), vb;
    __m512d block[ADF_MAX_GLR / 16 + 1];
    double b;
    int lo = k, nb = 0, j;
    for (; k + 16 <= hi; k += 16) {
        const __m512d s0 = _mm512_loadu_pd(sig + k), s1 = _mm512_loadu_pd(sig + k + 8);
        const __m512d n0 = _mm512_add_pd(_mm512_loadu_pd(num + k + off),
                                         _mm512_mul_pd(vpsi, s0));
        const __m512d n1 = _mm512_add_pd(_mm512_loadu_pd(num + k + 8 + off),
                                         _mm512_mul_pd(vpsi, s1));
        __m512d l;
        _mm512_storeu_pd(num + k + off, n0);
        _mm512_storeu_pd(num + k + 8 + off, n1);
        _mm512_storeu_pd(ls + k + off, _mm512_add_pd(_mm512_loadu_pd(ls + k + off),
                                                     _mm512_mul_pd(vx, s0)));
        _mm512_storeu_pd(ls + k + 8 + off, _mm512_add_pd(_mm512_loadu_pd(ls + k + 8 + off),
                                                         _mm512_mul_pd(vx, s1)));
        l = _mm512_max_pd(
            _mm512_mul_pd(_mm512_mul_pd(n0, n0), _mm512_loadu_pd(scale + k)),
            _mm512_mul_pd(_mm512_mul_pd(n1, n1), _mm512_loadu_pd(scale + k + 8)));
        block[nb++] = l;
        m = _mm512_max_pd(l, m);
    }
    b = _mm512_reduce_max_pd(m);  /* the exact largest lane: order does not matter */
    if (b > *best) {
        vb = _mm512_set1_pd(b);
        for (j = 0; !_mm512_cmp_pd_mask(block[j], vb, _CMP_EQ_OQ); j++)
            continue;
        for (j = lo + 16 * j;; j++)
            if (num[j + off] * num[j + off] * scale[j] == b) break;
        *best = b;
        *arg = j;
    }
    return k;
}
#endif

/* The onsets aged lo..hi-1 of a signature with an affine or geometric tail
 * (adf_glr_update): num(a) = (q[a + off] + B) + w[a] C, l(a) = num^2 scale[a], the largest
 * joining (*best, *arg) as in glr_scalar.  Nothing is written: the sums come from the prefix
 * sums in B and C.  The versions (scalar, SSE2, AVX2, AVX-512F) give equal bits: each lane
 * does the scalar operations in their order (an affine tail's w[a] = a, which the AVX
 * versions make in registers, exact doubles), no fused multiply-add; the maximum is exact,
 * and each version keeps its first age. */
static int tail_scalar(const double *ADF_RESTRICT q, const double *ADF_RESTRICT w,
                       const double *ADF_RESTRICT scale, int k, int hi, int off, double bb,
                       double cc, double *best, int *arg) {
    double b = *best;
    int a = *arg;
    for (; k < hi; k++) {
        double n = (q[k + off] + bb) + w[k] * cc, l = n * n * scale[k];
        if (l > b || (l == b && k < a)) { b = l; a = k; }
    }
    *best = b;
    *arg = a;
    return k;
}

#if ADF_SIMD >= 1
/* the first age in lo.. whose l has the bits of b (b is one of them) */
static int tail_first(const double *q, const double *w, const double *scale, int j, int off,
                      double bb, double cc, double b) {
    for (;; j++) {
        double n = (q[j + off] + bb) + w[j] * cc;
        if (n * n * scale[j] == b) return j;
    }
}

static int tail_sse2(const double *ADF_RESTRICT q, const double *ADF_RESTRICT w,
                     const double *ADF_RESTRICT scale, int k,
                     int hi, int off, double bb, double cc, double *best, int *arg) {
    const __m128d vb = _mm_set1_pd(bb), vc = _mm_set1_pd(cc);
    __m128d m = _mm_set1_pd(-1.0);
    __m128d block[ADF_MAX_GLR / 4 + 1];
    double lane[2], b;
    int lo = k, nb = 0, j;
    for (; k + 4 <= hi; k += 4) {
        const __m128d n0 = _mm_add_pd(_mm_add_pd(_mm_loadu_pd(q + k + off), vb),
                                      _mm_mul_pd(_mm_loadu_pd(w + k), vc));
        const __m128d n1 = _mm_add_pd(_mm_add_pd(_mm_loadu_pd(q + k + 2 + off), vb),
                                      _mm_mul_pd(_mm_loadu_pd(w + k + 2), vc));
        const __m128d l = _mm_max_pd(_mm_mul_pd(_mm_mul_pd(n0, n0), _mm_loadu_pd(scale + k)),
                                     _mm_mul_pd(_mm_mul_pd(n1, n1),
                                                _mm_loadu_pd(scale + k + 2)));
        block[nb++] = l;
        m = _mm_max_pd(l, m);
    }
    _mm_storeu_pd(lane, m);
    b = lane[0] > lane[1] ? lane[0] : lane[1];
    if (b > *best) {
        const __m128d vm = _mm_set1_pd(b);
        for (j = 0; !_mm_movemask_pd(_mm_cmpeq_pd(block[j], vm)); j++) continue;
        *arg = tail_first(q, w, scale, lo + 4 * j, off, bb, cc, b);
        *best = b;
    }
    return k;
}
#endif

#if ADF_SIMD >= 2
/* AVX2 and AVX-512: each lane of the two vectors a pass keeps its largest l and the first
 * age where it rose to it (strictly: a later equal l does not move it), so the first age of
 * the maximum is the smallest age among the lanes that hold it: no second pass, no data
 * dependent loop.  mode 0: an affine tail, its weights (the ages) made in registers (exact
 * doubles); 1: a geometric tail, w[a] read (table); 2: C = 0 (a step's tail: (q + B) + a 0
 * is q + B, the same bits without the product). */
__attribute__((target("avx2"), always_inline))
static inline int tail_avx2_body(const double *ADF_RESTRICT q, const double *ADF_RESTRICT w,
                                 const double *ADF_RESTRICT scale, int k, int hi, int off,
                                 double bb, double cc, double *best, int *arg,
                                 const int mode) {
    const __m256d vb = _mm256_set1_pd(bb), vc = _mm256_set1_pd(cc);
    const __m256d eight = _mm256_set1_pd(8.0);
    __m256d m0 = _mm256_set1_pd(-1.0), m1 = m0, i0 = _mm256_setzero_pd(), i1 = i0;
    __m256d a0 = _mm256_set_pd(k + 3, k + 2, k + 1, k);
    __m256d a1 = _mm256_add_pd(a0, _mm256_set1_pd(4.0));
    double lane[8], age[8], b, first;
    int i;
    for (; k + 8 <= hi; k += 8) {
        const __m256d w0 = mode == 1 ? _mm256_loadu_pd(w + k) : a0;
        const __m256d w1 = mode == 1 ? _mm256_loadu_pd(w + k + 4) : a1;
        const __m256d p0 = _mm256_add_pd(_mm256_loadu_pd(q + k + off), vb);
        const __m256d p1 = _mm256_add_pd(_mm256_loadu_pd(q + k + 4 + off), vb);
        const __m256d n0 = mode == 2 ? p0 : _mm256_add_pd(p0, _mm256_mul_pd(w0, vc));
        const __m256d n1 = mode == 2 ? p1 : _mm256_add_pd(p1, _mm256_mul_pd(w1, vc));
        const __m256d l0 = _mm256_mul_pd(_mm256_mul_pd(n0, n0), _mm256_loadu_pd(scale + k));
        const __m256d l1 = _mm256_mul_pd(_mm256_mul_pd(n1, n1),
                                         _mm256_loadu_pd(scale + k + 4));
        i0 = _mm256_blendv_pd(i0, a0, _mm256_cmp_pd(l0, m0, _CMP_GT_OQ));
        i1 = _mm256_blendv_pd(i1, a1, _mm256_cmp_pd(l1, m1, _CMP_GT_OQ));
        m0 = _mm256_max_pd(l0, m0);
        m1 = _mm256_max_pd(l1, m1);
        a0 = _mm256_add_pd(a0, eight);
        a1 = _mm256_add_pd(a1, eight);
    }
    _mm256_storeu_pd(lane, m0);
    _mm256_storeu_pd(lane + 4, m1);
    _mm256_storeu_pd(age, i0);
    _mm256_storeu_pd(age + 4, i1);
    b = lane[0];
    for (i = 1; i < 8; i++) b = lane[i] > b ? lane[i] : b;
    if (b > *best) {
        first = (double)hi;
        for (i = 0; i < 8; i++)
            if (lane[i] == b && age[i] < first) first = age[i];
        *best = b;
        *arg = (int)first;
    }
    return k;
}

__attribute__((target("avx2")))
static int tail_avx2(const double *ADF_RESTRICT q, const double *ADF_RESTRICT w,
                     const double *ADF_RESTRICT scale, int k, int hi, int off, double bb,
                     double cc, double *best, int *arg, int table) {
    return table ? tail_avx2_body(q, w, scale, k, hi, off, bb, cc, best, arg, 1)
         : cc == 0.0 ? tail_avx2_body(q, w, scale, k, hi, off, bb, cc, best, arg, 2)
                     : tail_avx2_body(q, w, scale, k, hi, off, bb, cc, best, arg, 0);
}
#endif

#if ADF_SIMD >= 3
__attribute__((target("avx512f"), always_inline))
static inline int tail_avx512_body(const double *ADF_RESTRICT q, const double *ADF_RESTRICT w,
                                   const double *ADF_RESTRICT scale, int k, int hi, int off,
                                   double bb, double cc, double *best, int *arg,
                                   const int mode) {
    const __m512d vb = _mm512_set1_pd(bb), vc = _mm512_set1_pd(cc);
    const __m512d sixteen = _mm512_set1_pd(16.0);
    __m512d m0 = _mm512_set1_pd(-1.0), m1 = m0, i0 = _mm512_setzero_pd(), i1 = i0;
    __m512d a0 = _mm512_set_pd(k + 7, k + 6, k + 5, k + 4, k + 3, k + 2, k + 1, k);
    __m512d a1 = _mm512_add_pd(a0, _mm512_set1_pd(8.0));
    double b;
    for (; k + 16 <= hi; k += 16) {
        const __m512d w0 = mode == 1 ? _mm512_loadu_pd(w + k) : a0;
        const __m512d w1 = mode == 1 ? _mm512_loadu_pd(w + k + 8) : a1;
        const __m512d p0 = _mm512_add_pd(_mm512_loadu_pd(q + k + off), vb);
        const __m512d p1 = _mm512_add_pd(_mm512_loadu_pd(q + k + 8 + off), vb);
        const __m512d n0 = mode == 2 ? p0 : _mm512_add_pd(p0, _mm512_mul_pd(w0, vc));
        const __m512d n1 = mode == 2 ? p1 : _mm512_add_pd(p1, _mm512_mul_pd(w1, vc));
        const __m512d l0 = _mm512_mul_pd(_mm512_mul_pd(n0, n0), _mm512_loadu_pd(scale + k));
        const __m512d l1 = _mm512_mul_pd(_mm512_mul_pd(n1, n1),
                                         _mm512_loadu_pd(scale + k + 8));
        i0 = _mm512_mask_mov_pd(i0, _mm512_cmp_pd_mask(l0, m0, _CMP_GT_OQ), a0);
        i1 = _mm512_mask_mov_pd(i1, _mm512_cmp_pd_mask(l1, m1, _CMP_GT_OQ), a1);
        m0 = _mm512_max_pd(l0, m0);
        m1 = _mm512_max_pd(l1, m1);
        a0 = _mm512_add_pd(a0, sixteen);
        a1 = _mm512_add_pd(a1, sixteen);
    }
    b = _mm512_reduce_max_pd(_mm512_max_pd(m0, m1));  /* exact: order does not matter */
    if (b > *best) {
        const __m512d vm = _mm512_set1_pd(b);
        const double f0 = _mm512_mask_reduce_min_pd(_mm512_cmp_pd_mask(m0, vm, _CMP_EQ_OQ), i0);
        const double f1 = _mm512_mask_reduce_min_pd(_mm512_cmp_pd_mask(m1, vm, _CMP_EQ_OQ), i1);
        *best = b;
        *arg = (int)(f0 < f1 ? f0 : f1);
    }
    return k;
}

__attribute__((target("avx512f")))
static int tail_avx512(const double *ADF_RESTRICT q, const double *ADF_RESTRICT w,
                       const double *ADF_RESTRICT scale, int k, int hi, int off, double bb,
                       double cc, double *best, int *arg, int table) {
    return table ? tail_avx512_body(q, w, scale, k, hi, off, bb, cc, best, arg, 1)
         : cc == 0.0 ? tail_avx512_body(q, w, scale, k, hi, off, bb, cc, best, arg, 2)
                     : tail_avx512_body(q, w, scale, k, hi, off, bb, cc, best, arg, 0);
}
#endif

static void tail_ages(const double *q, const double *w, const double *scale, int lo, int hi,
                      int off, double bb, double cc, double *best, int *arg, int table) {
    int k = lo;
    (void)table;  /* the scalar and SSE2 versions read w[a] for either tail (a: equal bits) */
#if ADF_SIMD >= 3
    if (hi - k >= 32 && __builtin_cpu_supports("avx512f"))
        k = tail_avx512(q, w, scale, k, hi, off, bb, cc, best, arg, table);
#endif
#if ADF_SIMD >= 2
    if (hi - k >= 16 && __builtin_cpu_supports("avx2"))
        k = tail_avx2(q, w, scale, k, hi, off, bb, cc, best, arg, table);
#endif
#if ADF_SIMD >= 1
    if (hi - k >= 4) k = tail_sse2(q, w, scale, k, hi, off, bb, cc, best, arg);
#endif
    tail_scalar(q, w, scale, k, hi, off, bb, cc, best, arg);
}

static void glr_ages(double *num, double *ls, const double *sig, const double *scale,
                     int lo, int hi, int off, double psi, double x, double *best, int *arg) {
    int k = lo;
#if ADF_SIMD >= 3
    if (hi - k >= 32 && __builtin_cpu_supports("avx512f"))
        k = glr_avx512(num, ls, sig, scale, k, hi, off, psi, x, best, arg);
#endif
#if ADF_SIMD >= 2
    if (hi - k >= 16 && __builtin_cpu_supports("avx2"))
        k = glr_avx2(num, ls, sig, scale, k, hi, off, psi, x, best, arg);
#endif
#if ADF_SIMD >= 1
    if (hi - k >= 4) k = glr_sse2(num, ls, sig, scale, k, hi, off, psi, x, best, arg);
#endif
    glr_scalar(num, ls, sig, scale, k, hi, off, psi, x, best, arg);
}

/* The prefix-sum part of the tail at the current sample n, H = B + w[a] C for the onset t0
 * = n - a, so that sum_{t = t0+2}^{n} psi_t s_{t - t0} = H - H(at t0 + 1).  Affine (s_k = c
 * k + d): H = c (T - t0 P) + d P with P and T the sums of psi_t and t psi_t since the origin
 * (t counted from it): B = c (T - n P) + d P, C = c P, w[a] = a.  Geometric (s_k = s_2
 * r^(k-2)): H = s_2 r^(a-2) F with F = sum psi_t r^(t - n) since the origin (F = F / r +
 * psi per sample): B = 0, C = s_2 F, w[a] = r^(a-2).  (p, t: the sums of psi or of x.) */
static void tail_bc(const adf_glr *g, double p, double t, double *bb, double *cc) {
    *bb = g->tail == 2 ? 0.0 : g->tail_c * (t - (double)g->since * p) + g->tail_d * p;
    *cc = g->tail_c * p;
}

/* The prefix sums restart from 0 at this sample (the new origin): each live onset's part
 * takes them in, q = (q + B) + w[a] C (its whole sum now, the bits the loop would give), so
 * that the sums span at most `rebase` samples and their rounding stays small beside the
 * sums they give (affine: P and T grow with the span, T - n P as its 1.5th power on noise;
 * geometric: F by r^-span). */
static void glr_rebase(adf_glr *g) {
    int m = g->window, keep = g->count < m - 1 ? g->count : m - 1, a;
    double bb, cc, bx, cx;
    double *q = g->num + g->base, *qx = g->ls + g->base;
    tail_bc(g, g->sp, g->st, &bb, &cc);
    tail_bc(g, g->sx, g->stx, &bx, &cx);
    for (a = 1; a < keep; a++) {
        q[a] = (q[a] + bb) + g->w[a] * cc;
        qx[a] = (qx[a] + bx) + g->w[a] * cx;
    }
    g->since = 0;
    g->sp = 0.0; g->st = 0.0; g->sx = 0.0; g->stx = 0.0;
}

/* The live onsets (ages 0..window-2) move to the top of num and ls (when base reaches 0). */
static void glr_relocate(adf_glr *g) {
    int m = g->window, keep = g->count < m - 1 ? g->count : m - 1, top = ADF_GLR_RING - m + 1;
    memmove(g->num + top, g->num + g->base, (size_t)keep * sizeof *g->num);
    memmove(g->ls + top, g->ls + g->base, (size_t)keep * sizeof *g->ls);
    g->base = top;
}

/* MatchedGLR.update: statistic = max over onsets a of (sum psi s)^2 / (2 I sum s^2).
 * num and ls hold age a at [base + a]: a new sample steps base down by one, so that every
 * onset ages in place (no data movement) and the new one (age 0) takes the free slot;
 * glr_relocate moves the live ones to the top when base reaches 0 (every ADF_GLR_RING -
 * window samples).  Ages at or beyond the sample count are neither updated nor read (the
 * library fills them, unused).
 *
 * Signature without a known tail (tail 0): num and ls are the library's running sums,
 * num[a] += psi sig[a] and ls[a] += x sig[a] per sample (glr_ages): 48 bytes an onset.
 *
 * Affine or geometric tail (step, ramp, innovation signatures; adf_glr_init): ages 0 and 1
 * are the library's sums (psi s_0; the previous psi s_0 + psi s_1: the same bits); from age
 * 2 on num(a) = (q + B) + w[a] C (tail_bc), where q, stored once when the onset is one
 * sample old, is its age-1 sum minus its prefix-sum part then; ls likewise with x,
 * evaluated at the best onset only.  A sample reads q and scale per onset (and w for a
 * geometric tail) and writes one q: 16-24 bytes an onset, no per-onset store.  glr_rebase
 * restarts the prefix sums every `rebase` samples.  The sums are the library's to
 * rounding (another order of the same additions; measured within 5e-14 relative,
 * tests/test_native_core.py allows 1e-11), so a maximum could in principle fall on another
 * onset where two l agree to ~1e-14 (not seen in any test); the one exact tie the library
 * makes in practice, l = 0 at the onsets inside a run of psi = 0 (zero residuals), is kept
 * exact: those ages are skipped (their l is 0, and a tie goes to the younger onset,
 * already counted at age 0). */
double adf_glr_update(adf_glr *g, double x) {
    double z = x / g->sigma, psi, best, l;
    int m = g->window, b, n, a = 0;
    if (g->robust == ADF_SCORE_GAUSS) psi = z;
    else if (g->robust == ADF_SCORE_HUBER)
        psi = z < -g->huber_c ? -g->huber_c : (z > g->huber_c ? g->huber_c : z);
    else psi = 2.0 * z / (1.0 + z * z);
    if (g->tail && g->since >= g->rebase) glr_rebase(g);
    if (g->base == 0) glr_relocate(g);
    b = --g->base;
    g->count = g->count + 1 < m ? g->count + 1 : m;
    n = g->count;
    if (!g->tail) {
        g->num[b] = psi * g->sig[0];
        g->ls[b] = x * g->sig[0];
        l = g->num[b] * g->num[b] * g->scale[0];
        best = l > -1.0 ? l : -1.0;  /* age 0 */
        glr_ages(g->num, g->ls, g->sig, g->scale, 1, n, b, psi, x, &best, &a);
        g->statistic = best;
        g->onset = a;
        g->estimate = g->ls[b + a] / g->den[a];
        return g->statistic;
    } else {
        double i, bb, cc, bx, cx, num0 = psi * g->sig[0], ls0 = x * g->sig[0], num1 = 0.0;
        double ls1 = 0.0, est;
        g->since++;
        if (g->tail == 1) {
            i = (double)g->since;
            g->sp += psi; g->st += i * psi;
            g->sx += x; g->stx += i * x;
        } else {
            g->sp = g->sp * g->tail_d + psi;
            g->sx = g->sx * g->tail_d + x;
        }
        tail_bc(g, g->sp, g->st, &bb, &cc);
        tail_bc(g, g->sx, g->stx, &bx, &cx);
        l = num0 * num0 * g->scale[0];
        best = l > -1.0 ? l : -1.0;  /* age 0 */
        if (n >= 2) {
            num1 = g->num0 + psi * g->sig[1];
            ls1 = g->ls0 + x * g->sig[1];
            l = num1 * num1 * g->scale[1];
            if (l > best) { best = l; a = 1; }
            g->num[b + 1] = num1 - (bb + g->w[1] * cc);  /* H of this onset at age 1 */
            g->ls[b + 1] = ls1 - (bx + g->w[1] * cx);
        }
        g->zeros = psi == 0.0 ? g->zeros + 1 : 0;
        tail_ages(g->num, g->w, g->scale, g->zeros > 2 ? g->zeros : 2, n, b, bb, cc, &best,
                  &a, g->tail == 2);
        g->num0 = num0;
        g->ls0 = ls0;
        est = a == 0 ? ls0 : a == 1 ? ls1 : (g->ls[b + a] + bx) + g->w[a] * cx;
        g->statistic = best;
        g->onset = a;
        g->estimate = est / g->den[a];
        return g->statistic;
    }
}

/* ------------------------------------------------------------------ persistent jump */
/* PersistentJump: the p newest samples A of the raw residual against the n before them B
 * (Basseville & Nikiforov 1993, 2.4: a change between two windows), by the gap between the
 * two sets, so that one outlier in either window cannot make a jump. */
int adf_jump_init(adf_jump *j, int persist, int reference, double sigma) {
    if (persist < 1 || persist > ADF_MAX_JUMP || reference < 1 || reference > ADF_MAX_JUMP ||
        !(sigma > 0.0))
        return -1;
    memset(j, 0, sizeof *j);
    j->persist = persist; j->reference = reference; j->sigma = sigma;
    return 0;
}

void adf_jump_reset(adf_jump *j) {
    memset(j->window, 0, sizeof j->window);
    j->count = 0; j->onset = 0; j->statistic = 0.0; j->estimate = 0.0;
}

/* PersistentJump.update: one sample x [m/s] -> statistic [nats] (0 before p + n samples):
 *   up = min(A) - max(B), down = min(B) - max(A); J = max(up, down) / sigma;
 *   statistic J^2 / 2 for J > 0, estimate +up or -down (the signed gap), onset p - 1.
 * A non-finite x is not fed (the library refuses it). */
double adf_jump_update(adf_jump *j, double x) {
    const int n = j->reference, m = j->persist + j->reference;
    const double *w = j->window;
    double b_lo, b_hi, a_lo, a_hi, up, down, size, jump;
    int i;
    if (!isfinite(x)) return j->statistic;
    memmove(j->window, j->window + 1, (size_t)(m - 1) * sizeof *j->window);
    j->window[m - 1] = x;
    j->count = j->count + 1 < m ? j->count + 1 : m;
    if (j->count < m) return j->statistic;
    b_lo = b_hi = w[0];
    for (i = 1; i < n; i++) {  /* B: the reference window */
        if (w[i] < b_lo) b_lo = w[i];
        if (w[i] > b_hi) b_hi = w[i];
    }
    a_lo = a_hi = w[n];
    for (i = n + 1; i < m; i++) {  /* A: the p newest */
        if (w[i] < a_lo) a_lo = w[i];
        if (w[i] > a_hi) a_hi = w[i];
    }
    up = a_lo - b_hi;
    down = b_lo - a_hi;
    size = up >= down ? up : -down;
    jump = (down > up ? down : up) / j->sigma;  /* max(up, down) */
    j->statistic = jump > 0.0 ? 0.5 * jump * jump : 0.0;
    j->estimate = jump > 0.0 ? size : 0.0;
    j->onset = j->persist - 1;
    return j->statistic;
}

/* ------------------------------------------------------------------ adaptation drift */
/* numpy's pairwise summation (np.add.reduce of a contiguous float64 array: 8 partial sums
 * per block of at most 128, blocks halved at multiples of 8), so that the means below have
 * the bits of the library's ndarray.mean */
double adf_pairwise_sum(const double *a, long n) {
    long i;
    if (n < 8) {
        double res = 0.0;
        for (i = 0; i < n; i++) res += a[i];
        return res;
    }
    if (n <= 128) {
        double r[8], res;
        for (i = 0; i < 8; i++) r[i] = a[i];
        for (i = 8; i < n - (n % 8); i += 8) {
            r[0] += a[i]; r[1] += a[i + 1]; r[2] += a[i + 2]; r[3] += a[i + 3];
            r[4] += a[i + 4]; r[5] += a[i + 5]; r[6] += a[i + 6]; r[7] += a[i + 7];
        }
        res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
        for (; i < n; i++) res += a[i];
        return res;
    }
    {
        long n2 = n / 2;
        n2 -= n2 % 8;
        return adf_pairwise_sum(a, n2) + adf_pairwise_sum(a + n2, n - n2);
    }
}

/* AdaptationDrift: the mean of the `average` newest samples of an adapted parameter against
 * the mean of a frozen `reference` span that ended `horizon` samples ago,
 *   d = mean(x[k-average+1 .. k]) - mean(x[k-horizon-reference+1 .. k-horizon]),
 *   statistic = (d / sigma)^2 / 2 [nats], estimate d, onset horizon,
 * 0 until horizon + reference samples have been seen. */
int adf_drift_init(adf_drift *d, int average, int horizon, int reference, double sigma) {
    if (average < 1 || average > horizon || reference < 1 ||
        horizon > ADF_MAX_DRIFT - reference || !(sigma > 0.0))
        return -1;
    memset(d, 0, sizeof *d);
    d->average = average; d->horizon = horizon; d->reference = reference; d->sigma = sigma;
    return 0;
}

void adf_drift_reset(adf_drift *d) {
    memset(d->window, 0, sizeof d->window);
    d->count = 0; d->head = 0; d->onset = 0; d->statistic = 0.0; d->estimate = 0.0;
}

/* AdaptationDrift.update: one sample x -> statistic [nats]; a non-finite x is not fed (the
 * library refuses it) */
double adf_drift_update(adf_drift *d, double x) {
    const int n = d->horizon + d->reference;
    double current, z;
    if (!isfinite(x)) return d->statistic;
    d->head = d->head == 0 ? n - 1 : d->head - 1;
    d->window[d->head] = d->window[d->head + n] = x;
    if (d->count < n) d->count++;
    if (d->count < n) return d->statistic;  /* 0: the reference span is not complete yet */
    current = adf_pairwise_sum(d->window + d->head, d->average) / d->average;
    d->estimate = current - adf_drift_reference(d);
    z = d->estimate / d->sigma;
    d->statistic = 0.5 * z * z;
    d->onset = d->horizon;
    return d->statistic;
}

double adf_drift_reference(const adf_drift *d) {
    return adf_pairwise_sum(d->window + d->head + d->horizon, d->reference) / d->reference;
}

/* ------------------------------------------------------------------ gust intensity */
void adf_gust_init(adf_gust *g, double tau, double sigma_ref, double clip, int difference) {
    memset(g, 0, sizeof *g);
    g->tau = tau; g->sigma_ref = sigma_ref; g->clip = clip; g->difference = difference;
    g->power = sigma_ref * sigma_ref;
    g->estimate = sigma_ref;
}

/* GustIntensity.update: P += (min(d^2, c^2 P) - P) / tau; statistic n_eff/2 (rho-1-ln rho) */
double adf_gust_update(adf_gust *g, double x) {
    double d, sq, rho, n_eff, cap;
    if (g->difference) {
        double last = g->last;
        int had = g->has_last;
        g->last = x; g->has_last = 1;
        if (!had) return g->statistic;
        d = x - last;
    } else {
        d = x;
    }
    cap = g->clip * g->clip * g->power;
    sq = d * d < cap ? d * d : cap;
    g->power += (sq - g->power) / g->tau;
    if (g->power < 1e-300) g->power = 1e-300;
    rho = g->power / (g->sigma_ref * g->sigma_ref);
    n_eff = 2.0 * g->tau - 1.0;
    g->statistic = rho > 1.0 ? 0.5 * n_eff * (rho - 1.0 - log(rho)) : 0.0;
    g->estimate = sqrt(g->power);
    return g->statistic;
}

double adf_gust_factor(const adf_gust *g) {
    double rho = g->power / (g->sigma_ref * g->sigma_ref);
    return rho > 1.0 ? rho : 1.0;
}

/* ------------------------------------------------------------------ variance drop */
int adf_vdrop_init(adf_vdrop *v, int window, int min_samples, double sigma_ref,
                   double reference_tau, double freeze_llr, int difference, int block,
                   int external, double reference_gain, double reference_clip) {
    if (window < 3 || window > ADF_MAX_VD || min_samples < 3 || min_samples > window ||
        block < 1)
        return -1;
    memset(v, 0, sizeof *v);
    v->window = window; v->min_samples = min_samples; v->sigma_ref = sigma_ref;
    v->reference_tau = reference_tau; v->freeze_llr = freeze_llr;
    v->difference = difference; v->block = block; v->external = external;
    v->reference_gain = reference_gain;
    v->reference_clip = reference_clip;
    v->reference_power = sigma_ref * sigma_ref;
    v->estimate = 1.0;
    return 0;
}

static void shift_in(double *a, int n, double value) {
    memmove(a + 1, a, (size_t)(n - 1) * sizeof *a);
    a[0] = value;
}

/* VarianceDrop._take_max: onsets below min_samples - 1 excluded, first maximum */
static double vdrop_take_max(adf_vdrop *v, const double *llr, const double *rho, int n) {
    int k, a = 0;
    double best = -1.0;
    for (k = 0; k < n; k++) {
        double l = k < v->min_samples - 1 ? 0.0 : llr[k];
        if (l > best) { best = l; a = k; }
    }
    v->statistic = best;
    v->onset = a;
    v->estimate = best > 0.0 ? rho[a] : 1.0;
    return v->statistic;
}

/* VarianceDrop.update (x monitored, y the external reference when external). */
double adf_vdrop_update(adf_vdrop *v, double x, double y) {
    double d, dy, llr[ADF_MAX_VD], rho[ADF_MAX_VD], sx = 0.0, sy = 0.0;
    int n, k;
    if (v->block > 1) {
        v->acc += x;
        v->ref_acc += v->external ? y : 0.0;
        v->n_acc++;
        if (v->n_acc < v->block) return v->statistic;
        x = v->acc / v->block; v->acc = 0.0; v->n_acc = 0;
        y = v->external ? v->ref_acc / v->block : 0.0; v->ref_acc = 0.0;
    }
    if (v->difference) {
        double last = v->last, last_y = v->ref_last;
        int had = v->has_last;
        v->last = x; v->has_last = 1;
        v->ref_last = y; v->has_ref_last = 1;
        if (!had) return v->statistic;
        d = x - last;
        dy = v->external ? y - last_y : 0.0;
    } else {
        d = x;
        dy = v->external ? y : 0.0;
    }
    if (v->external) {
        double dy2 = dy * dy;
        n = v->count;
        if (v->reference_clip > 0.0 && n >= v->min_samples) {  /* one reference jump */
            double level = 0.0, cap;
            for (k = 0; k < n; k++) level += v->ref_sq[k];
            level /= n;
            cap = v->reference_clip * v->reference_clip * level;
            if (cap < dy2) dy2 = cap;
        }
        shift_in(v->sq, v->window, d * d);
        shift_in(v->ref_sq, v->window, dy2);
        v->count = v->count + 1 < v->window ? v->count + 1 : v->window;
        n = v->count;
        if (n < v->min_samples) return v->statistic;
        for (k = 0; k < n; k++) {
            double syk, r;
            sx += v->sq[k];
            sy += v->ref_sq[k];
            syk = sy * (v->reference_gain * v->reference_gain);
            if (syk < 1e-300) syk = 1e-300;
            r = sx / syk;
            if (r < 1e-300) r = 1e-300;
            rho[k] = r;
            llr[k] = r < 1.0 ? (k + 1.0) * log((1.0 + r) / (2.0 * sqrt(r))) : 0.0;
        }
        return vdrop_take_max(v, llr, rho, n);
    }
    if (v->count == v->window && v->statistic < v->freeze_llr) {
        double leaving = v->sq[v->window - 1];
        v->reference_power += (leaving - v->reference_power) / v->reference_tau;
    }
    shift_in(v->sq, v->window, d * d);
    v->count = v->count + 1 < v->window ? v->count + 1 : v->window;
    n = v->count;
    if (n < v->min_samples) return v->statistic;
    for (k = 0; k < n; k++) {
        double r, len = k + 1.0;
        sx += v->sq[k];
        r = sx / (len * v->reference_power);
        if (r < 1e-300) r = 1e-300;
        rho[k] = r;
        llr[k] = r < 1.0 ? 0.5 * len * (r - 1.0 - log(r)) : 0.0;
    }
    return vdrop_take_max(v, llr, rho, n);
}

/* ------------------------------------------------------------------ configuration */
void adf_config_default(adf_config *c) {
    int i;
    memset(c, 0, sizeof *c);
    c->mass = 70.0; c->wing_area = 2.0; c->prop_diameter = 0.6604;
    c->k_t0 = 0.36833333333333335; c->k_t1 = -0.2833333333333333;
    c->observer_model = ADF_OBSERVER_ONE; c->observer_gain = 0.5; c->theta_uu0 = -0.035;
    c->theta_uualpha0 = 0.0; c->adaptation_gain = 1e-5; c->n_max = 150.0; c->u_max = 80.0;
    c->theta_uu_max = 0.1; c->theta_uualpha_max = 0.5; c->alpha_max = 0.3;
    c->observer_gate = 3.0; c->ekf_gate = 5.0; c->gate_timeout = 5.0;
    c->ekf_q_wind_speed = 0.01; c->ekf_q_wind_dir = 1e-5; c->ekf_q_scale = 1e-9;
    c->ekf_r = 0.25; c->pitot_scale0 = 1.0;
    c->ekf_p0_wind_speed = 25.0; c->ekf_p0_wind_dir = 3.0; c->ekf_p0_scale = 1e-5;
    c->settle_time = 150.0;
    c->ar[0][0] = 0.401; c->ar[0][1] = 0.276; c->ar[1][0] = 0.476; c->ar[1][1] = 0.332;
    c->ar[2][0] = 0.784; c->ar[2][1] = 0.179;
    for (i = 0; i < 3; i++) c->gamma[i] = 1.0;
    c->hold_fraction = 0.5; c->isolation_time = 10.0;
    c->slope_window = 20; c->r4_r_axis = 2.0; c->r4_rdot_axis = 1.0;
    c->reset_confirm_time = 10.0; c->v_max = 150.0;
    c->v2_step_window_s = 10.0; c->v2_ramp_window_s = 30.0; c->v2_huber_c = 1.345;
    c->v2_turn_gate_rad = 0.3;
    c->v2_gust_tau_s = 5.0; c->v2_gust_clip = 3.0; c->v2_gust_p_ref = 0.4;
    c->sigma[0] = 0.281; c->sigma[1] = 0.259; c->sigma[2] = 0.0625;
    for (i = 0; i < 3; i++) { c->thr_step_huber[i] = 40.0; c->thr_ramp_huber[i] = 40.0; }
    c->thr_step_kf[0] = 40.0; c->thr_step_kf[1] = 40.0;
    c->clog_ratio = 1.265; c->clog_block_s = 1.0; c->clog_min_window_s = 10.0;
    c->clog_max_window_s = 120.0; c->thr_clog = 50.0;
    c->gamma_clog = 1.0; c->v2_sample_time = 0.1; c->alarm_rule = ADF_RULE_ANY;
    c->min_cos = 0.9;
    c->v2_jump_persist_s = 0.3; c->v2_jump_reference_s = 0.3; c->thr_jump = 40.0;
    c->thr_gps_jump = 1000.0;
    c->v2_gps_return_turn_rad = 3.141592653589793;
    c->v2_drift_horizon_s = 0.0; c->v2_drift_reference_s = 60.0;
    c->v2_drift_average_s = 10.0; c->v2_drift_sigma = 1e-3; c->thr_drift = 40.0;
}

/* a double as Python's repr writes it (the fewest digits that read back the same; fixed
 * notation, with ".0" for an integer, for exponents -4..15), for messages that quote the
 * library's */
static const char *py_repr(double x, char *buf, size_t len) {
    int prec, exp10;
    if (!isfinite(x) || x == 0.0) {
        snprintf(buf, len, "%s", x == 0.0 ? (signbit(x) ? "-0.0" : "0.0")
                                          : isnan(x) ? "nan" : x > 0.0 ? "inf" : "-inf");
        return buf;
    }
    for (prec = 1; prec < 17; prec++) {
        snprintf(buf, len, "%.*e", prec - 1, x);
        if (strtod(buf, NULL) == x) break;
    }
    snprintf(buf, len, "%.*e", prec - 1, x);
    exp10 = atoi(strchr(buf, 'e') + 1);
    if (exp10 < -4 || exp10 >= 16) return buf;  /* as %.*e: 1e-05, 1.5e+16 */
    snprintf(buf, len, "%.*f", prec - 1 - exp10 > 0 ? prec - 1 - exp10 : 0, x);
    if (!strchr(buf, '.')) strncat(buf, ".0", len - strlen(buf) - 1);
    return buf;
}

#define CHECK(cond, name, value, what)                                                    \
    do {                                                                                   \
        if (!(isfinite(value) && (cond)))                                                  \
            return fail(msg, len, "DiagnoserConfig.%s: must be " what ", got %.17g", name, \
                        value);                                                            \
    } while (0)

int adf_config_check(const adf_config *c, char *msg, size_t len) {
    static const char *ar_names[3][2] = {{"r1_ar1", "r1_ar2"}, {"r2_ar1", "r2_ar2"},
                                         {"r3_ar1", "r3_ar2"}};
    static const char *gamma_names[3] = {"gamma1", "gamma2", "gamma3"};
    static const char *sigma_names[3] = {"r1_sigma", "r2_sigma", "r3_sigma"};
    static const char *step_names[3] = {"threshold_r1_step_huber", "threshold_r2_step_huber",
                                        "threshold_r3_step_huber"};
    static const char *ramp_names[3] = {"threshold_r1_ramp_huber", "threshold_r2_ramp_huber",
                                        "threshold_r3_ramp_huber"};
    static const char *kf_names[2] = {"threshold_r1_step_kf", "threshold_r2_step_kf"};
    int i;
    CHECK(c->mass > 0.0, "mass", c->mass, "> 0");
    CHECK(c->wing_area > 0.0, "wing_area", c->wing_area, "> 0");
    CHECK(c->prop_diameter > 0.0, "prop_diameter", c->prop_diameter, "> 0");
    CHECK(1, "k_t0", c->k_t0, "finite");
    CHECK(1, "k_t1", c->k_t1, "finite");
    CHECK(c->observer_gain > 0.0, "observer_gain", c->observer_gain, "> 0");
    CHECK(1, "theta_uu0", c->theta_uu0, "finite");
    CHECK(1, "theta_uualpha0", c->theta_uualpha0, "finite");
    CHECK(c->adaptation_gain >= 0.0, "adaptation_gain", c->adaptation_gain, ">= 0");
    CHECK(c->n_max > 0.0, "n_max", c->n_max, "> 0");
    CHECK(c->u_max > 0.0, "u_max", c->u_max, "> 0");
    CHECK(c->theta_uu_max >= 0.0, "theta_uu_max", c->theta_uu_max, ">= 0");
    CHECK(c->theta_uualpha_max >= 0.0, "theta_uualpha_max", c->theta_uualpha_max, ">= 0");
    CHECK(c->alpha_max >= 0.0, "alpha_max", c->alpha_max, ">= 0");
    CHECK(c->observer_gate >= 0.0, "observer_gate", c->observer_gate, ">= 0");
    CHECK(c->ekf_gate >= 0.0, "ekf_gate", c->ekf_gate, ">= 0");
    CHECK(c->gate_timeout >= 0.0, "gate_timeout", c->gate_timeout, ">= 0");
    CHECK(c->ekf_q_wind_speed >= 0.0, "ekf_q_wind_speed", c->ekf_q_wind_speed, ">= 0");
    CHECK(c->ekf_q_wind_dir >= 0.0, "ekf_q_wind_dir", c->ekf_q_wind_dir, ">= 0");
    CHECK(c->ekf_q_scale >= 0.0, "ekf_q_scale", c->ekf_q_scale, ">= 0");
    CHECK(c->ekf_r > 0.0, "ekf_r", c->ekf_r, "> 0");
    CHECK(c->wind_speed0 >= 0.0, "wind_speed0", c->wind_speed0, ">= 0");
    CHECK(1, "wind_dir0", c->wind_dir0, "finite");
    CHECK(c->pitot_scale0 > 0.0, "pitot_scale0", c->pitot_scale0, "> 0");
    CHECK(c->ekf_p0_wind_speed >= 0.0, "ekf_p0_wind_speed", c->ekf_p0_wind_speed, ">= 0");
    CHECK(c->ekf_p0_wind_dir >= 0.0, "ekf_p0_wind_dir", c->ekf_p0_wind_dir, ">= 0");
    CHECK(c->ekf_p0_scale >= 0.0, "ekf_p0_scale", c->ekf_p0_scale, ">= 0");
    CHECK(c->settle_time >= 0.0, "settle_time", c->settle_time, ">= 0");
    for (i = 0; i < 3; i++) {
        CHECK(c->ar[i][0] >= -2.0 && c->ar[i][0] <= 2.0, ar_names[i][0], c->ar[i][0],
              "in [-2, 2]");
        CHECK(c->ar[i][1] >= -1.0 && c->ar[i][1] <= 1.0, ar_names[i][1], c->ar[i][1],
              "in [-1, 1]");
        CHECK(c->gamma[i] > 0.0, gamma_names[i], c->gamma[i], "> 0");
        CHECK(c->sigma[i] > 0.0, sigma_names[i], c->sigma[i], "> 0");
        CHECK(c->thr_step_huber[i] > 0.0, step_names[i], c->thr_step_huber[i], "> 0");
        CHECK(c->thr_ramp_huber[i] > 0.0, ramp_names[i], c->thr_ramp_huber[i], "> 0");
        if (i < 2)
            CHECK(c->thr_step_kf[i] > 0.0, kf_names[i], c->thr_step_kf[i], "> 0");
    }
    CHECK(c->hold_fraction > 0.0 && c->hold_fraction <= 1.0, "hold_fraction",
          c->hold_fraction, "in (0, 1]");
    CHECK(c->isolation_time >= 0.0, "isolation_time", c->isolation_time, ">= 0");
    CHECK(c->slope_window >= 3 && c->slope_window <= ADF_MAX_SLOPE, "slope_window",
          (double)c->slope_window, "in [3, 1024]");
    CHECK(c->r4_r_axis > 0.0, "r4_r_axis", c->r4_r_axis, "> 0");
    CHECK(c->r4_rdot_axis > 0.0, "r4_rdot_axis", c->r4_rdot_axis, "> 0");
    CHECK(c->reset_confirm_time >= 0.0, "reset_confirm_time", c->reset_confirm_time, ">= 0");
    CHECK(c->v_max > 0.0, "v_max", c->v_max, "> 0");
    CHECK(c->v2_step_window_s > 0.0, "v2_step_window_s", c->v2_step_window_s, "> 0");
    CHECK(c->v2_ramp_window_s > 0.0, "v2_ramp_window_s", c->v2_ramp_window_s, "> 0");
    CHECK(c->v2_huber_c > 0.0, "v2_huber_c", c->v2_huber_c, "> 0");
    CHECK(c->v2_turn_gate_rad > 0.0, "v2_turn_gate_rad", c->v2_turn_gate_rad, "> 0");
    CHECK(c->v2_gps_return_turn_rad >= 0.0, "v2_gps_return_turn_rad",
          c->v2_gps_return_turn_rad, ">= 0");
    CHECK(c->v2_gust_tau_s > 0.0, "v2_gust_tau_s", c->v2_gust_tau_s, "> 0");
    CHECK(c->v2_gust_clip >= 1.0, "v2_gust_clip", c->v2_gust_clip, ">= 1");
    CHECK(c->v2_gust_p_ref > 0.0, "v2_gust_p_ref", c->v2_gust_p_ref, "> 0");
    CHECK(c->clog_ratio > 0.0, "clog_ratio", c->clog_ratio, "> 0");
    CHECK(c->clog_block_s > 0.0, "clog_block_s", c->clog_block_s, "> 0");
    CHECK(c->clog_min_window_s > 0.0, "clog_min_window_s", c->clog_min_window_s, "> 0");
    CHECK(c->clog_max_window_s >= c->clog_min_window_s, "clog_max_window_s",
          c->clog_max_window_s, ">= clog_min_window_s");
    CHECK(c->thr_clog > 0.0, "threshold_clog_variance_drop", c->thr_clog, "> 0");
    CHECK(c->gamma_clog > 0.0, "gamma_clog", c->gamma_clog, "> 0");
    CHECK(c->v2_sample_time > 0.0, "v2_sample_time", c->v2_sample_time, "> 0");
    CHECK(c->v2_jump_persist_s > 0.0, "v2_jump_persist_s", c->v2_jump_persist_s, "> 0");
    CHECK(c->v2_jump_reference_s > 0.0, "v2_jump_reference_s", c->v2_jump_reference_s,
          "> 0");
    CHECK(c->thr_jump > 0.0, "threshold_r2_jump", c->thr_jump, "> 0");
    CHECK(c->thr_gps_jump > 0.0, "threshold_r3_gps_jump", c->thr_gps_jump, "> 0");
    for (i = 0; i < 2; i++) {  /* v2_channels.check_v2_config: 1..MAX_JUMP_SAMPLES samples */
        const double span = i == 0 ? c->v2_jump_persist_s : c->v2_jump_reference_s;
        const double n = nearbyint(span / c->v2_sample_time);
        if (!(n >= 1.0 && n <= ADF_MAX_JUMP)) {
            if (msg && len)
                snprintf(msg, len, "DiagnoserConfig.%s: must be 1 to %d samples of "
                         "v2_sample_time = %g s, got %.0f",
                         i == 0 ? "v2_jump_persist_s" : "v2_jump_reference_s", ADF_MAX_JUMP,
                         c->v2_sample_time, n);
            return ADF_BAD_CONFIG;
        }
    }
    CHECK(c->v2_drift_horizon_s >= 0.0, "v2_drift_horizon_s", c->v2_drift_horizon_s, ">= 0");
    CHECK(c->v2_drift_reference_s > 0.0, "v2_drift_reference_s", c->v2_drift_reference_s,
          "> 0");
    CHECK(c->v2_drift_average_s > 0.0, "v2_drift_average_s", c->v2_drift_average_s, "> 0");
    CHECK(c->v2_drift_sigma > 0.0, "v2_drift_sigma", c->v2_drift_sigma, "> 0");
    CHECK(c->thr_drift > 0.0, "threshold_r2_theta_drift", c->thr_drift, "> 0");
    if (c->v2_drift_horizon_s > 0.0) {  /* v2_channels.check_v2_config, drift on */
        static const char *names[3] = {"v2_drift_horizon_s", "v2_drift_reference_s",
                                       "v2_drift_average_s"};
        const double spans[3] = {c->v2_drift_horizon_s, c->v2_drift_reference_s,
                                 c->v2_drift_average_s};
        double n[3];
        char text[32];
        for (i = 0; i < 3; i++) {
            n[i] = nearbyint(spans[i] / c->v2_sample_time);
            if (!(n[i] >= 1.0)) {
                if (msg && len)
                    snprintf(msg, len, "DiagnoserConfig.%s: must be at least one sample of "
                             "v2_sample_time = %g s, got %s", names[i], c->v2_sample_time,
                             py_repr(spans[i], text, sizeof text));
                return ADF_BAD_CONFIG;
            }
        }
        if (n[2] > n[0]) {
            if (msg && len)
                snprintf(msg, len, "DiagnoserConfig.v2_drift_average_s: must be <= "
                         "v2_drift_horizon_s (%g s), got %s", c->v2_drift_horizon_s,
                         py_repr(c->v2_drift_average_s, text, sizeof text));
            return ADF_BAD_CONFIG;
        }
        if (n[0] + n[1] > ADF_MAX_DRIFT) {  /* the state's ring: the native core's limit */
            if (msg && len)
                snprintf(msg, len, "DiagnoserConfig.v2_drift_horizon_s / "
                         "v2_drift_reference_s: %.0f + %.0f samples of v2_sample_time = "
                         "%g s; the native core holds at most %d samples of Theta_uu "
                         "(horizon + reference)", n[0], n[1], c->v2_sample_time,
                         ADF_MAX_DRIFT);
            return ADF_BAD_CONFIG;
        }
    }
    if (c->alarm_rule < ADF_RULE_PAPER || c->alarm_rule > ADF_RULE_ANY)
        return fail(msg, len, "DiagnoserConfig.%s: must be paper, two_of_three or any "
                    "(code %g)", "alarm_rule", (double)c->alarm_rule);
    if (c->observer_model != ADF_OBSERVER_ONE && c->observer_model != ADF_OBSERVER_TWO)
        return fail(msg, len, "DiagnoserConfig.%s: must be 'one' or 'two' (code %g)",
                    "observer_model", (double)c->observer_model);
    return ADF_OK;
}

/* ------------------------------------------------------------------ the diagnoser */
static int build_detectors(adf_state *s, double dt, char *msg, size_t len);

static void initial_record(adf_state *s) {
    adf_outputs *o = &s->last;
    memset(o, 0, sizeof *o);
    o->wind_speed = s->ekf.v_w; o->wind_dir = s->ekf.psi_w; o->pitot_scale = s->ekf.a;
    o->theta_uu = s->cfg.theta_uu0;
    o->turbulence_factor = 1.0;
}

void adf_reset(adf_state *s) {
    const adf_config *c = &s->cfg;
    const double q[3] = {c->ekf_q_wind_speed, c->ekf_q_wind_dir, c->ekf_q_scale};
    const double x0[3] = {c->wind_speed0, c->wind_dir0, c->pitot_scale0};
    const double p0[3] = {c->ekf_p0_wind_speed, c->ekf_p0_wind_dir, c->ekf_p0_scale};
    int i;
    adf_ekf_init(&s->ekf, q, c->ekf_r, x0, p0);
    adf_observer_init(&s->obs, c->mass, c->wing_area, c->prop_diameter, c->k_t0, c->k_t1,
                      c->observer_gain, c->observer_model, c->theta_uu0, c->theta_uualpha0,
                      c->adaptation_gain);
    for (i = 0; i < 3; i++) {
        adf_whitener_init(&s->white[i], c->ar[i][0], c->ar[i][1]);
        adf_slope_init(&s->slope[i], c->slope_window);
    }
    s->gates.timeout = c->gate_timeout; s->gates.gated_time = 0.0; s->gates.released = 0;
    build_detectors(s, c->v2_sample_time, NULL, 0);  /* checked by adf_init */
    s->alarm = s->fault_code = s->hold_ekf = s->hold_observer = 0;
    s->normal_restored = s->alarm_count = 0;
    s->normal_time = s->alarm_time = s->confidence = 0.0;
    s->normal_course_lo = s->normal_course_hi = NAN;
    s->fired = 0;
    s->hist_head = 0; s->hist_count = 0;
    s->course_has = 0;
    s->course_last = s->course_u = s->span_step = s->span_ramp = 0.0;
    s->course_t = 0;
    for (i = 0; i < 2; i++) s->course_max[i].head = s->course_max[i].size =
        s->course_min[i].head = s->course_min[i].size = 0;
    s->onset[0] = s->onset[1] = s->onset[2] = 0;
    s->size[0] = s->size[1] = s->size[2] = 0.0;
    s->fault_sum[0] = s->fault_sum[1] = s->fault_sum[2] = s->fault_count = 0.0;
    s->time = 0.0; s->pending_dt = 0.0;
    initial_record(s);
}

int adf_init(adf_state *s, const adf_config *cfg, char *msg, size_t len) {
    int rc = adf_config_check(cfg, msg, len);
    if (rc != ADF_OK) return rc;
    memset(s, 0, sizeof *s);
    s->magic = ADF_MAGIC; s->version = ADF_VERSION; s->nbytes = (unsigned)sizeof *s;
    s->cfg = *cfg;
    rc = build_detectors(s, cfg->v2_sample_time, msg, len);
    if (rc != ADF_OK) return rc;
    adf_reset(s);
    return ADF_OK;
}

int adf_retune(adf_state *s, const adf_config *cfg, char *msg, size_t len) {
    int rc = adf_config_check(cfg, msg, len);
    if (rc != ADF_OK) return rc;
    s->cfg.gamma[0] = cfg->gamma[0]; s->cfg.gamma[1] = cfg->gamma[1];
    s->cfg.gamma[2] = cfg->gamma[2]; s->cfg.hold_fraction = cfg->hold_fraction;
    s->cfg.gamma_clog = cfg->gamma_clog;
    memcpy(s->cfg.thr_step_huber, cfg->thr_step_huber, sizeof cfg->thr_step_huber);
    memcpy(s->cfg.thr_ramp_huber, cfg->thr_ramp_huber, sizeof cfg->thr_ramp_huber);
    memcpy(s->cfg.thr_step_kf, cfg->thr_step_kf, sizeof cfg->thr_step_kf);
    s->cfg.thr_clog = cfg->thr_clog;
    s->cfg.thr_jump = cfg->thr_jump;
    s->cfg.thr_gps_jump = cfg->thr_gps_jump;
    s->cfg.thr_drift = cfg->thr_drift;
    return ADF_OK;
}

size_t adf_state_size(void) { return sizeof(adf_state); }

static int samples(double seconds, double dt) {  /* int(round(seconds / dt)), as Python */
    double n = nearbyint(seconds / dt);
    return n < 1.0 ? 1 : (n > 1e6 ? 1000000 : (int)n);
}

/* Steady gains through which a pitot step reaches R1 and R2 (docs/v2-design.md 4.1):
 * R1: scalar Riccati gain of the EKF's wind state, P = (q + sqrt(q^2 + 4 q r)) / 2,
 * K1 = P / (P + r); R2: the observer's output injection, K2 = L dt. */
static void derive_gains(adf_state *s, double dt) {
    double q = s->cfg.ekf_q_wind_speed, r = s->cfg.ekf_r;
    double p = 0.5 * (q + sqrt(q * q + 4.0 * q * r));
    s->gain_k[0] = p / (p + r);
    s->gain_k[1] = s->cfg.observer_gain * dt;
}

static void set_ray(adf_state *s, int i, int code, double a, double b, double c) {
    double n = sqrt(a * a + b * b + c * c);
    s->ray_code[i] = code;
    s->rays[i][0] = a / n; s->rays[i][1] = b / n; s->rays[i][2] = c / n;
}

/* Size the detectors with the first sample time dt (windows in seconds -> samples). */
static int build_detectors(adf_state *s, double dt, char *msg, size_t len) {
    const adf_config *c = &s->cfg;
    int i, k, m_step = samples(c->v2_step_window_s, dt), m_ramp = samples(c->v2_ramp_window_s, dt);
    int block = samples(c->clog_block_s, dt);
    int vd_max = samples(c->clog_max_window_s, c->clog_block_s);
    int vd_min = samples(c->clog_min_window_s, c->clog_block_s);
    double kf_sig[ADF_MAX_GLR], kf_shape[ADF_MAX_GLR];
    if (m_step < 3 || m_step > ADF_MAX_GLR || m_ramp < 3 || m_ramp > ADF_MAX_GLR) {
        if (msg) snprintf(msg, len, "v2_step_window_s / v2_ramp_window_s: windows of %d and %d "
                          "samples at dt = %g s; the native core takes 3..%d", m_step,
                          m_ramp, dt, ADF_MAX_GLR);
        return ADF_BAD_CONFIG;
    }
    if (vd_max > ADF_MAX_VD || vd_min < 3) {
        if (msg) snprintf(msg, len, "clog_min_window_s / clog_max_window_s: %d..%d blocks of "
                          "%d samples; the native core takes 3..%d", vd_min, vd_max, block,
                          ADF_MAX_VD);
        return ADF_BAD_CONFIG;
    }
    derive_gains(s, dt);
    for (i = 0; i < 3; i++) {
        adf_glr_init(&s->step[i], m_step, c->sigma[i], c->ar[i], ADF_SCORE_HUBER,
                     c->v2_huber_c, 0, NULL);
        adf_glr_init(&s->ramp[i], m_ramp, c->sigma[i], c->ar[i], ADF_SCORE_HUBER,
                     c->v2_huber_c, 1, NULL);
    }
    for (i = 0; i < 2; i++) {  /* innovation signature (1 - K)^k, then whitened */
        for (k = 0; k < m_step; k++) kf_shape[k] = pow(1.0 - s->gain_k[i], (double)k);
        whiten_signature(kf_shape, m_step, c->ar[i], kf_sig);
        if (adf_glr_init(&s->step_kf[i], m_step, c->sigma[i], c->ar[i], ADF_SCORE_HUBER,
                         c->v2_huber_c, 2, kf_sig) != 0) {
            if (msg) snprintf(msg, len, "the innovation signature of r%d is degenerate "
                              "(K = %g)", i + 1, s->gain_k[i]);
            return ADF_BAD_CONFIG;
        }
    }
    if (adf_jump_init(&s->jump, samples(c->v2_jump_persist_s, dt),
                      samples(c->v2_jump_reference_s, dt), c->sigma[1]) != 0 ||
        adf_jump_init(&s->gps_jump, samples(c->v2_jump_persist_s, dt),
                      samples(c->v2_jump_reference_s, dt), c->sigma[2]) != 0) {
        if (msg) snprintf(msg, len, "v2_jump_persist_s / v2_jump_reference_s: %d and %d "
                          "samples at dt = %g s; the native core takes 1..%d",
                          samples(c->v2_jump_persist_s, dt),
                          samples(c->v2_jump_reference_s, dt), dt, ADF_MAX_JUMP);
        return ADF_BAD_CONFIG;
    }
    adf_gust_init(&s->gust, c->v2_gust_tau_s / dt, c->v2_gust_p_ref, c->v2_gust_clip, 1);
    if (!(s->gain_k[0] > 0.0 && s->gain_k[1] <= 1.0)) {
        if (msg) snprintf(msg, len, "ekf_q_wind_speed / observer_gain: the derived gains K1 = "
                          "%g, K2 = %g must lie in (0, 1]", s->gain_k[0], s->gain_k[1]);
        return ADF_BAD_CONFIG;
    }
    /* VarianceDropParams defaults (sigma_ref 1, reference_tau 3000, freeze_llr 10) */
    adf_vdrop_init(&s->clog, vd_max, vd_min, 1.0, 3000.0, 10.0, 1, block, 1, c->clog_ratio,
                   c->v2_gust_clip);
    /* decision.signature_rays: pitot, absorbed pitot, GPS/wind, thrust model */
    set_ray(s, 0, ADF_FAULT_PITOT, 1.0, 1.0, 0.0);
    set_ray(s, 1, ADF_FAULT_PITOT, 1.0 / s->gain_k[0], 1.0 / s->gain_k[1],
            1.0 / s->gain_k[1] - 1.0 / s->gain_k[0]);
    set_ray(s, 2, ADF_FAULT_GPS_WIND, -1.0, 0.0, 1.0);
    set_ray(s, 3, ADF_FAULT_PROPULSION, 0.0, -1.0, -1.0);
    s->drift_on = c->v2_drift_horizon_s > 0.0;
    if (s->drift_on &&
        adf_drift_init(&s->drift, samples(c->v2_drift_average_s, dt),
                       samples(c->v2_drift_horizon_s, dt), samples(c->v2_drift_reference_s, dt),
                       c->v2_drift_sigma) != 0) {
        if (msg) snprintf(msg, len, "v2_drift_horizon_s / v2_drift_reference_s / "
                          "v2_drift_average_s: %d, %d and %d samples at dt = %g s; the "
                          "native core takes 1 <= average <= horizon, horizon + reference "
                          "<= %d", samples(c->v2_drift_horizon_s, dt),
                          samples(c->v2_drift_reference_s, dt),
                          samples(c->v2_drift_average_s, dt), dt, ADF_MAX_DRIFT);
        return ADF_BAD_CONFIG;
    }
    /* the EKF history reaches before the oldest candidate onset: the ramp's, or the
     * drift's horizon (V2Channels.history) */
    s->hist_len = (s->drift_on && s->drift.horizon > m_ramp ? s->drift.horizon : m_ramp) + 2;
    s->dt0 = dt;
    s->built = 1;
    return ADF_OK;
}

/* decision.isolate_rays: the ray of largest |cos| to the size vector; the confidence is
 * that |cos| minus the best |cos| of another fault code (docs/v2-design.md 4.5). */
static int isolate_rays(adf_state *s, double s0, double s1, double s2, int with_absorbed,
                        double *confidence) {
    double nv = sqrt(s0 * s0 + s1 * s1 + s2 * s2), cosv[4], rival = 0.0;
    /* R1 off its normal region (48): a propulsion fault leaves R1 at 0, so its ray is no
     * candidate and the nearer remaining ray wins without a dead zone (isolate_rays) */
    int i, best = 0, code, excluded = fabs(s0) > s->cfg.r4_r_axis;
    if (!(nv > 0.0)) { *confidence = 0.0; return ADF_FAULT_UNDETERMINED; }
    for (i = 0; i < 4; i++)  /* ray 1 (absorbed pitot) only at the onset: -1 = left out */
        cosv[i] = ((i == 1 && !with_absorbed)
                   || (excluded && s->ray_code[i] == ADF_FAULT_PROPULSION)) ? -1.0
                  : fabs(s0 * s->rays[i][0] + s1 * s->rays[i][1] + s2 * s->rays[i][2]) / nv;
    for (i = 1; i < 4; i++)
        if (cosv[i] > cosv[best]) best = i;
    code = s->ray_code[best];
    for (i = 0; i < 4; i++)
        if (s->ray_code[i] != code && cosv[i] > rival) rival = cosv[i];
    *confidence = cosv[best] - rival;
    return cosv[best] < (excluded ? 0.0 : s->cfg.min_cos) ? ADF_FAULT_UNDETERMINED : code;
}

#define CLOG_BIT (1 << 4)
static int alarm_due(int fired, int rule) {  /* decision.alarm_due on the fired set */
    int n = !!(fired & 2) + !!(fired & 4) + !!(fired & 8);
    if (fired & CLOG_BIT) return 1;
    if (rule == ADF_RULE_PAPER) return (fired & 2) && (fired & 4);
    if (rule == ADF_RULE_TWO_OF_THREE) return n >= 2;
    return n >= 1;
}

static void fire(adf_state *s, const double g[4], const double gammas[4]) {
    int i;
    for (i = 0; i < 4; i++)
        if (g[i] >= gammas[i]) s->fired |= 1 << (i + 1);
}

/* RayDecisionLogic._isolate_vector: the rays on the mean of the residuals x[0..2] since the
 * alarm onset; at the onset with every ray, afterwards (the wind EKF rolled back and held)
 * without the absorbed-pitot ray */
static void isolate_vector(adf_state *s, const double x[3], int onset) {
    int i;
    double n;
    if (onset) {
        for (i = 0; i < 3; i++) s->fault_sum[i] = 0.0;
        s->fault_count = 0.0;
    }
    for (i = 0; i < 3; i++) s->fault_sum[i] += x[i];
    s->fault_count += 1.0;
    n = s->fault_count;
    if (s->fired == CLOG_BIT) { s->fault_code = ADF_FAULT_PITOT; s->confidence = 1.0; }
    else s->fault_code = isolate_rays(s, s->fault_sum[0] / n, s->fault_sum[1] / n,
                                      s->fault_sum[2] / n, onset, &s->confidence);
}

static void remember(adf_state *s) {  /* V2Channels.remember: the EKF state, newest first */
    s->hist_head = s->hist_head == 0 ? s->hist_len - 1 : s->hist_head - 1;
    s->hist[s->hist_head][0] = s->ekf.v_w;
    s->hist[s->hist_head][1] = s->ekf.psi_w;
    s->hist[s->hist_head][2] = s->ekf.a;
    if (s->hist_count < s->hist_len) s->hist_count++;
}

/* wind_ekf.measurement: the pitot airspeed (9) the EKF's state predicts [m/s] */
static double wind_measurement(const adf_ekf *e, double v_gps, double psi_gps) {
    double d = e->psi_w - psi_gps;
    double r2 = e->v_w * e->v_w + v_gps * v_gps - 2.0 * v_gps * e->v_w * cos(d);  /* (5) */
    return e->a * (r2 > V_REL_FLOOR * V_REL_FLOOR ? sqrt(r2) : V_REL_FLOOR);
}

static void recall(adf_state *s, int back) {  /* V2Channels.recall into the EKF */
    int k = back < s->hist_count - 1 ? back : s->hist_count - 1;
    const double *h = s->hist[(s->hist_head + k) % s->hist_len];
    s->ekf.v_w = h[0]; s->ekf.psi_w = h[1]; s->ekf.a = h[2];
}

#define ADF_PI 3.141592653589793  /* math.pi */

/* the sliding extreme `q` over the newest `window` samples after sample number `t` of value
 * `x` arrives; returns the extreme (the largest for `is_max`, else the smallest) */
static double extreme_push(adf_extreme *q, double x, long long t, int window, int is_max) {
    const int cap = ADF_MAX_GLR + 1;
    int back;
    while (q->size && t - q->t[q->head] >= window) {  /* left the window */
        q->head = q->head + 1 == cap ? 0 : q->head + 1;
        q->size--;
    }
    while (q->size) {  /* dominated by x: never the extreme again */
        back = (q->head + q->size - 1) % cap;
        if (is_max ? q->v[back] <= x : q->v[back] >= x) q->size--;
        else break;
    }
    back = (q->head + q->size) % cap;
    q->v[back] = x;
    q->t[back] = t;
    q->size++;
    return q->v[q->head];
}

/* V2Channels.feed_course: the GPS course unwrapped (each change into (-pi, pi]), then the
 * course spans over the step and the ramp window (V2Channels.course_span): max - min of the
 * same values as the reference's scan of its ring (kept by sliding extremes: O(1) per sample
 * instead of the scan, which was ~20 % of a step), so the same gate decisions */
static void feed_course(adf_state *s, double psi) {
    double u;
    int w;
    if (!s->course_has) u = psi;
    else {
        double d = psi - s->course_last;
        while (d > ADF_PI) d -= 2.0 * ADF_PI;
        while (d <= -ADF_PI) d += 2.0 * ADF_PI;
        u = s->course_u + d;
    }
    s->course_last = psi; s->course_u = u; s->course_has = 1;
    s->course_t++;
    w = s->step[0].window;
    s->span_step = extreme_push(&s->course_max[0], u, s->course_t, w, 1) -
                   extreme_push(&s->course_min[0], u, s->course_t, w, 0);
    w = s->ramp[0].window;
    s->span_ramp = extreme_push(&s->course_max[1], u, s->course_t, w, 1) -
                   extreme_push(&s->course_min[1], u, s->course_t, w, 0);
}

static void reject(adf_state *s, double dt, adf_outputs *out) {
    s->pending_dt += dt;
    s->last.input_ok = 0;
    *out = s->last;
}

int adf_step(adf_state *s, const adf_inputs *in, double dt, adf_outputs *out, char *msg,
             size_t len) {
    const adf_config *c = &s->cfg;
    double rho, step_dt, r_obs = 0.0, v_thrust, r_ekf, v_gps2air, factor;
    double x[3], g[3], lv[3], sl[3], r4a, r4b, r4, g_clog = 0.0;
    int gating, obs_outside, hold_obs, ekf_outside, feed, gps, i, d[3], d_clog;
    adf_observer backup;
    int catch_up;
    if (!(dt > 0.0 && isfinite(dt))) {
        if (msg) snprintf(msg, len, "dt: the sample time must be a positive number of "
                          "seconds, got %g", dt);
        return ADF_BAD_DT;
    }
    s->time = floor((s->time + dt) * 1e9 + 0.5) / 1e9;  /* to the nanosecond, as Python */
    if (!adf_inputs_ok(in, c->v_max, c->n_max)) { reject(s, dt, out); return ADF_REJECTED; }
    gps = in->gps_valid != 0;
    rho = adf_isa_density(in->h_p);

    /* --- residual generators: R2 (37) first (it may refuse the sample), then R1 (17) */
    step_dt = dt + s->pending_dt;
    backup = s->obs;
    catch_up = step_dt > MAX_SUBSTEP + dt;  /* Python copies the observer only then */
    gating = !s->gates.released;
    obs_outside = c->observer_gate > 0.0 && fabs(in->v_pitot - s->obs.u_hat) > c->observer_gate;
    hold_obs = s->hold_observer || (!s->gates.released && obs_outside);
    while (step_dt > MAX_SUBSTEP + dt) {
        if (adf_observer_update(&s->obs, in->v_pitot, in->theta, in->n_prop, MAX_SUBSTEP, rho,
                                in->alpha, hold_obs, &r_obs) != 0) {
            s->obs = backup; reject(s, dt, out); return ADF_REJECTED;
        }
        step_dt -= MAX_SUBSTEP;
    }
    if (adf_observer_update(&s->obs, in->v_pitot, in->theta, in->n_prop, step_dt, rho,
                            in->alpha, hold_obs, &r_obs) != 0) {
        if (catch_up) s->obs = backup;
        reject(s, dt, out);
        return ADF_REJECTED;
    }
    s->pending_dt = 0.0;
    v_thrust = s->obs.v_thrust;
    r_ekf = adf_ekf_update(&s->ekf, in->v_pitot, in->v_gps, in->psi_gps, s->hold_ekf, gps,
                           gating ? c->ekf_gate : 0.0);
    v_gps2air = s->ekf.v_gps2air;
    if (!isfinite(v_gps2air)) v_gps2air = v_thrust;
    ekf_outside = gps && c->ekf_gate > 0.0 &&
                  r_ekf * r_ekf > c->ekf_gate * c->ekf_gate * s->ekf.innovation_var;
    /* InnovationGates.update */
    if (!(obs_outside || ekf_outside)) { s->gates.gated_time = 0.0; s->gates.released = 0; }
    else if (!((s->hold_ekf || s->hold_observer) || s->gates.released)) {
        s->gates.gated_time += dt;
        s->gates.released = s->gates.gated_time >= s->gates.timeout;
    }

    /* --- floating threshold: gust intensity of the pitot's first differences (4.2) */
    adf_gust_update(&s->gust, in->v_pitot);
    factor = adf_gust_factor(&s->gust);
    remember(s);

    /* --- channels (v2_channels): residual -> whitening (Fig. 8) -> detectors; slopes (47) */
    x[0] = gps ? r_ekf : 0.0;
    x[1] = r_obs;
    x[2] = gps ? v_gps2air - v_thrust : 0.0;  /* (38) */
    feed = s->time > c->settle_time;
    if (feed && gps) feed_course(s, in->psi_gps);  /* the turn gate follows R1/R3's samples */
    for (i = 0; i < 3; i++) {
        int live = i == 1 || gps;
        if (feed && live) {
            double w = adf_whitener_update(&s->white[i], x[i]);
            adf_glr_update(&s->step[i], w);
            adf_glr_update(&s->ramp[i], w);
            if (i < 2) adf_glr_update(&s->step_kf[i], w);
            if (i == 1) adf_jump_update(&s->jump, x[i]);  /* the raw residual */
            if (i == 2) adf_jump_update(&s->gps_jump, in->v_gps);  /* the ground speed */
        }
        sl[i] = live ? adf_slope_update(&s->slope[i], s->time, x[i]) : 0.0;
        lv[i] = s->slope[i].level;
    }
    if (feed && s->drift_on)  /* the adaptation drift follows the observer's Theta_uu */
        adf_drift_update(&s->drift, s->obs.theta_uu);
    if (feed && gps) adf_vdrop_update(&s->clog, in->v_pitot, in->v_gps);  /* clog (4.3) */
    else if (feed) adf_jump_reset(&s->gps_jump);  /* V2Channels.gps_lost: no fix, forget */
    for (i = 0; i < 3; i++) {  /* V2Channels.channel: largest stat / factor / threshold */
        double v, gi = -1.0, size = 0.0;
        int onset = 0, gated = i != 1;  /* TURN_GATED: step/ramp GLRs of R1 and R3 */
        if (gated && s->span_step > c->v2_turn_gate_rad) {  /* V2Channels._gated */
            if (0.0 > gi) { gi = 0.0; size = 0.0; onset = 0; }
        } else {
            v = s->step[i].statistic / factor / c->thr_step_huber[i];
            if (v > gi) { gi = v; size = s->step[i].estimate; onset = s->step[i].onset; }
        }
        if (gated && s->span_ramp > c->v2_turn_gate_rad) {
            if (0.0 > gi) { gi = 0.0; size = 0.0; onset = 0; }
        } else if ((v = s->ramp[i].statistic / factor / c->thr_ramp_huber[i]) > gi) {
            gi = v; size = s->ramp[i].estimate * (s->ramp[i].onset + 1);
            onset = s->ramp[i].onset;
        }
        if (i < 2) {
            v = s->step_kf[i].statistic / factor / c->thr_step_kf[i];
            if (v > gi) { gi = v; size = s->step_kf[i].estimate; onset = s->step_kf[i].onset; }
        }
        if (i > 0) {  /* the persistent jump (a step: its size, its onset; not gated) */
            const adf_jump *jp = i == 1 ? &s->jump : &s->gps_jump;
            v = jp->statistic / factor / (i == 1 ? c->thr_jump : c->thr_gps_jump);
            if (v > gi) { gi = v; size = jp->estimate; onset = jp->onset; }
        }
        if (i == 1 && s->drift_on) {  /* R2's channel: the adaptation drift, no size in m/s
                                         (its estimate is a change of Theta_uu) */
            v = s->drift.statistic / factor / c->thr_drift;
            if (v > gi) { gi = v; size = 0.0; onset = s->drift.onset; }
        }
        g[i] = gi;
        s->size[i] = size;
        s->onset[i] = onset;
    }
    g_clog = s->clog.statistic / factor / c->thr_clog;
    {
        const double gammas[4] = {c->gamma[0], c->gamma[1], c->gamma[2], c->gamma_clog};
        const double gg[4] = {g[0], g[1], g[2], g_clog};
        double hold[4];
        for (i = 0; i < 4; i++) hold[i] = c->hold_fraction * gammas[i];
        for (i = 0; i < 3; i++) d[i] = g[i] >= gammas[i];
        d_clog = g_clog >= gammas[3];

        /* --- decision (RayDecisionLogic; Sections VIII, IX) */
        r4a = (lv[0] / c->r4_r_axis) * (lv[0] / c->r4_r_axis) +
              (sl[0] / c->r4_rdot_axis) * (sl[0] / c->r4_rdot_axis);  /* (48) */
        r4b = (lv[1] / c->r4_r_axis) * (lv[1] / c->r4_r_axis) +
              (sl[1] / c->r4_rdot_axis) * (sl[1] / c->r4_rdot_axis);
        r4 = r4a > r4b ? r4a : r4b;
        if (!s->alarm) {
            s->hold_ekf = gg[0] >= hold[0];
            s->hold_observer = gg[1] >= hold[1];
            if (s->hold_ekf || s->hold_observer || gg[2] >= hold[2] || gg[3] >= hold[3])
                fire(s, gg, gammas);
            else
                s->fired = 0;  /* the suspicion episode ended without an alarm */
            if (alarm_due(s->fired, c->alarm_rule)) {
                int rollback = 0;
                s->alarm = 1;
                s->alarm_count++;
                s->normal_restored = 0;
                isolate_vector(s, x, 1);
                s->hold_ekf = s->hold_observer = 1;
                /* the wind EKF back to its state before the earliest onset of the fired
                 * residual channels (it absorbed part of a slow fault before the hold) */
                for (i = 0; i < 3; i++)
                    if ((s->fired & (1 << (i + 1))) && s->onset[i] + 1 > rollback)
                        rollback = s->onset[i] + 1;
                if (rollback) {
                    recall(s, rollback);
                    /* V2Channels.drift_reference: the drift took part in the alarm, so the
                     * observer's Theta_uu goes back to its frozen reference and u_hat to
                     * the rolled-back EKF's airspeed (9) */
                    if (s->drift_on && s->drift.count == s->drift.horizon + s->drift.reference
                        && !(s->drift.statistic / factor < c->thr_drift)) {
                        s->obs.theta_uu = adf_drift_reference(&s->drift);
                        if (gps) s->obs.u_hat = wind_measurement(&s->ekf, in->v_gps,
                                                                 in->psi_gps);
                    }
                }
                s->normal_time = 0.0;
                s->normal_course_lo = s->normal_course_hi = NAN;
                s->alarm_time = 0.0;
            }
        } else {
            int h0 = gg[0] < gammas[0] && gg[1] < gammas[1] && gg[2] < gammas[2] &&
                     gg[3] < gammas[3];
            s->alarm_time += dt;
            if (s->alarm_time <= c->isolation_time) { fire(s, gg, gammas); isolate_vector(s, x, 0); }
            int turned = 0;
            if (r4 <= 1.0 && h0) {
                /* RayDecisionLogic._turned: a fault isolated as GPS returns only once its
                 * normal period spans v2_gps_return_turn_rad of course (a stale held wind
                 * cancels a GPS velocity error on one course, not over half a turn) */
                double course = s->course_has ? s->course_u : NAN;
                s->normal_time += dt;
                if (isnan(s->normal_course_lo)) {
                    s->normal_course_lo = s->normal_course_hi = course;
                } else if (!isnan(course)) {
                    if (course < s->normal_course_lo) s->normal_course_lo = course;
                    if (course > s->normal_course_hi) s->normal_course_hi = course;
                }
                turned = s->fault_code != ADF_FAULT_GPS_WIND ||
                         s->normal_course_hi - s->normal_course_lo >= c->v2_gps_return_turn_rad;
            } else {
                s->normal_time = 0.0;
                s->normal_course_lo = s->normal_course_hi = NAN;
            }
            if (s->normal_time >= c->reset_confirm_time && turned) {
                s->alarm = 0;
                s->fault_code = ADF_FAULT_NONE;
                s->confidence = 0.0;
                s->hold_ekf = s->hold_observer = 0;
                s->normal_restored = 1;
                s->fired = 0;
                s->normal_time = 0.0;
                s->normal_course_lo = s->normal_course_hi = NAN;
            }
        }
    }

    {
        adf_outputs *o = &s->last;
        o->r1 = x[0]; o->r2 = x[1]; o->r3 = x[2];
        o->g1 = g[0]; o->g2 = g[1]; o->g3 = g[2]; o->r4 = r4;
        o->alarm = s->alarm; o->fault_code = s->fault_code;
        o->adaptation_hold = s->hold_ekf || s->hold_observer;
        o->normal_restored = s->normal_restored;
        o->wind_speed = s->ekf.v_w; o->wind_dir = s->ekf.psi_w; o->pitot_scale = s->ekf.a;
        o->u_hat = s->obs.u_hat; o->theta_uu = s->obs.theta_uu;
        o->v_gps2air = v_gps2air; o->v_thrust = v_thrust;
        o->d1 = d[0]; o->d2 = d[1]; o->d3 = d[2]; o->input_ok = 1;
        o->turbulence_factor = factor;
        o->isolation_confidence = s->confidence;
        o->g_clog = g_clog; o->d_clog = d_clog;
        o->fault_size_r1 = s->size[0]; o->fault_size_r2 = s->size[1];
        o->fault_size_r3 = s->size[2];
        *out = *o;
    }
    return ADF_OK;
}

/* ------------------------------------------------------------------ fields by name */
#include <stddef.h>
typedef struct { const char *name; size_t offset; int is_int; } field_entry;
#define F(n) {#n, offsetof(adf_config, n), 0}
#define FN(name, member) {name, offsetof(adf_config, member), 0}
static const field_entry FIELDS[] = {
    F(mass), F(wing_area), F(prop_diameter), F(k_t0), F(k_t1),
    {"observer_model", offsetof(adf_config, observer_model), 1},
    F(observer_gain), F(theta_uu0), F(theta_uualpha0), F(adaptation_gain), F(n_max),
    F(u_max), F(theta_uu_max), F(theta_uualpha_max), F(alpha_max), F(observer_gate),
    F(ekf_gate), F(gate_timeout), F(ekf_q_wind_speed), F(ekf_q_wind_dir), F(ekf_q_scale),
    F(ekf_r), F(wind_speed0), F(wind_dir0), F(pitot_scale0), F(ekf_p0_wind_speed),
    F(ekf_p0_wind_dir), F(ekf_p0_scale), F(settle_time),
    FN("r1_ar1", ar[0][0]), FN("r1_ar2", ar[0][1]), FN("r2_ar1", ar[1][0]),
    FN("r2_ar2", ar[1][1]), FN("r3_ar1", ar[2][0]), FN("r3_ar2", ar[2][1]),
    FN("gamma1", gamma[0]), FN("gamma2", gamma[1]), FN("gamma3", gamma[2]),
    F(hold_fraction), F(isolation_time),
    {"slope_window", offsetof(adf_config, slope_window), 1},
    F(r4_r_axis), F(r4_rdot_axis), F(reset_confirm_time), F(v_max),
    F(v2_step_window_s), F(v2_ramp_window_s), F(v2_huber_c), F(v2_turn_gate_rad),
    F(v2_gust_tau_s),
    F(v2_gust_clip), F(v2_gust_p_ref),
    FN("r1_sigma", sigma[0]), FN("r2_sigma", sigma[1]), FN("r3_sigma", sigma[2]),
    FN("threshold_r1_step_huber", thr_step_huber[0]),
    FN("threshold_r2_step_huber", thr_step_huber[1]),
    FN("threshold_r3_step_huber", thr_step_huber[2]),
    FN("threshold_r1_ramp_huber", thr_ramp_huber[0]),
    FN("threshold_r2_ramp_huber", thr_ramp_huber[1]),
    FN("threshold_r3_ramp_huber", thr_ramp_huber[2]),
    FN("threshold_r1_step_kf", thr_step_kf[0]), FN("threshold_r2_step_kf", thr_step_kf[1]),
    F(clog_ratio), F(clog_block_s), F(clog_min_window_s), F(clog_max_window_s),
    FN("threshold_clog_variance_drop", thr_clog), F(gamma_clog), F(v2_sample_time),
    F(v2_gps_return_turn_rad),
    {"alarm_rule", offsetof(adf_config, alarm_rule), 1},
    F(v2_jump_persist_s), F(v2_jump_reference_s), FN("threshold_r2_jump", thr_jump),
    FN("threshold_r3_gps_jump", thr_gps_jump),
    F(v2_drift_horizon_s), F(v2_drift_reference_s), F(v2_drift_average_s), F(v2_drift_sigma),
    FN("threshold_r2_theta_drift", thr_drift),
};
#undef F
#undef FN
#define NFIELDS (sizeof FIELDS / sizeof FIELDS[0])

int adf_config_set(adf_config *cfg, const char *name, double value) {
    size_t i;
    for (i = 0; i < NFIELDS; i++) {
        if (strcmp(FIELDS[i].name, name) == 0) {
            char *base = (char *)cfg + FIELDS[i].offset;
            if (FIELDS[i].is_int) *(int *)base = (int)value;
            else *(double *)base = value;
            return 0;
        }
    }
    return -1;
}

int adf_config_get(const adf_config *cfg, const char *name, double *value) {
    size_t i;
    for (i = 0; i < NFIELDS; i++) {
        if (strcmp(FIELDS[i].name, name) == 0) {
            const char *base = (const char *)cfg + FIELDS[i].offset;
            *value = FIELDS[i].is_int ? (double)*(const int *)base : *(const double *)base;
            return 0;
        }
    }
    return -1;
}

int adf_detector_statistics(const adf_state *s, double *out, int n) {
    const double f = adf_gust_factor(&s->gust), gate = s->cfg.v2_turn_gate_rad;
    const int step_closed = s->span_step > gate, ramp_closed = s->span_ramp > gate;
    double v[12];
    int i, k = 0;
    for (i = 0; i < 3; i++) {  /* V2_DETECTORS: r1, r2, r3 (TURN_GATED: R1's, R3's GLRs) */
        v[k++] = i != 1 && step_closed ? 0.0 : s->step[i].statistic / f;
        v[k++] = i != 1 && ramp_closed ? 0.0 : s->ramp[i].statistic / f;
        if (i < 2) v[k++] = s->step_kf[i].statistic / f;
        if (i == 1) v[k++] = s->jump.statistic / f;
        if (i == 2) v[k++] = s->gps_jump.statistic / f;
    }
    v[k++] = s->clog.statistic / f;
    if (s->drift_on) v[k++] = s->drift.statistic / f;
    for (i = 0; i < k && i < n; i++) out[i] = v[i];
    return k;
}

const char *adf_config_field(int i) { return i >= 0 && (size_t)i < NFIELDS ? FIELDS[i].name : NULL; }
size_t adf_config_size(void) { return sizeof(adf_config); }

/* A whole trace in one call (for callers such as ctypes that pay per call): x holds the
 * seven real inputs signal-major (x[j * n + k], adf_inputs order), gps the fix flags;
 * records receives n adf_outputs.  Returns the number of samples done (n, or the index of
 * a sample refused with ADF_BAD_DT / ADF_BAD_CONFIG). */
long adf_run_trace(adf_state *s, const double *x, const int *gps, long n, double dt,
                   adf_outputs *records, char *msg, size_t len) {
    long k;
    for (k = 0; k < n; k++) {
        adf_inputs in;
        int rc;
        in.v_pitot = x[k]; in.v_gps = x[n + k]; in.psi_gps = x[2 * n + k];
        in.theta = x[3 * n + k]; in.n_prop = x[4 * n + k]; in.alpha = x[5 * n + k];
        in.h_p = x[6 * n + k]; in.gps_valid = gps[k];
        rc = adf_step(s, &in, dt, &records[k], msg, len);
        if (rc == ADF_BAD_DT || rc == ADF_BAD_CONFIG) return k;
    }
    return n;
}
