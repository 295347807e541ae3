"""CMA-ES over the normalised free parameters of a ``worker.sim.ParamSpace`` (ask/tell).

The optimizer never runs a rollout itself: ``ask`` proposes a population, whoever holds an
evaluator (a loop, a process pool, Celery tasks) computes the costs, ``tell`` takes them back.
``checkpoint`` turns the optimizer's state into bytes (the CMA-ES object, its random state, the
best so far, the stopping state), and ``restore`` continues exactly where it stopped: the same
populations, the same costs, the same best, the same stop. The history, one record a
generation, is not in it: whoever drives the run keeps it (the service's generation table, the
command line's history.json), so a checkpoint stays the same size however long the run.

Random numbers: pycma draws from numpy's global generator. Every call into pycma runs with the
global state swapped for this optimization's own (and swapped back afterwards), so that two
optimizations in one process, or other code using ``numpy.random``, never disturb each other.
"""

from __future__ import annotations

import math
import pickle
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import replace
from typing import Any, Protocol

import cma
import numpy as np

from catalogue.parameters import of_revision
from worker.optimize.evaluate import Evaluation, penalty_cost
from worker.optimize.settings import OptimizerSettings
from worker.optimize.simconfig import ConfigLike, as_sim_config, config_duration, config_to_dict

CHECKPOINT_FORMAT = "gaitlab.optimization"
CHECKPOINT_VERSION = 2
READABLE_VERSIONS = (1, 2)  # version 1 also held the history

_RNG_LOCK = threading.RLock()


class SpaceLike(Protocol):
    """What the optimizer needs of ``worker.sim.ParamSpace``."""

    @property
    def names(self) -> Sequence[str]: ...

    @property
    def initial(self) -> Mapping[str, float]: ...

    @property
    def free(self) -> Sequence[str]: ...

    def to_normalized(self, values: Mapping[str, float]) -> np.ndarray: ...

    def from_normalized(self, z: np.ndarray) -> dict[str, float]: ...


def summarize_costs(costs: Sequence[float]) -> dict[str, Any]:
    """A generation's costs in four numbers: the best (the first of equal ones), the median,
    the worst, and the best's index. The one place they are computed: the engine's history
    and the service's generation rows both take them from here (through ``tell``)."""
    if not costs:
        raise ValueError("summarize_costs: no costs")
    values = [float(c) for c in costs]
    best_index = min(range(len(values)), key=lambda i: (values[i], i))
    return {
        "best_cost": values[best_index],
        "median_cost": float(np.median(values)),
        "worst_cost": max(values),
        "best_index": best_index,
    }


class CheckpointError(ValueError):
    """A checkpoint that cannot be restored (wrong format, or another parameter space)."""


def _randn(*shape: int) -> np.ndarray:
    """Standard normal samples from numpy's global generator, looked up at call time.

    pycma's default, ``np.random.randn``, is a bound method of the global generator: pickling
    it copies the generator, so a restored CMA-ES object would draw from a stale copy. This
    module-level function pickles by name and always reads the (swapped-in) global state.
    """
    return np.random.randn(*shape)


class _PinnedRandomState:
    """numpy's global random state swapped for ``state`` inside ``with``; the new one kept."""

    def __init__(self, state: Any) -> None:
        self.state = state

    @contextmanager
    def active(self) -> Iterator[None]:
        with _RNG_LOCK:
            saved = np.random.get_state()
            np.random.set_state(self.state)
            try:
                yield
            finally:
                self.state = np.random.get_state()
                np.random.set_state(saved)


def _as_mapping(space: Any, attr: str) -> dict[str, float]:
    """``space.<attr>`` as {name: value}, whether it is a dict or an array over names/free."""
    value = getattr(space, attr)
    if isinstance(value, Mapping):
        return {str(k): float(v) for k, v in value.items()}
    array = np.asarray(value, dtype=float).ravel()
    for names in (list(space.names), list(space.free)):
        if len(array) == len(names):
            return dict(zip(names, array.tolist(), strict=True))
    raise TypeError(f"param space: cannot read {attr} of length {len(array)}")


