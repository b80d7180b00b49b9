"""Measurement-planning figures (planning issue).

* On simulated robots: 30 planned poses give a validation RMS at least 20 % lower than 30
  random poses (mean over seeds), measured by actually identifying
  (:func:`robocal.identify.identify`) from simulated measurements at those poses.  The
  validation RMS is that of the calibrated model's predictions against the noise-free
  truth on 500 held-out random poses (as in ``bench_accuracy.py``).  Without constraints
  the random and validation poses are the simulator's own (``robocal simulate``); with a
  tracker they are random poses the tracker can see (what one would measure unplanned).
* The predicted expected RMS is within +-25 % of the one achieved (mean over seeds).
* Planning 30 poses from 10,000 candidates in <= 10 s on the 2-core machine (the API
  call, and ``robocal plan`` as a whole process).
* With a tracker and the capsule guard, every chosen pose satisfies the constraints.

Each seed draws new hidden errors, world frame and candidate pool; each pose set is
measured ``--repeats`` times with fresh noise (the mean over draws is the seed's figure),
and ``--random-sets`` random sets per seed make the random baseline.  A certified lower
bound on the expected RMS of *any* 30 poses (of a pool four times the planner's) shows how
much planning can gain at all: where it is less than 20 % no planner reaches the figure.

    python benchmarks/bench_plan.py [--seeds 12] [--repeats 10] [--random-sets 4]
                                    [--robots seed-abb-6r,ur5] [--criteria task,D]

The figure is judged on the first criterion: ``task``, which without ``--task`` poses is
the I-optimal criterion (the expected error averaged over the admissible workspace, which
is what the validation RMS measures).  ``D`` (the default of ``robocal plan``, for the
parameters' precision) is printed alongside.
"""

from __future__ import annotations

import robocal.single_thread_blas  # noqa: F401  (before numpy, as the CLI does)

import argparse
import math
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from robocal.identify import identify
from robocal.kinematics import tcp_positions
from robocal.model import load_preset, preset_names
from robocal.plan import CapsuleGuard, Constraints, PlanSettings, TrackerSight, plan_poses, violations
from robocal.plan.candidates import candidate_pool
from robocal.simulate import SimulationSettings, measure, random_configurations, simulate

SIGMA = 0.015
N_POSES = 30
TRACKER = Constraints(tracker=TrackerSight((2000.0, 0.0, 800.0), math.radians(30.0), 1000.0))


def design_bound(robot, constraints: Constraints, n: int, seed: int, pool: int = 40_000,
                 iterations: int = 400) -> float:
    """A certified lower bound (mm) on the expected RMS of *any* n poses from a random pool.

    The best continuous design (weights on the candidates) minimises ``trace(W M^-1)``;
    the multiplicative algorithm approaches it and, by the equivalence theorem, every
    iterate certifies ``min >= 2 t - max_j d_j`` (t its value, d_j the derivative toward
    candidate j).  No set of n poses does better than the best design.  The pool (40,000
    by default, four times the planner's) stands in for the whole admissible region that
    the local refinement explores.
    """
    from robocal.plan.planner import _setup

    setup = _setup(robot, PlanSettings(n_candidates=pool, seed=seed, constraints=constraints), None, None)
    flat = setup.jac.reshape(-1, setup.jac.shape[-1])  # rows (3 per candidate) for BLAS
    weight = setup.weight
    w = np.full(len(setup.jac), 1.0 / len(setup.jac))
    bound = 0.0
    for _ in range(iterations):
        inv = np.linalg.inv(flat.T @ (flat * np.repeat(w, 3)[:, None]))
        d = np.sum((flat @ (inv @ weight @ inv)) * flat, axis=1).reshape(-1, 3).sum(axis=1)
        t = float(np.trace(weight @ inv))
        bound = max(bound, 2 * t - float(d.max()))
        w *= d / t
        w /= w.sum()
    return SIGMA * math.sqrt(bound / n)


def _region_poses(robot, constraints: Constraints, seed: int, random_sets: int):
    """``random_sets`` random calibration sets (30 poses each) and 500 validation poses: the
    simulator's (its own calibration poses first), or the tracker-visible ones."""
    sim = simulate(robot, SimulationSettings(n_calibration=N_POSES, n_validation=500, noise=SIGMA, seed=seed))
    rng = np.random.default_rng([seed, 11])
    local = robot.in_base_frame()
    if not constraints.any:
        extra = [random_configurations(local, N_POSES, rng) for _ in range(random_sets - 1)]
        return sim.truth, [sim.calibration.q, *extra], sim.validation.q
    sets = [candidate_pool(local, N_POSES, constraints, rng).q for _ in range(random_sets)]
    return sim.truth, sets, candidate_pool(local, 500, constraints, rng).q


