"""Whole rollouts: determinism, no NaN inside the bounds, malformed input, the task terms."""

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from worker.optimize.library import load_controller
from worker.sim import ParamError, SimConfig, load_params, param_space, simulate
from worker.sim.config import ConfigError

CONTROLLERS = Path(__file__).resolve().parents[2] / "data" / "controllers"

SHORT = SimConfig(planar=True, duration=0.6)
SHORT_3D = SimConfig(planar=False, duration=0.4)
DATA = Path(__file__).parent / "data"


def test_rollout_is_deterministic():
    v = param_space(SHORT_3D).initial
    a = simulate(v, SHORT_3D)
    b = simulate(v, SHORT_3D)
    assert a.cost == b.cost
    assert a.breakdown == b.breakdown
    assert a.metrics == b.metrics


def test_result_has_breakdown_metrics_and_events():
    r = simulate(param_space(SHORT).initial, SHORT)
    assert set(r.breakdown) == {"effort", "fall", "vel", "head", "headv", "torso", "foot"}
    assert r.cost == pytest.approx(sum(r.breakdown.values()))
    for k in (
        "distance_m",
        "mean_speed",
        "fall_time",
        "steps",
        "stride_length_m",
        "stride_frequency_hz",
        "cost_of_transport",
        "peak_grf_bw",
    ):
        assert k in r.metrics
    assert set(r.events) == {"heel_strikes", "toe_offs"}
    assert r.trajectories is None


def test_recording_at_100_hz():
    cfg = SHORT.replace(record=True, duration=0.5)
    r = simulate(param_space(cfg).initial, cfg)
    tr = r.trajectories
    n = len(tr["time"])
    assert n == pytest.approx(51, abs=1)
    assert np.allclose(np.diff(tr["time"]), 0.01)
    assert len(tr["joint_angles_deg"]["knee_flexion_l"]) == n
    assert len(tr["muscles"]["names"]) == 16
    assert len(tr["muscles"]["activation"]["SOL_l"]) == n
    assert np.array(tr["bodies"]["pos"]).shape == (n, 15, 3)
    assert max(tr["grf_bw"]["right_vertical"]) > 0.3  # the standing foot carries weight
    # recording does not change the rollout
    plain = simulate(param_space(cfg).initial, cfg.replace(record=False))
    assert plain.cost == r.cost


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=1), st.integers(0, 2**31 - 1))
def test_never_nan_inside_bounds(_, seed):
    cfg = SimConfig(planar=bool(seed % 2), duration=0.3)
    space = param_space(cfg)
    rng = np.random.default_rng(seed)
    v = {n: float(rng.uniform(space.lower[n], space.upper[n])) for n in space.free}
    r = simulate(v, cfg)
    assert math.isfinite(r.cost)
    assert all(math.isfinite(x) for x in r.breakdown.values())


def test_rejects_malformed_parameter_sets():
    space = param_space(SHORT)
    with pytest.raises(ParamError, match="bogus: unknown parameter"):
        simulate({"bogus": 1.0}, SHORT)
    with pytest.raises(ParamError, match="G_SOL: must be finite"):
        simulate({"G_SOL": float("nan")}, SHORT)
    with pytest.raises(ParamError, match="G_SOL: 99.0 is outside"):
        simulate({"G_SOL": 99.0}, SHORT)
    with pytest.raises(ParamError, match="expected a vector of"):
        space.from_normalized(np.zeros(space.n_free + 1))
    with pytest.raises(ParamError, match="mapping"):
        simulate(np.zeros(space.n_free), SHORT)


def test_rejects_bad_configuration():
    with pytest.raises(ConfigError, match="effort"):
        SimConfig(effort="happiness")
    with pytest.raises(ConfigError, match="duration"):
        SimConfig(duration=1e5)
    with pytest.raises(ConfigError, match="target_speed"):
        SimConfig(target_speed=float("nan"))


def test_normalization_round_trips():
    space = param_space(SimConfig())
    v = dict(space.initial)
    v["G_SOL"] = 2.0
    z = space.to_normalized(v)
    back = space.from_normalized(z)
    assert back["G_SOL"] == pytest.approx(2.0)
    lo, hi = space.normalized_bounds()
    assert np.all(lo <= z) and np.all(z <= hi)


