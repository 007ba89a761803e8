"""Equations of motion: 3-DOF point mass in wind axes with a roll loop, engine and fuel.

The aircraft moves relative to the mean air mass with airspeed V, flight-path angle gamma and
heading psi; turbulence and gusts change only the relative flow (forces), as in Etkin's
treatment of flight in a moving atmosphere. Along the flight path, (18) of the paper becomes::

    m dV/dt     = F_T cos(alpha_b) - D cos(eps) + L sin(eps) - m g sin(gamma) - m dW/dt . x
    m V dgamma/dt = F_up cos(phi) - m g cos(gamma)
    m V cos(gamma) dpsi/dt = F_up sin(phi)                    (coordinated turn)
    F_up = L cos(eps) + D sin(eps) + F_T sin(alpha_b)

with eps = atan(w_r / u_r) the vertical angle of the relative flow (gust angle of attack).
The pitch loop is fast and exact: it sets the body angle of attack alpha_b from the lift
balance that gives the commanded dgamma/dt = (gamma_c - gamma) / tau_gamma; a vertical gust
then changes the true angle of attack to alpha_b + eps (the actual normal load factor is
limited to -n_max/2 .. n_max by the pitch loop). Bank follows a roll loop (aileron
servo, first-order roll mode) whose gains are scheduled on the MEASURED dynamic pressure, so a
pitot under-reading raises the loop gain (the mechanism that makes the paper's aircraft leave
the envelope in a turn).

Everything here is plain floats, tuples and ``math`` so that the same source runs as Python
(the reference) and, unchanged, under ``numba.njit`` (see :mod:`airspeed_fdi.plant.backend`).
"""

from __future__ import annotations

import math

# --- state indices
X_N, X_E, X_H, X_V, X_GAM, X_PSI, X_PHI, X_P, X_AIL, X_NPROP, X_THR, X_FUEL = range(12)
N_STATE = 12

# --- parameter tuple indices (built by airspeed_fdi.plant.flight.pack_params)
(P_MASS_EMPTY, P_S, P_CLA, P_A0, P_CD0, P_K, P_TAU_R, P_PDA, P_TAU_A, P_AIL_MAX, P_VD,
 P_D, P_KT0, P_KT1, P_KT2, P_KQ0, P_KQ1, P_KQ2, P_JMAX, P_INERTIA, P_QPK, P_NPK, P_NW,
 P_IDLE, P_NMAX, P_F0, P_F1, P_TAU_E, P_BSFC, P_TAU_GAM, P_KPHI, P_KP, P_G, P_NZ_MAX) = range(34)
N_PARAM = 34

# --- per-sample input indices (held over one sensor sample)
(U_GAM_C, U_PHI_C, U_THR_C, U_KSCHED, U_KT_SCALE, U_KQ_SCALE, U_ENG_SCALE, U_RHO, U_WN,
 U_WE, U_DWN_DH, U_DWE_DH, U_H0) = range(13)
N_INPUT = 13

# --- indices of the tuple returned by aero()
(A_VREL, A_ALPHA_B, A_ALPHA_T, A_BETA, A_THRUST, A_DRAG, A_LIFT, A_FX, A_FUP, A_J,
 A_QE, A_QP, A_MASS, A_WX, A_WY, A_WZ) = range(16)

TWO_PI = 2.0 * math.pi


def aero(y, u, p, tu, tv, tw, gn, ge, gd):
    """Forces and flow angles at state ``y`` (see module docstring); returns a 16-tuple.

    ``tu, tv, tw``: Dryden turbulence [m/s] in path axes (x along V, z down);
    ``gn, ge, gd``: discrete gust [m/s] in north-east-down axes.
    """
    f = forces(y, u, p, tu, tv, tw, gn, ge, gd)
    beta = math.asin(f[A_BETA] / f[A_VREL])
    return (f[0], f[1], f[2], beta, f[4], f[5], f[6], f[7], f[8], f[9], f[10], f[11], f[12],
            f[13], f[14], f[15])


