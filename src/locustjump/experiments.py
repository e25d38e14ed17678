"""The experiments: one registry of stages, and the Experiment a stage makes from a config.

  takeoff  steps [0, takeoff.steps): the evolved take-off ANN; E = D * H * S_y
  landing  the frozen take-off ANN for [0, takeoff.steps), then the evolved
           landing ANN until landing.steps
  compose  the frozen take-off and landing ANNs, chosen every switch_every
           steps by the evolved upper ANN, for compose.steps
  goal, light, follow   (the steerable locust) the frozen take-off and landing
           skills, chosen, and the take-off's turn command set, by an upper ANN
           that also reads a target: reach a goal and stay, approach a light,
           follow a moving light

A stage is one entry of REGISTRY: the stages it needs, the layout of the genome
it evolves, its policy, its fitness kinds and its trial length. Its numbers live
in its section of the config (config.py), named like the stage.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable

import numpy as np

from locustjump import controllers as ctl
from locustjump import fitness as fit
from locustjump import tasks
from locustjump import worlds as worlds_mod
from locustjump.config import ALL_STAGES, TASK_STAGES, Config, ConfigError
from locustjump.metrics import Trajectory
from locustjump.worlds import Worlds

FitnessFn = Callable[[Trajectory], np.ndarray]


@dataclasses.dataclass(frozen=True)
class Stage:
    needs: tuple[str, ...]
    """Stages whose best genomes this one runs, frozen."""
    layout: Callable[[int, str], ctl.Layout]
    """(hidden units, controller.steering) -> the layout of the genome this stage evolves."""
    policy: Callable[[Experiment, ctl.MLP, dict], object]
    """(experiment, evolved nets, frozen nets by stage) -> the policy of the trials."""
    fitness: dict[str, Callable[[Config], FitnessFn]]
    """fitness kind -> config -> the fitness function of a trajectory."""
    steps: Callable[[Config], int]
    """Trial length in control steps."""
    settled: dict[str, Callable[[Trajectory], np.ndarray]] = dataclasses.field(default_factory=dict)
    """fitness kind -> (N,) bool of a trajectory: its fitness can no longer change,
    whatever the rest of the trial does (ends a Gymnasium episode early)."""


REGISTRY: dict[str, Stage] = {
    "takeoff": Stage(
        needs=(),
        layout=ctl.lower_layout,
        policy=lambda exp, net, frozen: (
            ctl.Single(net, exp.max_delta)
            if exp.cycle_steps is None
            else ctl.Sequence(
                net, net, exp.handover_step, exp.max_delta, None, exp.cycle_steps, exp.restore_steps, exp.alternate
            )
        ),
        fitness={
            "paper": lambda cfg: fit.takeoff_paper,
            "robust": lambda cfg: takeoff_cycles(cfg, takeoff_robust_one(cfg)),
        },
        steps=lambda cfg: takeoff_starts(cfg)[-1] + cfg.takeoff.steps,
        settled={"robust": fit.takeoff_robust_settled},
    ),
    "landing": Stage(
        needs=("takeoff",),
        layout=ctl.lower_layout,
        policy=lambda exp, net, frozen: ctl.Sequence(
            frozen["takeoff"],
            net,
            exp.handover_step,
            exp.max_delta,
            cycle_steps=exp.cycle_steps,
            restore_steps=exp.restore_steps if exp.cycle_steps is not None else 0,
        ),
        fitness={
            "paper": lambda cfg: fit.landing_paper,
            "robust": lambda cfg: (
                functools.partial(
                    fit.landing_cycles,
                    rest_window=cfg.landing.rest_window,
                    posture_weight=cfg.landing.posture_weight,
                    ends=landing_ends(cfg),
                )
                if cfg.landing.cycles > 1
                else functools.partial(
                    fit.landing_robust, rest_window=cfg.landing.rest_window, posture_weight=cfg.landing.posture_weight
                )
            ),
        },
        steps=lambda cfg: landing_ends(cfg)[-1],
    ),
    "compose": Stage(
        needs=("takeoff", "landing"),
        layout=ctl.upper_layout,
        policy=lambda exp, net, frozen: ctl.Composed(
            frozen["takeoff"], frozen["landing"], net, exp.switch_every, exp.max_delta, exp.restore_steps
        ),
        fitness={
            "paper": lambda cfg: fit.compose_paper,
            "robust": lambda cfg: functools.partial(fit.compose_robust, segments=cfg.compose.segments),
            "jumps": lambda cfg: functools.partial(
                fit.compose_jumps,
                segments=cfg.compose.segments,
                jump_cap_m=cfg.compose.jump_cap_m,
                jump_floor_m=cfg.compose.jump_floor_m,
            ),
        },
        steps=lambda cfg: cfg.compose.steps,
        settled={"robust": fit.compose_robust_settled, "jumps": fit.compose_robust_settled},
    ),
}


def takeoff_robust_one(cfg: Config) -> FitnessFn:
    """The robust fitness of one take-off: a steering take-off's (takeoff_turn) where
    it has turn commands, else takeoff_robust."""
    t = cfg.takeoff
    if not t.turn_commands:
        return functools.partial(fit.takeoff_robust, upright_margin=t.upright_margin, height_exponent=t.height_exponent)
    return functools.partial(
        fit.takeoff_turn,
        turn_deg=t.turn_deg,
        tolerance_deg=t.turn_tolerance_deg,
        upright_margin=t.upright_margin,
        height_exponent=t.height_exponent,
        turn_of=t.turn_of,
        body_at=t.body_heading_at,
        pivot_worth=t.pivot_worth,
        pivot_reach_m=t.pivot_reach_m,
    )


def cycle_steps(cfg: Config, stage: str) -> int | None:
    """The steps after which a trial of several cycles (takeoff.cycles, landing.cycles)
    repeats its first cycle's schedule, after a stand-up; None for one cycle."""
    if stage == "takeoff" and cfg.takeoff.cycles > 1:
        return cfg.takeoff.steps
    if stage == "landing" and cfg.landing.cycles > 1:
        return cfg.landing.steps
    return None


