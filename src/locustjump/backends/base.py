"""What every backend shares: the evaluate() built on its rollout(), and which
MuJoCo warnings make a simulation's state untrustworthy."""

from __future__ import annotations

import mujoco as _mj
import numpy as np

from locustjump.creature import Creature
from locustjump.rollout import INTERRUPT


class BackendError(RuntimeError):
    """A backend cannot run (a missing optional package, a cluster that will not
    start or keeps losing workers); the message says what to do."""


# Warnings after which a simulation's state cannot be trusted.
UNSTABLE_WARNINGS = np.array(
    [
        _mj.mjtWarning.mjWARN_CONTACTFULL,
        _mj.mjtWarning.mjWARN_CNSTRFULL,
        _mj.mjtWarning.mjWARN_BADQPOS,
        _mj.mjtWarning.mjWARN_BADQVEL,
        _mj.mjtWarning.mjWARN_BADQACC,
    ],
    dtype=int,
)


class Backend:
    def __init__(self, creature: Creature):
        self.creature = creature

    def rollout(self, policy, n: int, steps: int, start=None):
        """n trials of policy; start (n,) as in rollout.run_loop."""
        raise NotImplementedError

    def evaluate(self, experiment, genomes: np.ndarray):
        """(fitness (N,), trajectory of the nominal world) of N genomes. With several
        worlds (experiment.start_offsets) every genome runs in each, in one rollout,
        and its fitness is the worst; a failed world (NaN) fails the genome."""
        genomes = experiment.layout.check(genomes, f"{experiment.stage} genomes")
        n, worlds = genomes.shape[0], experiment.worlds
        start = None
        if worlds > 1:
            start = np.repeat(np.asarray(experiment.start_offsets, dtype=float), n)
            genomes = np.tile(genomes, (worlds, 1))
        policy = experiment.policy(genomes)
        traj = self.rollout(policy, genomes.shape[0], experiment.steps, start)
        if INTERRUPT.is_set():  # the rollout stopped early: its result is not a generation
            raise KeyboardInterrupt
        fitness = experiment.fitness(traj)
        if worlds > 1:
            fitness = np.min(fitness.reshape(worlds, n), axis=0)  # np.min keeps NaN
            traj = traj.select(np.arange(n))
        return fitness, traj

    def close(self) -> None:
        pass
