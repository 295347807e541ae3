"""Metabolic energy rate (supplement §3; Anderson 1999 and Bhargava et al. 2004).

Per MTU, in W: activation heat Ȧ, maintenance heat Ṁ, shortening heat Ṡ and positive
mechanical work Ẇ; the whole body adds a basal rate B = 1.51 W/kg × mass.

Shortening heat: we use Ṡ = 0.25 F_CE (−v_CE) while shortening and 0 while lengthening, the
form of Anderson & Pandy (1999) that the supplement builds on (Bhargava et al. 2004 use a
force-dependent coefficient; Umberger et al. 2003 a fibre-type one; the constant 0.25 is the
choice the paper's own reference makes).
"""

from __future__ import annotations

import numpy as np
from numba import njit

BASAL_W_PER_KG = 1.51
SHORTENING_COEFF = 0.25
#: Model 2 charges the PD servos' positive work at this efficiency [ours]: they stand for
#: muscles the model lacks (arms, trunk, the hips' coronal and transverse muscles), and muscle
#: does positive work at about 25 % efficiency (Margaria 1968).
SERVO_WORK_EFFICIENCY = 0.25


@njit(cache=True)
def activation_heat(u, mass, lam):
    """Ȧ = mass [40 λ sin(πu/2) + 133 (1 − λ)(1 − cos(πu/2))] (supplement eq. 12, 15)."""
    return mass * (
        40.0 * lam * np.sin(0.5 * np.pi * u) + 133.0 * (1.0 - lam) * (1.0 - np.cos(0.5 * np.pi * u))
    )


@njit(cache=True)
def g_length(l_ce_norm):
    """g(l̃_CE): the fibre-length dependence of the maintenance heat (supplement eq. 14)."""
    if l_ce_norm < 0.5:
        return 0.5
    if l_ce_norm < 1.0:
        return l_ce_norm
    if l_ce_norm < 1.5:
        return -2.0 * l_ce_norm + 3.0
    return 0.0


@njit(cache=True)
def maintenance_heat(a, l_ce_norm, mass, lam):
    """Ṁ = mass g(l̃) [74 λ sin(πa/2) + 111 (1 − λ)(1 − cos(πa/2))] (supplement eq. 13, 16)."""
    return (
        mass
        * g_length(l_ce_norm)
        * (
            74.0 * lam * np.sin(0.5 * np.pi * a)
            + 111.0 * (1.0 - lam) * (1.0 - np.cos(0.5 * np.pi * a))
        )
    )


@njit(cache=True)
def shortening_heat(f_ce, v_ce):
    """Ṡ = 0.25 F_CE (−v_CE) while shortening (v_CE < 0), else 0."""
    if v_ce >= 0.0:
        return 0.0
    return SHORTENING_COEFF * f_ce * (-v_ce)


@njit(cache=True)
def positive_work(f_ce, v_ce):
    """Ẇ = F_CE (−v_CE) while shortening: positive mechanical work only."""
    if v_ce >= 0.0:
        return 0.0
    return f_ce * (-v_ce)


@njit(cache=True)
def muscle_rate(u, a, l_ce_norm, f_ce, v_ce, mass, lam):
    """Total metabolic rate of one MTU (W)."""
    return (
        activation_heat(u, mass, lam)
        + maintenance_heat(a, l_ce_norm, mass, lam)
        + shortening_heat(f_ce, v_ce)
        + positive_work(f_ce, v_ce)
    )


@njit(cache=True)
def muscle_rate_delivered(u, a, l_ce_norm, f_ce, v_ce, mass, lam, rho):
    """Model 2: the rate with the shortening heat and positive work charged for the work the
    joint receives. The MTU's length changes by ρ·r per radian while its torque is r·F (Geyer &
    Herr's geometry, kept), so the joint receives 1/ρ times the work the fibre does; both
    work-related terms are scaled by 1/ρ (an explicit correction [ours], docs/model.md)."""
    return (
        activation_heat(u, mass, lam)
        + maintenance_heat(a, l_ce_norm, mass, lam)
        + (shortening_heat(f_ce, v_ce) + positive_work(f_ce, v_ce)) / rho
    )


@njit(cache=True)
def rate(model, u, a, l_ce_norm, f_ce, v_ce, mass, lam, rho):
    """The rate of the given model revision: model 1 charges the fibre's work, model 2 the
    joint's (`muscle_rate_delivered`)."""
    if model < 2:
        return muscle_rate(u, a, l_ce_norm, f_ce, v_ce, mass, lam)
    return muscle_rate_delivered(u, a, l_ce_norm, f_ce, v_ce, mass, lam, rho)


def basal_rate(body_mass: float) -> float:
    return BASAL_W_PER_KG * body_mass
