"""The robust objective in the optimizer: each candidate judged on K perturbed worlds.

``RobustEvaluator`` wraps any evaluator (in-process, process pool, Celery). Before each
generation the optimizer tells it the generation (``at_generation``); it then draws that
generation's K worlds with ``worker.sim.robust.perturbed_configs`` (common random numbers: every
candidate of the generation meets the same K worlds; fresh ones each generation, deterministic
in (seed, generation), so a resumed run meets the worlds it would have met), sends every
(candidate, world) pair to the inner evaluator as one batch where the evaluator can take mixed
configs (``evaluate_pairs``: the pool spreads them over its processes like any evaluations),
and gives each candidate the mean, or a chosen quantile, of its K costs.

With ``nominal`` (the default) world 0 is the unperturbed configuration, so that what the
optimizer keeps still walks well in the world the gait's figures are measured in.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from catalogue.perturbations import check_robust
from worker.optimize.evaluate import Evaluation, json_safe
from worker.optimize.simconfig import ConfigLike, as_sim_config, config_to_dict


@dataclass(frozen=True)
class RobustSettings:
    """K worlds a candidate, what they may hold, and how their costs are pooled."""

    k: int
    mix: Mapping[str, Any]  # a worker.sim.robust.PerturbationMix as a dict
    quantile: float | None = None
    nominal: bool = True
    seed: int = 0
    stratified: bool = False  # slope, push force and mass one world in each part of the range

    def __post_init__(self) -> None:
        # the one check of the robust options (catalogue.perturbations), as a run's are checked
        check_robust(
            {
                "k": self.k,
                "mix": dict(self.mix),
                "quantile": self.quantile,
                "nominal": self.nominal,
                "stratified": self.stratified,
            }
        )
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"robust.seed: expected an integer >= 0, got {self.seed!r}")

    def to_dict(self) -> dict[str, Any]:
        out = {
            "k": self.k,
            "mix": dict(self.mix),
            "quantile": self.quantile,
            "nominal": self.nominal,
            "seed": self.seed,
        }
        if self.stratified:  # only when on, as a run stores it
            out["stratified"] = True
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RobustSettings:
        unknown = set(data) - {"k", "mix", "quantile", "nominal", "seed", "stratified"}
        if unknown:
            raise ValueError(f"robust: unknown field {sorted(unknown)[0]!r}")
        if "k" not in data:
            raise ValueError("robust.k: required")
        return cls(
            k=data["k"],
            mix=dict(data.get("mix") or {}),
            quantile=data.get("quantile"),
            nominal=bool(data.get("nominal", True)),
            seed=int(data.get("seed", 0)),
            stratified=data.get("stratified", False),
        )


def worlds_of(config: ConfigLike, settings: RobustSettings, generation: int) -> list[dict]:
    """The generation's K world configurations (as dicts), world 0 the nominal one if asked."""
    from worker.sim.robust import PerturbationMix, perturbed_configs

    base = as_sim_config(config)
    mix = PerturbationMix.from_dict(settings.mix)
    drawn = settings.k - 1 if settings.nominal else settings.k
    worlds = [base] if settings.nominal else []
    if drawn:
        worlds += perturbed_configs(
            base,
            mix,
            drawn,
            seed=settings.seed,
            generation=generation,
            stratified=settings.stratified,
        )
    return [config_to_dict(w) for w in worlds]


def judge(
    inner: Any,
    worlds: Sequence[Mapping[str, Any]],
    values: Sequence[Mapping[str, float]],
    quantile: float | None,
) -> list[Evaluation]:
    """Each parameter set's evaluations in every world, pooled (``pool``), through ``inner``:
    every (candidate, world) pair in one batch where it can take mixed configs."""
    pairs = [(dict(w), dict(v)) for v in values for w in worlds]
    if hasattr(inner, "evaluate_pairs"):
        flat = list(inner.evaluate_pairs(pairs))
    else:  # one batch a world
        by_world = [list(inner.evaluate(dict(w), [dict(v) for v in values])) for w in worlds]
        flat = [by_world[j][i] for i in range(len(values)) for j in range(len(worlds))]
    k = len(worlds)
    return [pool(flat[i * k : (i + 1) * k], quantile) for i in range(len(values))]


