"""Measurement planning: choose the poses to measure and predict the accuracy before measuring.

* :func:`plan_poses` chooses N configurations from a pool of admissible random candidates
  (joint limits, a Cartesian box for the TCP, what the tracker can see, a capsule
  self-collision guard) by an optimality criterion of the identification Jacobian
  (D, O1, A, E or task-space), predicts the expected validation RMS (the noise floor)
  against random sets of the same size, draws the accuracy-vs-N curve and orders the
  poses for a short robot path;
* :func:`evaluate_poses` predicts the same for a pose set the user already has.
"""

from robocal.plan.capsules import CapsuleGuard, beam_blocked, self_collision
from robocal.plan.constraints import Constraints, TrackerSight, admissible, violations
from robocal.plan.criteria import CRITERIA, criterion_value, expected_rms, information_matrix
from robocal.plan.planner import (
    CurvePoint,
    Evaluation,
    Plan,
    PlanSettings,
    Prediction,
    RandomBaseline,
    evaluate_poses,
    plan_poses,
)

__all__ = [
    "CRITERIA",
    "CapsuleGuard",
    "Constraints",
    "CurvePoint",
    "Evaluation",
    "Plan",
    "PlanSettings",
    "Prediction",
    "RandomBaseline",
    "TrackerSight",
    "admissible",
    "beam_blocked",
    "criterion_value",
    "evaluate_poses",
    "expected_rms",
    "information_matrix",
    "plan_poses",
    "self_collision",
    "violations",
]
