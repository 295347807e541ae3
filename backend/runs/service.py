"""What can be done to runs: create, change state, clone. HTTP handlers only translate."""

from __future__ import annotations

import secrets
from collections.abc import Callable, Sequence
from typing import Any

from pydantic import ValidationError
from sqlalchemy import func, select

from backend.auth.service import user_may_change, user_may_read
from backend.catalogue.library import LIBRARY, Library
from backend.db import Database, notify_after_commit
from backend.kit.errors import ApiError, conflict, forbidden, invalid, not_found
from backend.models import Run, User, utcnow
from backend.queue import TaskQueue
from backend.runs import notes, pipeline, repository
from backend.runs.schemas import (  # noqa: F401  (generation_out/_event: re-exported)
    SIM_FIELDS,
    Owner,
    Progress,
    RunConfig,
    RunCreate,
    RunOptions,
    RunOut,
    RunUpdate,
    StageOut,
    StorageOut,
    StoragePart,
    generation_event,
    generation_out,
    progress_of,
)
from backend.runs.state import Action, RunState, TransitionError, transition, user_actions
from backend.tasknames import ADVANCE as ADVANCE_RUN
from backend.tasknames import RECORD, START_RUN
from backend.version import code_version
from catalogue import (
    LAST_STAGE_FIELDS,
    PRESETS,
    RUN_DEFAULTS,
    RUN_OPTIONS,
    RUN_STAGE_FIELDS,
    TEMPLATES,
    gait,
    is_default_name,
    run_stages,
    stage_name,
)
from catalogue.bodies import BODY_FIELDS, DEFAULT_MODEL, check_body
from catalogue.controllers import model_of
from catalogue.perturbations import check_robust
from catalogue.runs import TERMINAL_STATES
from catalogue.world import WorldError, check_robust_slope, check_world

#: the stored configuration's keys that creation derives from the others (a clone derives
#: them again): the warm start's values, and a library controller's simulation configuration
DERIVED_KEYS = ("start_values", "source_config")


def allowed_actions(run: Run, user: User | None) -> list[str]:
    """What `user` may do with `run` now (None: a share link, which only reads): the state
    changes of backend/runs/state.py for the owner or an admin, clone for any reader, share,
    edit (rename, tags, notes, archive) and delete for the owner or an admin."""
    if user is None:
        return []
    actions: list[str] = []
    if user_may_change(user, run):
        actions += [a.value for a in user_actions(run.state)]
    actions.append("clone")
    if user_may_change(user, run):
        actions += ["share", "edit", "delete"]
    return actions


def stages_out(run: Run) -> list[StageOut]:
    """A run's stages (one for a run without stages) with the generation each began with."""
    starts = list(run.stage_starts or [0])
    return [
        StageOut(**stage, index=i, first_generation=starts[i] if i < len(starts) else None)
        for i, stage in enumerate(run_stages(run.config))
    ]


def run_out(run: Run, user: User | None = None) -> RunOut:
    """The API's view of a run, for `user` (None: a share link)."""
    done = run.generation
    return RunOut(
        id=run.id,
        name=run.name,
        state=run.state,
        owner=Owner(id=run.owner.id, name=run.owner.name),
        preset=run.preset,
        config=run.config,
        sim=run.sim,
        seed=run.seed,
        code_version=run.code_version,
        created_at=run.created_at,
        started_at=run.started_at,
        finished_at=run.finished_at,
        updated_at=run.updated_at,
        progress=progress_of(run, done),
        best_cost=run.best_cost,
        best_generation=run.best_generation,
        best_metrics=run.best_metrics,
        stop_reason=run.stop_reason,
        error=run.error,
        parent_id=run.parent_id,
        has_model=bool(run.has_model),
        stage=run.stage or 0,
        stages=stages_out(run),
        tags=[row.tag for row in run.tag_rows],
        notes=run.notes or "",
        notes_html=notes.render(run.notes or ""),
        archived=run.archived_at is not None,
        archived_at=run.archived_at,
        allowed_actions=allowed_actions(run, user),  # type: ignore[arg-type]
    )


