"""Hill-type muscle-tendon units (supplement §2, Table 1; element forms of Geyer & Herr 2010).

Eight MTUs per leg act on the sagittal hip, knee and ankle. Each has a contractile element (CE)
with force-length f_l and force-velocity f_v relations, parallel elements (HPE against stretch,
LPE against collapse) and a compliant series element (the tendon, SE). The state is the fibre
length l_CE; each step we solve the force balance for f_v, invert it for v_CE and integrate.

Force balance (Geyer & Herr's form, chosen because it stays well conditioned when a·f_l is
small): F_SE + F_LPE = (a F0 f_l + F_HPE) f_v, so f_v = (F_SE + F_LPE) / (a F0 f_l + F_HPE).

Integration: backward (implicit) Euler on l_CE, solved per MTU by a safeguarded Newton
iteration. At large lengthening speeds f_v saturates and the explicit update becomes stiff; the
implicit one is unconditionally stable, which is what lets the whole model run at a 1 ms step
(``tests/sim/test_muscles.py`` shows it agrees with a 0.1 ms reference).
"""

from __future__ import annotations

import numpy as np
from numba import njit

MUSCLES = ("SOL", "TA", "GAS", "VAS", "HAM", "RF", "GLU", "HFL")
N_PER_LEG = len(MUSCLES)
N_MUSCLES = 2 * N_PER_LEG
SOL, TA, GAS, VAS, HAM, RF, GLU, HFL = range(N_PER_LEG)

# Joints a muscle crosses, as columns of the geometry table.
HIP, KNEE, ANKLE = 0, 1, 2
JOINTS = ("hip", "knee", "ankle")

# Element constants (Geyer & Herr 2010; supplement §2).
W = 0.56  # f_l width
C = np.log(0.05)  # f_l(1 ± w) = 0.05
K_FV = 5.0  # f_v curvature
N_FV = 1.5  # f_v eccentric force enhancement
EPS_REF = 0.04  # tendon reference strain
V_MAX = 10.0  # in optimal fibre lengths per second
TAU_ACT = 0.01  # activation time constant (s)
U_MIN = 0.01  # excitation bounds
U_MAX = 1.0

# Table 1: F0 (N), l_opt (m), l_slack (m), mass (kg), lambda (type I fraction), rho.
_TABLE = {
    "SOL": (4000.0, 0.037, 0.243, 0.63, 0.81, 0.5),
    "TA": (800.0, 0.056, 0.225, 0.19, 0.70, 0.7),
    "GAS": (1500.0, 0.047, 0.374, 0.30, 0.54, 0.7),
    "VAS": (6000.0, 0.075, 0.215, 1.90, 0.50, 0.7),
    "HAM": (3000.0, 0.094, 0.290, 1.20, 0.44, 0.7),
    "RF": (1000.0, 0.075, 0.281, 0.32, 0.423, 0.7),
    "GLU": (1500.0, 0.103, 0.122, 0.65, 0.50, 0.5),
    "HFL": (2000.0, 0.103, 0.094, 0.87, 0.50, 0.5),
}
PI = np.pi
# Geometry per joint: (sign, r, phi_M, phi_R); sign +1 where the MTU extends the joint (its
# action opposes positive = flexion/dorsiflexion), -1 where it flexes it, 0 where it does not
# cross. Angles in our convention (hip/knee flexion +, ankle dorsiflexion +), Table 1.
_GEOM = {
    "SOL": {ANKLE: (+1, 0.047, PI / 2 - 1.92, PI / 2 - 1.40)},
    "TA": {ANKLE: (-1, 0.037, PI / 2 - 1.40, PI / 2 - 1.92)},
    "GAS": {
        KNEE: (-1, 0.047, PI - 2.44, PI - 2.88),
        ANKLE: (+1, 0.047, PI / 2 - 1.92, PI / 2 - 1.40),
    },
    "VAS": {KNEE: (+1, 0.056, PI - 2.88, PI - 2.18)},
    "HAM": {HIP: (+1, 0.075, 0.0, PI - 2.71), KNEE: (-1, 0.047, 0.0, 0.0)},
    "RF": {HIP: (-1, 0.094, 0.0, 0.0), KNEE: (+1, 0.056, PI - 2.88, PI - 2.18)},
    "GLU": {HIP: (+1, 0.094, 0.0, PI - 2.62)},
    "HFL": {HIP: (-1, 0.094, 0.0, 0.0)},
}

# Columns of the per-muscle parameter array.
P_F0, P_LOPT, P_LSLACK, P_MASS, P_LAMBDA, P_RHO = range(6)
N_PARAM_COLS = 6


