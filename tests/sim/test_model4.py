"""Model revision 4: the toes' spring is passive tissue, so only the efforts change
(docs/model.md, "Revision 4")."""

import numpy as np
import pytest

from worker.optimize.library import load_controller
from worker.sim import SimConfig, param_space, servos, simulate
from worker.sim.layout import N_CENTRE_JOINTS, N_JOINTS, N_SIDE_JOINTS, TOE
from worker.sim.metabolics import SERVO_WORK_EFFICIENCY


def one_side(toe_passive: bool, toe_angle: float, toe_velocity: float):
    """arms_and_toe on a hand-made state: every joint of side 0 at rest at 0 but the toe."""
    par = param_space(SimConfig(model=3)).vector(param_space(SimConfig(model=3)).initial)
    qadr = np.arange(N_JOINTS, dtype=np.int64)
    dadr = np.arange(N_JOINTS, dtype=np.int64)
    qpos = np.zeros(N_JOINTS)
    qvel = np.zeros(N_JOINTS)
    toe = N_CENTRE_JOINTS + TOE
    qpos[toe], qvel[toe] = toe_angle, toe_velocity
    qfrc = np.zeros(N_JOINTS)
    damping = np.zeros(N_JOINTS)
    pw = np.zeros(1)
    tau2 = servos.arms_and_toe(
        par,
        0,
        qpos,
        qvel,
        qfrc,
        damping,
        qadr,
        dadr,
        True,
        toe_passive,
        par[servos.P.kp_toe],
        pw,
        0.0,
    )
    return par, qfrc, damping, pw[0], tau2


def test_the_passive_toe_spring_pushes_as_before_and_is_not_charged():
    # toes bent up 0.3 rad and springing back (−2 rad/s): the spring does positive work
    par, f3, d3, pw3, tau3 = one_side(False, 0.3, -2.0)
    _, f4, d4, pw4, tau4 = one_side(True, 0.3, -2.0)
    toe = N_CENTRE_JOINTS + TOE
    assert np.array_equal(f3, f4) and np.array_equal(d3, d4)  # the same torques and damping
    spring = -par[servos.P.kp_toe] * 0.3
    whole = spring - servos.TOE_DAMPING * -2.0
    assert f3[toe] == pytest.approx(spring)
    assert pw3 == pytest.approx(whole * -2.0) and pw3 > 0  # revision 3 charges its recoil
    assert pw4 == 0.0  # nothing else on the side moves: no servo power at all
    assert tau3 - tau4 == pytest.approx(whole * whole)  # and its torque left out of the effort
    # the other side's toe is not touched
    assert f4[N_CENTRE_JOINTS + N_SIDE_JOINTS + TOE] == 0.0


@pytest.fixture(scope="module")
def walks():
    c = load_controller("walk-1.25-rev3")
    config = c.config().replace(duration=3.0, record=True)
    assert config.model == 3
    return simulate(c.values, config), simulate(c.values, config.replace(model=4))


def test_revision_4_moves_bit_for_bit_as_revision_3(walks):
    r3, r4 = walks
    assert r3.events == r4.events
    for key in ("joint_angles_deg", "grf_bw", "time", "com"):
        assert r3.trajectories[key] == r4.trajectories[key], key
    assert {k: v for k, v in r3.metrics.items() if k not in ENERGY} == {
        k: v for k, v in r4.metrics.items() if k not in ENERGY
    }


ENERGY = {"metabolic_energy_j", "cost_of_transport"}


def test_revision_4_charges_less_by_the_toe_springs_recoil(walks):
    """The energy saved is the springs' positive work at the servos' efficiency, estimated here
    from the 100 Hz recording (the kernel counts it every 1 ms step, hence the tolerance)."""
    r3, r4 = walks
    saved = r3.metrics["metabolic_energy_j"] - r4.metrics["metabolic_energy_j"]
    tr = r3.trajectories
    t = np.asarray(tr["time"])
    kp = load_controller("walk-1.25-rev3").values.get("kp_toe", 30.0)
    work = 0.0
    for s in ("l", "r"):
        q = np.radians(np.asarray(tr["joint_angles_deg"][f"toe_extension_{s}"]))
        dq = np.gradient(q, t)
        p = np.maximum(0.0, (-kp * q - servos.TOE_DAMPING * dq) * dq)
        work += float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))
    assert saved > 0
    assert saved == pytest.approx(work / SERVO_WORK_EFFICIENCY, rel=0.15)
