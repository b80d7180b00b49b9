"""Local refinement of a chosen pose set beyond the random candidate pool.

The pool is a random sample of the admissible joint space, so the best pose set is only
approximately in it: a design of N poses cannot share its measurements out by weights as
a continuous design does, and gains from placing each pose exactly.  Each round perturbs
every chosen pose (Gaussian in joint space, a step that shrinks round by round), keeps the
perturbations that stay in the sampling box, in the sensible region and within every
constraint, and runs the exchange algorithm over the chosen poses and their perturbations.
The criterion never gets worse, and every pose kept passed the same admissibility test as
the pool's.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from robocal.plan.selection import exchange_refinement

#: perturbations drawn per chosen pose and round
PER_POSE = 40

#: first step (rad, 1 sigma per joint) and its factor per round
FIRST_STEP = 0.25
SHRINK = 0.5


@dataclass(frozen=True)
class Refinement:
    """Result of :func:`refine_poses`.

    Attributes
    ----------
    q : (N, n) array, rad, the refined poses
    jac : (N, 3, P) their column-scaled Jacobians
    rounds : int; swaps : int, exchanges made over all rounds
    moved : int, poses of the result that are not among the starting ones
    """

    q: np.ndarray
    jac: np.ndarray
    rounds: int
    swaps: int
    moved: int = 0


def refine_poses(
    q: np.ndarray,
    jac: np.ndarray,
    jacobian: Callable[[np.ndarray], np.ndarray],
    admissible: Callable[[np.ndarray], np.ndarray],
    box: tuple[np.ndarray, np.ndarray],
    criterion: str,
    weight: np.ndarray | None,
    rng: np.random.Generator,
    rounds: int = 4,
    progress: Callable[[int], None] | None = None,
) -> Refinement:
    """Improve the criterion of a pose set by exchanges with nearby admissible poses.

    Parameters
    ----------
    q : (N, n) array, rad, the chosen poses (admissible)
    jac : (N, 3, P) their column-scaled Jacobians
    jacobian : maps (K, n) rad to (K, 3, P) column-scaled Jacobians
    admissible : maps (K, n) rad to (K,) bool: sensible and within every constraint
    box : (lo, hi), (n,) rad each: where configurations may be
    criterion, weight : as for :func:`robocal.plan.selection.exchange_refinement`
    rng : numpy Generator
    rounds : int, perturbation rounds (0: no refinement)
    progress : called with 1 after each round

    Returns
    -------
    Refinement
    """
    q, jac = np.array(q, dtype=float), np.array(jac, dtype=float)
    start = q.copy()
    lo, hi = box
    n = len(q)
    step, swaps = FIRST_STEP, 0
    for _ in range(rounds):
        near = np.repeat(q, PER_POSE, axis=0) + rng.normal(scale=step, size=(n * PER_POSE, q.shape[1]))
        near = near[np.all((near >= lo) & (near <= hi), axis=1)]
        near = near[admissible(near)] if len(near) else near
        if len(near):
            all_q = np.vstack([q, near])
            all_jac = np.concatenate([jac, jacobian(near)])
            chosen, _, round_swaps = exchange_refinement(all_jac, np.arange(n), criterion, weight)
            q, jac, swaps = all_q[chosen], all_jac[chosen], swaps + round_swaps
        step *= SHRINK
        if progress:
            progress(1)
    kept = (q[:, None, :] == start[None, :, :]).all(axis=2).any(axis=1)
    return Refinement(q, jac, rounds, swaps, int((~kept).sum()))
