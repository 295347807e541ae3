"""The one registry of the Celery task names: the API sends by these names, worker.tasks
registers its tasks under them. Plain strings, so that a sender needs no worker code.

    START_RUN       (run)                  QUEUED → RUNNING, population 0 stored and dispatched
    EVALUATE        (run, g, indices)      costs of some candidates of generation g
    TELL            (run, g)               CMA-ES told; generation g persisted, g+1 dispatched
    ADVANCE         (run)                  re-drive a run from what the database holds
    RECORD          (run, g)               the best gait of g re-simulated with recording on
    DELIVER_WEBHOOK (delivery)             one attempt of a webhook delivery, retried with
                                           backoff while its attempts last
    EVALUATE_BATCH  (config, values)       stateless rollouts, for worker.optimize's
                                           CeleryEvaluator (its EVALUATE_BATCH_TASK)
"""

from __future__ import annotations

START_RUN = "gaitlab.start_run"
EVALUATE = "gaitlab.evaluate"
TELL = "gaitlab.tell_generation"
ADVANCE = "gaitlab.advance_run"
RECORD = "gaitlab.record_best"
EVALUATE_BATCH = "gaitlab.evaluate_batch"
DELIVER_WEBHOOK = "gaitlab.deliver_webhook"

ALL = (START_RUN, EVALUATE, TELL, ADVANCE, RECORD, EVALUATE_BATCH, DELIVER_WEBHOOK)
