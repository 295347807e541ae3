"""The human-likeness figures on hand-made recordings, where each figure is known."""

import numpy as np
import pytest

from worker.sim import SimConfig, gaitcycle, param_space, simulate
from worker.sim import humanlike as hl
from worker.sim.muscles import MUSCLES

BANDS = hl.load_bands()


def _cycle(signal_curves):
    return {
        side: {
            "strides": 2,
            **{k: {"mean": list(v), "sd": [0.0] * len(v)} for k, v in signal_curves.items()},
        }
        for side in ("left", "right")
    }


def test_band_coverage_counts_the_samples_inside_the_band():
    hip = BANDS["hip_flexion_deg"]
    inside = hip["mean"]
    # the band's mean is inside everywhere; 100° off is inside nowhere
    cov = hl.band_coverage(
        _cycle({"hip_flexion_lab_deg": inside, "knee_flexion_deg": inside + 100}), BANDS
    )
    assert cov["hip"] == 1.0
    assert cov["knee"] == 0.0
    assert cov["ankle"] is None  # no curve, no figure
    # inside for the first 40 of 101 samples only
    half = np.where(np.arange(101) < 40, inside, inside + 100)
    assert hl.band_coverage(_cycle({"hip_flexion_lab_deg": half}), BANDS)["hip"] == pytest.approx(
        40 / 101
    )


def test_the_lab_pelvis_frame_is_the_bands_mean_pelvis_tilt():
    # the lab's pelvis frame is the model's pitched forward by the bands' cycle-mean tilt
    tilt = BANDS["pelvis_tilt_deg"]["mean"]
    assert abs(gaitcycle.LAB_PELVIS_PITCH_DEG + float(np.mean(tilt))) < 0.05


def test_hip_and_pelvis_are_judged_in_the_lab_frame_and_the_pelvis_is_not_scored():
    # a model whose thigh swings like the human's, with its pelvis upright: in its own frame the
    # hip reads 9° less flexed than the band's mean and the pelvis 9° less anteriorly tilted
    t = np.round(np.arange(0, 4.001, 0.01), 6)
    alpha = gaitcycle.LAB_PELVIS_PITCH_DEG
    hip_band = BANDS["hip_flexion_deg"]["mean"]
    tilt_band = BANDS["pelvis_tilt_deg"]["mean"]
    phase = (t % 1.0) * 100.0
    hip = np.interp(phase, np.arange(101), hip_band) - alpha
    tilt = np.interp(phase, np.arange(101), tilt_band) + alpha
    zeros = np.zeros_like(t)
    traj = {
        "time": t.tolist(),
        "joint_angles_deg": {
            **{
                f"{j}_{s}": zeros.tolist()
                for j in ("knee_flexion", "ankle_dorsiflexion")
                for s in "lr"
            },
            "hip_flexion_l": hip.tolist(),
            "hip_flexion_r": hip.tolist(),
            "pelvis_tilt": tilt.tolist(),
            "pelvis_list": zeros.tolist(),
            "pelvis_rotation": zeros.tolist(),
        },
        "grf_bw": {"left_vertical": zeros.tolist(), "right_vertical": zeros.tolist()},
        "muscles": {
            kind: {f"{m}_{s}": zeros.tolist() for m in MUSCLES for s in "lr"}
            for kind in ("activation", "metabolic_power")
        },
    }
    strikes = {"left": [0.0, 1.0, 2.0, 3.0], "right": [0.0, 1.0, 2.0, 3.0]}
    cycle = gaitcycle.gait_cycle_averages(traj, strikes)
    events = {"heel_strikes": strikes, "toe_offs": {"left": [], "right": []}}
    f = hl.figures(traj, cycle, events, {}, gait="walk", target_speed=1.25, mass=70.0, bands=BANDS)
    assert f["band_coverage"]["hip"] > 0.97
    assert f["band_coverage"]["pelvis_tilt"] > 0.97
    assert f["band_coverage_model_frame"]["hip"] < 0.5
    assert f["band_coverage_model_frame"]["pelvis_tilt"] < 0.5
    assert "band_hip" in f["score_parts"] and "band_pelvis_tilt" not in f["score_parts"]


def test_closeness():
    assert hl.closeness(1.2, 1.0, 1.3) == 1.0
    # 0.26 above 1.3, tolerance 0.65: 1 − 0.4
    assert hl.closeness(1.56, 1.0, 1.3) == pytest.approx(0.6)
    assert hl.closeness(2.0, 1.0, 1.3) == 0.0
    assert hl.closeness(None, 1.0, 1.3) == 0.0


def test_low_pass_keeps_slow_signals_and_removes_fast_ones():
    t = np.arange(0, 4, 0.01)
    slow = np.sin(2 * np.pi * 1.0 * t)
    fast = 0.5 * np.sin(2 * np.pi * 40.0 * t)
    y = hl.low_pass(slow + fast, 100.0)
    assert np.max(np.abs(y[50:-50] - slow[50:-50])) < 0.02