def takeoff_starts(cfg: Config) -> tuple[int, ...]:
    """The first sample of each take-off of a take-off trial (takeoff.cycles of them:
    each later one a stand-up after the one before)."""
    period = cfg.takeoff.steps + cfg.controller.restore_steps
    return tuple(c * period for c in range(cfg.takeoff.cycles))


def takeoff_cycles(cfg: Config, one: FitnessFn) -> FitnessFn:
    """The take-off fitness `one`, over each take-off of a trial of several (takeoff.cycles)."""
    if cfg.takeoff.cycles == 1:
        return one
    return functools.partial(fit.takeoff_cycles, fitness=one, starts=takeoff_starts(cfg), steps=cfg.takeoff.steps)


def landing_ends(cfg: Config) -> tuple[int, ...]:
    """The last sample of each landing of a landing trial (landing.cycles of them: the
    first ends at landing.steps, each later one a stand-up and landing.steps on)."""
    period = cfg.controller.restore_steps + cfg.landing.steps
    return tuple(cfg.landing.steps + c * period for c in range(cfg.landing.cycles))


def _task_stage(name: str, robust, approach) -> Stage:
    """A goal-directed stage: the seeking upper ANN on the frozen steerable skills."""
    return Stage(
        needs=("takeoff", "landing"),
        layout=ctl.seeking_layout,
        policy=lambda exp, net, frozen: ctl.Seeking(
            frozen["takeoff"], frozen["landing"], net, exp.switch_every, exp.max_delta, restore_steps=exp.restore_steps
        ),
        fitness={"approach": approach, "robust": robust},
        steps=lambda cfg: getattr(cfg, name).steps,
    )


def _goal(form):
    return lambda cfg: functools.partial(form, rest_window=cfg.goal.rest_window)


