"""Gaits side by side: replay several controllers and overlay them on the human data.

    python -m worker.optimize.compare data/controllers/walk-1.25-rev2.json runs/weak/best.json [...]
                                      --out docs/whatif/plantarflexor-weakness [--duration T] [--json]

Each controller is replayed with recording on its own body (a what-if controller on its changed
body); the comparison is a table of the figures a gait lab reports (speed, stride, cadence, cost
of transport, peak GRF, the stance knee, the peak ankle plantarflexion moment, the muscles'
metabolic share, the human-likeness score) and, with ``--out``, figures of the legs' mean joint
angles, vertical GRF and joint moments over the gait cycle, one colour per controller, on the
human bands (Bovi et al. 2011). The body each was optimized for is named in the table.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from worker.optimize.library import Controller, ControllerError, load_controller  # noqa: E402
from worker.optimize.report import (  # noqa: E402
    BANDS_CITATION,
    JOINTS,
    _plot_band,
    load_bands,
    simulate_controller,
)

COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink")
STYLES = ("-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1)))


def body_of(config: Any) -> str:
    """The body a configuration simulates, in words (only what differs from the default)."""
    parts = [f"{config.stature:g} m, {config.mass:g} kg"]
    for name, factor in config.strength:
        parts.append(f"{name} {100 * factor:.0f} %")
    if config.extra_mass_torso:
        parts.append(f"+{config.extra_mass_torso:g} kg torso")
    if config.extra_mass_legs:
        parts.append(f"+{config.extra_mass_legs:g} kg each leg")
    return ", ".join(parts)


def _mean_curve(gait_cycle: Mapping[str, Any], signal: str) -> np.ndarray | None:
    curves = [
        np.asarray(gait_cycle[s][signal]["mean"], dtype=float)
        for s in ("left", "right")
        if (gait_cycle.get(s) or {}).get(signal)
    ]
    return np.mean(curves, axis=0) if curves else None


def figures_of(controller: Controller, result: Any) -> dict[str, Any]:
    """The comparison's figures of one replayed controller."""
    config = controller.config()
    m, h = result.metrics, result.human or {}
    names = result.trajectories["muscles"]["names"] if result.trajectories else []
    power = result.trajectories["muscles"]["metabolic_power"] if result.trajectories else {}
    per_muscle: dict[str, float] = {}
    for name in names:
        short = name.rsplit("_", 1)[0]
        per_muscle[short] = per_muscle.get(short, 0.0) + float(np.mean(power[name]))
    total = sum(per_muscle.values()) or 1.0
    cov = h.get("band_coverage") or {}
    return {
        "name": controller.name,
        "body": body_of(config),
        "fell_at_s": m.get("fall_time"),
        "speed_m_s": m.get("mean_speed"),
        "stride_length_m": m.get("stride_length_m"),
        "cadence_steps_per_min": h.get("cadence_steps_per_min"),
        "cost_of_transport": m.get("cost_of_transport"),
        "peak_grf_filtered_bw": h.get("peak_grf_filtered_bw"),
        "stance_knee_flexion_peak_deg": h.get("stance_knee_flexion_peak_deg"),
        "peak_ankle_plantarflexion_nm_kg": (h.get("peak_moments_nm_kg") or {}).get(
            "ankle_plantarflexion"
        ),
        "plantarflexor_metabolic_share": (per_muscle.get("SOL", 0.0) + per_muscle.get("GAS", 0.0))
        / total,
        "band_coverage": {j: cov.get(j) for j in ("hip", "knee", "ankle")},
        "human_score": h.get("score"),
    }


ROWS = (
    ("body", "body", None),
    ("fell_at_s", "fall", None),
    ("speed_m_s", "speed [m/s]", ".2f"),
    ("stride_length_m", "stride length [m]", ".2f"),
    ("cadence_steps_per_min", "cadence [steps/min]", ".0f"),
    ("cost_of_transport", "cost of transport [J/(kg·m)]", ".2f"),
    ("peak_grf_filtered_bw", "peak vertical GRF, 15 Hz [BW]", ".2f"),
    ("stance_knee_flexion_peak_deg", "stance knee flexion peak [°]", ".1f"),
    ("peak_ankle_plantarflexion_nm_kg", "peak ankle plantarflexion moment [N·m/kg]", ".2f"),
    ("plantarflexor_metabolic_share", "SOL + GAS share of muscle energy", ".0%"),
    ("band_coverage", "hip / knee / ankle inside the band", None),
    ("human_score", "human-likeness score", ".0f"),
)


