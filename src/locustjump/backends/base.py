"""What every backend shares: the evaluate() built on its rollout(), and which
MuJoCo warnings make a simulation's state untrustworthy."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco as _mj
import numpy as np

from locustjump import controllers as ctl
from locustjump.creature import Creature
from locustjump.rollout import INTERRUPT
from locustjump.worlds import Worlds, aggregate, nominal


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

    def rollout(self, policy, n: int, steps: int, start=None, worlds=None):
        """n trials of policy; start (n,) as in rollout.run_loop; worlds (a
        locustjump.worlds.Worlds of n) the randomised world of each."""
        raise NotImplementedError

    def evaluate(self, experiment, genomes: np.ndarray):
        """(fitness (N,), trajectory of the first world) of N genomes. With several
        worlds (experiment.start_offsets, or the randomised experiment.draws) every
        genome runs in each, in one rollout, and its fitness is the worst of the fixed
        worlds, or the draws' aggregate; a failed world (NaN) fails the genome. With
        turn commands (experiment.commands) all of that runs once per command, and
        (the mean + the worst command's) / 2 counts; with targets
        (experiment.targets), once per target, and the mean counts."""
        return self.evaluate_many([(experiment, genomes)])[0]

    def evaluate_many(self, jobs: list) -> list:
        """evaluate() of several (experiment, genomes) jobs of one trial length, all in
        one rollout (several runs pooled into one batch: a study on the warp backend).
        Each job's result is what evaluate() alone gives it on a backend whose
        simulations do not depend on the batch around them (batch, reference and warp;
        ray splits its own population, and has no rollout to pool). The jobs' worlds
        are all randomised or all nominal (those of one stage of one config are)."""
        plans = [Plan.of(experiment, genomes) for experiment, genomes in jobs]
        steps = {p.experiment.steps for p in plans}
        if len(steps) > 1:
            raise ValueError(f"pooled jobs must have one trial length, got {sorted(steps)}")
        sizes = [p.size for p in plans]
        traj = self.rollout(
            ctl.concat([p.policy for p in plans]),
            sum(sizes),
            steps.pop(),
            _concat_or_none([p.start for p in plans], sizes, lambda n: np.zeros(n), np.concatenate),
            _concat_or_none([p.worlds for p in plans], sizes, nominal, Worlds.concat),
        )
        if INTERRUPT.is_set():  # the rollout stopped early: its result is not a generation
            raise KeyboardInterrupt
        ends = np.cumsum(sizes)
        return [p.finish(traj.select(slice(e - n, e))) for p, n, e in zip(plans, sizes, ends, strict=True)]

    def close(self) -> None:
        pass


def _concat_or_none(parts: list, sizes: list, filler, join):
    """The parts joined, a filler of the right size for any None; None if all are."""
    if all(part is None for part in parts):
        return None
    if len(parts) == 1:
        return parts[0]
    return join([filler(n) if part is None else part for part, n in zip(parts, sizes, strict=True)])


@dataclass
class Plan:
    """One evaluate() job laid out as simulations: its policy over n of them, their
    start offsets and worlds, and how their trajectories make its (fitness, trajectory)."""

    experiment: object
    n: int  # genomes
    k: int  # worlds per genome
    c: int  # tasks (turn commands or targets) per world, 0: none
    policy: object
    start: np.ndarray | None
    worlds: Worlds | None

    @property
    def size(self) -> int:
        return self.n * self.k * max(self.c, 1)

    @classmethod
    def of(cls, experiment, genomes: np.ndarray) -> Plan:
        genomes = experiment.layout.check(genomes, f"{experiment.stage} genomes")
        n = genomes.shape[0]
        start, worlds = None, None
        if experiment.draws is not None:
            k = len(experiment.draws)
            worlds = experiment.draws.take(np.repeat(np.arange(k), n))  # world-major, as start below
            genomes = np.tile(genomes, (k, 1))
        elif experiment.worlds > 1:
            k = experiment.worlds
            start = np.repeat(np.asarray(experiment.start_offsets, dtype=float), n)
            genomes = np.tile(genomes, (k, 1))
        else:
            k = 1
        # the tasks: turn commands or targets
        targets = experiment.targets
        c = len(experiment.commands) or (0 if targets is None else len(targets))
        if c:  # every world once per task, task-major
            genomes = np.tile(genomes, (c, 1))
            start = None if start is None else np.tile(start, c)
            worlds = None if worlds is None else worlds.take(np.tile(np.arange(k * n), c))
        policy = experiment.policy(genomes, np.repeat(np.arange(c), k * n) if c else None)
        return cls(experiment, n, k, c, policy, start, worlds)

    def finish(self, traj):
        """(fitness (n,), trajectory of the first world) from the plan's trajectories."""
        experiment, n, k, c = self.experiment, self.n, self.k, self.c
        fitness = experiment.fitness(traj).reshape(max(c, 1), k, n)
        if k > 1 and self.worlds is not None:
            fitness = np.stack([aggregate(f, experiment.aggregate) for f in fitness])
        else:
            fitness = np.min(fitness, axis=1)  # np.min keeps NaN
        # np.mean and np.min keep NaN: a failed trial fails the genome
        if experiment.targets is not None:
            fitness = np.mean(fitness, axis=0)
        elif experiment.commands:  # every command counts, the worst twice: a gradient where one still fails
            fitness = (np.mean(fitness, axis=0) + np.min(fitness, axis=0)) / 2.0
        else:
            fitness = fitness[0]
        if k > 1 or c > 1:
            traj = traj.select(np.arange(n))
        return fitness, traj
