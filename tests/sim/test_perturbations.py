"""Perturbations (docs/model.md, "Perturbations"): pushes, slope, body changes, noise.

Each changes a rollout, and the same configuration (the same seed) gives the same result bit
for bit; a push of zero force changes nothing; bad input is a ConfigError naming the field.
Rollouts are short (≤ 1 s simulated).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from worker.optimize.library import load_controller
from worker.sim import ConfigError, SimConfig, build_model, simulate
from worker.sim import muscles as mu
from worker.sim.cli import simulate_main
from worker.sim.config import MUSCLE_NAMES, PERTURBATION_DEFAULTS, Push
from worker.sim.layout import BODY_NAMES
from worker.sim.rollout import _model, slope_gravity, strength_factors, terrain_heights

DURATION = 0.8


@pytest.fixture(scope="module")
def walker():
    c = load_controller("data/controllers/walk-1.25.json")
    return dict(c.values), c.config(duration=DURATION)


@pytest.fixture(scope="module")
def base(walker):
    values, config = walker
    return _key(simulate(values, config))


def _key(result) -> dict:
    d = result.to_dict()
    return {k: d[k] for k in ("cost", "breakdown", "metrics", "events")}


def _push(t=0.3, dur=0.1, force=(0.0, 0.0, 0.0), **kw):
    return {"time": t, "duration": dur, "force": list(force), **kw}


PERTURBATIONS = {
    "push forward": {"pushes": [_push(force=(100.0, 0.0, 0.0))]},
    "push backward": {"pushes": [_push(force=(-100.0, 0.0, 0.0))]},
    "push sideways": {"pushes": [_push(force=(0.0, 100.0, 0.0))]},
    "push on the pelvis, world frame": {
        "pushes": [_push(force=(0.0, -80.0, 0.0), body="pelvis", frame="world")]
    },
    "two pushes": {"pushes": [_push(force=(60.0, 0.0, 0.0)), _push(t=0.5, force=(0, 60.0, 0))]},
    "uphill": {"slope_deg": 5.0},
    "downhill": {"slope_deg": -5.0},
    "weak soleus": {"strength": {"SOL": 0.8}},
    "weak left plantarflexors": {"strength": {"plantarflexors_l": 0.7}},
    "stronger": {"strength": {"all": 1.2}},
    "backpack": {"extra_mass_torso": 5.0},
    "heavy legs": {"extra_mass_legs": 2.0},
    "heavier": {"mass": 79.2},
    "taller": {"stature": 1.85},
    "sensor noise": {"sensor_noise": 0.01, "noise_seed": 3},
    "motor noise": {"motor_noise": 0.05, "noise_seed": 3},
    "half time step": {"timestep": 0.0005},
    "uneven ground": {"terrain_roughness": 0.01, "terrain_seed": 2},
}


@pytest.mark.parametrize("changes", PERTURBATIONS.values(), ids=PERTURBATIONS.keys())
def test_each_perturbation_changes_the_rollout_deterministically(walker, base, changes):
    values, config = walker
    perturbed = config.replace(**changes)
    first = _key(simulate(values, perturbed))
    assert first != base
    assert first["cost"] != base["cost"]
    assert _key(simulate(values, perturbed)) == first


@pytest.mark.parametrize(
    "pushes",
    [
        [_push()],
        [_push(body="head", frame="world"), _push(t=0.0, dur=0.8, body="foot_r")],
        [_push(t=5.0)],  # after the rollout's end
    ],
    ids=["torso", "several bodies", "after the end"],
)
def test_a_push_of_zero_force_changes_nothing_bit_for_bit(walker, base, pushes):
    values, config = walker
    assert _key(simulate(values, config.replace(pushes=pushes))) == base


def test_a_push_acts_only_while_it_lasts(walker, base):
    values, config = walker
    late = _key(simulate(values, config.replace(pushes=[_push(t=0.75, force=(200, 0, 0))])))
    # the push starts at 0.75 s: until then nothing differs (the heel strikes before it)
    strikes = [t for ts in base["events"]["heel_strikes"].values() for t in ts if t < 0.75]
    got = [t for ts in late["events"]["heel_strikes"].values() for t in ts if t < 0.75]
    assert got == strikes
    assert late["metrics"]["distance_m"] > base["metrics"]["distance_m"]


def test_a_forward_push_moves_the_body_forward_and_a_backward_one_back(walker, base):
    values, config = walker
    fwd = simulate(values, config.replace(pushes=[_push(force=(150, 0, 0))]))
    back = simulate(values, config.replace(pushes=[_push(force=(-150, 0, 0))]))
    assert fwd.metrics["distance_m"] > base["metrics"]["distance_m"]
    assert back.metrics["distance_m"] < base["metrics"]["distance_m"]


def test_heading_frame_pushes_turn_with_the_heading(walker):
    values, config = walker
    h = math.pi / 2
    turned = config.replace(heading=h)
    heading = simulate(values, turned.replace(pushes=[_push(force=(0, 100, 0))]))
    # left of a heading of +90° is the world's -x
    world = simulate(values, turned.replace(pushes=[_push(force=(-100, 0, 0), frame="world")]))
    assert heading.cost == pytest.approx(world.cost, rel=1e-9)
    at_zero = simulate(values, config.replace(pushes=[_push(force=(0, 100, 0))]))
    at_zero_world = simulate(
        values, config.replace(pushes=[_push(force=(0, 100, 0), frame="world")])
    )
    assert _key(at_zero) == _key(at_zero_world)


def test_noise_depends_on_the_seed_only(walker):
    values, config = walker
    noisy = config.replace(sensor_noise=0.01, motor_noise=0.02, noise_seed=7)
    a = simulate(values, noisy)
    b = simulate(values, noisy.replace(noise_seed=8))
    assert a.cost != b.cost
    # recording cuts the rollout into 10 ms chunks: the noise must not depend on the chunks
    rec = simulate(values, noisy.replace(record=True))
    assert rec.cost == a.cost
    assert rec.metrics == a.metrics


def test_uneven_ground_depends_on_its_seed_and_roughness(walker):
    values, config = walker
    h = terrain_heights(0.01, 0)
    assert h.std() == pytest.approx(0.01, rel=0.05)
    assert np.all(h[:, :40] == 0.0)  # level at the start
    assert not np.array_equal(h, terrain_heights(0.01, 1))
    assert np.array_equal(terrain_heights(0.02, 0), np.clip(2 * h, -0.1, 0.1))
    rough = config.replace(terrain_roughness=0.02, terrain_seed=0)
    a = simulate(values, rough.replace(duration=1.0))
    b = simulate(values, rough.replace(duration=1.0, terrain_seed=1))
    assert a.cost != b.cost
    m = _model(rough.replace(heading=math.pi / 2))
    gid = m.geom("terrain").id
    assert m.geom_pos[gid, 0] == pytest.approx(0.0, abs=1e-12) and m.geom_pos[gid, 1] > 30
    assert m.geom_conaffinity[m.geom("floor").id] == 0
    # the plain model is untouched
    assert build_model(1.75, 72.0, False).nhfield == 0


def test_slope_gravity_pulls_back_uphill_and_keeps_its_magnitude():
    g = np.array([0.0, 0.0, -9.81])
    up = slope_gravity(5.0, 0.0, g)
    assert up[0] < 0 and up[1] == pytest.approx(0.0)
    assert np.linalg.norm(up) == pytest.approx(9.81)
    assert math.degrees(math.atan2(-up[0], -up[2])) == pytest.approx(5.0)
    down = slope_gravity(-5.0, math.pi / 2, g)
    assert down[1] > 0 and down[0] == pytest.approx(0.0, abs=1e-12)
    m = _model(SimConfig(slope_deg=5.0))
    assert m.opt.gravity[0] == pytest.approx(up[0])
    assert list(_model(SimConfig()).opt.gravity) == [0.0, 0.0, -9.81]


def test_uphill_is_slower_than_downhill(walker):
    values, config = walker
    up = simulate(values, config.replace(slope_deg=5.0))
    down = simulate(values, config.replace(slope_deg=-5.0))
    assert up.metrics["distance_m"] < down.metrics["distance_m"]


def test_strength_factors_multiply_and_name_sides_and_groups():
    names = mu.muscle_names()
    f = strength_factors(SimConfig(strength={"SOL": 0.8, "all": 0.5, "GAS_r": 2.0}))
    by = dict(zip(names, f, strict=True))
    assert by["SOL_l"] == pytest.approx(0.4) and by["SOL_r"] == pytest.approx(0.4)
    assert by["GAS_l"] == pytest.approx(0.5) and by["GAS_r"] == pytest.approx(1.0)
    assert by["TA_l"] == pytest.approx(0.5)
    g = dict(zip(names, strength_factors(SimConfig(strength={"plantarflexors": 0.7})), strict=True))
    assert g["SOL_l"] == g["GAS_r"] == pytest.approx(0.7)
    assert g["TA_l"] == g["VAS_r"] == 1.0
    one = dict(
        zip(names, strength_factors(SimConfig(strength={"hip_flexors_r": 0.5})), strict=True)
    )
    assert one["HFL_r"] == one["RF_r"] == pytest.approx(0.5)
    assert one["HFL_l"] == one["RF_l"] == 1.0
    assert list(strength_factors(SimConfig())) == [1.0] * len(names)
    assert tuple(MUSCLE_NAMES) == tuple(mu.MUSCLES)


def test_extra_mass_goes_to_the_torso_and_the_legs():
    plain = build_model(1.75, 72.0, False)
    m = _model(SimConfig(extra_mass_torso=5.0, extra_mass_legs=2.0))
    assert m.body_mass.sum() == pytest.approx(plain.body_mass.sum() + 5.0 + 2 * 2.0)
    assert m.body("torso").mass[0] == pytest.approx(plain.body("torso").mass[0] + 5.0)
    legs = ("thigh_l", "shank_l", "foot_l", "toes_l")
    assert sum(m.body(b).mass[0] for b in legs) == pytest.approx(
        sum(plain.body(b).mass[0] for b in legs) + 2.0
    )
    # the shared model is left as it was
    assert build_model(1.75, 72.0, False).body_mass.sum() == pytest.approx(plain.body_mass.sum())


def test_the_push_bodies_are_the_models():
    for planar in (False, True):
        m = build_model(1.75, 72.0, planar)
        assert tuple(m.body(b).name for b in range(1, m.nbody)) == BODY_NAMES


BAD = [
    ({"pushes": [_push(t=-0.5)]}, "pushes[0].time"),
    ({"pushes": [_push(), _push(dur=-0.1)]}, "pushes[1].duration"),
    ({"pushes": [_push(dur=0.0)]}, "pushes[0].duration"),
    ({"pushes": [_push(body="tail")]}, "pushes[0].body"),
    ({"pushes": [_push(frame="pelvis")]}, "pushes[0].frame"),
    ({"pushes": [_push(force=(1.0, 2.0))]}, "pushes[0].force"),
    ({"pushes": [_push(force=(math.nan, 0, 0))]}, "pushes[0].force"),
    ({"pushes": [_push(force=(1e5, 0, 0))]}, "pushes[0].force"),
    ({"pushes": [{"time": 1.0, "force": [0, 0, 0]}]}, "pushes[0].duration"),
    ({"pushes": [{**_push(), "colour": "red"}]}, "pushes[0].colour"),
    ({"pushes": "sideways"}, "pushes"),
    ({"slope_deg": 45.0}, "slope_deg"),
    ({"slope_deg": math.inf}, "slope_deg"),
    ({"strength": {"SOL": -0.2}}, "strength.SOL"),
    ({"strength": {"SOL": 0.0}}, "strength.SOL"),
    ({"strength": {"BICEPS": 1.0}}, "strength.BICEPS"),
    ({"strength": 3}, "strength"),
    ({"extra_mass_torso": -1.0}, "extra_mass_torso"),
    ({"extra_mass_legs": 500.0}, "extra_mass_legs"),
    ({"sensor_noise": -0.1}, "sensor_noise"),
    ({"motor_noise": 2.0}, "motor_noise"),
    ({"noise_seed": -1}, "noise_seed"),
    ({"noise_seed": 1.5}, "noise_seed"),
    ({"terrain_roughness": 0.5}, "terrain_roughness"),
    ({"terrain_roughness": -0.01}, "terrain_roughness"),
    ({"terrain_seed": -3}, "terrain_seed"),
]


@pytest.mark.parametrize(("changes", "field"), BAD, ids=[f for _, f in BAD])
def test_bad_perturbations_are_config_errors_naming_the_field(changes, field):
    with pytest.raises(ConfigError) as e:
        SimConfig(**changes)
    assert str(e.value).startswith(f"{field}:")


def test_an_unperturbed_configs_dict_is_unchanged_and_a_perturbed_one_round_trips():
    plain = SimConfig()
    assert not set(PERTURBATION_DEFAULTS) & set(plain.to_dict())
    assert not plain.perturbed
    c = SimConfig(
        pushes=[_push(force=(0, 50, 0))],
        slope_deg=-3.0,
        strength={"SOL": 0.8},
        extra_mass_torso=5.0,
        sensor_noise=0.01,
        noise_seed=4,
    )
    assert c.perturbed
    assert isinstance(c.pushes[0], Push)
    assert SimConfig.from_dict(c.to_dict()) == c
    assert hash(SimConfig.from_dict(c.to_dict())) == hash(c)


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["--push", "0.1,0.1,0,50,0,tail"], "pushes[0].body"),
        (["--push", "0.1,0.1,0,50"], "--push"),
        (["--strength", "SOL=-1"], "strength.SOL"),
        (["--strength", "SOL"], "--strength"),
        (["--slope", "30"], "slope_deg"),
        (["--sensor-noise", "-1"], "sensor_noise"),
        (["--terrain-roughness", "1"], "terrain_roughness"),
    ],
)
def test_the_command_line_names_the_bad_field_in_one_line(capsys, args, field):
    assert simulate_main(["--duration", "0.1", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f": {field}" in err


def test_the_command_line_applies_the_perturbations(capsys):
    import json

    args = ["--params", "data/controllers/walk-1.25.json", "--duration", "0.5", "--json"]
    assert simulate_main(args) == 0
    plain = json.loads(capsys.readouterr().out)
    assert simulate_main([*args, "--push", "0.2,0.1,150,0,0", "--slope", "3"]) == 0
    pushed = json.loads(capsys.readouterr().out)
    assert pushed["cost"] != plain["cost"]