#: the perturbation stream of the held-out worlds (worker.sim.robust.perturbed_configs)
HELD_OUT_STREAM = 1


def held_out_worlds(config: ConfigLike, settings: RobustSettings, m: int) -> list[dict]:
    """M worlds from the robust mix that no generation meets, the same for every stage and
    every candidate: world 0 the nominal one (with ``settings.nominal``), the others drawn
    stratified (slope, push force and mass one in each part of the range)."""
    from worker.sim.robust import PerturbationMix, perturbed_configs

    base = as_sim_config(config)
    drawn = m - 1 if settings.nominal else m
    worlds = [base] if settings.nominal else []
    if drawn:
        worlds += perturbed_configs(
            base,
            PerturbationMix.from_dict(settings.mix),
            drawn,
            seed=settings.seed,
            generation=0,
            stratified=True,
            stream=HELD_OUT_STREAM,
        )
    return [config_to_dict(w) for w in worlds]


#: the generations whose bests a held-out selection judges, unless told (--select-last)
SELECT_LAST = 10


class Candidates:
    """What a robust stage may keep: the best of each of its last ``last`` generations, the
    best it kept, and the search's mean at its end. A robust run ranks each generation on its
    own K worlds, so the lowest cost of the run can be an easy generation's; ``select`` judges
    these few on one set of held-out worlds and keeps the lowest there."""

    def __init__(self, last: int | None = None) -> None:
        last = SELECT_LAST if last is None else last
        if isinstance(last, bool) or not isinstance(last, int) or last < 1:
            raise ValueError(f"--select-last: expected an integer >= 1, got {last!r}")
        self.last = last
        self.entries: list[tuple[str, dict[str, float]]] = []
        # the last generations' bests: (label, values, generation)
        self._tail: list[tuple[str, dict[str, float], int]] = []

    def after_generation(self, opt: Any, label: str = "") -> None:
        """Note the generation just told (its best), keeping the last ``last``."""
        if opt.generation_best_z is None:
            return
        g = opt.generation - 1
        best = (f"{label}gen {g} best", opt.to_values(opt.generation_best_z), g)
        self._tail = [*self._tail, best][-self.last :]

    def tail_document(self) -> list[dict[str, Any]]:
        """The generations' bests noted so far, as JSON (a resumable run keeps them on disk:
        ``generation_best_z`` is not in the checkpoint)."""
        return [{"label": n, "generation": g, "values": dict(v)} for n, v, g in self._tail]

    def restore_tail(self, document: Any, generations: int) -> None:
        """The tail from ``tail_document``, less any generation past the checkpoint's
        ``generations`` (told again on resuming)."""
        self._tail = [
            (str(d["label"]), {k: float(v) for k, v in d["values"].items()}, d["generation"])
            for d in document or []
            if isinstance(d, dict)
            and isinstance(d.get("values"), dict)
            and isinstance(d.get("generation"), int)
            and d["generation"] < generations
        ][-self.last :]

    def after_run(self, opt: Any, label: str = "") -> None:
        """The run's tail, its kept best (when not in the tail) and its final mean."""
        tail = [(name, values) for name, values, _ in self._tail]
        self._tail = []
        kept = opt.best_values
        self.entries += tail
        if opt.best_generation is not None and all(v != kept for _, v in tail):
            self.entries.append((f"{label}kept best, gen {opt.best_generation - 1}", kept))
        self.entries.append(
            (f"{label}mean after gen {opt.generation - 1}", opt.to_values(opt.mean_z))
        )


