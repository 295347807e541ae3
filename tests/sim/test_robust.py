"""The robust objective (worker/sim/robust.py): K perturbed rollouts per candidate."""

from __future__ import annotations

import numpy as np
import pytest

from worker.optimize.library import load_controller
from worker.sim import ConfigError, SimConfig, simulate
from worker.sim.robust import PerturbationMix, perturbed_configs, robust_cost

MIX = PerturbationMix(
    push_force_n=(50.0, 150.0),
    push_window_s=(0.1, 0.4),
    slope_deg=3.0,
    mass_fraction=0.1,
    timesteps=(0.001, 0.0005),
    sensor_noise=0.005,
    motor_noise=0.01,
)


@pytest.fixture(scope="module")
def walker():
    c = load_controller("data/controllers/walk-1.25.json")
    return dict(c.values), c.config(duration=0.5)


def test_common_random_numbers_within_a_generation_fresh_ones_each_generation(walker):
    _, config = walker
    a = perturbed_configs(config, MIX, 4, seed=1, generation=3)
    assert a == perturbed_configs(config, MIX, 4, seed=1, generation=3)
    assert a != perturbed_configs(config, MIX, 4, seed=1, generation=4)
    assert a != perturbed_configs(config, MIX, 4, seed=2, generation=3)
    assert len(set(a)) == 4  # the K worlds differ from each other
    for w in a:
        assert w.perturbed
        assert len(w.pushes) == 1 and 50.0 <= np.linalg.norm(w.pushes[0].force) <= 150.0
        assert 0.1 <= w.pushes[0].time <= 0.4
        assert abs(w.slope_deg) <= 3.0
        assert 0.9 * config.mass <= w.mass <= 1.1 * config.mass
        assert w.timestep in (0.001, 0.0005)
        assert SimConfig.from_dict(w.to_dict()) == w


def test_planar_worlds_are_not_pushed_sideways():
    config = SimConfig(planar=True, duration=1.0)
    mix = PerturbationMix(push_force_n=(10.0, 20.0), push_directions=("sideways", "forward"))
    for w in perturbed_configs(config, mix, 20, seed=0, generation=0):
        assert w.pushes[0].force[1] == 0.0 and w.pushes[0].force[0] > 0.0


def test_an_empty_mix_leaves_the_world_as_it_is():
    config = SimConfig(duration=1.0)
    assert perturbed_configs(config, PerturbationMix(), 3, seed=5, generation=1) == [config] * 3


def test_the_robust_cost_is_the_mean_of_its_rollouts_or_their_quantile(walker):
    from worker.optimize.evaluate import evaluate_candidate
    from worker.optimize.robust import pool

    values, config = walker
    worlds = perturbed_configs(config, MIX, 3, seed=0, generation=0)
    costs = [simulate(values, w).cost for w in worlds]
    evaluations = [evaluate_candidate(w, values) for w in worlds]
    mean = pool(evaluations, None)
    assert mean.metrics["robust_costs"] == costs
    assert mean.cost == pytest.approx(sum(costs) / 3, rel=1e-12)
    q = pool(evaluations, 0.9)
    assert q.cost == pytest.approx(float(np.quantile(costs, 0.9)), rel=1e-12)
    assert q.cost > mean.cost or len(set(costs)) == 1
    assert pool(evaluations, 1.0).cost == max(costs)
    assert 0.0 <= mean.metrics["robust_survived"] <= 1.0


def test_robust_cost_of_plain_numbers():
    assert robust_cost([1.0, 2.0, 6.0]) == 3.0
    assert robust_cost([1.0, 2.0, 6.0], 0.5) == 2.0
    assert robust_cost([1.0, 2.0, 6.0], 0.0) == 1.0
    with pytest.raises(ConfigError, match="^quantile"):
        robust_cost([1.0], 1.5)
    with pytest.raises(ConfigError, match="^costs"):
        robust_cost([])


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"push_force_n": (100.0, 50.0)}, "mix.push_force_n"),
        ({"push_force_n": (-1.0, 50.0)}, "mix.push_force_n"),
        ({"push_directions": ("up",)}, "mix.push_directions"),
        ({"slope_deg": 45.0}, "mix.slope_deg"),
        ({"mass_fraction": -0.1}, "mix.mass_fraction"),
        ({"timesteps": (0.01,)}, "mix.timesteps"),
        ({"sensor_noise": -1.0}, "mix.sensor_noise"),
        ({"colour": 1}, "mix.colour"),
    ],
)
def test_a_bad_mix_names_its_field(changes, field):
    with pytest.raises(ConfigError) as e:
        PerturbationMix.from_dict(changes)
    assert str(e.value).startswith(f"{field}:")


def test_k_must_be_a_positive_integer():
    with pytest.raises(ConfigError, match="^k:"):
        perturbed_configs(SimConfig(), MIX, 0, seed=0, generation=0)


def test_the_catalogue_serves_the_mixs_own_defaults():
    """A field the form leaves out means what PerturbationMix gives it (the catalogue says so)."""
    import dataclasses

    from catalogue.perturbations import MIX_DEFAULTS, MIX_FIELDS

    defaults = {f.name: f.default for f in dataclasses.fields(PerturbationMix)}
    assert set(defaults) == set(MIX_FIELDS) == set(MIX_DEFAULTS)
    assert defaults == MIX_DEFAULTS


def test_stratified_draws_put_one_world_in_each_part_of_each_range(walker):
    """Stratified: each of K = 5 worlds' slope, push force and mass lies in its own fifth of
    the range (a Latin hypercube), deterministic in (seed, generation); the push directions,
    times and time steps are drawn as without it."""
    _, config = walker
    k = 5
    plain = perturbed_configs(config, MIX, k, seed=4, generation=2)
    worlds = perturbed_configs(config, MIX, k, seed=4, generation=2, stratified=True)
    assert worlds == perturbed_configs(config, MIX, k, seed=4, generation=2, stratified=True)
    assert worlds != perturbed_configs(config, MIX, k, seed=4, generation=3, stratified=True)

    def parts(values, lo, hi):
        return sorted(int((v - lo) / (hi - lo) * k) for v in values)

    assert parts([w.slope_deg for w in worlds], -3.0, 3.0) == list(range(k))
    forces = [float(np.linalg.norm(w.pushes[0].force)) for w in worlds]
    assert parts(forces, 50.0, 150.0) == list(range(k))
    assert parts([w.mass / config.mass for w in worlds], 0.9, 1.1) == list(range(k))
    for a, b in zip(plain, worlds, strict=True):
        assert a.timestep == b.timestep and a.pushes[0].time == b.pushes[0].time
        assert np.sign(a.pushes[0].force).tolist() == np.sign(b.pushes[0].force).tolist()
    # five independent draws of this generation do not spread so (the reason for the option)
    assert parts([w.slope_deg for w in plain], -3.0, 3.0) != list(range(k))
