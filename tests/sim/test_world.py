"""A recording's world (worker/sim/world.py): the pushes as the compiled loop applies them, the
slope's gravity and the height field's surface round the walk, read from the rollout's own
model and push table; an unrecorded result has none."""

from __future__ import annotations

import math

import numpy as np
import pytest

from worker.sim import PRESETS, param_space, simulate, world
from worker.sim import body as bd
from worker.sim.rollout import Rollout, terrain_heights

CONFIG = PRESETS["walk-1.25"].config.replace(duration=1.0)


def rollout(**changes) -> Rollout:  # type: ignore[no-untyped-def]
    config = CONFIG.replace(**changes)
    return Rollout(param_space(config).initial, config)


def test_pushes_are_told_on_their_steps_in_the_world_frame() -> None:
    ro = rollout(
        heading=math.pi / 2,
        timestep=0.0005,
        pushes=[
            {"time": 0.30021, "duration": 0.0001, "force": [100.0, 20.0, 0.0]},
            {
                "time": 0.5,
                "duration": 0.2,
                "force": [0.0, 0.0, 50.0],
                "body": "pelvis",
                "frame": "world",
            },
            {"time": 0.95, "duration": 0.1, "force": [10.0, 0.0, 0.0]},
            {"time": 2.0, "duration": 0.1, "force": [10.0, 0.0, 0.0]},
        ],
    )
    short, lift, cut = world.pushes(ro, t_end=1.0)
    # one step at least, from round(time / dt)
    assert (short["start"], short["end"]) == pytest.approx((0.3, 0.3005))
    # forward along the heading (+y), left across it (-x)
    assert short["force_world"] == pytest.approx([-20.0, 100.0, 0.0])
    assert short["force"] == [100.0, 20.0, 0.0] and short["frame"] == "heading"
    assert lift["force_world"] == [0.0, 0.0, 50.0] and lift["body"] == "pelvis"
    assert lift["point"] == pytest.approx(ro.m.body("pelvis").ipos.tolist(), abs=1e-6)
    assert (cut["start"], cut["end"]) == pytest.approx((0.95, 1.0))  # cut where it stopped


def test_the_slope_is_the_gravity_the_model_pulls_with() -> None:
    w = world.world(rollout(slope_deg=-6.0), 1.0, np.zeros((1, 1, 3)))
    a = math.radians(-6.0)
    assert w["slope_deg"] == -6.0 and w["pushes"] == [] and w["terrain"] is None
    assert w["gravity"] == pytest.approx([-9.81 * math.sin(a), 0.0, -9.81 * math.cos(a)])


def test_the_height_field_is_the_models_surface_round_the_walk() -> None:
    ro = rollout(terrain_roughness=0.02, terrain_seed=5, heading=0.3)
    ch, sh = math.cos(0.3), math.sin(0.3)
    # bodies from 1 to 4 m along the heading, 0.1 m left of it
    along = np.array([1.0, 4.0])
    pos = np.stack([along * ch - 0.1 * sh, along * sh + 0.1 * ch, [0.9, 0.9]], axis=1)[:, None]
    t = world.terrain(ro, pos)
    assert t is not None
    assert (t["x0"], t["y0"]) == pytest.approx((1.0 - 2.0, 0.1 - 1.0), abs=bd.TERRAIN_CELL)
    assert t["x0"] + (t["cols"] - 1) * t["cell"] >= 4.0 + 2.0 - 1e-9
    assert t["y0"] + (t["rows"] - 1) * t["cell"] >= 0.1 + 1.0 - 1e-9
    i0 = round((t["y0"] + bd.TERRAIN_HALF_WIDTH) / bd.TERRAIN_CELL)
    j0 = round((t["x0"] + bd.TERRAIN_BEHIND) / bd.TERRAIN_CELL)
    expected = terrain_heights(0.02, 5)[i0 : i0 + t["rows"], j0 : j0 + t["cols"]]
    assert np.abs(np.array(t["heights"]) - expected).max() < 2e-5
    assert t["heading"] == 0.3 and t["roughness"] == 0.02 and t["seed"] == 5


def test_only_a_recorded_result_tells_its_world() -> None:
    config = PRESETS["planar-walk-1.25"].config.replace(duration=0.2)
    values = param_space(config).initial
    assert "world" not in simulate(values, config).to_dict()
    recorded = simulate(values, config.replace(record=True)).to_dict()
    assert recorded["world"]["pushes"] == [] and recorded["world"]["terrain"] is None
