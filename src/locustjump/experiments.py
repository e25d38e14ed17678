"""The three experiments: trial length, which controller acts when, which fitness.

  takeoff  steps [0, takeoff.steps): the evolved take-off ANN; E = D * H * S_y
  landing  the frozen take-off ANN for [0, takeoff.steps), then the evolved
           landing ANN until landing.steps
  compose  the frozen take-off and landing ANNs, chosen every switch_every
           steps by the evolved upper ANN, for compose.steps
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Callable

import numpy as np

from locustjump import controllers as ctl
from locustjump import fitness as fit
from locustjump.config import Config
from locustjump.metrics import Trajectory

# The genomes each stage needs from earlier stages.
NEEDS = {"takeoff": (), "landing": ("takeoff",), "compose": ("takeoff", "landing")}


@dataclasses.dataclass(frozen=True)
class Experiment:
    stage: str
    steps: int
    layout: ctl.Layout  # of the genomes this stage evolves
    fitness: Callable[[Trajectory], np.ndarray]
    frozen: dict  # stage name -> (G,) genome of an earlier stage
    hidden: int
    switch: int  # landing: the step the landing ANN takes over; compose: every how many steps

    def policy(self, genomes: np.ndarray):
        """The policy that drives N trials, one per genome."""
        g = self.layout.check(genomes, f"{self.stage} genomes")
        n = g.shape[0]
        net = ctl.MLP.from_genomes(g, self.layout)
        if self.stage == "takeoff":
            return ctl.Single(net)
        lower = ctl.lower_layout(self.hidden)
        takeoff = ctl.MLP.from_genomes(np.repeat(self.frozen["takeoff"][None], n, axis=0), lower)
        if self.stage == "landing":
            return ctl.Sequence(takeoff, net, self.switch)
        landing = ctl.MLP.from_genomes(np.repeat(self.frozen["landing"][None], n, axis=0), lower)
        return ctl.Composed(takeoff, landing, net, self.switch)

    def bounds(self, cfg: Config):
        c = cfg.controller
        return self.layout.bounds(c.weight_bound, c.temperature_bounds)

    def init_bounds(self, cfg: Config):
        c = cfg.controller
        return self.layout.init_bounds(c.init_bound, c.temperature_bounds)


def make(cfg: Config, stage: str, frozen: dict | None = None) -> Experiment:
    """The experiment of one stage; frozen holds the earlier stages' best genomes."""
    frozen = dict(frozen or {})
    missing = [s for s in NEEDS[stage] if s not in frozen]
    if missing:
        raise ValueError(f"stage {stage} needs the {' and '.join(missing)} genome(s) of an earlier run")
    hidden = cfg.controller.hidden
    lower = ctl.lower_layout(hidden)
    for name in NEEDS[stage]:
        frozen[name] = lower.check(frozen[name], f"{name} genome")[0]
    if stage == "takeoff":
        f = fit.takeoff_paper if cfg.takeoff.fitness == "paper" else fit.takeoff_robust
        return Experiment(stage, cfg.takeoff.steps, lower, f, frozen, hidden, 0)
    if stage == "landing":
        if cfg.landing.fitness == "paper":
            f = fit.landing_paper
        else:
            f = functools.partial(fit.landing_robust, rest_window=cfg.landing.rest_window)
        return Experiment(stage, cfg.landing.steps, lower, f, frozen, hidden, cfg.takeoff.steps)
    if stage == "compose":
        if cfg.compose.fitness == "paper":
            f = fit.compose_paper
        else:
            f = functools.partial(fit.compose_robust, segments=cfg.compose.segments)
        return Experiment(stage, cfg.compose.steps, ctl.upper_layout(hidden), f, frozen, hidden, cfg.compose.switch_every)
    raise ValueError(f"unknown stage '{stage}' (known: takeoff, landing, compose)")