def _validation_rms(robot, truth, q, q_val, true_val, rng, repeats: int) -> float:
    """Mean over noise draws of the identified model's validation RMS (mm)."""
    draws = []
    for _ in range(repeats):
        cal = identify(robot, measure(truth, q, rng, SIGMA)[0])
        err = cal.predict(q_val) - true_val
        draws.append(float(np.sqrt(np.mean(np.sum(err**2, axis=1)))))
    return float(np.mean(draws))


def accuracy(robot_name: str, constraints: Constraints, seeds: int, repeats: int, criteria: list[str],
             random_sets: int) -> bool:
    robot = load_preset(robot_name)
    where = "; ".join(constraints.describe()) or "no constraints"
    print(f"{robot_name}, {where}: {N_POSES} poses, noise {SIGMA} mm, {seeds} seeds x {repeats} noise draws; "
          f"({random_sets} random sets per seed); validation RMS on 500 held-out poses vs the noise-free truth")
    print(f"{'seed':>4} {'random RMS':>11} {'predicted':>10}" + "".join(f" {c + ' RMS':>10} {'predicted':>10}" for c in criteria))
    achieved = {c: [] for c in ["random", *criteria]}
    predicted = {c: [] for c in ["random", *criteria]}
    for seed in range(seeds):
        truth, random_q, q_val = _region_poses(robot, constraints, seed, random_sets)
        true_val = tcp_positions(truth, q_val)
        rng = np.random.default_rng([seed, 7])
        plans = {c: plan_poses(robot, N_POSES, PlanSettings(criterion=c, sigma=SIGMA, seed=1000 + seed,
                                                            constraints=constraints)) for c in criteria}
        # the random sets' prediction: the mean over random sets of the same pool (what plan prints)
        predicted["random"].append(plans[criteria[0]].random.mean_mm)
        for c in criteria:
            predicted[c].append(plans[c].prediction.expected_rms_mm)
        achieved["random"].append(float(np.mean([_validation_rms(robot, truth, q, q_val, true_val, rng, repeats)
                                                 for q in random_q])))
        for c, p in plans.items():
            achieved[c].append(_validation_rms(robot, truth, p.q, q_val, true_val, rng, repeats))
        print(f"{seed:>4}" + "".join(f" {achieved[c][-1]:>8.4f}mm {predicted[c][-1]:>8.4f}mm" for c in achieved))
    ok = True
    mean_random = float(np.mean(achieved["random"]))
    bound = design_bound(robot, constraints, N_POSES, 1000)
    ceiling = 1 - bound / np.mean(predicted["random"])
    print(f"best possible (certified lower bound for any {N_POSES} poses of a 40,000-pose pool): {bound:.5f} mm, "
          f"{100 * ceiling:.1f} % below the random sets' expected RMS"
          + ("" if ceiling >= 0.20 else ": the 20 % figure is out of reach of any planner here"))
    for c in criteria:
        mean = float(np.mean(achieved[c]))
        gain = 1.0 - mean / mean_random
        sem = float(np.std(np.array(achieved[c]) / mean_random, ddof=1) / math.sqrt(seeds))
        passed = gain >= 0.20
        ok &= passed if c == criteria[0] else True
        expected_gain = 1.0 - np.mean(predicted[c]) / np.mean(predicted["random"])
        print(f"criterion {c}: mean validation RMS {mean:.5f} mm vs random {mean_random:.5f} mm: "
              f"{100 * gain:.1f} % lower (+-{100 * sem:.1f} % standard error; predicted {100 * expected_gain:.1f} %; "
              f"target >= 20 %)  {'PASS' if passed else 'FAIL'}")
    for c in ["random", *criteria]:
        ratio = float(np.mean(predicted[c]) / np.mean(achieved[c]))
        passed = abs(ratio - 1.0) <= 0.25
        ok &= passed
        print(f"{c} poses: predicted expected RMS {np.mean(predicted[c]):.5f} mm, achieved {np.mean(achieved[c]):.5f} mm "
              f"(mean over seeds): ratio {ratio:.3f} (target 0.75-1.25)  {'PASS' if passed else 'FAIL'}")
    return ok


