"""Explicit foot-ground pairs against MuJoCo's filtered broad phase: the same contacts."""

import mujoco
import numpy as np
import pytest

from worker.optimize.library import load_controller
from worker.sim import body as bd
from worker.sim.rollout import Rollout


def _broad_phase_model(config) -> mujoco.MjModel:
    """The body as it collided before: no pairs, the foot geoms found against the ground by
    contype 2 / conaffinity 2 in the broad phase, constraint islands on."""
    spec = bd.build_spec(config.stature, config.mass, config.planar, config.model)
    bd.broad_phase_collisions(spec)
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    return spec.compile()


@pytest.mark.parametrize("name", ["walk-1.25-rev3", "planar-walk-1.25"])
def test_pairs_step_the_rollout_as_the_broad_phase_did_bit_for_bit(name):
    c = load_controller(name)
    config = c.config().replace(duration=1.5)
    old = _broad_phase_model(config)
    assert old.npair == 0 and old.geom_conaffinity.any()
    new, before = Rollout(dict(c.values), config), Rollout(dict(c.values), config, old)
    contacts = 0
    while not new.done:
        new.advance(10)
        before.advance(10)
        assert new.d.ncon == before.d.ncon
        for i in range(new.d.ncon):
            a, b = new.d.contact[i], before.d.contact[i]
            assert (a.geom1, a.geom2) == (b.geom1, b.geom2)
        contacts += new.d.ncon
        assert np.array_equal(new.d.qpos, before.d.qpos)
        assert np.array_equal(new.d.sensordata, before.d.sensordata)
    assert contacts > 0
    assert np.array_equal(new.A, before.A) and np.array_equal(new.S, before.S)
