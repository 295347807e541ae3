"""The reflex controller's laws and state transitions, on hand-made signals.

Parameters are the supplement's initial walking values (p_SOL = 0.01, G_SOL = 1.2, …); each
expected stimulation is worked out by hand in its comment.
"""

import numpy as np
import pytest

from worker.sim import SimConfig, param_space, servos
from worker.sim import muscles as mu
from worker.sim import reflexes as rx
from worker.sim.params import PIdx as P

PAR = param_space(SimConfig()).vector(param_space(SimConfig()).initial)


def _stim(st, fs=None, ls=None, **kw):
    signals = dict(
        pd_trunk=0.0,
        share=1.0,
        knee_d=0.3,
        dknee_d=0.0,
        load_other_d=0.0,
        pitch_d=0.105,
        thigh_d=0.0,
        dthigh_d=0.0,
        thigh_target=0.0,
    )
    signals.update(kw)
    u = np.zeros(mu.N_PER_LEG)
    fs = np.zeros(mu.N_PER_LEG) if fs is None else np.asarray(fs, float)
    ls = np.full(mu.N_PER_LEG, 0.5) if ls is None else np.asarray(ls, float)
    rx.stimulate(u, st, PAR, fs, ls, *signals.values())
    return dict(zip(mu.MUSCLES, u, strict=True))


def test_stance_force_feedback_and_tibialis_inhibition():
    fs = np.zeros(8)
    fs[mu.SOL], fs[mu.GAS], fs[mu.VAS] = 0.5, 0.4, 0.3
    ls = np.full(8, 0.5)
    ls[mu.TA] = 0.82
    u = _stim(rx.STANCE, fs, ls)
    assert u["SOL"] == pytest.approx(0.01 + 1.2 * 0.5)  # p + G_SOL F̃_SOL
    assert u["GAS"] == pytest.approx(0.01 + 1.1 * 0.4)
    assert u["VAS"] == pytest.approx(0.08 + 1.2 * 0.3)
    # p + G_TA (l̃ − H_TA) − G_SOL,TA F̃_SOL = 0.01 + 1.1 × 0.10 − 0.4 × 0.5
    assert u["TA"] == pytest.approx(0.01 + 0.11 - 0.2)
    assert u["RF"] == pytest.approx(0.01)


def test_knee_overextension_inhibits_vasti_only_while_extending():
    # θ_EH = π − 2.97 = 0.1715927; knee at 0.1, extending: −2.0 × 0.0715927
    u = _stim(rx.STANCE, knee_d=0.1, dknee_d=-0.5)
    assert u["VAS"] == pytest.approx(0.08 - 2.0 * (np.pi - 2.97 - 0.1))
    assert _stim(rx.STANCE, knee_d=0.1, dknee_d=0.5)["VAS"] == pytest.approx(0.08)


def test_trunk_balance_goes_to_the_extensors_or_the_flexor_by_the_load_share():
    # K_p (Θ − θ_ref) + D_p Θ̇ = 1.91 × 0.1 + 0.2 × 0.5 = 0.291
    pd = rx.trunk_pd(PAR, 0.205, 0.5)
    assert pd == pytest.approx(0.291)
    u = _stim(rx.STANCE, pd_trunk=pd, share=0.25)
    assert u["HAM"] == pytest.approx(0.05 + 0.25 * 0.291)
    assert u["GLU"] == pytest.approx(0.05 + 0.25 * 0.291)
    assert u["HFL"] == pytest.approx(0.05)
    u = _stim(rx.STANCE, pd_trunk=-0.3, share=0.5)
    assert u["HFL"] == pytest.approx(0.05 + 0.15)
    assert u["GLU"] == pytest.approx(0.05)
    assert rx.load_share(0.3, 0.3, 0.9) == pytest.approx(0.3 / 1.200001)
    assert rx.load_share(2.0, 1.0, 0.0) == 1.0


def test_swing_initiation_adds_its_terms_to_stance():
    fs = np.zeros(8)
    fs[mu.VAS] = 0.3
    # VAS: p + G_VAS F̃ − s_VAS × contralateral load = 0.08 + 0.36 − 1.0 × 0.6
    u = _stim(rx.SWING_INIT, fs, load_other_d=0.6)
    assert u["VAS"] == pytest.approx(0.08 + 0.36 - 0.6)
    assert u["RF"] == pytest.approx(0.01 + 0.01)  # + s_RF
    assert u["GLU"] == pytest.approx(0.05 - 0.25)  # − s_GLU (clipped later, in the loop)
    assert u["HFL"] == pytest.approx(0.05 + 0.25)  # + s_HFL