def _passive(space):
    """Every excitation at its minimum, every servo off."""
    v = dict(space.initial)
    for n in space.names:
        if n.startswith("p_"):
            v[n] = 0.01
        elif n.startswith(("G_", "K_", "D_", "s_", "k", "c_")) or n in ("a_hip", "arm_coupling"):
            v[n] = 0.0
    return v


def test_passive_body_falls_and_pays_the_fall_penalty():
    cfg = SimConfig(planar=False, duration=3.0)
    r = simulate(_passive(param_space(cfg)), cfg)
    assert r.metrics["fell"]
    assert r.metrics["fall_time"] < 2.0
    # 100 for each 10 ms evaluation from the fall to the end
    remaining = (cfg.duration - r.metrics["fall_time"]) / 0.01
    assert r.breakdown["fall"] == pytest.approx(100 * remaining, rel=0.03)
    # and stopping early costs what simulating the fallen body to the end costs (up to the few
    # heel strikes of the fallen body, which are evaluation instants too)
    full = simulate(_passive(param_space(cfg)), cfg.replace(stop_on_fall=False))
    assert full.breakdown["fall"] == pytest.approx(r.breakdown["fall"], rel=0.05)
    assert full.breakdown["fall"] >= r.breakdown["fall"]


def test_standing_still_pays_the_velocity_term():
    values = load_params(DATA / "standing_planar.json")
    cfg = SimConfig(planar=True, duration=6.0, target_speed=1.25)
    r = simulate(values, cfg)
    assert not r.metrics["fell"]
    assert abs(r.metrics["distance_m"]) < 0.3
    # one K_vel of about Q(0 − 1.25) = 1.56 per second without a step
    assert r.breakdown["vel"] > 4 * 1.25**2
    slow = simulate(values, cfg.replace(target_speed=0.0))
    assert slow.breakdown["vel"] < 0.1 * r.breakdown["vel"]


@pytest.mark.parametrize("effort", ["metabolic", "activation", "torque"])
def test_effort_models(effort):
    cfg = SHORT.replace(effort=effort)
    r = simulate(param_space(cfg).initial, cfg)
    assert r.breakdown["effort"] > 0
    assert math.isfinite(r.breakdown["effort"])


def test_bootstrap_objective_prefers_walking_on_to_standing():
    """Under the bootstrap objective, standing still costs more than the same time walking
    forward; under the paper's, its terms are the same as ever."""
    standing = load_params(DATA / "standing_planar.json")
    cfg = SimConfig(planar=True, duration=4.0, objective="bootstrap")
    r = simulate(standing, cfg)
    assert set(r.breakdown) == {"effort", "fall", "vel", "progress"}
    assert r.breakdown["progress"] == pytest.approx(
        100 * (0.9 * 1.25 * 4.0 - r.metrics["distance_m"])
    )
    assert r.cost == pytest.approx(sum(r.breakdown.values()))
    with pytest.raises(ConfigError, match="objective"):
        SimConfig(objective="fun")


def test_paced_objective_is_the_papers_plus_the_distance_shortfall():
    """The paced cost adds 100 per metre short of (target − 0.05) × T to the paper's terms."""
    values = load_params(CONTROLLERS / "planar-walk-1.25.json")
    paper = simulate(values, SimConfig(planar=True, duration=2.0, target_speed=1.25))
    slow = simulate(
        values, SimConfig(planar=True, duration=2.0, target_speed=1.25, objective="paced")
    )
    fast = simulate(
        values, SimConfig(planar=True, duration=2.0, target_speed=3.0, objective="paced")
    )
    assert slow.breakdown["progress"] == 0.0  # it walks 1.28 m/s
    assert slow.cost == pytest.approx(paper.cost)
    distance = fast.metrics["distance_m"]
    assert fast.breakdown["progress"] == pytest.approx(100.0 * (2.95 * 2.0 - distance))
    for term in ("effort", "head", "torso", "foot", "fall"):
        assert term in fast.breakdown