def _recording():
    """4 s at 100 Hz; left heel strikes at 1, 2, 3 s, toe-offs 0.6 s later; the knee at
    5 + 15 sin(π (t − hs)/0.6) in stance; vertical GRF a 1.2 BW half-sine in stance; the COM
    4 cm up and down once a second."""
    t = np.round(np.arange(0, 4.001, 0.01), 6)
    knee = np.full_like(t, 40.0)
    grf = np.zeros_like(t)
    for hs in (1.0, 2.0, 3.0):
        w = (t >= hs) & (t <= hs + 0.6)
        phase = (t[w] - hs) / 0.6
        knee[w] = 5.0 + 15.0 * np.sin(np.pi * phase)
        grf[w] = 1.2 * np.sin(np.pi * phase)
    zeros = np.zeros_like(t).tolist()
    traj = {
        "time": t.tolist(),
        "joint_angles_deg": {"knee_flexion_l": knee.tolist(), "knee_flexion_r": knee.tolist()},
        "grf_bw": {"left_vertical": grf.tolist(), "right_vertical": zeros},
        "com": {
            "x": (1.3 * t).tolist(),
            "y": zeros,
            "z": (0.95 + 0.02 * np.cos(2 * np.pi * t)).tolist(),
        },
    }
    events = {
        "heel_strikes": {"left": [1.0, 2.0, 3.0], "right": []},
        "toe_offs": {"left": [1.6, 2.6, 3.6], "right": []},
    }
    metrics = {"stride_frequency_hz": 1.0, "stride_length_m": 1.3, "cost_of_transport": 3.2}
    return traj, events, metrics


def test_figures_of_a_hand_made_recording():
    traj, events, metrics = _recording()
    f = hl.figures(traj, {}, events, metrics, gait="walk", target_speed=1.3, mass=70.0, bands=BANDS)
    assert f["cadence_steps_per_min"] == pytest.approx(120.0)
    assert f["stance_knee_flexion_peak_deg"] == pytest.approx(20.0, abs=0.05)
    assert f["stance_knee_flexion_min_deg"] == pytest.approx(5.0)
    assert f["peak_grf_raw_bw"] == pytest.approx(1.2, abs=1e-3)
    # a 0.6 s half-sine passes a 15 Hz low-pass nearly unchanged
    assert f["peak_grf_filtered_bw"] == pytest.approx(1.2, abs=0.02)
    assert f["com_vertical_excursion_m"] == pytest.approx(0.04, abs=1e-3)
    assert f["cost_of_transport"] == 3.2
    # human ranges at 1.3 m/s: stride 0.9 + 0.4 × 1.3 = 1.42 m ± 8 %, cadence 120 × 1.3 / 1.42
    # = 109.86 ± 8 % (up to 118.65): 120 is 1.35 above, of a tolerance of 59.32
    parts = f["score_parts"]
    assert parts["stride_length_m"] == pytest.approx(1 - (1.42 * 0.92 - 1.3) / (0.5 * 1.42 * 0.92))
    hi = 1.08 * 120 * 1.3 / 1.42
    assert parts["cadence_steps_per_min"] == pytest.approx(1 - (120 - hi) / (0.5 * hi))
    assert parts["peak_grf_filtered_bw"] == 1.0
    assert f["score"] == pytest.approx(100 * np.mean(list(parts.values())))


def test_a_hyperextended_stance_knee_scores_nothing():
    traj, events, metrics = _recording()
    knee = np.asarray(traj["joint_angles_deg"]["knee_flexion_l"]) - 10.0  # dips to −5°
    traj["joint_angles_deg"]["knee_flexion_l"] = knee.tolist()
    f = hl.figures(traj, {}, events, metrics, gait="walk", target_speed=1.3, mass=70.0, bands=BANDS)
    assert f["stance_knee_flexion_min_deg"] == pytest.approx(-5.0)
    assert f["score_parts"]["stance_knee_flexion_min_deg"] == 0.0


def test_a_recorded_rollout_carries_its_figures():
    c = SimConfig(planar=True, duration=1.5, record=True)
    r = simulate(param_space(c).initial, c)
    assert r.human is not None and 0.0 <= r.human["score"] <= 100.0
    # joint moments: muscles + stops + passive damping; the recorded signals line up in time
    n = len(r.trajectories["time"])
    assert len(r.trajectories["joint_moments_nm"]["knee_flexion_l"]) == n
    assert len(r.trajectories["com"]["z"]) == n
    no_record = simulate(param_space(c).initial, c.replace(record=False))
    assert no_record.human is None
    assert no_record.cost == r.cost  # recording changes nothing


def test_gains_on_bounds_tell_a_bound_from_a_term_turned_off():
    space = param_space(SimConfig())
    values = dict(space.initial)
    values["c_d_sp"] = space.upper["c_d_sp"]  # a placement gain at its bound
    values["G_GLU"] = 0.0  # a reflex turned off
    values["p_VAS"] = 0.01  # a pre-stimulation at the excitation minimum
    assert hl.gains_on_bounds(values, space) == ["c_d_sp"]
    floors = set(hl.gains_on_bounds(values, space, floors=True))
    assert {"G_GLU", "p_VAS"} <= floors and "c_d_sp" not in floors
    # the supplement's own pre-stimulations of 0.01 sit at that floor too
    assert "p_SOL" in floors