def _cell(key: str, value: Any, spec: str | None) -> str:
    if key == "fell_at_s":
        return "none in the replay" if value is None else f"fell at {value:.1f} s"
    if key == "band_coverage":
        return " / ".join("–" if v is None else f"{100 * v:.0f} %" for v in value.values())
    if value is None:
        return "–"
    return format(value, spec) if spec else str(value)


def markdown_table(rows: Sequence[Mapping[str, Any]]) -> str:
    head = "| | " + " | ".join(r["name"] for r in rows) + " |"
    lines = [head, "|---|" + "---|" * len(rows)]
    for key, label, spec in ROWS:
        lines.append(f"| {label} | " + " | ".join(_cell(key, r[key], spec) for r in rows) + " |")
    return "\n".join(lines)


def plot_overlay(
    runs: Sequence[tuple[str, Mapping[str, Any]]], out: Path, bands: Any
) -> list[Path]:
    """Joint angles with GRF, and joint moments, one colour and dash per controller."""
    paths = []
    panels = [*JOINTS, ("grf_vertical_bw", "grf_vertical_bw", "vertical GRF [body weights]")]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4), constrained_layout=True)
    for ax, (signal, variable, label) in zip(axes, panels, strict=True):
        _plot_band(ax, bands, variable)
        for i, (name, cycle) in enumerate(runs):
            y = _mean_curve(cycle, signal)
            if y is None:
                y = _mean_curve(cycle, variable)
            if y is not None:
                ax.plot(
                    np.linspace(0, 100, len(y)), y, color=COLOURS[i % 6], ls=STYLES[i % 6],
                    lw=1.8, label=name,
                )  # fmt: skip
        ax.set_xlabel("gait cycle [%]")
        ax.set_ylabel(label)
        ax.set_xlim(0, 100)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, bbox_to_anchor=(0.5, -0.14))
    fig.suptitle(f"joint angles and vertical GRF, legs' mean (grey: {BANDS_CITATION}, mean ± 1 SD)")
    path = out / "gait_cycle.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    paths.append(path)

    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    for ax, joint in zip(axes, ("hip", "knee", "ankle"), strict=True):
        for i, (name, cycle) in enumerate(runs):
            y = _mean_curve(cycle, f"{joint}_moment_nm_kg")
            if y is not None:
                ax.plot(
                    np.linspace(0, 100, len(y)),
                    y,
                    color=COLOURS[i % 6],
                    ls=STYLES[i % 6],
                    lw=1.8,
                    label=name,
                )
        ax.axhline(0, color="0.6", lw=0.8)
        ax.set_xlabel("gait cycle [%]")
        ax.set_ylabel(f"{joint} moment [N·m/kg], extension +")
        ax.set_xlim(0, 100)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, bbox_to_anchor=(0.5, -0.14))
    fig.suptitle("net joint moments, legs' mean")
    path = out / "joint_moments.png"
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    paths.append(path)
    return paths


def compare(
    paths: Sequence[str], out: Path | None = None, duration: float | None = None
) -> list[dict[str, Any]]:
    """Replay each controller; write the overlay figures into ``out`` if given."""
    controllers = [load_controller(p) for p in paths]
    rows, cycles = [], []
    for c in controllers:
        result = simulate_controller(c, duration)
        rows.append(figures_of(c, result))
        cycles.append((c.name, result.gait_cycle or {}))
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        plot_overlay(cycles, out, load_bands())
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m worker.optimize.compare", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("controllers", nargs="+", help="controller files (2 to 6)")
    p.add_argument("--out", type=Path, help="write gait_cycle.png and joint_moments.png here")
    p.add_argument("--duration", type=float, help="replay length in s (default: each file's)")
    p.add_argument("--json", action="store_true", help="the figures as JSON")
    a = p.parse_args(argv)
    if not 2 <= len(a.controllers) <= 6:
        print("compare: error: controllers: give 2 to 6 files", file=sys.stderr)
        return 2
    if a.duration is not None and not 0 < a.duration <= 120:
        print("compare: error: --duration: expected seconds in (0, 120]", file=sys.stderr)
        return 2
    try:
        rows = compare(a.controllers, a.out, a.duration)
    except (ControllerError, OSError, ValueError) as exc:
        print(f"compare: error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(rows, indent=1) if a.json else markdown_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