def inherit_model(
    config: RunConfig, source: tuple[int, dict[str, Any]] | None, given: dict[str, Any]
) -> RunConfig:
    """A run from a working gait runs on the model revision and the body that gait was made
    on (`source`), unless the request says otherwise: a revision-2 controller on revision 1's
    stops, or a what-if controller on the preset's body, would not be the gait it started from."""
    if source is None:
        return config
    model, body = source
    update: dict[str, Any] = {}
    if "model" not in given:
        update["model"] = model
    if "body" not in given and body:
        update["body"] = check_body(body)
    return config.model_copy(update=update)


def resolve_config(fields: dict[str, Any]) -> RunConfig:
    """The complete configuration: defaults, then the template (its preset, start and stages),
    then the preset, then the given fields; every stage filled in; each target speed in its
    gait's range (the catalogue's, which the dashboard's form checks too).

    A template's stages take the run's fields the request gives (they apply to every stage),
    then their own values, then the run's defaults; stages the request gives take their own
    values first, then the run's."""
    template = TEMPLATES.get(fields["template"]) if fields.get("template") else None
    given = {key: value for key, value in fields.items() if value is not None}
    given.pop("stages", None)
    preset_name = given.get("preset") or (template.preset if template is not None else None)
    if preset_name is None:
        raise invalid("preset", "give a preset (GET /api/presets) or a template")
    preset = PRESETS[preset_name]
    data: dict[str, Any] = dict(RUN_DEFAULTS)
    data.update({key: getattr(preset, key) for key in SIM_FIELDS})
    if template is not None:
        data.update({k: v for k, v in template.fields.items() if k not in given})
        data["preset"] = preset_name
    warm = given.get("warm_start", data.get("warm_start"))
    if warm is not None:  # a run from a working gait explores around it
        for name, option in RUN_OPTIONS.items():
            if option.warm_start_default is not None and name in data:
                data[name] = option.warm_start_default
    data.update(given)
    if data.get("body") is not None:  # only the fields given, checked; an empty body is none
        data["body"] = check_body(data["body"]) or None
    if data.get("robust") is not None:
        data["robust"] = check_robust(data["robust"])
    if data.get("seed") is None:
        data["seed"] = secrets.randbelow(2**31)
    requested = fields.get("stages")
    if requested is not None:
        data["stages"] = [_stage(i, dict(stage), {}, data) for i, stage in enumerate(requested)]
    elif template is not None:
        # a template's stages give way to the run's fields the request gives
        data["stages"] = [
            _stage(i, dict(stage), given, data) for i, stage in enumerate(template.stages)
        ]
    if data.get("stages"):
        last = data["stages"][-1]
        # the run's own fields are its last stage's (what its result is optimized for), its
        # generations the sum of its stages'
        for key in LAST_STAGE_FIELDS:
            data[key] = last[key]
        data["generations"] = sum(int(stage["generations"]) for stage in data["stages"])
    data["world"] = _world(data)
    try:
        config = RunConfig.model_validate(data)
    except ValidationError as exc:  # a rule across fields (the stages' bodies): 422 naming it
        raise invalid_fields(exc) from exc
    for i, stage in enumerate(config.stages or []):
        _check_speed(f"stages.{i}.target_speed", config.gait, stage.target_speed)
    _check_speed("target_speed", config.gait, config.target_speed)
    return config


def _world(data: dict[str, Any]) -> dict[str, Any] | None:
    """The run's world, checked against every stage's rollout (a push starts within each) and
    its robust objective (slopes drawn around the world's stay in range); none for an empty
    one. A 422 names the field (world.pushes.0.time)."""
    world = data.get("world")
    if world is None:
        return None
    durations = [float(s["duration"]) for s in data.get("stages") or [data]]
    try:
        checked = check_world(world, durations)
        if data.get("robust"):
            check_robust_slope(checked, data["robust"]["mix"].get("slope_deg", 0.0))
    except WorldError as exc:
        raise invalid(exc.field, exc.reason) from None
    return checked or None