def muscle_names() -> list[str]:
    return [f"{m}_{s}" for s in ("l", "r") for m in MUSCLES]


def muscle_tables(mass_scale: float = 1.0, length_scale: float = 1.0):
    """Per-MTU parameters (16 × 6) and geometry (16 × 3 joints × 4: sign, r, phi_M, phi_R).

    Forces scale with body mass^(2/3), lengths and moment arms with leg length [ours]; muscle
    masses scale with force × length so that the metabolic model stays consistent.
    """
    params = np.zeros((N_MUSCLES, N_PARAM_COLS))
    geom = np.zeros((N_MUSCLES, 3, 4))
    f_scale = mass_scale ** (2.0 / 3.0)
    for side in range(2):
        for i, name in enumerate(MUSCLES):
            k = side * N_PER_LEG + i
            f0, lopt, lslack, mass, lam, rho = _TABLE[name]
            params[k] = (
                f0 * f_scale,
                lopt * length_scale,
                lslack * length_scale,
                mass * f_scale * length_scale,
                lam,
                rho,
            )
            for j, (sign, r, phim, phir) in _GEOM[name].items():
                geom[k, j] = (sign, r * length_scale, phim, phir)
    return params, geom


@njit(cache=True, fastmath=False)
def f_l(l_ce_norm):
    """Force-length: exp(c |(l̃ - 1)/w|³) (Geyer & Herr 2010, eq. in supplement §2)."""
    x = abs((l_ce_norm - 1.0) / W)
    return np.exp(C * x * x * x)


@njit(cache=True)
def f_v(v_norm):
    """Force-velocity, ṽ = v_CE / v_max, shortening ṽ < 0 (Geyer & Herr 2010)."""
    if v_norm < 0.0:
        return (1.0 + v_norm) / (1.0 - K_FV * v_norm)
    return N_FV + (N_FV - 1.0) * (v_norm - 1.0) / (7.56 * K_FV * v_norm + 1.0)


@njit(cache=True)
def f_v_inverse(fv):
    """ṽ for a force-velocity factor, clamped to [0, N] so that ṽ stays in [-1, 1]."""
    if fv <= 0.0:
        return -1.0
    if fv < 1.0:
        return (fv - 1.0) / (1.0 + K_FV * fv)
    if fv >= N_FV:
        return 1.0
    return (1.0 - fv) / ((fv - N_FV) * 7.56 * K_FV - (N_FV - 1.0))


@njit(cache=True)
def f_se(l_se, l_slack, f0):
    """Series elastic element (tendon): F0 ((l̃_SE - 1)/ε_ref)² beyond slack."""
    e = (l_se / l_slack - 1.0) / EPS_REF
    if e <= 0.0:
        return 0.0
    return f0 * e * e


@njit(cache=True)
def f_hpe(l_ce_norm, f0):
    """High parallel element: resists stretch beyond l_opt."""
    if l_ce_norm <= 1.0:
        return 0.0
    x = (l_ce_norm - 1.0) / W
    return f0 * x * x


@njit(cache=True)
def f_lpe(l_ce_norm, f0):
    """Low parallel element: keeps the CE from collapsing below 1 - w."""
    if l_ce_norm >= 1.0 - W:
        return 0.0
    x = (1.0 - W - l_ce_norm) / (W / 2.0)
    return f0 * x * x


@njit(cache=True)
def mtu_length(geom_k, lopt, lslack, rho, q_hip, q_knee, q_ankle):
    """l_MTU = l_opt + l_slack + Σ_j Δ_j(θ_j) (supplement eq. 11): the compiled loop's
    `mtu_length_and_arms`, with its constant part computed here."""
    sines = reference_sines(geom_k.reshape((1, geom_k.shape[0], geom_k.shape[1])))[0]
    return mtu_length_and_arms(
        geom_k, lopt, lslack, rho, sines, q_hip, q_knee, q_ankle, np.empty(3)
    )


@njit(cache=True)
def moment_arm(geom_k, j, theta):
    """Moment arm: r at the hip, r cos(θ - φ_M) at knee and ankle (without the sign)."""
    r = geom_k[j, 1]
    if j == 0:
        return r
    return r * np.cos(theta - geom_k[j, 2])


@njit(cache=True)
def reference_sines(geom):
    """sin(φ_R − φ_M) of every MTU at every joint (0 where it does not cross): the constant
    part of eq. 11, for `mtu_length_and_arms`."""
    out = np.zeros((geom.shape[0], 3))
    for k in range(geom.shape[0]):
        for j in range(1, 3):
            if geom[k, j, 0] != 0.0:
                out[k, j] = np.sin(geom[k, j, 3] - geom[k, j, 2])
    return out


