"""Gait reports: replay a controller with recording, plot it against human data, write markdown.

    gaitlab report data/controllers/walk-1.25.json [more ...] --out docs/gaits/ [--duration T]
                   [--bands CSV]

writes ``<out>/<name>.md`` and its figures in ``<out>/<name>/``: hip, knee and ankle angles
over the gait cycle against the human walking bands (mean ± 1 SD, Bovi et al. 2011), vertical
ground reaction force in body weights against its band, and muscle activations over the gait
cycle. The gait-cycle averages come from ``Result.gait_cycle`` (the simulation's own,
heel strike to heel strike of the same leg).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from worker.optimize.library import REPO_ROOT, Controller, ControllerError, load_controller  # noqa: E402

BANDS_CSV = REPO_ROOT / "data" / "reference" / "walking_normative_bands.csv"
BANDS_CITATION = "Bovi et al. 2011, Gait & Posture 33(1):6-13"
SIDES = ("left", "right")
SIDE_COLOURS = {"left": "tab:blue", "right": "tab:red"}
#: (gait-cycle signal, band variable, axis label); the hip in the lab's pelvis frame, as the
#: band was measured (``worker.sim.gaitcycle.LAB_PELVIS_PITCH_DEG``; recordings made before
#: that signal existed fall back to the model's frame)
JOINTS = (
    ("hip_flexion_lab_deg", "hip_flexion_deg", "hip flexion, lab pelvis frame [deg]"),
    ("knee_flexion_deg", "knee_flexion_deg", "knee flexion [deg]"),
    ("ankle_dorsiflexion_deg", "ankle_dorsiflexion_deg", "ankle dorsiflexion [deg]"),
)
MUSCLES = ("SOL", "TA", "GAS", "VAS", "HAM", "RF", "GLU", "HFL")
MUSCLE_NAMES = {
    "SOL": "soleus",
    "TA": "tibialis anterior",
    "GAS": "gastrocnemius",
    "VAS": "vasti",
    "HAM": "hamstrings",
    "RF": "rectus femoris",
    "GLU": "glutei",
    "HFL": "hip flexors",
}
BASAL_W_PER_KG = 1.51  # MODEL.md §3, basal metabolic rate


class ReportError(ValueError):
    """Input a report cannot be made from."""


Bands = dict[str, dict[str, np.ndarray]]


def load_bands(path: Path = BANDS_CSV) -> Bands:
    """A band file: ``{variable: {"percent", "min", "mean", "max"}}`` (columns ``<var>_min`` ...)."""
    from worker.sim.humanlike import BandError
    from worker.sim.humanlike import load_bands as read

    try:
        return read(path)
    except BandError as exc:
        raise ReportError(str(exc)) from exc


def _cycle_signal(gait_cycle: Mapping[str, Any], side: str, signal: str) -> tuple[Any, Any] | None:
    data = (gait_cycle.get(side) or {}).get(signal)
    if not data or not data.get("mean"):
        return None
    mean = np.asarray(data["mean"], dtype=float)
    sd = np.asarray(data.get("sd") or np.zeros_like(mean), dtype=float)
    return mean, sd


def stride_counts(gait_cycle: Mapping[str, Any]) -> dict[str, int]:
    """Complete strides behind each leg's averages."""
    counts: dict[str, int] = {}
    for side in SIDES:
        entry = gait_cycle.get(side) or {}
        value = entry.get("strides", gait_cycle.get("strides", 0))
        counts[side] = int(value) if isinstance(value, int | float) else 0
    return counts


def _plot_sides(ax: Any, gait_cycle: Mapping[str, Any], signal: str) -> bool:
    plotted = False
    for side in SIDES:
        curve = _cycle_signal(gait_cycle, side, signal)
        if curve is None:
            continue
        mean, sd = curve
        percent = np.linspace(0.0, 100.0, len(mean))
        colour = SIDE_COLOURS[side]
        ax.plot(percent, mean, color=colour, lw=1.8, label=f"simulation, {side} (mean ± SD)")
        ax.fill_between(percent, mean - sd, mean + sd, color=colour, alpha=0.15, lw=0)
        plotted = True
    return plotted


