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

    def rollout(self, policy, n: int, steps: int):
        raise NotImplementedError

    def evaluate(self, experiment, genomes: np.ndarray):
        genomes = np.asarray(genomes, dtype=float)
        policy = experiment.policy(genomes)
        traj = self.rollout(policy, genomes.shape[0], experiment.steps)
        if INTERRUPT.is_set():  # the rollout stopped early: its result is not a generation
            raise KeyboardInterrupt
        return experiment.fitness(traj), traj

    def close(self) -> None:
        pass