def test_swing_retraction_and_hip_flexion():
    fs = np.zeros(8)
    fs[mu.HAM], fs[mu.GLU], fs[mu.SOL] = 0.5, 0.4, 0.9
    ls = np.full(8, 0.5)
    ls[mu.HFL], ls[mu.HAM] = 0.75, 0.95
    u = _stim(rx.SWING, fs, ls, pitch_d=0.205)
    assert u["HAM"] == pytest.approx(0.05 + 0.65 * 0.5)
    assert u["GLU"] == pytest.approx(0.05 + 0.5 * 0.4)
    assert u["SOL"] == pytest.approx(0.01)  # no force feedback in swing
    # p + k_θ (Θ − θ_ref) + G_HFL (l̃_HFL − H_HFL) − G_HAM,HFL (l̃_HAM − H_HAM,HFL)
    # = 0.05 + 1.15 × 0.1 + 0.5 × 0.10 − 4.0 × 0.10
    assert u["HFL"] == pytest.approx(0.05 + 0.115 + 0.05 - 0.4)


def test_stance_preparation_servos_hip_and_knee_with_muscles():
    # hip: K_p (θ_d − θ) − D_p θ̇ = 1.0 × (0.5 − 0.2) − 0.2 × 1.0 = 0.1 → HFL
    # knee: K_p (knee_target − knee) − D_p kneė = 1.0 × (0.1415927 − 0.5) − 0 → VAS 0.3584073
    u = _stim(rx.STANCE_PREP, thigh_target=0.5, thigh_d=0.2, dthigh_d=1.0, knee_d=0.5)
    assert u["HFL"] == pytest.approx(0.05 + 0.1)
    assert u["GLU"] == pytest.approx(0.05)
    assert u["VAS"] == pytest.approx(0.08 + (0.5 - (np.pi - 3.0)))
    assert u["HAM"] == pytest.approx(0.05)


def test_simbicon_thigh_target():
    # θ_d0 + c_d d + c_v v = (π − 2.8) + 0.5 × 0.1 + 0.2 × 1.25
    assert servos.thigh_target(1, PAR, 0.1, 1.25, 1.25) == pytest.approx(np.pi - 2.8 + 0.05 + 0.25)


def _next(st, **kw):
    args = dict(
        t=1.0,
        t_in=0.2,
        t_off=0.99,
        contact=True,
        other_landed=False,
        com_along=0.0,
        ankle_x=0.0,
        d_si_m=0.4,
        d_sp=-0.15,
    )
    args.update(kw)
    return rx.next_state(st, *args.values())


def test_state_transitions():
    # stance → swing initiation when the other leg lands, or the COM is d_SI past the ankle
    assert _next(rx.STANCE, other_landed=True)[0] == rx.SWING_INIT
    assert _next(rx.STANCE, com_along=0.41)[0] == rx.SWING_INIT
    assert _next(rx.STANCE, com_along=0.39) == (rx.STANCE, 1.0)  # still loaded: t_off = t
    # a stance foot off the ground for more than 20 ms has lifted off
    assert _next(rx.STANCE, contact=False, t_off=0.985)[0] == rx.STANCE
    assert _next(rx.STANCE, contact=False, t_off=0.975)[0] == rx.SWING
    assert _next(rx.SWING_INIT, contact=False)[0] == rx.SWING
    assert _next(rx.SWING_INIT)[0] == rx.SWING_INIT
    # swing → stance at a touchdown ahead of the COM, after 50 ms of swing
    assert _next(rx.SWING, ankle_x=0.1)[0] == rx.STANCE
    assert _next(rx.SWING, ankle_x=0.1, t_in=0.04, d_sp=0.2)[0] == rx.SWING
    assert _next(rx.SWING, ankle_x=-0.1, d_sp=0.2)[0] == rx.SWING  # a trailing scuff
    # swing → stance preparation once the ankle is d_SP ahead of the COM
    assert _next(rx.SWING, contact=False, ankle_x=-0.14)[0] == rx.STANCE_PREP
    assert _next(rx.SWING, contact=False, ankle_x=-0.16)[0] == rx.SWING
    assert _next(rx.STANCE_PREP)[0] == rx.STANCE
    assert _next(rx.STANCE_PREP, contact=False)[0] == rx.STANCE_PREP


def test_parameter_indices_are_the_named_ones():
    assert PAR[P.G_SOL] == 1.2 and PAR[P.p_VAS] == 0.08 and PAR[P.d_SP] == -0.15