def forces(y, u, p, tu, tv, tw, gn, ge, gd):
    """:func:`aero` without the sideslip angle, which the derivative does not need: entry
    ``A_BETA`` holds the lateral relative flow v_r [m/s] instead (beta = asin(v_r / v_rel))."""
    v = max(y[X_V], 1.0)
    gam = y[X_GAM]
    psi = y[X_PSI]
    phi = y[X_PHI]
    n = y[X_NPROP]
    mass = p[P_MASS_EMPTY] + max(y[X_FUEL], 0.0)
    cg = math.cos(gam)
    sg = math.sin(gam)
    cp = math.cos(psi)
    sp = math.sin(psi)
    # wind perturbation (turbulence + gust) in path axes
    gh = gn * cp + ge * sp
    wx = tu + cg * gh - sg * gd
    wy = tv - gn * sp + ge * cp
    wz = tw + sg * gh + cg * gd
    # relative flow: aircraft velocity relative to the local air, path axes
    ur = v - wx
    vr = -wy
    wr = -wz
    r_xz = math.sqrt(ur * ur + wr * wr)
    vrel = math.sqrt(r_xz * r_xz + vr * vr)
    se = wr / r_xz
    ce = ur / r_xz
    eps = math.atan2(wr, ur)
    rho = u[U_RHO]
    # propeller (1): advance ratio on the axial inflow, non-linear k_T(J), k_Q(J)
    d = p[P_D]
    n_pos = max(n, 1e-3)
    j = max(ur, 0.0) / (n_pos * d)
    jc = min(j, p[P_JMAX])
    kt = (p[P_KT0] + (p[P_KT1] + p[P_KT2] * jc) * jc) * u[U_KT_SCALE]
    kq = (p[P_KQ0] + (p[P_KQ1] + p[P_KQ2] * jc) * jc) * u[U_KQ_SCALE]
    rn2 = rho * n * abs(n)
    d2 = d * d
    thrust = kt * rn2 * d2 * d2
    q_prop = kq * rn2 * d2 * d2 * d
    # lift balance: body angle of attack that gives the commanded flight-path rate
    cphi = max(math.cos(phi), 0.1)
    gdot_c = (u[U_GAM_C] - gam) / p[P_TAU_GAM]
    f_up_req = mass * (v * gdot_c + p[P_G] * cg) / cphi
    qs_nom = 0.5 * rho * v * v * p[P_S]
    alpha_b = (f_up_req + qs_nom * p[P_CLA] * p[P_A0]) / (qs_nom * p[P_CLA] + thrust)
    # aerodynamic forces in the disturbed flow
    alpha_t = alpha_b + eps
    qs = 0.5 * rho * vrel * vrel * p[P_S]
    cl = p[P_CLA] * (alpha_t - p[P_A0])
    # the pitch loop limits the actual normal load factor to -n_max/2 .. n_max
    cl_lim = p[P_NZ_MAX] * mass * p[P_G] / qs
    if cl > cl_lim or cl < -0.5 * cl_lim:
        cl = min(max(cl, -0.5 * cl_lim), cl_lim)
        alpha_t = p[P_A0] + cl / p[P_CLA]
        alpha_b = alpha_t - eps
    lift = qs * cl
    drag = qs * (p[P_CD0] + p[P_K] * cl * cl)
    sa = math.sin(alpha_b)
    ca = math.cos(alpha_b)
    fx = thrust * ca - drag * ce + lift * se
    f_up = thrust * sa + lift * ce + drag * se
    # engine torque
    x = (n - p[P_NPK]) / p[P_NW]
    q_max = p[P_QPK] * (1.0 - x * x)
    if n > p[P_NMAX]:
        q_max *= max(0.0, 1.0 - (n - p[P_NMAX]) / 2.0)
    q_max = max(q_max, 0.0)
    if y[X_FUEL] <= 0.0:
        q_max = 0.0
    thr = min(max(y[X_THR], 0.0), 1.0)
    q_eng = (p[P_IDLE] + (1.0 - p[P_IDLE]) * thr) * q_max * u[U_ENG_SCALE]
    return (vrel, alpha_b, alpha_t, vr, thrust, drag, lift, fx, f_up, j, q_eng, q_prop,
            mass, wx, wy, wz)