def _plot_band(ax: Any, bands: Bands | None, variable: str) -> None:
    if not bands or variable not in bands:
        return
    band = bands[variable]
    ax.fill_between(
        band["percent"],
        band["min"],
        band["max"],
        color="0.6",
        alpha=0.35,
        lw=0,
        label=f"human, {BANDS_CITATION} (mean ± 1 SD)",
    )
    ax.plot(band["percent"], band["mean"], color="0.35", lw=1.2, ls="--")


def plot_joint_angles(
    gait_cycle: Mapping[str, Any], bands: Bands | None, path: Path, title: str
) -> Path:
    """Hip, knee and ankle angles over the gait cycle against the human band."""
    fig, axes = plt.subplots(1, 3, figsize=(13, 4), constrained_layout=True)
    for ax, (signal, variable, label) in zip(axes, JOINTS, strict=True):
        _plot_band(ax, bands, variable)
        if not _plot_sides(ax, gait_cycle, signal) and signal != variable:
            _plot_sides(ax, gait_cycle, variable)
            label = label.replace("lab pelvis frame", "model pelvis frame")
        ax.set_xlabel("gait cycle [%] (heel strike to heel strike)")
        ax.set_ylabel(label)
        ax.set_xlim(0, 100)
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, bbox_to_anchor=(0.5, -0.12))
    fig.suptitle(title)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_grf(gait_cycle: Mapping[str, Any], bands: Bands | None, path: Path, title: str) -> Path:
    """Vertical ground reaction force in body weights over the gait cycle against the band."""
    fig, ax = plt.subplots(figsize=(6.5, 4), constrained_layout=True)
    _plot_band(ax, bands, "grf_vertical_bw")
    _plot_sides(ax, gait_cycle, "grf_vertical_bw")
    ax.set_xlabel("gait cycle [%] (heel strike to heel strike)")
    ax.set_ylabel("vertical ground reaction force [body weights]")
    ax.set_xlim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title(title)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


def plot_moments(gait_cycle: Mapping[str, Any], path: Path, title: str) -> Path:
    """Net hip, knee and ankle moments over the gait cycle (N·m/kg, extension +)."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), sharex=True)
    plotted = False
    for ax, (signal, label) in zip(
        axes,
        (
            ("hip_moment_nm_kg", "hip extension moment [N·m/kg]"),
            ("knee_moment_nm_kg", "knee extension moment [N·m/kg]"),
            ("ankle_moment_nm_kg", "ankle plantarflexion moment [N·m/kg]"),
        ),
        strict=True,
    ):
        plotted = _plot_sides(ax, gait_cycle, signal) or plotted
        ax.axhline(0.0, color="0.7", lw=0.8)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("gait cycle [%]")
    if plotted:
        axes[0].legend(fontsize=8, loc="best")
    else:  # a recording from before the moments were recorded
        axes[1].text(
            0.5,
            0.5,
            "no joint moments in this recording",
            ha="center",
            va="center",
            transform=axes[1].transAxes,
        )
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _bounds(controller: Controller) -> tuple[list[str], list[str]] | None:
    """(free parameters on a bound, terms turned off) of a controller's values."""
    from worker.sim import param_space
    from worker.sim.humanlike import gains_on_bounds

    try:
        space = param_space(controller.config())
        return (
            gains_on_bounds(controller.values, space),
            gains_on_bounds(controller.values, space, floors=True),
        )
    except Exception:  # values that do not fit their space: nothing to say about bounds
        return None


