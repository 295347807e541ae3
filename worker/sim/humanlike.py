"""How human a recorded gait is: the figures gait labs report, against human data.

From a recorded rollout (`Result.trajectories`, `Result.gait_cycle`, its events and metrics):
per-joint band coverage (hip, knee, ankle, pelvis tilt against the Bovi et al. 2011 walking
bands), cadence, stride length, the stance knee's flexion peak (walking: in the first half of
stance, ``LOADING_PART``) and minimum, peak vertical GRF
(the 100 Hz samples, and low-passed at 15 Hz as the human data were), the COM's vertical
excursion, net joint moments and their peaks, cost of transport, the torque each joint stop
carries in stance, and one human-likeness score (docs/model.md, "Human-likeness"). Nothing here
simulates: the numbers are read off the recording.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from catalogue import reference

BANDS_CSV = (
    Path(__file__).resolve().parents[2] / "data" / "reference" / "walking_normative_bands.csv"
)
BANDS_CITATION = "Bovi et al. 2011, Gait & Posture 33(1):6-13"
#: the joints whose band coverage is reported: (figure name, gait-cycle signal, band variable).
#: Hip and pelvis are compared in the lab's pelvis frame (``gaitcycle.LAB_PELVIS_PITCH_DEG``).
BAND_JOINTS = (
    ("hip", "hip_flexion_lab_deg", "hip_flexion_deg"),
    ("knee", "knee_flexion_deg", "knee_flexion_deg"),
    ("ankle", "ankle_dorsiflexion_deg", "ankle_dorsiflexion_deg"),
    ("pelvis_tilt", "pelvis_tilt_lab_deg", "pelvis_tilt_deg"),
)
#: the same two in the model's own pelvis frame, reported beside them (not scored)
MODEL_FRAME_JOINTS = (
    ("hip", "hip_flexion_deg", "hip_flexion_deg"),
    ("pelvis_tilt", "pelvis_tilt_deg", "pelvis_tilt_deg"),
)
#: band coverages that enter the score: the pelvis tilt's mean defines the lab frame, so its
#: coverage there tests only its swing over the cycle and is reported, not scored
SCORED_BANDS = ("hip", "knee", "ankle")
GRF_CUTOFF_HZ = 15.0  # the human GRF data's low-pass (Bovi et al. 2011 filter their force plates)
#: samples before this (s) are the start's transient and not judged [ours]
SETTLE_S = 1.0
#: the part of each stance whose knee flexion peak is the "stance flexion peak", walking: the
#: first half, loading response and mid-stance (Perry's phases: 0–30 % of a 60 % stance), where
#: a person's knee flexes to about 19° and extends again. The second half ends in pre-swing,
#: where the knee flexes for the swing (a person's is at about 37° at toe-off), so a peak over
#: the whole stance would be the toe-off angle. Running: the whole stance (its peak is at
#: mid-stance; the knee extends to toe-off).
LOADING_PART = {"walk": 0.5, "run": 1.0}
SIDES = ("left", "right")

Bands = dict[str, dict[str, np.ndarray]]


class BandError(ValueError):
    """A band file that cannot be read."""


def load_bands(path: Path = BANDS_CSV) -> Bands:
    """A band file: ``{variable: {"percent", "min", "mean", "max"}}`` (columns ``<var>_min`` ...)."""
    try:
        with path.open(newline="") as handle:
            rows = list(csv.DictReader(handle))
    except OSError as exc:
        raise BandError(f"{path}: {exc.strerror}") from exc
    if not rows or "gait_cycle_percent" not in rows[0]:
        raise BandError(f"{path}: expected a gait_cycle_percent column")
    percent = np.array([float(r["gait_cycle_percent"]) for r in rows])
    bands: Bands = {}
    for column in rows[0]:
        if column.endswith("_mean"):
            variable = column[: -len("_mean")]
            if f"{variable}_min" in rows[0] and f"{variable}_max" in rows[0]:
                bands[variable] = {
                    "percent": percent,
                    **{
                        edge: np.array([float(r[f"{variable}_{edge}"]) for r in rows])
                        for edge in ("min", "mean", "max")
                    },
                }
    return bands


# --- human reference ranges by gait and speed [ours, from BENCHMARKS.md and the literature] ---
def human_ranges(gait: str, speed: float) -> dict[str, tuple[float, float]]:
    """The human range of each scored figure at this gait and speed (m/s); the stride, cadence
    and cost-of-transport relations are the catalogue's (`catalogue/reference.py`).

    Walking: stride length ≈ 0.9 + 0.4 v m (1.4 m at 1.25 m/s, Umberger & Martin 2007's 0.9 Hz),
    cadence = 120 v / stride, both ±8 %; peak vertical GRF 1.0–1.3 BW (the bands' peaks are 1.05
    and 1.15); gross cost of transport 2.8–4.0 J/(kg·m) (3.0–3.5 at 1.25 m/s, Roberts et al.
    2016); stance knee flexion peak 10–25°; COM vertical excursion 3–6 cm. Running: cadence
    ≈ 150 + 7 v steps/min ±8 % (≈ 170 at 3 m/s); peak GRF 2.0–3.0 BW (Keller et al. 1996);
    gross cost of transport 4.2–5.5 (net ≈ 4.2, Margaria et al. 1963, plus basal); stance knee
    flexion peak 30–50°; COM excursion 6–10 cm. The stance knee's minimum: −2° to 10° walking,
    to 20° running (a knee that hyperextends onto its stop scores 0 beyond −3°).
    """
    cadence = reference.cadence_steps_per_min(gait, speed)
    stride = reference.stride_length_m(gait, speed)
    if gait == "run":
        return {
            "cadence_steps_per_min": reference.within(cadence),
            "stride_length_m": reference.within(stride),
            "peak_grf_filtered_bw": (2.0, 3.0),
            "cost_of_transport": reference.COST_OF_TRANSPORT["run"],
            "stance_knee_flexion_peak_deg": (30.0, 50.0),
            "stance_knee_flexion_min_deg": (-2.0, 20.0),
            "com_vertical_excursion_m": (0.06, 0.10),
        }
    return {
        "cadence_steps_per_min": reference.within(cadence),
        "stride_length_m": reference.within(stride),
        "peak_grf_filtered_bw": (1.0, 1.3),
        "cost_of_transport": reference.COST_OF_TRANSPORT["walk"],
        "stance_knee_flexion_peak_deg": (10.0, 25.0),
        "stance_knee_flexion_min_deg": (-2.0, 10.0),
        "com_vertical_excursion_m": (0.03, 0.06),
    }


def closeness(x: float | None, lo: float, hi: float) -> float:
    """1 inside [lo, hi], falling linearly to 0 at 50 % of the nearer edge outside it."""
    if x is None or not np.isfinite(x):
        return 0.0
    if lo <= x <= hi:
        return 1.0
    edge = lo if x < lo else hi
    return float(max(0.0, 1.0 - abs(x - edge) / (0.5 * abs(edge))))


# --- the figures ----------------------------------------------------------------------------
def band_coverage(
    gait_cycle: Mapping[str, Any], bands: Bands, joints: tuple = BAND_JOINTS
) -> dict[str, float | None]:
    """Per joint, the fraction of the cycle's 101 samples where the mean curve lies inside the
    band (mean over the legs with strides)."""
    out: dict[str, float | None] = {}
    for name, signal, variable in joints:
        band = bands.get(variable)
        fractions = []
        for side in SIDES:
            data = (gait_cycle.get(side) or {}).get(signal)
            if band is None or not data or not data.get("mean"):
                continue
            y = np.asarray(data["mean"], dtype=float)
            pct = np.linspace(0.0, 100.0, len(y))
            lo = np.interp(pct, band["percent"], band["min"])
            hi = np.interp(pct, band["percent"], band["max"])
            fractions.append(float(np.mean((y >= lo) & (y <= hi))))
        out[name] = float(np.mean(fractions)) if fractions else None
    return out


def _intervals(starts: list[float], ends: list[float]) -> list[tuple[float, float]]:
    """Each start paired with the first end after it."""
    out = []
    ends = sorted(ends)
    for a in sorted(starts):
        later = [b for b in ends if b > a]
        if later:
            out.append((a, later[0]))
    return out


def low_pass(y: np.ndarray, fs: float, cutoff: float = GRF_CUTOFF_HZ) -> np.ndarray:
    """Zero-lag 2nd-order Butterworth, forward and backward (4th order in effect)."""
    if len(y) <= 9 or cutoff >= 0.5 * fs:
        return np.asarray(y, dtype=float)
    from scipy.signal import butter, filtfilt  # imported here: scipy.signal takes seconds

    b, a = butter(2, cutoff, fs=fs)
    return filtfilt(b, a, np.asarray(y, dtype=float))


def figures(
    trajectories: Mapping[str, Any],
    gait_cycle: Mapping[str, Any],
    events: Mapping[str, Any],
    metrics: Mapping[str, Any],
    *,
    gait: str,
    target_speed: float,
    mass: float,
    bands: Bands | None = None,
) -> dict[str, Any]:
    """Every human-likeness figure of one recorded rollout, and its score."""
    t = np.asarray(trajectories["time"], dtype=float)
    fs = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 100.0
    judged = t >= min(SETTLE_S, t[-1] / 2)
    hs = events.get("heel_strikes", {})
    to = events.get("toe_offs", {})
    out: dict[str, Any] = {}

    if bands is None:
        bands = load_bands()
    out["band_coverage"] = band_coverage(gait_cycle, bands) if gait == "walk" else None
    out["band_coverage_model_frame"] = (
        band_coverage(gait_cycle, bands, MODEL_FRAME_JOINTS) if gait == "walk" else None
    )

    freq = metrics.get("stride_frequency_hz")
    out["cadence_steps_per_min"] = None if freq is None else 120.0 * float(freq)
    out["stride_length_m"] = metrics.get("stride_length_m")

    # stance phases of each leg: heel strike to its toe-off
    joints = trajectories["joint_angles_deg"]
    peaks, stance_min = [], None
    stance_masks = {}
    for side in SIDES:
        knee = np.asarray(joints[f"knee_flexion_{side[0]}"], dtype=float)
        mask = np.zeros(len(t), dtype=bool)
        for a, b in _intervals(hs.get(side, []), to.get(side, [])):
            if a < SETTLE_S:
                continue
            w = (t >= a) & (t <= b)
            mask |= w
            loading = (t >= a) & (t <= a + LOADING_PART.get(gait, 1.0) * (b - a))
            if loading.any():  # a stance shorter than one sample has no loading peak
                peaks.append(float(knee[loading].max()))
            if w.any():
                low = float(knee[w].min())
                stance_min = low if stance_min is None else min(stance_min, low)
        stance_masks[side] = mask
    out["stance_knee_flexion_peak_deg"] = float(np.mean(peaks)) if peaks else None
    out["stance_knee_flexion_min_deg"] = stance_min

    grf = trajectories["grf_bw"]
    raw = max(float(np.max(np.asarray(grf[f"{s}_vertical"])[judged])) for s in SIDES)
    filtered = max(
        float(np.max(low_pass(np.asarray(grf[f"{s}_vertical"], dtype=float), fs)[judged]))
        for s in SIDES
    )
    out["peak_grf_raw_bw"] = raw
    out["peak_grf_filtered_bw"] = filtered

    excursion = None
    if "com" in trajectories:
        z = np.asarray(trajectories["com"]["z"], dtype=float)
        swings = []
        strikes = sorted(h for h in hs.get("left", []) if h >= SETTLE_S)
        for a, b in zip(strikes, strikes[1:], strict=False):
            w = (t >= a) & (t <= b)
            if w.sum() > 2:
                swings.append(float(z[w].max() - z[w].min()))
        excursion = float(np.mean(swings)) if swings else None
    out["com_vertical_excursion_m"] = excursion

    out["peak_moments_nm_kg"] = _moment_peaks(gait_cycle)
    out["stops_in_stance_nm"] = _stop_load(trajectories, stance_masks)
    out["cost_of_transport"] = metrics.get("cost_of_transport")

    ranges = human_ranges(gait, target_speed)
    parts = {name: closeness(out.get(name), lo, hi) for name, (lo, hi) in ranges.items()}
    if out["band_coverage"] is not None:
        for name in SCORED_BANDS:
            value = out["band_coverage"].get(name)
            parts[f"band_{name}"] = 0.0 if value is None else float(value)
    out["score_parts"] = parts
    out["score"] = 100.0 * float(np.mean(list(parts.values())))
    return out


def _moment_peaks(gait_cycle: Mapping[str, Any]) -> dict[str, float | None]:
    """Peaks of the legs' mean net joint moments over the cycle (N·m/kg, extension +)."""
    out: dict[str, float | None] = {}
    for joint, positive, negative in (
        ("hip", "hip_extension", "hip_flexion"),
        ("knee", "knee_extension", "knee_flexion"),
        ("ankle", "ankle_plantarflexion", "ankle_dorsiflexion"),
    ):
        curves = [
            np.asarray(gait_cycle[s][f"{joint}_moment_nm_kg"]["mean"], dtype=float)
            for s in SIDES
            if (gait_cycle.get(s) or {}).get(f"{joint}_moment_nm_kg")
        ]
        if not curves:
            out[positive] = out[negative] = None
            continue
        mean = np.mean(curves, axis=0)
        out[positive] = float(max(0.0, mean.max()))
        out[negative] = float(max(0.0, -mean.min()))
    return out


def _stop_load(trajectories: Mapping[str, Any], stance: Mapping[str, np.ndarray]) -> dict:
    """Mean |torque| each joint stop carries in stance (N·m), soft and hard, over both legs:
    hip, knee and ankle, and the toes' hard range where the recording has it (the toes have no
    soft stop: their soft load reads 0)."""
    stops = trajectories.get("stop_torques_nm")
    if not stops:
        return {}
    out: dict[str, dict[str, float]] = {}
    joints = ["hip_flexion", "knee_flexion", "ankle_dorsiflexion"]
    if "toe_extension_l" in stops.get("hard", {}):
        joints.append("toe_extension")
    for joint in joints:
        entry = {}
        for kind in ("soft", "hard"):
            values = []
            for side in SIDES:
                series = stops[kind].get(f"{joint}_{side[0]}")
                if series is None:  # no such stop
                    continue
                y = np.abs(np.asarray(series, dtype=float))
                mask = stance[side]
                if mask.any():
                    values.append(y[mask])
            entry[kind] = float(np.mean(np.concatenate(values))) if values else 0.0
        out[joint.split("_")[0]] = entry
    return out


def criteria(human: Mapping[str, Any], gait: str, target_speed: float) -> list[tuple[str, bool]]:
    """The human-like gait criteria (the library's bar), each as (what was measured, passed):
    hip, knee and ankle inside the band ≥ 70 % of the cycle at 1.25 m/s and ≥ 60 % at other
    walking speeds; cadence and stride length in the human range for the speed; the stance knee
    never below −2° and its flexion peak 10–25° (walking); filtered peak GRF ≤ 1.5 BW walking,
    ≤ 3 BW running; cost of transport ≤ 4.5 J/(kg·m) at 1.25 m/s; COM excursion 3–6 cm walking.
    """

    def fmt(x: Any, spec: str = ".2f") -> str:
        return "–" if x is None else format(x, spec)

    out: list[tuple[str, bool]] = []
    ranges = human_ranges(gait, target_speed)
    if gait == "walk":
        need = 0.7 if abs(target_speed - 1.25) < 1e-6 else 0.6
        cov = human.get("band_coverage") or {}
        for joint in ("hip", "knee", "ankle"):
            v = cov.get(joint)
            out.append(
                (
                    f"{joint} inside the band {fmt(None if v is None else 100 * v, '.0f')} % of the "
                    f"cycle (≥ {100 * need:.0f} %)",
                    v is not None and v >= need,
                )
            )
    for key, label, spec in (
        ("cadence_steps_per_min", "cadence", ".0f"),
        ("stride_length_m", "stride length", ".2f"),
    ):
        lo, hi = ranges[key]
        v = human.get(key)
        out.append(
            (
                f"{label} {fmt(v, spec)} (human {lo:{spec}}–{hi:{spec}})",
                v is not None and lo <= v <= hi,
            )
        )
    knee_min = human.get("stance_knee_flexion_min_deg")
    out.append(
        (
            f"stance knee never below −2°: minimum {fmt(knee_min, '.1f')}°",
            knee_min is not None and knee_min >= -2.0,
        )
    )
    if gait == "walk":
        peak = human.get("stance_knee_flexion_peak_deg")
        out.append(
            (
                f"stance knee flexion peak {fmt(peak, '.1f')}° (10–25°)",
                peak is not None and 10.0 <= peak <= 25.0,
            )
        )
    grf = human.get("peak_grf_filtered_bw")
    bound = 1.5 if gait == "walk" else 3.0
    out.append(
        (f"peak vertical GRF, 15 Hz: {fmt(grf)} BW (≤ {bound:g})", grf is not None and grf <= bound)
    )
    if gait == "walk" and abs(target_speed - 1.25) < 1e-6:
        cot = human.get("cost_of_transport")
        out.append(
            (f"cost of transport {fmt(cot)} J/(kg·m) (≤ 4.5)", cot is not None and cot <= 4.5)
        )
    if gait == "walk":
        com = human.get("com_vertical_excursion_m")
        out.append(
            (
                f"COM vertical excursion {fmt(None if com is None else 100 * com, '.1f')} cm (3–6)",
                com is not None and 0.03 <= com <= 0.06,
            )
        )
    return out


#: parameters whose lower bound is a physical floor, not a modelling choice: a pre-stimulation
#: at the excitation minimum, a feedback gain at 0 (that reflex off)
FLOOR_PREFIXES = ("p_", "G_", "k_", "s_")


def gains_on_bounds(
    values: Mapping[str, float], space: Any, margin: float = 0.01, *, floors: bool = False
) -> list[str]:
    """The free parameters within `margin` of their range's width from a bound: a gain that the
    optimizer drove to its bound is a sign that the model lacks something (docs/model.md).
    Read from the complete set the rollout runs (``space.validate``): a set made on an earlier
    revision, replayed on a later one, lacks the later parameters, which take their inherited
    or initial values.

    A pre-stimulation at the excitation minimum or a reflex gain at 0 is the optimizer turning
    that term off, which the range cannot widen: those are listed only with `floors=True`
    (and only those then)."""
    complete = space.validate(values)
    out = []
    for name in space.free:
        lo, hi = space.lower[name], space.upper[name]
        x = complete[name]
        at_lo = x <= lo + margin * (hi - lo)
        at_hi = x >= hi - margin * (hi - lo)
        floor = at_lo and name.startswith(FLOOR_PREFIXES) and lo in (0.0, 0.01)
        if (at_lo or at_hi) and floor == floors:
            out.append(name)
    return out