def normalized_bounds(space: SpaceLike) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the free parameters in normalised coordinates."""
    initial = _as_mapping(space, "initial")
    z_low = np.asarray(space.to_normalized({**initial, **_as_mapping(space, "lower")}), float)
    z_high = np.asarray(space.to_normalized({**initial, **_as_mapping(space, "upper")}), float)
    lower, upper = np.minimum(z_low, z_high), np.maximum(z_low, z_high)
    for name, lo, hi in zip(space.free, lower, upper, strict=True):
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo <= 1e-12:
            raise ValueError(f"{name}: a free parameter needs finite bounds lower < upper")
    return lower, upper


def _default_space(config: ConfigLike) -> SpaceLike:
    from worker.sim import param_space

    space: SpaceLike = param_space(as_sim_config(config))
    return space


class Optimization:
    """One CMA-ES run over ``param_space(config)``; build it with ``create`` or ``restore``."""

    def __init__(self) -> None:  # use create() or restore()
        self.config: dict[str, Any] = {}
        self.settings = OptimizerSettings()
        self.space: SpaceLike
        self.free: list[str] = []
        self.base_values: dict[str, float] = {}
        self.metadata: dict[str, Any] = {}
        self.generation = 0
        self.best_cost = math.inf
        self.best_z: np.ndarray | None = None
        self.best_evaluation: dict[str, Any] | None = None
        self.best_generation: int | None = None
        # the last generation told in this process: its best candidate (not checkpointed)
        self.generation_best_z: np.ndarray | None = None
        self.history: list[dict[str, Any]] = []
        self.elapsed_s = 0.0
        self.stop_reason: str | None = None
        self._es: Any = None
        self._rng = _PinnedRandomState(None)
        self._pending: list[np.ndarray] | None = None
        self._pending_since: float | None = None
        # The CMA-ES object and random state as they were before the pending ask: what a
        # checkpoint taken between ask and tell stores (see checkpoint()).
        self._before_ask: tuple[bytes, Any] | None = None
        self._last_improvement = 0

    # ------------------------------------------------------------------ construction
    @classmethod
    def create(
        cls,
        config: ConfigLike,
        settings: OptimizerSettings,
        start: Mapping[str, float] | None = None,
        *,
        space: SpaceLike | None = None,
        metadata: Mapping[str, Any] | None = None,
    ) -> Optimization:
        """A fresh run from ``start`` (a full or partial parameter set; else the space's
        initial values). Parameters of ``start`` the space lacks are ignored; parameters the
        space has and ``start`` lacks keep their initial values. Values outside the bounds
        are clipped to them.
        """
        self = cls()
        self.config = config_to_dict(config) if config is not None else {}
        self.settings = settings
        self.space = space if space is not None else _default_space(config)
        self.free = [str(n) for n in self.space.free]
        if not self.free:
            raise ValueError("param space: no free parameters to optimize")
        initial = _as_mapping(self.space, "initial")
        lower, upper = _as_mapping(self.space, "lower"), _as_mapping(self.space, "upper")
        base = dict(initial)
        for name, value in (start or {}).items():
            if name in base:
                value = float(value)
                if not math.isfinite(value):
                    raise ValueError(f"{name}: start value is not finite")
                base[name] = min(max(value, lower.get(name, value)), upper.get(name, value))
        self.base_values = base
        self.metadata = dict(metadata or {})
        z_low, z_high = normalized_bounds(self.space)
        x0 = np.clip(np.asarray(self.space.to_normalized(base), float), z_low, z_high)
        self._rng = _PinnedRandomState(np.random.RandomState(settings.seed).get_state())
        options = {
            "popsize": settings.popsize,
            "bounds": [z_low.tolist(), z_high.tolist()],
            "seed": float("nan"),  # our own generator (see _randn), seeded above
            "randn": _randn,
            "tolfun": settings.tolfun,
            "tolx": settings.tolx,
            "maxiter": math.inf,  # max_generations is checked here, so it can be raised later
            "verbose": -10,
            "verb_disp": 0,
            "verb_log": 0,
            "signals_filename": "",
        }
        with self._rng.active():
            self._es = cma.CMAEvolutionStrategy(x0.tolist(), settings.sigma0, options)
        return self

    @classmethod
    def restore(
        cls,
        blob: bytes,
        *,
        space: SpaceLike | None = None,
        history: Sequence[Mapping[str, Any]] | None = None,
    ) -> Optimization:
        """The optimization ``checkpoint()`` wrote, ready to continue exactly.

        ``history``: the records of the generations before the checkpoint, where the caller
        kept them (they are not in the checkpoint); the history starts empty otherwise.
        """
        try:
            state = pickle.loads(blob)
        except Exception as exc:
            raise CheckpointError(f"checkpoint: not readable ({exc})") from exc
        if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
            raise CheckpointError("checkpoint: not a gaitlab optimization checkpoint")
        if state.get("version") not in READABLE_VERSIONS:
            raise CheckpointError(f"checkpoint: unsupported version {state.get('version')!r}")
        self = cls()
        self.config = state["config"]
        self.settings = OptimizerSettings.from_dict(state["settings"])
        self.space = space if space is not None else _default_space(self.config)
        self.free = list(state["free"])
        if [str(n) for n in self.space.free] != self.free:
            raise CheckpointError(
                "checkpoint: its free parameters differ from the current parameter space"
            )
        self.base_values = dict(state["base_values"])
        self.metadata = dict(state["metadata"])
        self.generation = int(state["generation"])
        self.best_cost = float(state["best_cost"])
        self.best_z = None if state["best_z"] is None else np.asarray(state["best_z"], float)
        self.best_evaluation = state["best_evaluation"]
        self.best_generation = state["best_generation"]
        self.history = [dict(h) for h in (history or state.get("history") or [])]
        self.elapsed_s = float(state["elapsed_s"])
        self.stop_reason = state["stop_reason"]
        self._last_improvement = int(state["last_improvement"])
        self._es = pickle.loads(state["es"])
        self._rng = _PinnedRandomState(state["rng_state"])
        if state["asked"] is not None:
            again = self.ask()
            asked = [np.asarray(z, float) for z in state["asked"]]
            if len(again) != len(asked) or not all(
                np.array_equal(a, b) for a, b in zip(again, asked, strict=True)
            ):
                raise CheckpointError("checkpoint: its pending population does not re-ask")
            self._pending_since = None
        return self

    def checkpoint(self) -> bytes:
        """The optimizer's state as bytes (a pickle: restore only checkpoints you wrote); of
        a fixed size, the history is not in it.

        Between ``ask`` and ``tell`` it holds the state from before the ask (pycma keys the
        solutions it handed out by hashes that another process would not reproduce), and
        ``restore`` asks again, getting the same population.
        """
        if self._pending is not None and self._before_ask is not None:
            es_blob, rng_state = self._before_ask
        else:
            es_blob, rng_state = self._es.pickle_dumps(), self._rng.state
        state = {
            "format": CHECKPOINT_FORMAT,
            "version": CHECKPOINT_VERSION,
            "config": self.config,
            "settings": self.settings.to_dict(),
            "free": self.free,
            "base_values": self.base_values,
            "metadata": self.metadata,
            "generation": self.generation,
            "best_cost": self.best_cost,
            "best_z": None if self.best_z is None else self.best_z.tolist(),
            "best_evaluation": self.best_evaluation,
            "best_generation": self.best_generation,
            "elapsed_s": self.elapsed_s,
            "stop_reason": self.stop_reason,
            "last_improvement": self._last_improvement,
            "es": es_blob,
            "rng_state": rng_state,
            "asked": None if self._pending is None else [z.tolist() for z in self._pending],
        }
        return pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL)

    # ------------------------------------------------------------------ the loop
    @property
    def dimension(self) -> int:
        return len(self.free)

    @property
    def sigma(self) -> float:
        return float(self._es.sigma)

    @property
    def mean_z(self) -> np.ndarray:
        return np.asarray(self._es.mean, float).copy()

    @property
    def best_values(self) -> dict[str, float]:
        """The best parameter set so far (the start values before any generation)."""
        if self.best_z is None:
            return self._of_revision(dict(self.base_values))
        return self.to_values(self.best_z)

    def to_values(self, z: np.ndarray | Sequence[float]) -> dict[str, float]:
        """The full parameter set of a normalised candidate (fixed parameters from the start),
        without the parameters of a later model revision than the space's: the gait never read
        them, and a stored value would replace the inherited one on a later revision."""
        free_values = self.space.from_normalized(np.asarray(z, float))
        values = dict(self.base_values)
        for name in self.free:
            values[name] = float(free_values[name])
        return self._of_revision(values)

    def _of_revision(self, values: dict[str, float]) -> dict[str, float]:
        model = getattr(self.space, "model", None)
        return values if not isinstance(model, int) else of_revision(values, model)

    def ask(self) -> list[np.ndarray]:
        """This generation's population in normalised coordinates.

        Deterministic given the state: asking again before ``tell`` returns the same
        population, and so does asking after ``restore`` of a checkpoint.
        """
        if self._pending is None:
            self._before_ask = (self._es.pickle_dumps(), self._rng.state)
            with self._rng.active():
                population = self._es.ask()
            self._pending = [np.array(z, dtype=float) for z in population]
            self._pending_since = time.monotonic()
        elif self._pending_since is None:
            self._pending_since = time.monotonic()
        return [z.copy() for z in self._pending]

    def tell(
        self,
        zs: Sequence[np.ndarray | Sequence[float]],
        costs: Sequence[float],
        evaluations: Sequence[Evaluation] | None = None,
    ) -> dict[str, Any]:
        """Take the costs of the population ``ask`` returned (in the same order), and return
        the generation's record (the one appended to ``history``).

        ``evaluations`` (optional) supply the breakdown and metrics kept in the history.
        A non-finite cost is replaced by the penalty cost.
        """
        if self.stop_reason is not None:
            raise RuntimeError(f"optimization has stopped ({self.stop_reason})")
        pending = self._pending if self._pending is not None else self.ask()
        if len(zs) != len(pending) or len(costs) != len(pending):
            raise ValueError(
                f"tell: expected {len(pending)} candidates and costs, "
                f"got {len(zs)} and {len(costs)}"
            )
        if evaluations is not None and len(evaluations) != len(pending):
            raise ValueError(f"tell: expected {len(pending)} evaluations, got {len(evaluations)}")
        for index, (given, asked) in enumerate(zip(zs, pending, strict=True)):
            given_array = np.asarray(given, dtype=float)
            if given_array.shape != asked.shape or not np.allclose(
                given_array, asked, rtol=0.0, atol=1e-12
            ):
                raise ValueError(f"tell: candidate {index} is not the one ask() returned")
        penalty = penalty_cost(config_duration(self.config))
        values = [float(c) if math.isfinite(float(c)) else penalty for c in costs]
        with self._rng.active():
            self._es.tell(pending, values)
        now = time.monotonic()
        wall = 0.0 if self._pending_since is None else now - self._pending_since
        self._pending = None
        self._pending_since = None
        self._before_ask = None
        self.generation += 1
        self.elapsed_s += wall
        record = self._record(pending, values, evaluations, wall)
        self.stop_reason = self._check_stop()
        return record

    def _record(
        self,
        pending: list[np.ndarray],
        costs: list[float],
        evaluations: Sequence[Evaluation] | None,
        wall: float,
    ) -> dict[str, Any]:
        summary = summarize_costs(costs)
        best_index = summary["best_index"]
        best_cost = summary["best_cost"]
        best_eval = evaluations[best_index].to_dict() if evaluations is not None else None
        self.generation_best_z = pending[best_index].copy()
        threshold = self.best_cost - self.settings.tolfun if math.isfinite(self.best_cost) else None
        improved = best_cost < self.best_cost
        if improved:
            if threshold is None or best_cost < threshold:
                self._last_improvement = self.generation
            self.best_cost = best_cost
            self.best_z = pending[best_index].copy()
            self.best_evaluation = best_eval
            self.best_generation = self.generation
        failed = (
            sum(1 for e in evaluations if e.error is not None) if evaluations is not None else 0
        )
        record = {
            "generation": self.generation,
            **summary,
            "improved": improved,
            "best_so_far": self.best_cost,
            "best_breakdown": (best_eval or {}).get("breakdown"),
            "best_metrics": (best_eval or {}).get("metrics"),
            "failed": failed,
            "sigma": self.sigma,
            "wall_time_s": wall,
            "elapsed_s": self.elapsed_s,
            "evaluations": len(costs),
        }
        self.history.append(record)
        return dict(record)

    @property
    def generations_without_improvement(self) -> int:
        """The stagnation counter: generations since the best improved by more than tolfun."""
        return self.generation - self._last_improvement

    def _check_stop(self) -> str | None:
        settings = self.settings
        if self.generation >= settings.max_generations:
            return "max_generations"
        if settings.time_budget_s is not None and self.elapsed_s >= settings.time_budget_s:
            return "time_budget"
        stagnation = settings.stagnation_generations
        if stagnation is not None and self.generations_without_improvement >= stagnation:
            return "stagnation"
        criteria = {k: v for k, v in dict(self._es.stop()).items() if k != "maxiter"}
        if criteria:
            return str(next(iter(criteria)))
        return None

    def extend(
        self, max_generations: int | None = None, time_budget_s: float | None = None
    ) -> None:
        """Raise the generation limit or the time budget of a run (a resumed one, say); a run
        that stopped only on the old limit goes on."""
        changes: dict[str, Any] = {}
        if max_generations is not None:
            changes["max_generations"] = max_generations
        if time_budget_s is not None:
            changes["time_budget_s"] = time_budget_s
        if not changes:
            return
        self.settings = replace(self.settings, **changes)
        if self.stop_reason in ("max_generations", "time_budget"):
            self.stop_reason = self._check_stop()

    def step(self, evaluator: Any) -> list[Evaluation]:
        """Run one generation through ``evaluator`` (anything with ``evaluate``)."""
        zs = self.ask()
        at_generation = getattr(evaluator, "at_generation", None)
        if at_generation is not None:  # the robust objective draws the generation's worlds
            at_generation(self.generation)
        evaluations = list(evaluator.evaluate(self.config, [self.to_values(z) for z in zs]))
        self.tell(zs, [e.cost for e in evaluations], evaluations)
        return evaluations

    def run(
        self,
        evaluator: Any,
        on_generation: Callable[[Optimization, list[Evaluation]], None] | None = None,
    ) -> str:
        """Generations until a stopping rule fires; returns the stop reason."""
        while self.stop_reason is None:
            evaluations = self.step(evaluator)
            if on_generation is not None:
                on_generation(self, evaluations)
        return self.stop_reason