def human_table(
    human: Mapping[str, Any],
    gait: str,
    target_speed: float,
    bounds: tuple[list[str], list[str]] | None = None,
) -> str:
    """Markdown: the human-likeness figures and the human-like criteria."""
    from worker.sim.humanlike import criteria

    checks = criteria(human, gait, target_speed)
    failing = [text.split(" (")[0] for text, passed in checks if not passed]
    verdict = (
        "human-like by every criterion"
        if not failing
        else "not human-like yet; failing: " + "; ".join(failing)
    )
    lines = [
        f"Human-likeness score: **{human.get('score', 0):.0f}/100** (docs/model.md). "
        f"{len(checks) - len(failing)} of {len(checks)} criteria pass against the human figures "
        f"(Bovi et al. 2011 bands, BENCHMARKS.md): {verdict}.",
        "",
        "| criterion | result |",
        "|---|---|",
    ]
    for text, passed in checks:
        lines.append(f"| {text} | {'PASS' if passed else 'FAIL'} |")
    if bounds is not None:
        on, off = bounds
        lines.append(
            f"| free parameters on a bound: {', '.join(on) or 'none'}"
            + (
                f" (terms turned off, at 0 or the excitation minimum: {', '.join(off)})"
                if off
                else ""
            )
            + f" | {'PASS' if not on else 'FAIL'} |"
        )
    lab = human.get("band_coverage") or {}
    own = human.get("band_coverage_model_frame") or {}
    if lab and own:
        lines += [
            "",
            "Hip and pelvis tilt are compared in the gait lab's pelvis frame, pitched 9° forward"
            " of the model's (docs/model.md): inside the band "
            + ", ".join(
                f"{j.replace('_', ' ')} {_percent(lab.get(j))} (model frame {_percent(own.get(j))})"
                for j in ("hip", "pelvis_tilt")
            )
            + " of the cycle; the pelvis tilt is not scored.",
        ]
    peaks = human.get("peak_moments_nm_kg") or {}
    if peaks:
        lines += [
            "",
            "Peak net joint moments (N·m/kg): "
            + ", ".join(f"{k.replace('_', ' ')} {_number(v)}" for k, v in peaks.items())
            + f". Peak vertical GRF: {_number(human.get('peak_grf_raw_bw'))} BW at 100 Hz, "
            f"{_number(human.get('peak_grf_filtered_bw'))} BW after a 15 Hz low-pass.",
        ]
    stops = human.get("stops_in_stance_nm") or {}
    if stops:
        lines += [
            "",
            "Mean |torque| the joint stops carry in stance (soft stop / hard range): "
            + ", ".join(
                f"{j} {_number(v['soft'], 1)} / {_number(v['hard'], 1)} N·m"
                for j, v in stops.items()
            )
            + ".",
        ]
    return "\n".join(lines)


