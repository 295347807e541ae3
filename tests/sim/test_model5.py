"""Model revision 5: the stance preparation's knee PD has its own gains, K_sp_knee and
D_sp_knee, instead of the hip's K_sp and D_sp (docs/model.md, "Revision 5")."""

import json

import numpy as np
import pytest

from catalogue.controllers import ControllerError, parameter_values, parse_controller
from catalogue.parameters import of_revision
from worker.optimize.engine import Optimization
from worker.optimize.library import Controller, load_controller, validate_controller
from worker.optimize.settings import OptimizerSettings
from worker.optimize.space import FreeSubspace, carry_over
from worker.optimize.warmstart import adapt_values, load_parameter_set
from worker.sim import SimConfig, param_space, simulate
from worker.sim import muscles as mu
from worker.sim import reflexes as rx
from worker.sim.params import PIdx as P

KNEE_GAINS = ("K_sp_knee", "D_sp_knee")


def test_the_knee_gains_are_free_from_revision_5_on_only():
    for model in (1, 3, 4):
        space = param_space(SimConfig(model=model))
        assert not set(KNEE_GAINS) & set(space.free)
        assert set(KNEE_GAINS) <= set(space.names)  # in the files, not searched
    five = param_space(SimConfig(model=5))
    assert set(five.free) - set(param_space(SimConfig(model=4)).free) == set(KNEE_GAINS)


def test_a_set_without_the_knee_gains_takes_the_hips():
    space = param_space(SimConfig(model=5))
    v = space.validate({"K_sp": 0.7, "D_sp": 0.05})
    assert (v["K_sp_knee"], v["D_sp_knee"]) == (0.7, 0.05)
    given = space.validate({"K_sp": 0.7, "K_sp_knee": 1.5})
    assert given["K_sp_knee"] == 1.5 and given["D_sp_knee"] == given["D_sp"] == 0.2


def test_before_revision_5_the_controller_reads_the_hips_gains_whatever_is_given():
    values = {"K_sp": 0.7, "D_sp": 0.05, "K_sp_knee": 3.0, "D_sp_knee": 1.0}
    four = param_space(SimConfig(model=4)).vector(values)
    assert (four[P.K_sp_knee], four[P.D_sp_knee]) == (0.7, 0.05)
    five = param_space(SimConfig(model=5)).vector(values)
    assert (five[P.K_sp_knee], five[P.D_sp_knee]) == (3.0, 1.0)


def stance_preparation(par, knee_d, dknee_d):
    """One leg's stimulations in stance preparation, the thigh on its target."""
    u = np.zeros(mu.N_PER_LEG)
    fs = np.zeros(mu.N_PER_LEG)
    ls = np.full(mu.N_PER_LEG, 0.5)  # TA below H_TA: no length feedback
    rx.stimulate(u, rx.STANCE_PREP, par, fs, ls, 0.0, 1.0, knee_d, dknee_d, 0.0, 0.1, 0.0, 0.0, 0.0)
    return dict(zip(mu.MUSCLES, u, strict=True))


def test_the_stance_preparation_knee_pd_uses_the_knees_gains_on_revision_5():
    values = {"K_sp": 0.5, "D_sp": 0.05, "K_sp_knee": 2.0, "D_sp_knee": 0.3}
    for model, k, d in ((4, 0.5, 0.05), (5, 2.0, 0.3)):
        par = param_space(SimConfig(model=model)).vector(values)
        target = par[P.knee_target_sp]
        # flexed 0.2 rad past the target and still: VAS gets k · 0.2
        flexed = stance_preparation(par, target + 0.2, 0.0)
        assert flexed["VAS"] == pytest.approx(par[P.p_VAS] + k * 0.2)
        assert flexed["HAM"] == pytest.approx(par[P.p_HAM])
        # on the target and extending at 2 rad/s: the damping goes to HAM, d · 2
        braking = stance_preparation(par, target, -2.0)
        assert braking["HAM"] == pytest.approx(par[P.p_HAM] + d * 2.0)
        assert braking["VAS"] == pytest.approx(par[P.p_VAS])


@pytest.fixture(scope="module")
def held_knee():
    c = load_controller("walk-1.25-rev3-knee-damping")
    return c, validate_controller(c).replace(duration=3.0, record=True)


