"""Would a landing that puts the legs back to the crouch let a steering take-off jump
again upright? Issue 16's turning compose overturns on its second take-off, which
starts from the landed posture (phi1 at -20 degrees). This replays a scripted
schedule of one run's frozen skills at one turn command: the take-off ANN for the
take-off stage's steps, the landing ANN for L steps, then R steps in which every servo
target moves back toward the crouch (0) at the ANN's rate limit (controllers.Restore,
what controller.restore_steps runs in a composed gait), then the take-off ANN
again, then the landing ANN. R = 0 is the landed posture as it is. At the run's
timestep over 1, 2 and 4: the second jump's distance (BL), min S_y over the whole
trial, and whether it overturned.

usage: python3 scripts/restore_probe.py RUN [--landing-steps L] [--restore R,R,...] [--command C,C,...]
       (RUN: a run with finished take-off and landing stages of the steerable or the paper's locust)
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from locustjump import controllers, evaluate, experiments, fidelity, runs
from locustjump import creature as creature_mod
from locustjump.backends.reference import SinglePhysics
from locustjump.metrics import jump_metrics
from locustjump.rollout import run_loop


class Schedule:
    """Take-off [0, t), landing [t, t + L), restore [t + L, t + L + R), take-off for t
    more steps, landing after."""

    targets = None

    def __init__(self, seq, restore: controllers.Restore, takeoff_steps: int, landing_steps: int, restore_steps: int):
        self.nets = (*seq.nets, restore)
        self.max_delta, self.command, self.mirror = seq.max_delta, seq.command, seq.mirror
        a = takeoff_steps + landing_steps
        self.bounds = (takeoff_steps, a, a + restore_steps, a + restore_steps + takeoff_steps)

    def choose(self, step, obs, prev):
        t, l_end, r_end, t2_end = self.bounds
        which = 0 if step < t else 1 if step < l_end else 2 if step < r_end else 0 if step < t2_end else 1
        return np.full(obs.shape[0], which, dtype=np.int8)


def replay(cfg, genomes: dict, command: float, landing_steps: int, restore_steps: int) -> dict:
    exp = experiments.make(cfg, "landing", {"takeoff": genomes["takeoff"]})
    if exp.commands:
        exp = dataclasses.replace(exp, commands=(float(command),))
    cr = creature_mod.build(cfg.physics)
    seq = exp.policy(genomes["landing"][None], np.zeros(1, dtype=np.intp) if exp.commands else None)
    policy = Schedule(seq, controllers.Restore(seq.max_delta), cfg.takeoff.steps, landing_steps, restore_steps)
    phys = SinglePhysics(cr)
    phys.reset()
    steps = policy.bounds[3] + landing_steps
    traj = run_loop(phys, cr, policy, 1, steps)
    jumps = jump_metrics(traj, cr.body_length, gravity=cr.model.opt.gravity)["jumps"]
    second = [j for j in jumps if j["takeoff_s"] >= policy.bounds[2] * traj.dt]
    up = traj.up[0]
    return {
        "second_jump_bl": float(second[0]["distance_bl"]) if second else 0.0,
        "min_up": float(up.min()),
        "overturned": bool((up < 0.0).any()),
        "phi1_deg_at_retakeoff": float(np.degrees(traj.angles[0, policy.bounds[2], creature_mod.JOINTS.index("phi1")])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--landing-steps", type=int, default=100)
    ap.add_argument("--restore", default="0,10,20,40", help="restore phases, control steps")
    ap.add_argument("--command", default="0,1", help="turn commands (the steerable locust's)")
    args = ap.parse_args()
    try:
        restores = [int(r) for r in args.restore.split(",")]
        commands = [float(c) for c in args.command.split(",")]
    except ValueError:
        sys.exit("restore_probe.py: --restore and --command take numbers separated by commas")
    if args.landing_steps < 1 or min(restores) < 0:
        sys.exit("restore_probe.py: --landing-steps must be >= 1 and --restore >= 0")
    try:
        cfg, genomes = evaluate.load_run(args.run)
    except (runs.RunError, OSError) as err:
        sys.exit(f"restore_probe.py: {err}")
    if not {"takeoff", "landing"} <= set(genomes):
        sys.exit(f"restore_probe.py: {args.run}: needs finished take-off and landing stages")
    print(f"{args.run}: landing {args.landing_steps} steps; second jump (BL) / min S_y / overturned / phi1 (deg)")
    print("| command | restore steps | " + " | ".join(f"dt/{f}" for f in fidelity.FACTORS) + " |")
    print("|---|---|" + "---|" * len(fidelity.FACTORS))
    for c in commands:
        for r in restores:
            cells = []
            for f in fidelity.FACTORS:
                m = replay(fidelity.at_factor(cfg, f), genomes, c, args.landing_steps, r)
                cells.append(
                    f"{m['second_jump_bl']:.2f} / {m['min_up']:.2f} / {'yes' if m['overturned'] else 'no'}"
                    f" / {m['phi1_deg_at_retakeoff']:.0f}"
                )
            print(f"| {c:+g} | {r} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