@njit(cache=True)
def mtu_length_and_arms(geom_k, lopt, lslack, rho, sines_k, q_hip, q_knee, q_ankle, arms):
    """l_MTU (eq. 11) and `moment_arm` at every joint in one pass, as the compiled loop uses
    them: one sine and one cosine of θ − φ_M per joint the MTU crosses (none for the others,
    whose arm is 0), with the reference sines (`reference_sines`) computed once."""
    length = lopt + lslack
    for j in range(3):
        sign = geom_k[j, 0]
        if sign == 0.0:
            arms[j] = 0.0
            continue
        r = geom_k[j, 1]
        theta = q_hip if j == 0 else (q_knee if j == 1 else q_ankle)
        if j == 0:
            length += sign * rho * r * (theta - geom_k[j, 3])
            arms[j] = r
        else:
            x = theta - geom_k[j, 2]
            length += sign * rho * r * (np.sin(x) - sines_k[j])
            arms[j] = r * np.cos(x)
    return length


@njit(cache=True)
def ce_velocity(l_ce, l_mtu, a, f0, lopt, lslack):
    """v_CE (m/s) from the force balance at fibre length l_ce."""
    ln = l_ce / lopt
    fse = f_se(l_mtu - l_ce, lslack, f0)
    num = fse + f_lpe(ln, f0)
    den = a * f0 * f_l(ln) + f_hpe(ln, f0)
    if den < 1e-9 * f0:
        den = 1e-9 * f0
    return f_v_inverse(num / den) * V_MAX * lopt


@njit(cache=True)
def integrate_fibre(l_ce, l_mtu, a, f0, lopt, lslack, dt):
    """One backward-Euler step of dl_CE/dt = v_CE(l_CE): solve l - l_old - dt v(l) = 0.

    The residual is continuous and bracketed by l_old ± dt v_max (since |ṽ| ≤ 1), so Newton
    steps that leave the bracket fall back to bisection: never NaN, always converges.
    """
    vmax = V_MAX * lopt
    lo = l_ce - dt * vmax
    hi = l_ce + dt * vmax
    lo = max(lo, 0.05 * lopt)
    x = l_ce + dt * ce_velocity(l_ce, l_mtu, a, f0, lopt, lslack)
    if x < lo:
        x = lo
    if x > hi:
        x = hi
    tol = 1e-10 * lopt
    h = 1e-7 * lopt
    for _ in range(30):
        r = x - l_ce - dt * ce_velocity(x, l_mtu, a, f0, lopt, lslack)
        if abs(r) < tol:
            return x
        if r > 0.0:
            hi = x
        else:
            lo = x
        rp = x + h - l_ce - dt * ce_velocity(x + h, l_mtu, a, f0, lopt, lslack)
        d = (rp - r) / h
        step_ok = False
        if d > 1e-12:
            xn = x - r / d
            if lo < xn < hi:
                x = xn
                step_ok = True
        if not step_ok:
            x = 0.5 * (lo + hi)
        if hi - lo < tol:
            return x
    return x


@njit(cache=True)
def mtu_forces(l_ce, l_mtu, a, f0, lopt, lslack, v_ce):
    """(F_MTU = F_SE, F_CE) at a given state."""
    ln = l_ce / lopt
    fse = f_se(l_mtu - l_ce, lslack, f0)
    fce = a * f0 * f_l(ln) * f_v(v_ce / (V_MAX * lopt))
    return fse, fce


def equilibrium_fibre_length(l_mtu, a, f0, lopt, lslack):
    """Fibre length at which the MTU is static (v_CE = 0): F_SE + F_LPE = a F0 f_l + F_HPE.

    Used for the initial state [ours]: starting every fibre in equilibrium avoids the force
    transient a start at l_opt would give.
    """
    lo, hi = 0.2 * lopt, min(2.0 * lopt, l_mtu - 0.5 * lslack)
    if hi <= lo:
        return lo

    def g(lc):
        ln = lc / lopt
        return f_se(l_mtu - lc, lslack, f0) + f_lpe(ln, f0) - a * f0 * f_l(ln) - f_hpe(ln, f0)

    glo, ghi = g(lo), g(hi)
    if glo * ghi > 0:
        return lopt if abs(glo) > abs(ghi) and ghi < 0 else (hi if ghi > 0 else lo)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        gm = g(mid)
        if (gm > 0) == (glo > 0):
            lo, glo = mid, gm
        else:
            hi = mid
    return 0.5 * (lo + hi)