def invalid_fields(exc: ValidationError, detail: str | None = None) -> ApiError:
    """A 422 naming each field of a validation error (dotted: stages.1.planar)."""
    errors = [
        {"field": ".".join(str(p) for p in e["loc"]) or "body", "reason": e["msg"]}
        for e in exc.errors()
    ]
    message = detail or "; ".join(f"{e['field']}: {e['reason']}" for e in errors)
    return ApiError(422, message, errors)


#: the stage fields whose null is a value (no stagnation rule, no stop rule)
NULLABLE_STAGE_FIELDS = ("stagnation_generations", "until")


def _own_effort(
    stage: dict[str, Any], run: dict[str, Any], changed: dict[str, Any]
) -> dict[str, Any]:
    """A stored stage's effort model when it is its own (not the run's: a template's discovery
    stages), which a clone's new effort leaves as it is; else nothing."""
    own = stage.get("effort")
    if "effort" in changed and own and own != run.get("effort"):
        return {"effort": own}
    return {}


def _stage(
    index: int, stage: dict[str, Any], overrides: dict[str, Any], run: dict[str, Any]
) -> dict[str, Any]:
    """A stage with every field: `overrides` first, then the stage's own (a None given
    explicitly stays: `stagnation_generations: null` means no stagnation rule), then the
    run's."""
    out = {key: run.get(key) for key in RUN_STAGE_FIELDS}
    out.update({"name": None, "until": None})
    out.update({k: v for k, v in stage.items() if v is not None or k in NULLABLE_STAGE_FIELDS})
    # a name that only says the objective, duration and body ("planar bootstrap 3 s") follows
    # them
    named = bool(out["name"]) and not is_default_name(str(out["name"]), out)
    # a stage's own effort model is part of its recipe (a template's discovery stages): the
    # request's effort is the other stages'
    out.update(
        {
            k: v
            for k, v in overrides.items()
            if k in RUN_STAGE_FIELDS and not (k == "effort" and stage.get("effort"))
        }
    )
    if not named:
        out["name"] = stage_name(out, run_effort=run.get("effort"))
    if out["generations"] is None:
        raise invalid(f"stages.{index}.generations", "a stage needs a number of generations")
    return out


def _check_speed(field: str, gait_name: str, speed: float) -> None:
    walk_or_run = gait(gait_name)
    if not walk_or_run.speed_min <= speed <= walk_or_run.speed_max:
        raise invalid(
            field,
            f"a {gait_name} run takes a target speed from {walk_or_run.speed_min:g} to "
            f"{walk_or_run.speed_max:g} m/s, got {speed:g}",
        )