REGISTRY["goal"] = _task_stage("goal", _goal(fit.goal_robust), _goal(fit.goal_approach))
REGISTRY["light"] = _task_stage("light", lambda cfg: fit.light_robust, lambda cfg: fit.light_approach)
# the light moves (follow.radius, follow.speed)
REGISTRY["follow"] = _task_stage("follow", lambda cfg: fit.light_robust, lambda cfg: fit.light_approach)
# The config names the stages and fitness kinds that it validates; the registry
# covers exactly those (tested: test_experiments.py).


def needs(stage: str) -> tuple[str, ...]:
    return REGISTRY[stage].needs


def layout(cfg: Config, stage: str) -> ctl.Layout:
    """The layout of the genome `stage` evolves."""
    return REGISTRY[stage].layout(cfg.controller.hidden, cfg.controller.steering)


def genome_size(cfg: Config, stage: str) -> int:
    return layout(cfg, stage).size


def fitness_fn(cfg: Config, stage: str) -> FitnessFn:
    """The fitness of `stage`'s trials, of the kind the config chooses."""
    return REGISTRY[stage].fitness[getattr(cfg, stage).fitness](cfg)


def settled_fn(cfg: Config, stage: str):
    """Trajectory -> (N,) bool, True where the fitness can no longer change; None
    where it can change until the trial's last step."""
    return REGISTRY[stage].settled.get(getattr(cfg, stage).fitness)


def trial_steps(cfg: Config, stage: str) -> int:
    return REGISTRY[stage].steps(cfg)


@dataclasses.dataclass(frozen=True)
class Experiment:
    stage: str
    steps: int
    layout: ctl.Layout  # of the genomes this stage evolves
    fitness: FitnessFn
    frozen: dict  # stage name -> (G,) genome of an earlier stage
    frozen_layouts: dict  # stage name -> its Layout
    max_delta: np.ndarray  # (C,) rad: each drive channel's largest angle change per control step
    handover_step: int  # the step the landing ANN takes over (landing)
    switch_every: int  # the upper ANN chooses every this many steps (compose)
    start_offsets: tuple[float, ...] = (0.0,)  # per world: the hind joints' start angle, rad
    draws: Worlds | None = None  # randomised worlds of one generation (for_generation), or none
    aggregate: str = "mean"  # how a genome's fitness sums up its draws (Config.stage_randomize)
    commands: tuple[float, ...] = ()  # turn commands: every genome runs once per command (Backend.evaluate)
    targets: tasks.Targets | None = None  # a goal-directed stage's: every genome seeks each, scored by the mean
    mirror: str = "none"  # controller.mirror_turns
    restore_steps: int = 0  # controller.restore_steps: the stand-up before a composed take-off
    cycle_steps: int | None = None  # takeoff.cycles or landing.cycles > 1: a trial's cycle repeats after this many
    alternate: bool = False  # takeoff.cycle_commands = "alternate": the command in even cycles, 0 in odd

    @property
    def worlds(self) -> int:
        return len(self.start_offsets)

    def policy(self, genomes: np.ndarray, task: np.ndarray | None = None):
        """The policy that drives N trials, one per genome; task (N,) gives each
        trial's turn command or target, as an index into commands or targets."""
        g = self.layout.check(genomes, f"{self.stage} genomes")
        n = g.shape[0]
        frozen = {
            s: ctl.MLP.from_genomes(np.repeat(self.frozen[s][None], n, axis=0), self.frozen_layouts[s])
            for s in self.frozen
        }
        policy = REGISTRY[self.stage].policy(self, ctl.MLP.from_genomes(g, self.layout), frozen)
        policy.mirror = self.mirror
        if task is not None and self.commands:
            policy.command = np.asarray(self.commands, dtype=float)[task]
        elif task is not None and self.targets is not None:
            policy.targets = self.targets.take(task)
        return policy

    def bounds(self, cfg: Config):
        c = cfg.controller
        return self.layout.bounds(c.weight_bound, c.temperature_bounds)

    def init_bounds(self, cfg: Config):
        c = cfg.controller
        return self.layout.init_bounds(c.init_bound, c.temperature_bounds)


