"""Every shipped controller's 20 s result, and each effort and objective, bit for bit.

The numbers in data/golden.json were recorded by `python -m tests.sim.golden --write` before the
simulation was split into its modules; a change meant to keep the science unchanged must keep
them all. Floats are compared by their exact bits.
"""

import json

import pytest

from tests.sim.golden import GOLDEN, cases, run_case

HELD = json.loads(GOLDEN.read_text())


@pytest.mark.parametrize(("case", "controller", "changes"), cases(), ids=[c[0] for c in cases()])
def test_result_is_bit_identical_to_the_held_numbers(case, controller, changes):
    assert case in HELD, f"{case}: no held numbers (run python -m tests.sim.golden --write)"
    got = run_case(controller, changes)
    held = HELD[case]
    assert got["cost"] == held["cost"], f"{case}: cost {got['cost']} != {held['cost']}"
    assert got["breakdown"] == held["breakdown"]
    assert got["metrics"] == held["metrics"]
    assert got["events"] == held["events"]
    assert got.get("trajectories") == held.get("trajectories")
    assert got.get("gait_cycle") == held.get("gait_cycle")