@dataclass(frozen=True)
class Choice:
    """What ``choose`` kept: the candidate's label and values, its pooled evaluation on the M
    held-out worlds, and every candidate's line (label, held-out cost, survival, speed)."""

    index: int  # of the chosen among the lines
    label: str
    values: dict[str, float]
    evaluation: Evaluation
    worlds: int
    lines: list[dict[str, Any]]

    def record(self) -> dict[str, Any]:
        """The choice as a controller file's metadata keeps it."""
        return {"worlds": self.worlds, "chosen": self.label, "candidates": self.lines}

    def report(self) -> list[str]:
        """The choice as the command lines print it, a line a candidate after the first."""
        out = [f"judged {len(self.lines)} candidates on {self.worlds} held-out worlds"]
        for i, line in enumerate(self.lines):
            mark = "*" if i == self.index else " "
            out.append(
                f" {mark} {line['label']}: cost {line['cost']:.2f} "
                f"survived {100 * (line['survived'] or 0):.0f} %"
            )
        return out


def choose(
    inner: Any, config: ConfigLike, settings: RobustSettings, candidates: Candidates, m: int
) -> Choice:
    """``select`` over the candidates noted, as a ``Choice``."""
    chosen, lines, judged = select(inner, config, settings, candidates.entries, m)
    label, values = candidates.entries[chosen]
    return Choice(chosen, label, dict(values), judged[chosen], m, lines)


def select(
    inner: Any,
    config: ConfigLike,
    settings: RobustSettings,
    candidates: Sequence[tuple[str, Mapping[str, float]]],
    m: int,
) -> tuple[int, list[dict[str, Any]], list[Evaluation]]:
    """The candidate with the lowest pooled cost on M held-out worlds (the first of equal
    ones), each candidate's line (its label, held-out cost, share of worlds survived and
    speed), and its pooled evaluation."""
    if isinstance(m, bool) or not isinstance(m, int) or not 2 <= m <= 256:
        raise ValueError(f"--select-worlds: expected an integer in [2, 256], got {m!r}")
    if not candidates:
        raise ValueError("select: no candidates")
    worlds = held_out_worlds(config, settings, m)
    judged = judge(inner, worlds, [v for _, v in candidates], settings.quantile)
    chosen = min(range(len(judged)), key=lambda i: (judged[i].cost, i))
    lines = [
        {
            "label": label,
            "cost": e.cost,
            "survived": e.metrics.get("robust_survived"),
            "mean_speed": e.metrics.get("mean_speed"),
        }
        for (label, _), e in zip(candidates, judged, strict=True)
    ]
    return chosen, lines, judged


def pool(evaluations: Sequence[Evaluation], quantile: float | None) -> Evaluation:
    """One candidate's K evaluations as one: the mean (or quantile) cost, mean breakdown and
    numeric metrics, ``fell`` if any world fell, and the share of worlds survived."""
    from worker.sim.robust import robust_cost

    costs = [e.cost for e in evaluations]
    breakdown: dict[str, float] = {}
    for key in {k for e in evaluations for k in e.breakdown}:
        values = [e.breakdown[key] for e in evaluations if key in e.breakdown]
        breakdown[key] = float(sum(values) / len(values))
    metrics: dict[str, Any] = {}
    keys = [k for e in evaluations for k in e.metrics]
    for key in dict.fromkeys(keys):
        values = [e.metrics[key] for e in evaluations if key in e.metrics]
        if all(isinstance(v, bool) for v in values):
            metrics[key] = any(values)
        elif all(isinstance(v, int | float) and math.isfinite(v) for v in values):
            metrics[key] = float(sum(values) / len(values))
        else:
            metrics[key] = values[0]
    fell = [bool(e.metrics.get("fell")) or e.failed for e in evaluations]
    metrics["robust_k"] = len(evaluations)
    metrics["robust_survived"] = 1.0 - sum(fell) / len(fell)
    metrics["robust_costs"] = costs
    errors = [e.error for e in evaluations if e.error]
    return Evaluation(
        cost=robust_cost(costs, quantile),
        breakdown=breakdown,
        metrics=json_safe(metrics),
        error=errors[0] if len(errors) == len(evaluations) else None,
        wall_time_s=sum(e.wall_time_s for e in evaluations),
    )