def plot_activations(gait_cycle: Mapping[str, Any], path: Path, title: str) -> Path:
    """The eight muscles' activations over the gait cycle, both legs."""
    fig, axes = plt.subplots(2, 4, figsize=(14, 6), sharex=True, constrained_layout=True)
    for ax, muscle in zip(axes.ravel(), MUSCLES, strict=True):
        _plot_sides(ax, gait_cycle, f"activation_{muscle}")
        ax.set_title(f"{muscle} ({MUSCLE_NAMES[muscle]})", fontsize=10)
        ax.set_xlim(0, 100)
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("gait cycle [%]")
    for ax in axes[:, 0]:
        ax.set_ylabel("activation [0-1]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8, bbox_to_anchor=(0.5, -0.06))
    fig.suptitle(title)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path


@dataclass
class HumanFigure:
    quantity: str
    value: str
    source: str


def human_figures(gait: str, speed: float | None) -> dict[str, HumanFigure]:
    """The human figures of ``reference/BENCHMARKS.md`` a gait of this kind compares with."""
    if gait == "run":
        v = speed or 3.0
        return {
            "mean_speed": HumanFigure("speed [m/s]", "walk-run transition ≈ 2", "BENCHMARKS.md"),
            "cost_of_transport": HumanFigure(
                "cost of transport [J/(kg·m)]",
                f"net ≈ 4.2, nearly independent of speed (≈ {4.2 + BASAL_W_PER_KG / v:.1f} gross "
                f"at {v:g} m/s, adding basal {BASAL_W_PER_KG} W/kg)",
                "Margaria et al. 1963",
            ),
            "peak_grf_bw": HumanFigure(
                "peak vertical GRF [BW]", "≈ 2.2–2.6 at 3 m/s", "Keller et al. 1996"
            ),
        }
    return {
        "mean_speed": HumanFigure("speed [m/s]", "preferred 1.24 ± 0.17", "Kowalsky et al. 2019"),
        "stride_length_m": HumanFigure(
            "stride length [m]", "≈ 1.35–1.4 at 1.25 m/s", "derived in BENCHMARKS.md"
        ),
        "stride_frequency_hz": HumanFigure(
            "stride frequency [Hz]", "≈ 0.9 at ~1.3 m/s", "Umberger & Martin 2007"
        ),
        "cost_of_transport": HumanFigure(
            "cost of transport [J/(kg·m)]",
            "gross 3.0–3.5 at ~1.25 m/s (net ≈ 2.1 at the optimum)",
            "Roberts et al. 2016; Margaria et al. 1963",
        ),
        "peak_grf_bw": HumanFigure(
            "peak vertical GRF [BW]", "≈ 1.05 and 1.15 (trough ≈ 0.8)", "Bovi et al. 2011 band"
        ),
    }


def _percent(x: Any) -> str:
    return "–" if x is None else f"{100 * float(x):.0f} %"


def _number(value: Any, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if isinstance(value, int | float):
        return f"{value:.{digits}f}"
    return str(value)


def metrics_table(
    metrics: Mapping[str, Any],
    gait: str,
    target_speed: float | None,
    filtered_grf: float | None = None,
) -> str:
    """Markdown table: the simulation's figures beside the human ones. With ``filtered_grf``
    (the recording's peak after a 15 Hz low-pass, as the human data were filtered) the GRF row
    compares that, with the rollout's 10 ms peak beside it."""
    figures = human_figures(gait, target_speed)
    order = (
        "mean_speed",
        "stride_length_m",
        "stride_frequency_hz",
        "cost_of_transport",
        "peak_grf_bw",
    )
    labels = {
        "mean_speed": "speed [m/s]",
        "stride_length_m": "stride length [m]",
        "stride_frequency_hz": "stride frequency [Hz]",
        "cost_of_transport": "cost of transport [J/(kg·m)]",
        "peak_grf_bw": "peak vertical GRF [BW]",
    }
    lines = ["| quantity | simulation | human | source |", "|---|---|---|---|"]
    for key in order:
        human = figures.get(key)
        value = _number(metrics.get(key))
        if key == "mean_speed" and metrics.get("speed_last_half") is not None:
            # the steady gait, as the library's criterion judges it
            value = f"{_number(metrics['speed_last_half'])} (second half; whole rollout {value})"
        if key == "peak_grf_bw" and filtered_grf is not None:
            value = f"{_number(filtered_grf)} (15 Hz low-pass; 10 ms peak {value})"
        lines.append(
            f"| {labels[key]} | {value} | "
            f"{human.value if human else '–'} | {human.source if human else ''} |"
        )
    return "\n".join(lines)


def simulate_controller(controller: Controller, duration: float | None = None) -> Any:
    """The recorded rollout of a controller (``worker.sim.Result``)."""
    from worker.sim import simulate

    config = controller.config(duration=duration, record=True)
    return simulate(dict(controller.values), config)


def write_report(
    controller: Controller,
    out_dir: Path,
    *,
    duration: float | None = None,
    bands_path: Path | None = None,
    result: Any = None,
) -> Path:
    """Simulate ``controller`` with recording and write its figures and markdown report."""
    config = controller.config(duration=duration, record=True)
    if result is None:
        result = simulate_controller(controller, duration)
    gait_cycle = getattr(result, "gait_cycle", None) or {}
    strides = stride_counts(gait_cycle)
    if not any(strides.values()):
        raise ReportError(f"{controller.name}: the rollout has no complete stride to average")
    gait = str(getattr(config, "gait", "walk"))
    planar = bool(getattr(config, "planar", False))
    bands: Bands | None
    if bands_path is not None:
        bands = load_bands(bands_path)
    elif gait == "walk":
        bands = load_bands()
    else:
        bands = None  # no running band ships; a user may pass one with --bands
    figures_dir = out_dir / controller.name
    figures_dir.mkdir(parents=True, exist_ok=True)
    label = f"{controller.name}{' (planar)' if planar else ''}"
    angles = plot_joint_angles(
        gait_cycle, bands, figures_dir / "joint_angles.png", f"{label}: sagittal joint angles"
    )
    grf = plot_grf(
        gait_cycle,
        bands,
        figures_dir / "grf_vertical.png",
        f"{label}: vertical ground reaction force",
    )
    activations = plot_activations(
        gait_cycle, figures_dir / "activations.png", f"{label}: muscle activations"
    )
    moments = plot_moments(gait_cycle, figures_dir / "joint_moments.png", f"{label}: joint moments")
    human = getattr(result, "human", None) or {}
    metrics = dict(result.metrics)
    meta = controller.metadata
    band_note = (
        f"Grey: human walking band, mean ± 1 SD ({BANDS_CITATION}; `data/reference/`)."
        if bands is not None and bands_path is None
        else f"Grey: the band file `{bands_path}`."
        if bands is not None
        else "No running band ships with gaitlab; compare with the literature figures above "
        "(or pass a band file with --bands)."
    )
    fall = metrics.get("fall_time")
    rel = Path(controller.name)
    lines = [
        f"# {label}",
        "",
        f"{gait} at a target speed of {_number(getattr(config, 'target_speed', None))} m/s, "
        f"effort model `{getattr(config, 'effort', '?')}`"
        f"{', planar model' if planar else ', 3D model'}. Replayed for "
        f"{_number(getattr(config, 'duration', None), 1)} s of simulated time: "
        + (f"**fell at {_number(fall)} s**." if fall is not None else "no fall.")
        + f" Gait-cycle averages over {strides['left']} (left) and {strides['right']} (right)"
        " complete strides.",
        "",
        metrics_table(
            metrics,
            gait,
            getattr(config, "target_speed", None),
            human.get("peak_grf_filtered_bw"),
        ),
        "",
        "Simulation figures: mean over the rollout (speed, cost of transport: the model's "
        "metabolic energy including basal, per kg and metre) or over its strides.",
        "",
        "## Human-likeness",
        "",
        human_table(human, gait, float(getattr(config, "target_speed", 0.0)), _bounds(controller))
        if human
        else "No human-likeness figures (the recording lacks them).",
        "",
        "## Joint angles",
        "",
        f"![sagittal joint angles]({(rel / angles.name).as_posix()})",
        "",
        f"Hip flexion, knee flexion and ankle dorsiflexion (degrees) over the gait cycle "
        f"(0 % = heel strike of the leg shown). Coloured: simulation, mean ± SD over strides. "
        f"{band_note}",
        "",
        "## Vertical ground reaction force",
        "",
        f"![vertical ground reaction force]({(rel / grf.name).as_posix()})",
        "",
        f"Vertical ground reaction force under the leg shown, in body weights. {band_note}",
        "",
        "## Muscle activations",
        "",
        f"![muscle activations]({(rel / activations.name).as_posix()})",
        "",
        "Activation (0–1) of the eight muscle-tendon units of each leg over the gait cycle.",
        "",
        "## Joint moments",
        "",
        f"![joint moments]({(rel / moments.name).as_posix()})",
        "",
        "Net joint moments (muscles, stops and passive damping; what inverse dynamics of the "
        "motion gives), per kg, extension and plantarflexion positive. No human moment band "
        "ships with gaitlab (none found under a licence that allows it); typical walking peaks "
        "are about 1.0 (hip extension), 0.5–0.8 (knee extension) and 1.4–1.6 N·m/kg (ankle "
        "plantarflexion; Winter 2009, Biomechanics and Motor Control of Human Movement).",
        "",
        "## Provenance",
        "",
        "| | |",
        "|---|---|",
    ]
    for key in (
        "preset",
        "model",
        "effort",
        "seed",
        "generations",
        "popsize",
        "wall_time_s",
        "total_wall_time_s",
        "commit",
    ):
        if key in meta:
            lines.append(f"| {key} | {meta[key]} |")
    if meta.get("held"):  # curriculum --hold: kept at the starting value through every stage
        held = ", ".join(f"{name} = {controller.values[name]:.4g}" for name in meta["held"])
        lines.append(f"| held at their starting values | {held} |")
    if meta.get("command"):
        lines.append(f"| command | `{meta['command']}` |")
    report = out_dir / f"{controller.name}.md"
    report.write_text("\n".join(lines) + "\n")
    return report


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _UsageError(message)


def report_main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``gaitlab report``; returns the exit status."""
    parser = _Parser(prog="gaitlab report", description="Write a gait report for a controller.")
    parser.add_argument("controllers", nargs="+", help="controller files or library names")
    parser.add_argument("--out", type=Path, default=REPO_ROOT / "docs" / "gaits")
    parser.add_argument("--duration", type=float, help="simulated seconds (default: its own)")
    parser.add_argument("--bands", type=Path, help="a band CSV to compare against")
    try:
        args = parser.parse_args(list(sys.argv[1:] if argv is None else argv))
        if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
            raise _UsageError(f"--duration: expected a positive number, got {args.duration}")
        controllers = [load_controller(name) for name in args.controllers]
        for controller in controllers:
            print(write_report(controller, args.out, duration=args.duration, bands_path=args.bands))
    except SystemExit as exc:
        return int(exc.code or 0)
    except (_UsageError, ControllerError, ReportError) as exc:
        print(f"gaitlab report: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(report_main())
