"""A slope that starts ahead of the walker (SimConfig.slope_start_m, docs/model.md,
"Perturbations"): level ground, then the ground turns to the slope over
SLOPE_TRANSITION_M, gravity following the ground under the centre of mass.

Short rollouts of the model-1 walk-1.25 (about 1.2 m/s).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from catalogue.world import SLOPE_TRANSITION_M, WorldError, check_world, sim_fields
from worker.optimize.library import load_controller
from worker.sim import ConfigError, SimConfig, simulate
from worker.sim import kernel as K
from worker.sim.cli import simulate_main
from worker.sim.robust import PerturbationMix, perturbed_configs
from worker.sim.rollout import Rollout, slope_gravity

DURATION = 0.8


@pytest.fixture(scope="module")
def walker():
    c = load_controller("data/controllers/walk-1.25.json")
    return dict(c.values), c.config(duration=DURATION)


def _key(result) -> dict:
    d = result.to_dict()
    return {k: d[k] for k in ("cost", "breakdown", "metrics", "events")}


def test_the_ground_is_level_then_turns_linearly_then_is_the_slope():
    a = math.radians(5.0)
    assert K.slope_angle(-1.0, a) == 0.0
    assert K.slope_angle(0.0, a) == 0.0
    assert K.slope_angle(SLOPE_TRANSITION_M / 4, a) == pytest.approx(a / 4)
    assert K.slope_angle(SLOPE_TRANSITION_M / 2, -a) == pytest.approx(-a / 2)
    assert K.slope_angle(SLOPE_TRANSITION_M, a) == a
    assert K.slope_angle(30.0, a) == a


def test_a_slope_beyond_the_walk_changes_nothing_bit_for_bit(walker):
    values, config = walker
    plain = _key(simulate(values, config))
    far = config.replace(slope_deg=5.0, slope_start_m=20.0)  # 0.8 s walks about 1 m
    assert _key(simulate(values, far)) == plain


def test_a_slope_ahead_acts_once_reached_and_is_deterministic(walker):
    values, config = walker
    plain = _key(simulate(values, config))
    start = config.replace(slope_deg=8.0)
    up, down = (config.replace(slope_deg=s, slope_start_m=0.2) for s in (8.0, -8.0))
    got_up = _key(simulate(values, up))
    assert got_up != plain and got_up["cost"] != plain["cost"]
    assert got_up != _key(simulate(values, start))  # not the slope from the start
    assert _key(simulate(values, up)) == got_up
    assert simulate(values, up).metrics["distance_m"] < simulate(values, down).metrics["distance_m"]


def test_gravity_follows_the_ground_under_the_centre_of_mass(walker):
    values, config = walker
    start = 0.3
    c = config.replace(duration=2.5, slope_deg=6.0, slope_start_m=start)
    ro = Rollout(values, c)
    g = float(np.linalg.norm(ro.m.opt.gravity))
    assert list(ro.m.opt.gravity) == [0.0, 0.0, -9.81]  # level at the start
    x0 = ro.S[K.S_X0]
    seen = set()
    while not ro.done:
        ro.advance(25)
        # the gravity the last step ran under, from the centre of mass it sensed
        ahead = ro.S[K.S_COMX] - x0 - start
        want = slope_gravity(math.degrees(K.slope_angle(ahead, math.radians(6.0))), 0.0, [0, 0, -g])
        np.testing.assert_allclose(ro.m.opt.gravity, want, rtol=0, atol=1e-12)
        seen.add("level" if ahead <= 0 else "turning" if ahead < SLOPE_TRANSITION_M else "slope")
    assert seen == {"level", "turning", "slope"}
    np.testing.assert_allclose(ro.m.opt.gravity, slope_gravity(6.0, 0.0, [0, 0, -g]), atol=1e-12)


def test_the_recording_says_where_the_slope_starts(walker):
    values, config = walker
    rec = simulate(values, config.replace(record=True, slope_deg=4.0, slope_start_m=1.5))
    world = rec.world
    assert world["slope_deg"] == 4.0 and world["slope_start_m"] == 1.5
    assert world["slope_transition_m"] == SLOPE_TRANSITION_M
    ro = Rollout(values, config)
    assert world["slope_from"] == pytest.approx(ro.S[K.S_X0] + 1.5)
    plain = simulate(values, config.replace(record=True, slope_deg=4.0))
    assert "slope_from" not in plain.world


@pytest.mark.parametrize("bad", [-0.5, 80.0, math.nan])
def test_a_bad_slope_start_is_a_config_error_naming_it(bad):
    with pytest.raises(ConfigError) as e:
        SimConfig(slope_deg=5.0, slope_start_m=bad)
    assert str(e.value).startswith("slope_start_m:")


def test_a_world_checks_where_its_slope_starts():
    world = check_world({"slope_deg": -4, "slope_start_m": 3})
    assert world == {"slope_deg": -4.0, "slope_start_m": 3.0}
    assert sim_fields(world) == {"slope_deg": -4.0, "slope_start_m": 3.0}
    with pytest.raises(WorldError) as e:
        check_world({"slope_deg": 4, "slope_start_m": -1})
    assert e.value.field == "world.slope_start_m" and "behind the walker's start" in e.value.reason
    with pytest.raises(WorldError) as e:
        check_world({"slope_start_m": 2})
    assert e.value.field == "world.slope_start_m" and "needs a slope_deg" in e.value.reason


def test_the_robust_mix_draws_slopes_that_start_where_it_says(walker):
    _, config = walker
    mix = PerturbationMix(slope_deg=5.0, slope_start_m=3.0)
    worlds = perturbed_configs(config, mix, 4, seed=1, generation=2)
    assert all(w.slope_start_m == 3.0 and 0 < abs(w.slope_deg) <= 5.0 for w in worlds)
    # without the mix's start, a drawn slope keeps the world's
    own = config.replace(slope_deg=1.0, slope_start_m=2.0)
    drawn = perturbed_configs(own, PerturbationMix(slope_deg=3.0), 3, seed=1, generation=2)
    assert all(w.slope_start_m == 2.0 for w in drawn)
    with pytest.raises(ConfigError, match=r"^mix\.slope_start_m:"):
        PerturbationMix(slope_deg=5.0, slope_start_m=-1.0)


def test_the_command_line_takes_the_slopes_start(capsys):
    import json

    args = ["--params", "data/controllers/walk-1.25.json", "--duration", "0.8", "--json"]
    assert simulate_main([*args, "--slope", "8"]) == 0
    whole = json.loads(capsys.readouterr().out)
    assert simulate_main([*args, "--slope", "8", "--slope-start", "0.2"]) == 0
    ahead = json.loads(capsys.readouterr().out)
    assert ahead["cost"] != whole["cost"]
    assert simulate_main([*args, "--slope", "8", "--slope-start", "-1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ": slope_start_m" in err
