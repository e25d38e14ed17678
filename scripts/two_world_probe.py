"""Does a worst-of-two-worlds fitness keep knife-edge take-offs out? A probe for issue 14.

Evolves take-offs with the robust fitness taken as the worse of two worlds: the
default one, and the same with both hind joints' start angles moved by PERTURB rad.
A gait that only works on one side of a branch point (a contact a control sample
early or late, an uprightness just above the bar) should lose its advantage. Then
each best genome goes through the fidelity gate in the default, unperturbed world.

usage: python3 scripts/two_world_probe.py [--seeds 1 2] [--generations 60] [--optimizer cmaes]
"""

from __future__ import annotations

import argparse
import collections

import numpy as np

from locustjump import config, creature, experiments, fidelity, optim, train
from locustjump.backends.batch import BatchBackend, BatchPhysics
from locustjump.optim.rcga import make_rng

PERTURB = 1e-3  # rad; 1e-3 moved an old exploit's jump between 0.92 and 1.37 BL


class PerturbedPhysics(BatchPhysics):
    def __init__(self, cr, n, nthread):
        super().__init__(cr, n, nthread)
        self.joints = cr.qpos_joint[3:].ravel()  # phi1, phi2, both sides

    def reset(self):
        super().reset()
        self.qpos[:, self.joints] += PERTURB


class PerturbedBackend(BatchBackend):
    def physics(self, n, part=0):
        key = (n, part)
        if key not in self._physics:
            self._physics[key] = PerturbedPhysics(self.creature, n, 1)
        return self._physics[key]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--generations", type=int, default=60)
    ap.add_argument("--optimizer", default="cmaes")
    args = ap.parse_args()
    for seed in args.seeds:
        cfg = config.load("robust", overrides=[f"seed={seed}", f'optimizer.kind="{args.optimizer}"'])
        exp = experiments.make(cfg, "takeoff")
        cr = creature.build(cfg.physics)
        worlds = (BatchBackend(cr, nthread=1), PerturbedBackend(cr, nthread=1))

        def fitness(genomes, worlds=worlds, exp=exp):
            return np.minimum(*(w.evaluate(exp, genomes)[0] for w in worlds))

        opt = train.strategy(cfg, exp)
        init = opt.init(make_rng(cfg.seed))
        state, _ = collections.deque(optim.evolve(opt, init, fitness, args.generations), maxlen=1)[0]
        best_f = state.best_fitness
        rows = fidelity.replays(cfg, "takeoff", {"takeoff": state.best_genome})
        fails = fidelity.failures("takeoff", rows)
        r1, r4 = rows[1], rows[4]
        print(
            f"| {args.optimizer} s{seed} | {best_f:.4f} | "
            f"{r1['takeoff_speed_mps']:.2f} / {r4['takeoff_speed_mps']:.2f} | "
            f"{r1['first_jump_bl']:.2f} / {rows[2]['first_jump_bl']:.2f} / {r4['first_jump_bl']:.2f} | "
            f"{r1['min_up']:.2f} / {r4['min_up']:.2f} | {'pass' if not fails else 'FAIL: ' + '; '.join(fails)} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
