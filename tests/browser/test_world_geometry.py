"""The replays' ground geometry (frontend/static/js/world.js), run in Node: a slope from the start
turns every point by the slope; a slope that starts ahead bends the ground (level, turning over
the transition, then the slope) continuously, with the slope there the simulation's own
(kernel.slope_angle). No browser: the module has no DOM."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import pytest

from catalogue.world import SLOPE_TRANSITION_M
from worker.sim import kernel as K

WORLD_JS = Path(__file__).resolve().parents[2] / "frontend" / "static" / "js" / "world.js"
NODE = shutil.which("node")

pytestmark = pytest.mark.skipif(NODE is None, reason="needs Node.js")


def _run(world: dict, points: list[list[float]]) -> dict:
    script = f"""
import {{ readWorld, slopeAt, groundAt, tilt, describeWorld }} from {json.dumps(WORLD_JS.as_uri())};
const w = readWorld({json.dumps(world)});
const pts = {json.dumps(points)};
const f = tilt(w);
console.log(JSON.stringify({{
  shown: pts.map((p) => f(p)),
  slope: pts.map((p) => slopeAt(w, p[0])),
  ground: pts.map((p) => groundAt(w, p[0])),
  text: describeWorld(w),
}}));
"""
    out = subprocess.run(
        [NODE, "--input-type=module", "-e", script],
        capture_output=True,
        text=True,
        check=True,
        timeout=30,
    )
    return json.loads(out.stdout)


def test_a_slope_from_the_start_turns_every_point_by_it():
    a = math.radians(5.0)
    got = _run({"heading": 0, "slope_deg": 5.0}, [[2.0, 0.3, 0.0], [-1.0, 0.0, 1.0]])
    assert got["shown"][0] == pytest.approx([2 * math.cos(a), 0.3, 2 * math.sin(a)])
    assert got["shown"][1] == pytest.approx(
        [-math.cos(a) - math.sin(a), 0.0, -math.sin(a) + math.cos(a)]
    )
    assert got["slope"] == pytest.approx([a, a])


def test_a_slope_ahead_bends_the_ground_continuously_as_the_simulation_turns_gravity():
    a = math.radians(-6.0)
    start = 3.4  # slope_from: the start's centre of mass plus slope_start_m
    world = {
        "heading": 0,
        "slope_deg": -6.0,
        "slope_start_m": 3.0,
        "slope_from": start,
        "slope_transition_m": SLOPE_TRANSITION_M,
    }
    xs = [0.0, start, start + 0.5, start + SLOPE_TRANSITION_M, start + 6.0]
    got = _run(world, [[x, 0.0, 0.0] for x in xs])
    # the slope is the simulation's at each point
    assert got["slope"] == pytest.approx([K.slope_angle(x - start, a) for x in xs], abs=1e-12)
    # level up to the start, then down the slope; the ground's length is kept
    assert got["ground"][0] == [0.0, 0.0] and got["ground"][1] == pytest.approx([start, 0.0])
    x_end, z_end = got["ground"][-1]
    assert z_end < 0
    k = a / SLOPE_TRANSITION_M
    x_t, z_t = math.sin(k * SLOPE_TRANSITION_M) / k, (1 - math.cos(k * SLOPE_TRANSITION_M)) / k
    assert got["ground"][3] == pytest.approx([start + x_t, z_t])
    assert x_end == pytest.approx(start + x_t + 4.0 * math.cos(a))
    assert z_end == pytest.approx(z_t + 4.0 * math.sin(a))
    # continuous: just before and after the transition's ends
    eps = 1e-6
    ends = [
        start - eps,
        start + eps,
        start + SLOPE_TRANSITION_M - eps,
        start + SLOPE_TRANSITION_M + eps,
    ]
    near = _run(world, [[x, 0.0, 1.0] for x in ends])["shown"]
    assert near[0] == pytest.approx(near[1], abs=1e-5)
    assert near[2] == pytest.approx(near[3], abs=1e-5)
    # a point 1 m above the ground stands square on it
    up = _run(world, [[start + 6.0, 0.0, 1.0]])["shown"][0]
    assert [up[0] - x_end, up[2] - z_end] == pytest.approx([-math.sin(a), math.cos(a)])
    assert got["text"] == "a 6.0° downhill slope from 3.0 m ahead"