class RobustEvaluator:
    """Judges each candidate on the generation's K worlds through ``inner``."""

    def __init__(self, inner: Any, settings: RobustSettings) -> None:
        self.inner = inner
        self.settings = settings
        self.generation = 0
        self.workers = getattr(inner, "workers", 1)

    def at_generation(self, generation: int) -> None:
        self.generation = int(generation)

    def evaluate(
        self, config: ConfigLike, values: Sequence[Mapping[str, float]]
    ) -> list[Evaluation]:
        worlds = worlds_of(config, self.settings, self.generation)
        return judge(self.inner, worlds, values, self.settings.quantile)

    def close(self) -> None:
        self.inner.close()

    def __enter__(self) -> RobustEvaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ---------------------------------------------------------------------- command line
#: (flag, attribute): the options that define the robust objective, for --resume checks
FLAGS = (
    ("--robust", "robust"),
    ("--robust-quantile", "robust_quantile"),
    ("--push", "push"),
    ("--push-directions", "push_directions"),
    ("--slope", "slope"),
    ("--slope-start", "slope_start"),
    ("--mass-fraction", "mass_fraction"),
    ("--timesteps", "timesteps"),
    ("--sensor-noise", "sensor_noise"),
    ("--motor-noise", "motor_noise"),
    ("--no-nominal", "no_nominal"),
    ("--stratified", "stratified"),
)


def _range(text: str) -> tuple[float, float]:
    parts = text.split(":")
    try:
        numbers = [float(x) for x in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected N or LO:HI newtons, got {text!r}") from None
    if len(numbers) == 1:
        return numbers[0], numbers[0]
    if len(numbers) != 2 or numbers[0] > numbers[1]:
        raise argparse.ArgumentTypeError(f"expected N or LO:HI with LO <= HI, got {text!r}")
    return numbers[0], numbers[1]


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas, got {text!r}"
        ) from None


def _words(text: str) -> tuple[str, ...]:
    return tuple(w.strip() for w in text.split(",") if w.strip())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The robust objective's options (off unless --robust K is given)."""
    group = parser.add_argument_group(
        "robust objective",
        "judge each candidate on K perturbed rollouts (common to a generation, fresh each one)",
    )
    group.add_argument("--robust", type=int, metavar="K", help="rollouts a candidate (1-64)")
    group.add_argument(
        "--robust-quantile",
        type=float,
        metavar="Q",
        help="cost = this quantile of the K costs (default: their mean)",
    )
    group.add_argument(
        "--push", type=_range, metavar="N|LO:HI", help="torso push force, newtons, 0.1 s"
    )
    group.add_argument(
        "--push-directions",
        type=_words,
        metavar="LIST",
        help="forward,backward,sideways (default all)",
    )
    group.add_argument("--slope", type=float, metavar="DEG", help="ground slope up to ± DEG")
    group.add_argument(
        "--slope-start",
        type=float,
        metavar="M",
        help="the slopes start M metres ahead, after level ground (default: from the start)",
    )
    group.add_argument("--mass-fraction", type=float, metavar="F", help="body mass × (1 ± F)")
    group.add_argument(
        "--timesteps", type=_floats, metavar="LIST", help="time steps to draw from, s"
    )
    group.add_argument("--sensor-noise", type=float, metavar="SD", help="sensor noise SD")
    group.add_argument("--motor-noise", type=float, metavar="SD", help="excitation noise SD")
    group.add_argument(
        "--no-nominal", action="store_true", default=None, help="no unperturbed world among the K"
    )
    group.add_argument(
        "--stratified",
        action="store_true",
        default=None,
        help="slope, push force and mass: one drawn world in each equal part of the range",
    )


