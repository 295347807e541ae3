"""bench.robustness: every perturbation row of a controller, on its own revision or another."""

from __future__ import annotations

from bench import robustness
from worker.optimize.library import controller_path, load_controller
from worker.sim import simulate


def test_the_rows_of_a_3d_walk_and_their_perturbations() -> None:
    tasks = robustness.tasks_for(controller_path("walk-1.25-rev3"), 20.0)
    rows = [t.row for t in tasks]
    assert rows.count("sideways 100 N") == len(robustness.PUSH_TIMES) == 6
    assert set(rows) == set(robustness.rows())
    push = next(t for t in tasks if t.row == "backward 100 N").changes["pushes"][0]
    assert push["force"] == [-100.0, 0.0, 0.0] and push["duration"] == 0.1
    assert all("model" not in t.changes for t in tasks)  # its own revision


def test_another_revision_is_replayed_on_every_row() -> None:
    """run-3.0, made on revision 1, runs on; on revision 6 it falls within 2 s."""
    path = controller_path("run-3.0")
    own = robustness.tasks_for(path, 20.0)
    later = robustness.tasks_for(path, 20.0, model=6)
    assert all(t.changes["model"] == 6 for t in later)
    assert [t.row for t in later] == [t.row for t in own]
    robustness._init(2.5)
    try:
        _, own_ok, _ = robustness._run(own[0])  # the unperturbed row
        _, later_ok, fall = robustness._run(later[0])
    finally:
        robustness._init(20.0)
    c = load_controller(path)
    alone = simulate(dict(c.values), c.config(duration=2.5).replace(model=6))
    assert own_ok and not later_ok and c.config().model == 1
    assert fall == alone.metrics["fall_time"]
