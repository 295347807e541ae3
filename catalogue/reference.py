"""Human walking and running figures against speed, the relations a simulated gait is held to
(`worker/sim/humanlike.py`'s ranges and the library page's curves), from BENCHMARKS.md and the
literature they cite. Plain numbers: the standard library only."""

from __future__ import annotations

from dataclasses import dataclass

#: the stride and cadence ranges: the relation's value ±8 % [ours]
LOW, HIGH = 0.92, 1.08
#: the speeds each relation is drawn over (m/s): walking up to the walk–run transition (≈ 2 m/s)
SPEEDS = {"walk": (0.75, 2.0), "run": (2.0, 5.0)}
PREFERRED_WALKING_SPEED = (1.24, 0.17)  # m/s, mean ± SD, Kowalsky et al. 2019, J Exp Biol 222
#: gross metabolic cost of transport (J/(kg·m), basal included), the range humanlike scores
COST_OF_TRANSPORT = {"walk": (2.8, 4.0), "run": (4.2, 5.5)}

CITATIONS = {
    "stride_walk": "stride ≈ 0.9 + 0.4 v m (1.4 m and ≈ 0.9 Hz at 1.25 m/s: Umberger & Martin "
    "2007, J Exp Biol 210:3255), ±8 %",
    "cadence_run": "cadence ≈ 150 + 7 v steps/min (≈ 170 at 3 m/s), ±8 %",
    "cot_walk": "gross 2.8–4.0 J/(kg·m), 3.0–3.5 at 1.25 m/s (Roberts et al. 2016, PLoS ONE "
    "11:e0168070)",
    "cot_run": "gross 4.2–5.5 J/(kg·m): net ≈ 4.2 nearly independent of speed (Margaria et al. "
    "1963, J Appl Physiol 18:367) plus basal",
}


def stride_length_m(gait: str, speed: float) -> float:
    """A person's stride length (m) at this speed (m/s): 0.9 + 0.4 v walking; running, from
    the cadence relation (stride = 120 v / cadence)."""
    if gait == "run":
        return 120.0 * speed / cadence_steps_per_min(gait, speed)
    return 0.9 + 0.4 * speed


def cadence_steps_per_min(gait: str, speed: float) -> float:
    """A person's cadence (steps/min) at this speed: 150 + 7 v running; walking, 120 v over
    the stride length (two steps a stride)."""
    if gait == "run":
        return 150.0 + 7.0 * speed
    return 120.0 * speed / stride_length_m(gait, speed)


def stride_frequency_hz(gait: str, speed: float) -> float:
    """Strides per second: cadence / 120."""
    return cadence_steps_per_min(gait, speed) / 120.0


def within(value: float) -> tuple[float, float]:
    """The human range around a relation's value: ±8 %."""
    return (LOW * value, HIGH * value)


@dataclass(frozen=True)
class Curve:
    """One human relation over a speed range: the low, middle and high value at each speed."""

    gait: str
    quantity: str  # stride_length_m | stride_frequency_hz | cost_of_transport
    speed: tuple[float, ...]
    low: tuple[float, ...]
    mid: tuple[float, ...]
    high: tuple[float, ...]
    citation: str


def curves(step: float = 0.05) -> list[Curve]:
    """The human curves of stride length, stride frequency and gross cost of transport against
    speed, for walking and running, each sampled every `step` m/s."""
    out = []
    for gait, (lo, hi) in SPEEDS.items():
        points = round((hi - lo) / step) + 1
        speeds = tuple(round(lo + step * i, 4) for i in range(points))
        cite = CITATIONS["stride_walk" if gait == "walk" else "cadence_run"]
        for quantity, f in (
            ("stride_length_m", stride_length_m),
            ("stride_frequency_hz", stride_frequency_hz),
        ):
            mid = tuple(f(gait, v) for v in speeds)
            out.append(
                Curve(
                    gait,
                    quantity,
                    speeds,
                    tuple(within(m)[0] for m in mid),
                    mid,
                    tuple(within(m)[1] for m in mid),
                    cite,
                )
            )
        c_lo, c_hi = COST_OF_TRANSPORT[gait]
        out.append(
            Curve(
                gait,
                "cost_of_transport",
                speeds,
                (c_lo,) * points,
                (0.5 * (c_lo + c_hi),) * points,
                (c_hi,) * points,
                CITATIONS[f"cot_{gait}"],
            )
        )
    return out