class RunService:
    def __init__(
        self,
        db: Database,
        queue: TaskQueue,
        *,
        visibility: str = "owner",
        library: Library = LIBRARY,
        max_active_runs: int = 0,
    ):
        self.max_active_runs = max_active_runs  # QUEUED or RUNNING per user; 0 = no cap
        self.db = db
        self.queue = queue
        self.visibility = visibility
        self.library = library

    # ------------------------------------------------------------------ creation
    def create(
        self,
        user: User,
        body: RunCreate,
        *,
        parent_id: int | None = None,
        admit: Callable[[], None] | None = None,
    ) -> Run:
        """Validate the run completely, then `admit` it (the rate limit: it raises to refuse),
        then store and queue it: a request refused for its input takes no slot."""
        fields = body.model_dump(exclude_unset=True)
        config = resolve_config(fields)
        with self.db.read() as session:
            start_values, source = self._start_values(session, user, config)
            config = inherit_model(config, source, fields)
        source_config = self._source_config(config)
        if admit is not None:
            admit()
        with self.db.write() as session:
            self._check_active_runs(session, user)
            stored = config.model_dump(mode="json")
            if stored.get("warm_start"):  # its one key, as it was given
                stored["warm_start"] = config.warm_start.model_dump(  # type: ignore[union-attr]
                    mode="json", exclude_none=True
                )
            stored["start_values"] = start_values
            if source_config is not None:
                stored["source_config"] = source_config
            run = Run(
                name=config.name,
                owner_id=user.id,
                parent_id=parent_id,
                preset=config.preset,
                config=stored,
                sim=config.sim(),
                seed=config.seed,
                code_version=code_version(),
                state=RunState.QUEUED.value,
                max_generations=config.generations,
            )
            session.add(run)
            session.flush()
            run_id = run.id
        self.queue.send(START_RUN, run_id)
        return self.get(run_id)

    def _check_active_runs(self, session: Any, user: User) -> None:
        """409 when the user has `max_active_runs` runs QUEUED or RUNNING. The user's row is
        locked first (PostgreSQL; SQLite's writers are serialized), so that two concurrent
        requests cannot both take the last place."""
        cap = self.max_active_runs
        if not cap:
            return
        session.execute(select(User.id).where(User.id == user.id).with_for_update())
        active = session.scalar(
            select(func.count())
            .select_from(Run)
            .where(
                Run.owner_id == user.id,
                Run.state.in_([RunState.QUEUED.value, RunState.RUNNING.value]),
            )
        )
        if (active or 0) >= cap:
            raise conflict(
                f"{active} runs of this user are queued or running, the most allowed "
                f"(GAITLAB_MAX_ACTIVE_RUNS={cap}); wait for one to finish, or pause or cancel one"
            )

    def _start_values(
        self, session: Any, user: User, config: RunConfig
    ) -> tuple[dict[str, float] | None, tuple[int, dict[str, Any]] | None]:
        """The warm start's values, and the (model revision, body) of the gait they come from
        (None for given values or no warm start)."""
        warm = config.warm_start
        if warm is None:
            return None, None
        if warm.values is not None:
            return dict(warm.values), None
        if warm.controller is not None:  # resolved now: the stored config needs no file later
            controller = self.library.get(warm.controller)
            if controller is None:
                known = ", ".join(self.library.controllers()) or "none"
                reason = f"no controller {warm.controller!r} in the library; known: {known}"
                raise invalid("warm_start.controller", reason)
            meta = controller.metadata
            body = {k: meta[k] for k in BODY_FIELDS if meta.get(k) is not None}
            return dict(controller.values), (model_of(meta) or DEFAULT_MODEL, body)
        source = repository.get_run(session, int(warm.run_id or 0))
        if source is None or not user_may_read(user, source, self.visibility):
            raise invalid("warm_start.run_id", f"run {warm.run_id} does not exist")
        if not source.best_values:
            raise invalid("warm_start.run_id", f"run {warm.run_id} has no best parameters yet")
        source_planar = bool((source.sim or {}).get("planar", source.config.get("planar")))
        first_planar = config.stages[0].planar if config.stages else config.planar
        if source_planar != first_planar:
            # the planar and the 3D model have different parameter sets: a seed from the other
            # model would leave the parameters it lacks at their initial values unannounced
            models = {True: "planar", False: "3D"}
            raise invalid(
                "warm_start.run_id",
                f"run {warm.run_id} optimized the {models[source_planar]} model and this run "
                f"starts {models[first_planar]}: choose a preset of the same model "
                f"(run {warm.run_id}'s preset is {source.preset})",
            )
        stored = dict(source.config)
        source_model = int(stored.get("model", DEFAULT_MODEL))
        return dict(source.best_values), (source_model, dict(stored.get("body") or {}))

    def _source_config(self, config: RunConfig) -> dict[str, Any] | None:
        """The simulation configuration of the library controller the run starts from (None
        for any other start), stored with the run: the worker that records the source gait
        (worker.runner.source_recording) replays it from the database, so a worker needs no
        copy of this API's library, which may have changed or be on another host."""
        warm = config.warm_start
        if warm is None or warm.controller is None:
            return None
        controller = self.library.get(warm.controller)
        return None if controller is None else controller.config_dict()

    def clone(
        self,
        user: User,
        run_id: int,
        changes: RunOptions,
        *,
        admit: Callable[[], None] | None = None,
    ) -> Run:
        with self.db.read() as session:
            source = repository.get_run(session, run_id)
            if source is None or not user_may_read(user, source, self.visibility):
                raise not_found()
            base = {k: v for k, v in source.config.items() if k not in DERIVED_KEYS}
        if isinstance(base.get("warm_start"), dict):  # stored with its unset keys as null
            base["warm_start"] = {k: v for k, v in base["warm_start"].items() if v is not None}
        delta = changes.model_dump(exclude_unset=True)
        if base.get("stages") and "stages" not in delta:
            if delta.get("template"):  # the new template's stages
                base.pop("stages")
            else:  # a run field changed applies to every stage, as it does to a template's
                changed = {k: v for k, v in delta.items() if k in RUN_STAGE_FIELDS}
                base["stages"] = [
                    {**stage, **changed, **_own_effort(stage, base, changed)}
                    for stage in base["stages"]
                ]
        if "preset" in delta and delta["preset"] != base["preset"]:
            run_planar = bool(base.get("planar"))
            for key in SIM_FIELDS:  # the new preset's own values unless changed too
                base.pop(key, None)
            if base.get("stages") and "stages" not in delta:
                # and its target speed, and its body in the stages on the run's body (a planar
                # stage of a 3D run stays planar)
                def follows(key: str, value: Any) -> bool:
                    return key == "target_speed" or (key == "planar" and value == run_planar)

                base["stages"] = [
                    {k: v for k, v in stage.items() if k in delta or not follows(k, v)}
                    for stage in base["stages"]
                ]
        base.update(delta)
        if "name" not in delta:
            base["name"] = f"clone of {source.name or f'run {source.id}'}"[:200]
        try:
            body = RunCreate.model_validate(base)
        except ValidationError as exc:
            raise invalid_fields(exc, "invalid clone") from exc
        return self.create(user, body, parent_id=source.id, admit=admit)

    # ------------------------------------------------------------------ reading
    def list(
        self,
        user: User,
        *,
        states: Sequence[str] = (),
        preset: str | None = None,
        owner: str | None = None,
        tags: Sequence[str] = (),
        search: str | None = None,
        archived: str = "exclude",
        sort: str = repository.DEFAULT_SORT,
        limit: int = 50,
        offset: int = 0,
    ) -> tuple[list[RunOut], int]:
        """The runs `user` may see, filtered and sorted, as the API shows them to that user,
        and how many there are. `owner` is a user name or "me". Owners are isolated: a user
        lists their own runs (naming another owner lists nothing) unless an admin, or the
        service shares runs in the lab."""
        sees_all = user.is_admin or self.visibility == "lab"
        with self.db.read() as session:
            owner_id: int | None = None
            if owner == "me":
                owner_id = user.id
            elif owner:
                owner_id = repository.user_id(session, owner)
                if owner_id is None:
                    return [], 0
            elif not sees_all:
                owner_id = user.id
            if not sees_all and owner_id != user.id:
                return [], 0
            runs, total = repository.list_runs(
                session,
                states=states,
                preset=preset,
                owner_id=owner_id,
                tags=tags,
                search=search,
                archived=archived,
                sort=sort,
                limit=limit,
                offset=offset,
            )
            return [run_out(r, user) for r in runs], total

    def get(self, run_id: int) -> Run:
        with self.db.read() as session:
            run = repository.get_run(session, run_id)
            if run is None:
                raise not_found()
            return run

    # ------------------------------------------------------------------ state changes
    def act(self, user: User, run_id: int, action: Action) -> Run:
        with self.db.write() as session:
            run = repository.get_run(session, run_id)
            if run is None or not user_may_read(user, run, self.visibility):
                raise not_found()
            if not user_may_change(user, run):
                raise forbidden("only the run's owner or an admin can change it")
            try:
                transition(session, run, action)
            except TransitionError as exc:
                raise conflict(str(exc)) from exc
            unrecorded = pipeline.unrecorded_best(session, run_id)
            if run.state == RunState.CANCELLING.value and unrecorded is None:
                # nothing to record: the cancel ends in the same transaction
                transition(session, run, Action.FINISH_CANCEL)
        if action is Action.RESUME:
            self.queue.send(ADVANCE_RUN, run_id)
        if action in (Action.PAUSE, Action.CANCEL) and unrecorded is not None:
            # no generation will be told for a while (or ever) to record the latest best: a
            # worker records it now (the API runs no simulation); a CANCELLING run becomes
            # CANCELLED in the transaction that stores it, so its `recording` event comes first
            self.queue.send(RECORD, run_id, unrecorded)
        return self.get(run_id)

    # ------------------------------------------------------------------ organising
    def _owned(self, session: Any, user: User, run_id: int, what: str) -> Run:
        run = pipeline.lock_run(session, run_id)
        if run is None or not user_may_read(user, run, self.visibility):
            raise not_found()
        if not user_may_change(user, run):
            raise forbidden(f"only the run's owner or an admin can {what} it")
        return run

    def update(self, user: User, run_id: int, changes: RunUpdate) -> Run:
        """Rename, tag, annotate, archive or unarchive a run (the owner or an admin)."""
        given = changes.model_fields_set
        with self.db.write() as session:
            run = self._owned(session, user, run_id, "change")
            for field in ("name", "tags", "notes", "archived"):
                if field in given and getattr(changes, field) is None:
                    raise invalid(field, "must not be null (leave it out to keep it)")
            if changes.name is not None:
                run.name = changes.name
                run.config = {**run.config, "name": changes.name}  # what a clone starts from
            if changes.tags is not None:
                repository.set_tags(session, run, changes.tags)
            if changes.notes is not None:
                run.notes = changes.notes
            if changes.archived is not None and changes.archived != (run.archived_at is not None):
                run.archived_at = utcnow() if changes.archived else None
            if given:
                run.updated_at = utcnow()
        return self.get(run_id)

    def delete(self, user: User, run_id: int) -> dict[str, int]:
        """Delete a run (the owner or an admin). A run still going is cancelled first, in a
        transaction of its own (its streams hear the cancel, and a crash between the two
        leaves a cancelled run, deleted by asking again); then every row of the run goes in
        one transaction, and its open streams end (the run is gone; its share links too)."""
        with self.db.write() as session:
            run = self._owned(session, user, run_id, "delete")
            if RunState(run.state) not in TERMINAL_STATES:
                if RunState(run.state) is not RunState.CANCELLING:
                    transition(session, run, Action.CANCEL)
                if run.state == RunState.CANCELLING.value:
                    # its best is not recorded: nothing of the run is kept
                    transition(session, run, Action.FINISH_CANCEL)
        with self.db.write() as session:
            self._owned(session, user, run_id, "delete")
            removed = repository.delete_run(session, run_id)
            notify_after_commit(session, run_id)  # its feeds read now that it is gone
        return removed

    def storage(self, run: Run) -> StorageOut:
        with self.db.read() as session:
            parts = repository.storage(session, run.id)
        out = {name: StoragePart(rows=rows, bytes=size) for name, (rows, size) in parts.items()}
        return StorageOut(run_id=run.id, total_bytes=sum(p.bytes for p in out.values()), **out)


def readable_runs(
    session: Any, user: User, run_ids: Sequence[int], visibility: str = "owner"
) -> list[Run]:
    """The runs `run_ids`, in that order, when the user may read every one; else one 404 that
    names every run refused (or missing), the field being `runs`: a request over several runs
    is refused as a whole, never answered for some of them."""
    runs = {run_id: repository.get_run(session, run_id) for run_id in run_ids}
    refused = [
        run_id
        for run_id, run in runs.items()
        if run is None or not user_may_read(user, run, visibility)
    ]
    if refused:
        names = ", ".join(map(str, refused))
        reason = f"run {names} not found" if len(refused) == 1 else f"runs {names} not found"
        raise ApiError(404, reason, [{"field": "runs", "reason": reason}])
    return [runs[run_id] for run_id in run_ids]  # type: ignore[misc]