def test_a_walk_judged_as_a_run_pays_for_every_step_without_flight():
    """The paced objective's flight term counts the heel strikes (after the first two) that
    come with a foot on the ground throughout since the previous one."""
    values = load_params(CONTROLLERS / "planar-walk-1.25.json")
    base = SimConfig(planar=True, duration=3.0, target_speed=1.25, objective="paced")
    walk = simulate(values, base)
    run = simulate(values, base.replace(gait="run"))
    strikes = run.metrics["steps"]
    grounded = round((1.0 - run.metrics["flight_fraction"]) * (strikes - 2))
    assert strikes > 3 and grounded >= 2
    assert "flight" not in walk.breakdown
    assert run.breakdown["flight"] == pytest.approx(10.0 * grounded)
    assert run.cost == pytest.approx(walk.cost + run.breakdown["flight"])
    # the library's run-3.0 flies in most steps once under way, and pays for the others only
    runner = load_controller("run-3.0")
    config = runner.config()
    assert config.gait == "run" and config.objective == "paced"
    flying = simulate(runner.values, config)
    rest = flying.metrics["steps"] - 2
    grounded = round((1.0 - flying.metrics["flight_fraction"]) * rest)
    assert 0 < grounded < rest / 4
    assert flying.breakdown["flight"] == pytest.approx(10.0 * grounded)


@pytest.mark.parametrize("heading", [0.0, 0.4, math.pi / 2, -2.5, math.pi])
def test_lean_and_roll_are_measured_along_the_heading(heading):
    """The trunk's and the thighs' lean (the reflexes' Θ and thigh angles) and the pelvis' roll
    (the hip's frontal servo) are angles in the heading's planes: a body leaning 0.2 rad
    forward and rolled 0.1 rad (left side up) reads so whatever the heading."""
    import mujoco

    from worker.sim import kernel as K

    q_yaw = np.array([math.cos(heading / 2), 0, 0, math.sin(heading / 2)])
    q_pitch = np.array([math.cos(0.1), 0, math.sin(0.1), 0])  # 0.2 rad about the body's y
    q_roll = np.array([math.cos(0.05), math.sin(0.05), 0, 0])  # 0.1 rad about its x
    q, out = np.zeros(4), np.zeros(4)
    mujoco.mju_mulQuat(q, q_yaw, q_pitch)
    xmat = np.zeros((1, 9))
    mujoco.mju_quat2Mat(xmat[0], q)
    ch, sh = math.cos(heading), math.sin(heading)
    assert K.pitch_of(xmat, 0, ch, sh) == pytest.approx(0.2, abs=1e-12)
    assert K.roll_of(xmat, 0, ch, sh) == pytest.approx(0.0, abs=1e-12)
    mujoco.mju_mulQuat(out, q_yaw, q_roll)
    mujoco.mju_quat2Mat(xmat[0], out)
    assert K.roll_of(xmat, 0, ch, sh) == pytest.approx(0.1, abs=1e-12)
    assert K.pitch_of(xmat, 0, ch, sh) == pytest.approx(0.0, abs=1e-12)


def test_a_walk_turned_half_round_walks_as_it_did():
    """Heading π mirrors x and y: the pyramidal friction cone and every measure are symmetric
    under it, so the shipped walk moves as at heading 0 (until the rounding of the turned
    coordinates has grown), instead of falling on a lean read backwards."""
    c = load_controller("walk-1.25-rev5-knee")
    from worker.optimize.library import validate_controller

    config = validate_controller(c).replace(duration=3.0, record=True)
    ahead, turned = simulate(c.values, config), simulate(c.values, config.replace(heading=math.pi))
    assert not turned.metrics["fell"]
    assert turned.cost == pytest.approx(ahead.cost, rel=1e-6)
    knee = "knee_flexion_l"
    a = np.asarray(ahead.trajectories["joint_angles_deg"][knee])
    b = np.asarray(turned.trajectories["joint_angles_deg"][knee])
    assert np.max(np.abs(a - b)) < 0.01
    tilt = np.asarray(ahead.trajectories["joint_angles_deg"]["pelvis_tilt"])
    turned_tilt = np.asarray(turned.trajectories["joint_angles_deg"]["pelvis_tilt"])
    assert np.max(np.abs(tilt - turned_tilt)) < 0.01  # the recording reads it along the heading too
