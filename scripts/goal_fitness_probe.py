"""Why issue 16's first goal stage stood still: three upper ANNs on the 20 evaluation
targets, scored with both goal fitness forms (robust and approach).

usage: python3 scripts/goal_fitness_probe.py GOAL_RUN
GOAL_RUN: a goal run on the steerable pipeline's skills with a checkpoint (its best so
far is the first candidate). The others: the shipped compose upper ANN as a seeking ANN
(controllers.seeking_from_upper) on the run's skills, and on the shipped skills made
steerable (controllers.mirrored_split), where it hops straight on.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from locustjump import controllers, evaluate, experiments, runs
from locustjump import creature as creature_mod
from locustjump import fitness as fit
from locustjump.backends.batch import BatchBackend


def main() -> None:
    run = Path(sys.argv[1])
    cfg, genomes = evaluate.load_run(run)
    _, shipped, _ = evaluate.load_pretrained()
    hidden = cfg.controller.hidden
    best = runs.load_latest_checkpoint(run / "goal" / "checkpoint.ckpt").best_genome
    start = controllers.seeking_from_upper(shipped["compose"], hidden)
    made_steerable = {s: controllers.mirrored_split(shipped[s], hidden) for s in ("takeoff", "landing")}
    candidates = {
        "the run's best so far": (genomes, best),
        "the shipped compose upper ANN on the run's skills": (genomes, start),
        "the shipped compose on the shipped skills made steerable": (made_steerable, start),
    }
    creature = creature_mod.build(cfg.physics)
    print("| upper ANN | goal robust | goal approach | net displacement (m, median) | take-off share |")
    print("|---|---|---|---|---|")
    for name, (skills, genome) in candidates.items():
        exp = experiments.make(cfg, "goal", {s: skills[s] for s in ("takeoff", "landing")})
        n = len(exp.targets)
        policy = exp.policy(np.repeat(genome[None], n, axis=0), np.arange(n))
        traj = BatchBackend(creature, nthread=1).rollout(policy, n, exp.steps)
        robust = fit.goal_robust(traj, cfg.goal.rest_window).mean()
        approach = fit.goal_approach(traj, cfg.goal.rest_window).mean()
        moved = np.median(np.linalg.norm(traj.pos[:, -1, :2] - traj.pos[:, 0, :2], axis=1))
        print(f"| {name} | {robust:+.3f} | {approach:+.3f} | {moved:.2f} | {(traj.choice == 0).mean():.2f} |")


if __name__ == "__main__":
    main()