def derivative(y, u, p, tu, tv, tw, gn, ge, gd):
    """dy/dt of the 12 states (see module docstring)."""
    a = forces(y, u, p, tu, tv, tw, gn, ge, gd)
    v = max(y[X_V], 1.0)
    gam = y[X_GAM]
    psi = y[X_PSI]
    phi = y[X_PHI]
    n = y[X_NPROP]
    mass = a[A_MASS]
    g = p[P_G]
    cg = math.cos(gam)
    sg = math.sin(gam)
    cp = math.cos(psi)
    sp = math.sin(psi)
    # mean wind seen along the path changes with altitude (shear): -dW/dt term
    hdot = v * sg
    dwn = u[U_DWN_DH] * hdot
    dwe = u[U_DWE_DH] * hdot
    wdot_x = cg * (dwn * cp + dwe * sp)
    wdot_y = -dwn * sp + dwe * cp
    # (18) along the path, lift balance normal to it, coordinated turn
    vdot = a[A_FX] / mass - g * sg - wdot_x
    gamdot = (a[A_FUP] * math.cos(phi) - mass * g * cg) / (mass * v)
    psidot = (a[A_FUP] * math.sin(phi) / mass - wdot_y) / (v * max(cg, 0.1))
    # roll loop: servo, roll mode; gains scheduled on measured q (u[U_KSCHED])
    vd = p[P_VD]
    ail_c = u[U_KSCHED] * (p[P_KPHI] * (u[U_PHI_C] - phi) - p[P_KP] * y[X_P])
    ail_c = min(max(ail_c, -p[P_AIL_MAX]), p[P_AIL_MAX])
    aildot = (ail_c - y[X_AIL]) / p[P_TAU_A]
    pdot = (p[P_PDA] * y[X_AIL] * v / vd - y[X_P]) / (p[P_TAU_R] * vd / v)
    # shaft torque balance and throttle lag
    q_f = (p[P_F0] + p[P_F1] * n) * min(max(n, 0.0), 1.0)
    ndot = (a[A_QE] - a[A_QP] - q_f) / (TWO_PI * p[P_INERTIA])
    if n <= 0.0 and ndot < 0.0:
        ndot = 0.0
    thrdot = (u[U_THR_C] - y[X_THR]) / p[P_TAU_E]
    fueldot = -p[P_BSFC] * TWO_PI * max(n, 0.0) * a[A_QE] if y[X_FUEL] > 0.0 else 0.0
    # kinematics over ground: air-relative velocity plus mean wind at the current altitude
    dh = y[X_H] - u[U_H0]
    ndot_pos = v * cg * cp + u[U_WN] + u[U_DWN_DH] * dh
    edot_pos = v * cg * sp + u[U_WE] + u[U_DWE_DH] * dh
    return (ndot_pos, edot_pos, hdot, vdot, gamdot, psidot, y[X_P], pdot, aildot, ndot,
            thrdot, fueldot)


def _add(y, k, h):
    return (y[0] + h * k[0], y[1] + h * k[1], y[2] + h * k[2], y[3] + h * k[3],
            y[4] + h * k[4], y[5] + h * k[5], y[6] + h * k[6], y[7] + h * k[7],
            y[8] + h * k[8], y[9] + h * k[9], y[10] + h * k[10], y[11] + h * k[11])


def _rk4_combine(y, k1, k2, k3, k4, h6):
    return (y[0] + h6 * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0]),
            y[1] + h6 * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1]),
            y[2] + h6 * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2]),
            y[3] + h6 * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3]),
            y[4] + h6 * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4]),
            y[5] + h6 * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5]),
            y[6] + h6 * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6]),
            y[7] + h6 * (k1[7] + 2.0 * (k2[7] + k3[7]) + k4[7]),
            y[8] + h6 * (k1[8] + 2.0 * (k2[8] + k3[8]) + k4[8]),
            y[9] + h6 * (k1[9] + 2.0 * (k2[9] + k3[9]) + k4[9]),
            y[10] + h6 * (k1[10] + 2.0 * (k2[10] + k3[10]) + k4[10]),
            y[11] + h6 * (k1[11] + 2.0 * (k2[11] + k3[11]) + k4[11]))


def advance(y, u, p, tu, tv, tw, gn, ge, gd, k0, nsub, dt):
    """``nsub`` classical RK4 steps of ``dt`` from ``y``; disturbances held per step at k0+i.

    ``tu..gd`` are sequences indexed by internal step (lists for the Python backend, arrays
    for numba). Returns the new state tuple.
    """
    h2 = 0.5 * dt
    h6 = dt / 6.0
    for i in range(nsub):
        k = k0 + i
        a, b, c, e, f, g = tu[k], tv[k], tw[k], gn[k], ge[k], gd[k]
        k1 = derivative(y, u, p, a, b, c, e, f, g)
        k2 = derivative(_add(y, k1, h2), u, p, a, b, c, e, f, g)
        k3 = derivative(_add(y, k2, h2), u, p, a, b, c, e, f, g)
        k4 = derivative(_add(y, k3, dt), u, p, a, b, c, e, f, g)
        y = _rk4_combine(y, k1, k2, k3, k4, h6)
    return y