def varies_by_generation(cfg: Config, stage: str) -> bool:
    """Does a generation of training score in worlds or on targets of its own
    (for_generation)? Then an elite's old fitness is of other ones."""
    return cfg.randomize.draws > 0 or stage in TASK_STAGES


def for_generation(exp: Experiment, cfg: Config, generation: int) -> Experiment:
    """The experiment of one generation of training: with its randomised worlds, drawn
    from the seed, the stage and the generation, where [randomize] is on, and a
    goal-directed stage's targets, drawn alike."""
    if exp.stage in TASK_STAGES:
        targets = tasks.training_targets(getattr(cfg, exp.stage), cfg.seed, ALL_STAGES.index(exp.stage), generation)
        exp = dataclasses.replace(exp, targets=targets)
    if not cfg.randomize.draws:
        return exp
    r = cfg.stage_randomize(exp.stage)
    return dataclasses.replace(exp, draws=worlds_mod.draw(r, cfg.seed, exp.stage, generation), aggregate=r.aggregate)


def for_selection(exp: Experiment, cfg: Config, n_worlds: int) -> Experiment:
    """The experiment of a stage's final choice among its bests so far: n_worlds
    stratified over [randomize]'s ranges, of a stream training never drew."""
    r = dataclasses.replace(cfg.stage_randomize(exp.stage), draws=n_worlds, sampling="stratified")
    worlds = worlds_mod.draw(r, cfg.seed, exp.stage, 0, stream=worlds_mod.SELECTION_STREAM)
    return dataclasses.replace(exp, draws=worlds, aggregate=r.aggregate)


def check_stage(cfg: Config, stage: str) -> None:
    """A stage this config cannot run is a ConfigError, named."""
    if stage in TASK_STAGES and cfg.controller.steering == "none":
        raise ConfigError(f'stage {stage} drives the steerable locust: set controller.steering = "split"')


def make(cfg: Config, stage: str, frozen: dict | None = None) -> Experiment:
    """The experiment of one stage; frozen holds the earlier stages' best genomes."""
    if stage not in REGISTRY:
        raise ValueError(f"unknown stage '{stage}' (known: {', '.join(REGISTRY)})")
    spec = REGISTRY[stage]
    frozen = dict(frozen or {})
    missing = [s for s in spec.needs if s not in frozen]
    if missing:
        raise ConfigError(f"stage {stage} needs the {' and '.join(missing)} genome(s) of an earlier run")
    check_stage(cfg, stage)
    layouts = {s: layout(cfg, s) for s in spec.needs}
    genomes = {s: layouts[s].check(frozen[s], f"{s} genome")[0] for s in spec.needs}
    return Experiment(
        stage=stage,
        steps=trial_steps(cfg, stage),
        layout=layout(cfg, stage),
        fitness=fitness_fn(cfg, stage),
        frozen=genomes,
        frozen_layouts=layouts,
        max_delta=ctl.channel_limits(cfg.controller.max_delta_deg, cfg.controller.steering),
        handover_step=cfg.takeoff.steps,
        switch_every=(getattr(cfg, stage) if stage in TASK_STAGES else cfg.compose).switch_every,
        start_offsets=tuple(k * cfg.worlds.hind_start_offset for k in range(cfg.worlds.count)),
        commands=cfg.stage_commands(stage),
        mirror=cfg.controller.mirror_turns,
        restore_steps=cfg.controller.restore_steps,
        cycle_steps=cycle_steps(cfg, stage),
        alternate=stage == "takeoff" and cfg.takeoff.cycles > 1 and cfg.takeoff.cycle_commands == "alternate",
        # replays seek the fixed evaluation targets; training draws its own (for_generation)
        targets=tasks.eval_targets(getattr(cfg, stage), ALL_STAGES.index(stage)) if stage in TASK_STAGES else None,
    )