def settings_from_args(args: argparse.Namespace, seed: int) -> RobustSettings | None:
    """The robust settings the options give, or None without --robust; raises ValueError (or
    ConfigError) naming the option."""
    given = [flag for flag, attr in FLAGS[1:] if getattr(args, attr, None) is not None]
    if args.robust is None:
        if given:
            raise ValueError(f"{given[0]} needs --robust K")
        return None
    mix: dict[str, Any] = {}
    if args.push is not None:
        mix["push_force_n"] = list(args.push)
    if args.push_directions is not None:
        mix["push_directions"] = list(args.push_directions)
    for attr, key in (
        ("slope", "slope_deg"),
        ("slope_start", "slope_start_m"),
        ("mass_fraction", "mass_fraction"),
        ("sensor_noise", "sensor_noise"),
        ("motor_noise", "motor_noise"),
    ):
        if getattr(args, attr) is not None:
            mix[key] = float(getattr(args, attr))
    if args.timesteps is not None:
        mix["timesteps"] = list(args.timesteps)
    try:
        return RobustSettings(
            k=args.robust,
            mix=mix,
            quantile=args.robust_quantile,
            nominal=not args.no_nominal,
            seed=seed,
            stratified=bool(args.stratified),
        )
    except ValueError as exc:
        text = str(exc)
        for field, flag in (
            ("robust.k", "--robust"),
            ("robust.quantile", "--robust-quantile"),
            ("robust.mix.push_force_n", "--push"),
            ("robust.mix.push_directions", "--push-directions"),
            ("robust.mix.slope_deg", "--slope"),
            ("robust.mix.slope_start_m", "--slope-start"),
            ("robust.mix.mass_fraction", "--mass-fraction"),
            ("robust.mix.timesteps", "--timesteps"),
            ("robust.mix.sensor_noise", "--sensor-noise"),
            ("robust.mix.motor_noise", "--motor-noise"),
        ):
            if text.startswith(field):
                raise ValueError(f"{flag}: {text[len(field) :].lstrip(': ')}") from exc
        raise


SELECT_FLAGS = (("--select-worlds", "select_worlds"), ("--select-last", "select_last"))


def add_selection_arguments(parser: argparse.ArgumentParser) -> None:
    """--select-worlds M and --select-last N: what a robust run keeps, chosen on held-out worlds
    (both None when not given)."""
    parser.add_argument(
        "--select-worlds",
        type=int,
        metavar="M",
        help="keep, of the last generations' bests, the kept best and the final mean, the "
        "lowest on M held-out worlds from the same mix (with --robust)",
    )
    parser.add_argument(
        "--select-last",
        type=int,
        metavar="N",
        help=f"the generations whose bests --select-worlds judges (default {SELECT_LAST})",
    )


def check_selection(settings: RobustSettings | None, worlds: int | None, last: int | None) -> None:
    """Raises ValueError naming the option for a selection that cannot be made."""
    if worlds is None:
        if last is not None:
            raise ValueError("--select-last needs --select-worlds M")
        return
    if settings is None:
        raise ValueError("--select-worlds needs --robust K")
    if isinstance(worlds, bool) or not 2 <= worlds <= 256:
        raise ValueError(f"--select-worlds: expected an integer in [2, 256], got {worlds}")
    Candidates(last)  # checks --select-last


def to_flags(settings: Mapping[str, Any] | None) -> list[str]:
    """The command-line options that give these robust settings (for a reproduce command)."""
    if not settings:
        return []
    out = ["--robust", str(settings["k"])]
    if settings.get("quantile") is not None:
        out += ["--robust-quantile", repr(float(settings["quantile"]))]
    mix = settings.get("mix") or {}
    if "push_force_n" in mix:
        lo, hi = mix["push_force_n"]
        out += ["--push", f"{lo:g}:{hi:g}"]
    if "push_directions" in mix:
        out += ["--push-directions", ",".join(mix["push_directions"])]
    for key, flag in (
        ("slope_deg", "--slope"),
        ("slope_start_m", "--slope-start"),
        ("mass_fraction", "--mass-fraction"),
        ("sensor_noise", "--sensor-noise"),
        ("motor_noise", "--motor-noise"),
    ):
        if key in mix:
            out += [flag, repr(float(mix[key]))]
    if "timesteps" in mix:
        out += ["--timesteps", ",".join(repr(float(t)) for t in mix["timesteps"])]
    if not settings.get("nominal", True):
        out.append("--no-nominal")
    if settings.get("stratified"):
        out.append("--stratified")
    return out


__all__ = [
    "HELD_OUT_STREAM",
    "Candidates",
    "RobustEvaluator",
    "RobustSettings",
    "add_arguments",
    "held_out_worlds",
    "judge",
    "pool",
    "select",
    "settings_from_args",
    "to_flags",
    "worlds_of",
]
