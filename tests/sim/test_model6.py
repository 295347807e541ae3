"""Model revision 6: the leans the reflexes read (the trunk's Θ, the thighs' angles) and the head
pitch and torso tilt the objective charges are measured from gravity's vertical, not the
ground's normal (docs/model.md, "Revision 6")."""

import math

import numpy as np
import pytest

from worker.optimize.library import load_controller, validate_controller
from worker.sim import simulate


@pytest.fixture(scope="module")
def walker():
    c = load_controller("walk-1.25-rev5-knee")
    return c.values, validate_controller(c)


def excitations(result) -> np.ndarray:
    """The recorded excitations, time × muscle."""
    e = result.trajectories["muscles"]["excitation"]
    return np.array([e[name] for name in sorted(e)]).T


def test_on_level_ground_revision_6_is_revision_5_bit_for_bit(walker):
    values, config = walker
    five = simulate(values, config.replace(duration=3.0, record=True, model=5))
    six = simulate(values, config.replace(duration=3.0, record=True, model=6))
    assert five.cost == six.cost and five.breakdown == six.breakdown
    assert five.metrics == six.metrics and five.events == six.events
    for key in ("joint_angles_deg", "grf_bw", "com", "muscles"):
        assert five.trajectories[key] == six.trajectories[key], key


@pytest.mark.parametrize("slope", [-10.0, 10.0])
def test_the_torso_tilt_is_charged_from_gravitys_vertical(walker, slope):
    """The first 50 ms on a slope from the start, the body posed as the controller poses it
    (pitched 7.4° forward of the ground's normal) and barely moved: on revision 5 the tilt is
    about 7.4° on both slopes; on revision 6 about 17.4° from gravity's vertical downhill (more
    than revision 5 charges) and 2.6° uphill (inside K_torso's 0.1 rad dead zone: nothing)."""
    values, config = walker
    assert values["init_pitch_deg"] == pytest.approx(7.39, abs=0.01)
    step = config.replace(duration=0.05, slope_deg=slope)
    five = simulate(values, step.replace(model=5)).breakdown["torso"]
    six = simulate(values, step.replace(model=6)).breakdown["torso"]
    assert five > 0.0
    level = simulate(values, step.replace(model=5, slope_deg=0.0)).breakdown["torso"]
    assert five == pytest.approx(level, rel=0.01)
    if slope < 0:
        assert six > five
    else:
        assert six == 0.0


def test_on_a_slope_the_reflexes_read_the_lean_from_gravity(walker):
    """On a slope ahead the two revisions walk alike on the level ground before it and part
    once gravity turns: the stance hip's balance PD and the swing leg's thigh target read
    leans measured from another vertical."""
    values, config = walker
    world = config.replace(duration=5.0, record=True, slope_deg=5.0, slope_start_m=3.0)
    five, six = simulate(values, world.replace(model=5)), simulate(values, world.replace(model=6))
    t = np.asarray(five.trajectories["time"])
    x = np.asarray(five.trajectories["com"]["x"])
    level = t < t[np.argmax(x - x[0] > 3.0)]  # before the centre of mass reaches the slope
    a, b = excitations(five), excitations(six)
    assert np.array_equal(a[level], b[level])
    n = min(len(a), len(b))
    assert not np.array_equal(a[:n], b[:n])
    again = simulate(values, world.replace(model=6))  # deterministic
    assert again.cost == six.cost and again.trajectories["com"] == six.trajectories["com"]


def test_a_slope_from_the_start_tilts_the_sense_of_vertical_from_the_first_step(walker):
    values, config = walker
    world = config.replace(duration=0.2, record=True, slope_deg=5.0)
    a = excitations(simulate(values, world.replace(model=5)))
    b = excitations(simulate(values, world.replace(model=6)))
    assert not np.array_equal(a, b)
    assert math.isfinite(simulate(values, world.replace(model=6)).cost)