def test_the_toes_hard_range_load_is_recorded_where_the_toes_reach_it():
    from worker.optimize.library import load_controller

    ctrl = load_controller("walk-1.25-rev3")
    c = ctrl.config(duration=3.0, record=True)
    r = simulate(ctrl.values, c)
    hard = np.asarray(r.trajectories["stop_torques_nm"]["hard"]["toe_extension_l"])
    toe = np.asarray(r.trajectories["joint_angles_deg"]["toe_extension_l"])
    assert len(hard) == len(toe)
    # the range (0–30°) pushes back only at its ends, and this gait's push-off reaches the top
    assert np.all(hard[(toe > 1.0) & (toe < 29.0)] == 0.0)
    at_top = toe >= 30.0
    assert at_top.any() and np.all(hard[at_top] <= 0.0) and hard[at_top].min() < -5.0
    toe_load = r.human["stops_in_stance_nm"]["toe"]
    assert toe_load["soft"] == 0.0 and toe_load["hard"] > 1.0


def _human_knee_recording():
    """The bands' mean knee curve, strides of 1.1 s for 4.4 s, toe-off at 62 % of the cycle
    (where the band's vertical GRF ends)."""
    band = BANDS["knee_flexion_deg"]
    grf_band = BANDS["grf_vertical_bw"]["mean"]
    toe_off_pct = float(band["percent"][np.nonzero(grf_band > 0)[0][-1] + 1])
    stride = 1.1
    t = np.round(np.arange(0, 4.4001, 0.01), 6)
    phase = 100.0 * ((t % stride) / stride)
    knee = np.interp(phase, band["percent"], band["mean"])
    strikes = [1.1, 2.2, 3.3]
    traj = {
        "time": t.tolist(),
        "joint_angles_deg": {"knee_flexion_l": knee.tolist(), "knee_flexion_r": knee.tolist()},
        "grf_bw": {"left_vertical": [0.0] * len(t), "right_vertical": [0.0] * len(t)},
    }
    events = {
        "heel_strikes": {"left": strikes, "right": []},
        "toe_offs": {"left": [h + toe_off_pct / 100 * stride for h in strikes], "right": []},
    }
    return traj, events, band


def test_a_persons_knee_passes_the_stance_knee_criteria():
    # the human mean flexes to 19° in loading response and to 37–45° by toe-off (pre-swing):
    # the stance flexion peak is the first, which the 10–25° criterion is about
    traj, events, band = _human_knee_recording()
    f = hl.figures(traj, {}, events, {}, gait="walk", target_speed=1.25, mass=70.0, bands=BANDS)
    loading = band["mean"][band["percent"] <= 30]
    assert f["stance_knee_flexion_peak_deg"] == pytest.approx(float(loading.max()), abs=0.3)
    assert f["stance_knee_flexion_min_deg"] == pytest.approx(
        float(band["mean"][30:45].min()), abs=0.3
    )
    stance = band["mean"][band["percent"] <= 62]
    assert stance.max() > 30  # the toe-off angle, which is not the peak judged
    judged = dict(hl.criteria(f, "walk", 1.25))
    knee = {k: v for k, v in judged.items() if k.startswith("stance knee")}
    assert len(knee) == 2 and all(knee.values())


def test_the_walking_stance_peak_is_the_loading_one_and_running_takes_the_whole_stance():
    traj, events, _ = _recording()
    knee = np.asarray(traj["joint_angles_deg"]["knee_flexion_l"])
    t = np.asarray(traj["time"])
    # a knee that flexes to 50° in its last 10 % of stance (t − hs in 0.54–0.6 s)
    late = np.zeros_like(t, dtype=bool)
    for hs in (1.0, 2.0, 3.0):
        late |= (t >= hs + 0.545) & (t <= hs + 0.6)
    knee[late] = 50.0
    traj["joint_angles_deg"]["knee_flexion_l"] = knee.tolist()
    walk = hl.figures(traj, {}, events, metrics={}, gait="walk", target_speed=1.3, mass=70.0)
    run = hl.figures(traj, {}, events, metrics={}, gait="run", target_speed=3.0, mass=70.0)
    assert walk["stance_knee_flexion_peak_deg"] == pytest.approx(20.0, abs=0.05)
    assert run["stance_knee_flexion_peak_deg"] == pytest.approx(50.0)


def test_a_stance_shorter_than_one_sample_has_no_loading_peak():
    """A foot that touches down for 11 ms between two samples gives a stance with one sample
    in it and none in its loading part: it adds nothing to the peak and the figures stand."""
    traj, events, metrics = _recording()
    events["heel_strikes"]["left"].append(3.701)
    events["toe_offs"]["left"].append(3.712)
    f = hl.figures(traj, {}, events, metrics, gait="walk", target_speed=1.3, mass=70.0, bands=BANDS)
    assert f["stance_knee_flexion_peak_deg"] == pytest.approx(20.0, abs=0.05)
    assert f["stance_knee_flexion_min_deg"] == pytest.approx(5.0)
