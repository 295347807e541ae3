"""CMA-ES over the reflex controller's parameters, with pluggable evaluators.

``Optimization`` (ask/tell, checkpoint/restore) drives the search; evaluators in
``worker.optimize.evaluators`` run the rollouts; ``evaluate_candidate`` turns one rollout into an
``Evaluation`` that never carries a non-finite cost.
"""

from worker.optimize.engine import CheckpointError, Optimization
from worker.optimize.evaluate import PENALTY_COST, Evaluation, evaluate_candidate, penalty_cost
from worker.optimize.settings import OptimizerSettings, SettingsError

__all__ = [
    "PENALTY_COST",
    "CheckpointError",
    "Evaluation",
    "Optimization",
    "OptimizerSettings",
    "SettingsError",
    "evaluate_candidate",
    "penalty_cost",
]