def survey(names: list[str]) -> None:
    """Predicted gains and the certified ceiling for every preset (not gating: figures, not checks)."""
    print(f"predicted gain of {N_POSES} planned over {N_POSES} random poses (200 random sets), and the most any "
          f"{N_POSES} poses can gain (certified bound, 40,000-pose pool):")
    print(f"{'robot':>20} {'P':>3} {'task':>7} {'D':>7} {'ceiling':>8}")
    for name in names:
        robot = load_preset(name)
        gains = {}
        for c in ("task", "D"):
            plan = plan_poses(robot, N_POSES, PlanSettings(criterion=c, seed=1000, random_sets=200))
            gains[c] = 1 - plan.prediction.expected_rms_mm / plan.random.mean_mm
        ceiling = 1 - design_bound(robot, Constraints(), N_POSES, 1000) / plan.random.mean_mm
        print(f"{name:>20} {plan.prediction.identifiable_parameters:>3} {100 * gains['task']:>6.1f}% "
              f"{100 * gains['D']:>6.1f}% {100 * ceiling:>7.1f}%")


def speed() -> bool:
    robot = load_preset("seed-abb-6r")
    ok = True
    exe = shutil.which("robocal")
    cmd = [exe] if exe else [sys.executable, "-c", "from robocal.cli import main; main()"]
    for criterion in ("D", "task"):
        times = []
        for seed in range(3):
            start = time.perf_counter()
            plan_poses(robot, N_POSES, PlanSettings(n_candidates=10_000, seed=seed, criterion=criterion))
            times.append(time.perf_counter() - start)
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            subprocess.run(cmd + ["plan", "--robot", "seed-abb-6r", "--n", str(N_POSES), "--candidates", "10000",
                                  "--criterion", criterion, "--out", str(Path(tmp) / "poses.csv"), "--json"],
                           check=True, capture_output=True)
            process = time.perf_counter() - start
        passed = max(times) <= 10.0 and process <= 10.0
        ok &= passed
        print(f"plan 30 of 10,000 candidates ({criterion}: greedy, exchange, local refinement): API "
              f"{', '.join(f'{t:.2f}' for t in times)} s; 'robocal plan' process {process:.2f} s (target <= 10 s)  "
              f"{'PASS' if passed else 'FAIL'}")
    return ok


def constrained() -> bool:
    robot = load_preset("seed-abb-6r")
    constraints = Constraints(tracker=replace(TRACKER.tracker, line_of_sight=50.0), capsules=CapsuleGuard(50.0))
    start = time.perf_counter()
    plan = plan_poses(robot, N_POSES, PlanSettings(constraints=constraints))
    seconds = time.perf_counter() - start
    bad = violations(robot, plan.q, constraints)
    broken = int(np.any(np.column_stack(list(bad.values())), axis=1).sum())
    pred = plan.prediction
    ok = broken == 0 and pred.identifiable_rank == pred.identifiable_parameters
    print(f"tracker at (2000, 0, 800) mm, SMR incidence <= 30 deg, >= 1000 mm, beam clear of the arm, 50 mm capsules: "
          f"{plan.candidates} candidates of {plan.sampled} sampled, {seconds:.1f} s; chosen poses breaking a "
          f"constraint: {broken} of {pred.n}; rank {pred.identifiable_rank} of {pred.identifiable_parameters}; "
          f"expected RMS {pred.expected_rms_mm:.4f} mm vs random {plan.random.mean_mm:.4f} mm  {'PASS' if ok else 'FAIL'}")
    return ok


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=12)
    ap.add_argument("--repeats", type=int, default=10, help="noise draws per pose set and seed")
    ap.add_argument("--random-sets", type=int, default=4, help="random pose sets per seed")
    ap.add_argument("--robots", default="seed-abb-6r,ur5")
    ap.add_argument("--criteria", default="task,D", help="first is the one the figure is judged on")
    ap.add_argument("--no-tracker", action="store_true", help="skip the tracker-constrained accuracy runs")
    ap.add_argument("--no-survey", action="store_true", help="skip the predicted gains of every preset")
    args = ap.parse_args()
    ok = True
    criteria = [c.strip() for c in args.criteria.split(",") if c.strip()]
    for name in args.robots.split(","):
        ok &= accuracy(name.strip(), Constraints(), args.seeds, args.repeats, criteria, args.random_sets)
    if not args.no_tracker:
        for name in args.robots.split(","):
            ok &= accuracy(name.strip(), TRACKER, args.seeds, args.repeats, criteria, args.random_sets)
    if not args.no_survey:
        survey(list(preset_names()))
    ok &= speed()
    ok &= constrained()
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
