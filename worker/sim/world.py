"""What a recording tells of the world its rollout ran in, for the replay to draw: the pushes
as they acted, the slope (the direction gravity pulled) and the uneven ground's heights over
the region the body walked through (docs/model.md, "Perturbations").

Everything here is read from the rollout's own model and push table, not recomputed: the
pushes' world forces and step intervals are the compiled loop's, the heights the model's height
field as MuJoCo collides with it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from catalogue.world import SLOPE_TRANSITION_M

from . import body as bd
from . import kernel as K

#: The height field sent with a recording: the cells within this margin [m] of every recorded
#: body position, along the heading and across it (clipped to the field).
TERRAIN_MARGIN_AHEAD_M = 2.0
TERRAIN_MARGIN_ACROSS_M = 1.0
#: Heights are rounded like the recorded body positions: to 10 µm.
HEIGHT_DECIMALS = 5


def pushes(rollout: Any, t_end: float) -> list[dict[str, Any]]:
    """The pushes that acted in the rollout, in the configuration's order: each as configured
    (time, duration, force, body, frame) with what the compiled loop applied: `start` and `end`
    [s] of its steps (round(time/dt) to round(time/dt) + max(1, round(duration/dt)), the end
    cut where the rollout stopped), `force_world` [N] and `point`, the body's centre of mass in
    the body's frame [m], where the force acts. A push scheduled at or after the rollout's end
    never acted and is left out."""
    c = rollout.config
    dt = c.timestep
    out = []
    for p, row in zip(c.pushes, rollout.push, strict=True):
        start = row[K.PUSH_STEP0] * dt
        end = min(row[K.PUSH_STEP1] * dt, t_end)
        if start >= t_end:
            continue
        b = int(row[K.PUSH_BODY])
        out.append(
            {
                **p.to_dict(),
                "start": round(float(start), 9),
                "end": round(float(end), 9),
                "force_world": [round(float(row[k]), 6) for k in (K.PUSH_FX, K.PUSH_FY, K.PUSH_FZ)],
                "point": [round(float(v), 6) for v in rollout.m.body_ipos[b]],
            }
        )
    return out


def terrain(rollout: Any, positions: np.ndarray) -> dict[str, Any] | None:
    """The height field's heights [m] over the cells near the recorded `positions` (frames ×
    bodies × 3, world), or None on the flat floor. The field's own frame is the heading's:
    `x` along it, `y` across it (left), both from the start; world = rotate(heading) · (x, y).
    `heights[i][j]` is the surface at x = x0 + j·cell, y = y0 + i·cell (MuJoCo's grid: rows
    along y), as the model's height field holds it (normalised data · range + the geom's
    level); between grid points MuJoCo collides with the triangles of its prisms."""
    c = rollout.config
    if c.terrain_roughness <= 0.0:
        return None
    m = rollout.m
    gid = m.geom("terrain").id
    hid = int(m.geom_dataid[gid])
    nrow, ncol = int(m.hfield_nrow[hid]), int(m.hfield_ncol[hid])
    size = m.hfield_size[hid]
    adr = int(m.hfield_adr[hid])
    data = np.asarray(m.hfield_data[adr : adr + nrow * ncol], dtype=np.float64).reshape(nrow, ncol)
    z = data * size[2] + m.geom_pos[gid, 2]
    cell = bd.TERRAIN_CELL
    x_first, y_first = -bd.TERRAIN_BEHIND, -bd.TERRAIN_HALF_WIDTH
    ch, sh = math.cos(c.heading), math.sin(c.heading)
    pts = positions.reshape(-1, 3)
    along = pts[:, 0] * ch + pts[:, 1] * sh
    across = -pts[:, 0] * sh + pts[:, 1] * ch
    j0 = max(0, math.floor((along.min() - TERRAIN_MARGIN_AHEAD_M - x_first) / cell))
    j1 = min(ncol - 1, math.ceil((along.max() + TERRAIN_MARGIN_AHEAD_M - x_first) / cell))
    i0 = max(0, math.floor((across.min() - TERRAIN_MARGIN_ACROSS_M - y_first) / cell))
    i1 = min(nrow - 1, math.ceil((across.max() + TERRAIN_MARGIN_ACROSS_M - y_first) / cell))
    if j1 < j0 or i1 < i0:
        return None
    return {
        "roughness": c.terrain_roughness,
        "seed": c.terrain_seed,
        "heading": c.heading,
        "cell": cell,
        "field": {
            "x": [x_first, bd.TERRAIN_AHEAD],
            "y": [y_first, bd.TERRAIN_HALF_WIDTH],
            "rows": nrow,
            "cols": ncol,
        },
        "x0": round(x_first + j0 * cell, 9),
        "y0": round(y_first + i0 * cell, 9),
        "rows": i1 - i0 + 1,
        "cols": j1 - j0 + 1,
        "heights": z[i0 : i1 + 1, j0 : j1 + 1].round(HEIGHT_DECIMALS).tolist(),
    }


def world(rollout: Any, t_end: float, positions: np.ndarray) -> dict[str, Any]:
    """A recording's world: the heading, the slope and gravity, the pushes that acted and the
    ground's heights (None: the flat floor); with a slope ahead, where it starts."""
    c = rollout.config
    out: dict[str, Any] = {
        "heading": c.heading,
        "slope_deg": c.slope_deg,
        "gravity": [round(float(g), 9) for g in rollout.m.opt.gravity],
        "pushes": pushes(rollout, t_end),
        "terrain": terrain(rollout, positions),
    }
    if c.slope_start_m > 0.0 and c.slope_deg != 0.0:
        # a slope ahead: level up to `slope_from` (along the heading, the world's coordinate),
        # turning to the slope over `slope_transition_m`; gravity above is the last step's
        out["slope_start_m"] = c.slope_start_m
        out["slope_from"] = round(float(rollout.start_along + c.slope_start_m), 9)
        out["slope_transition_m"] = SLOPE_TRANSITION_M
    return out


__all__ = ["pushes", "terrain", "world"]