def test_an_earlier_revisions_controller_moves_bit_for_bit_as_on_revision_4(held_knee):
    c, config = held_knee
    assert "K_sp_knee" not in c.values
    r4 = simulate(c.values, config.replace(model=4))
    r5 = simulate(c.values, config.replace(model=5))
    assert r4.events == r5.events and r4.metrics == r5.metrics and r4.cost == r5.cost
    for key in ("joint_angles_deg", "grf_bw", "time", "com"):
        assert r4.trajectories[key] == r5.trajectories[key], key


def test_the_knee_gains_change_the_gait_on_revision_5_only(held_knee):
    c, config = held_knee
    stiffer = {**c.values, "K_sp_knee": 1.0, "D_sp_knee": 0.1}
    four = config.replace(model=4)
    assert simulate(stiffer, four).trajectories == simulate(c.values, four).trajectories
    five = config.replace(model=5)
    a, b = simulate(stiffer, five), simulate(c.values, five)
    assert a.trajectories["joint_angles_deg"] != b.trajectories["joint_angles_deg"]


def test_a_warm_start_from_an_earlier_revision_starts_where_it_walked(held_knee):
    c, _ = held_knee
    start = adapt_values(c.values, param_space(SimConfig(model=5)))
    assert start.values["K_sp_knee"] == c.values["K_sp"]
    assert start.values["D_sp_knee"] == c.values["D_sp"]


def test_a_revision_5_controller_must_give_the_knee_gains(held_knee):
    c, _ = held_knee
    five = Controller(name="x", values=dict(c.values), metadata={**c.metadata, "model": 5})
    with pytest.raises(ControllerError, match="K_sp_knee: missing"):
        validate_controller(five)
    complete = {**c.values, "K_sp_knee": 1.0, "D_sp_knee": 0.1}
    assert (
        validate_controller(
            Controller(name="x", values=complete, metadata={**c.metadata, "model": 5})
        ).model
        == 5
    )


def test_a_curriculum_start_from_an_earlier_revision_carries_the_hips_gains_over():
    space = param_space(SimConfig(model=5))
    start = carry_over(space, {"K_sp": 0.7, "D_sp": 0.05})
    assert (start["K_sp_knee"], start["D_sp_knee"]) == (0.7, 0.05)
    later = carry_over(space, {"K_sp": 0.7}, {"K_sp_knee": 2.0})
    assert later["K_sp_knee"] == 2.0


def test_of_revision_drops_only_the_parameters_of_later_revisions():
    values = {"K_sp": 0.7, "D_sp": 0.05, "K_sp_knee": 3.0, "D_sp_knee": 1.0}
    assert of_revision(values, 4) == {"K_sp": 0.7, "D_sp": 0.05}
    assert of_revision(values, 5) == values


def test_a_files_value_for_a_later_revisions_parameter_is_not_read(held_knee, tmp_path):
    """A revision-3 file that carries knee gains (written by an optimizer that wrote every
    name) warm-starts a revision-5 run where it walked: its knee gains are the hip's."""
    c, _ = held_knee
    stray = {**c.to_dict(), "values": {**c.values, "K_sp_knee": 1.0, "D_sp_knee": 0.2}}
    assert c.metadata["model"] == 3
    assert parse_controller(stray).values == c.values
    assert parameter_values(stray, "stray")[0] == c.values
    path = tmp_path / "stray.json"
    path.write_text(json.dumps(stray))
    start = adapt_values(load_parameter_set(str(path)).values, param_space(SimConfig(model=5)))
    assert (start.values["K_sp_knee"], start.values["D_sp_knee"]) == (
        c.values["K_sp"],
        c.values["D_sp"],
    )
    # a revision-5 file's own knee gains are read
    own = {**stray, "metadata": {**c.metadata, "model": 5}}
    assert parse_controller(own).values["K_sp_knee"] == 1.0


@pytest.mark.parametrize("model", [3, 5])
def test_an_optimization_writes_the_parameters_of_its_revision_only(model):
    space = param_space(SimConfig(model=model))
    for s in (space, FreeSubspace(space, ["K_sp", "G_SOL"])):
        opt = Optimization.create(SimConfig(model=model), OptimizerSettings(), space=s)
        written = set(opt.best_values) | set(opt.to_values(np.zeros(len(s.free))))
        assert ("K_sp_knee" in written) == (model >= 5)
        assert "K_sp" in written
