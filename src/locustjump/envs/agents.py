"""Evolved controllers as agents of the environments: obs -> action, with the
step count and the upper ANN's choice carried between calls."""

from __future__ import annotations

import numpy as np

from locustjump import controllers as ctl
from locustjump import experiments
from locustjump.config import Config


class EvolvedAgent:
    """The stage's evolved ANN(s) as a policy for its environment. Its actions are
    the ANN's own outputs, so the environment replays the trial `evaluate` runs.
    genomes: stage -> genome, the stage's own and those it composes."""

    def __init__(self, cfg: Config, stage: str, genomes: dict):
        frozen = {s: genomes[s] for s in experiments.needs(stage)}
        self.policy = experiments.make(cfg, stage, frozen).policy(genomes[stage][None])
        # a landing episode starts when the landing ANN takes over
        self.first_step = cfg.takeoff.steps if stage == "landing" else 0
        self.reset()

    def reset(self) -> None:
        self.k = self.first_step
        self.choice = np.zeros(1, dtype=np.int8)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = np.append(np.asarray(obs, dtype=float), 1.0)[None]  # the ANN's bias input
        self.choice = self.policy.choose(self.k, x, self.choice)
        net = ctl.active_net(self.policy, self.choice)
        out = net.output_tanh(x, np.empty((1, net.w1.shape[2])), np.empty((1, ctl.N_JOINTS)))
        self.k += 1
        return out[0]
