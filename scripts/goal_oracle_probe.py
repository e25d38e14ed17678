"""Can the steerable skills reach issue 16's goal targets at all? A hand-written
steering rule stands in for the seeking ANN's turn command, before hours of goal
evolution are spent on them.

usage: python3 scripts/goal_oracle_probe.py COMPOSE_RUN [--gain DEG] [--max-command C]
           [--constant U,U,...] [--dt-divisors 1,2,4] [--restore-steps R] [--schedule T,L]
           [--set KEY=VALUE ...] [--deadband DEG] [--takeoff RUN] [--landing RUN]
COMPOSE_RUN: a steerable compose run with a checkpoint (its best so far, or its
finished genome) and its frozen take-off and landing. The compose upper ANN picks
take-off or landing, as in the compose; the rule sets the turn command to
C * clip(bearing / DEG, -1, 1) (defaults 30 and 1: the +-1 commands aim 30 degrees)
and picks the landing once the target is within goal.reach_bl, so that the locust
stops there. It prints evaluate.task_lines on the goal's 20 evaluation targets at
the run's timestep divided by each divisor. With --constant, the compose instead
runs one trial per command U held throughout (the goal's trial length), and prints
whether it overturned, after how many take-offs, and how far the torso's heading
turned; with --schedule too, on that cycle, each cycle's lowest S_y and turn of the
torso's heading. --restore-steps sets controller.restore_steps, the scripted stand-up between
a landing and the next take-off. --schedule T,L replaces the upper ANN's choice too: a
fixed cycle of T control steps of take-off, L of landing, then the stand-up (if any)
and the next take-off, its command set by the rule at each hand-over (a settled
landing before every turn, whatever the upper ANN would do). --deadband DEG makes the
rule bang-bang: the command is +-C beyond DEG of bearing and 0 within it (for a
take-off whose turning command pivots on the spot and whose command 0 jumps straight).
--takeoff RUN and --landing RUN replay those runs' skills in place of COMPOSE_RUN's.
"""

from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

import numpy as np

from locustjump import config, controllers, evaluate, experiments, runs
from locustjump import creature as creature_mod
from locustjump.backends.batch import BatchBackend


class SteeringRule(controllers.Seeking):
    """The seeking policy, its turn command and its stop set by a rule."""

    gain = np.deg2rad(30.0)
    max_command = 1.0
    deadband = None  # radians: bang-bang, +-max_command beyond it and 0 within it
    stop_proximity = 1.0  # set from goal.reach_bl

    def aim(self) -> None:
        """The turn command from the target's bearing: max_command x clip(bearing / gain),
        or with a deadband max_command x sign(bearing) beyond it and 0 within it."""
        bearing = np.arctan2(self.sensed[:, 0], self.sensed[:, 1])
        if self.deadband is None:
            self.command = self.max_command * np.clip(bearing / self.gain, -1.0, 1.0)
        else:
            self.command = self.max_command * np.sign(bearing) * (np.abs(bearing) > self.deadband)

    def choose(self, step, obs, prev):
        choice = super().choose(step, obs, prev)
        if step % self.switch_every:
            return choice
        self.aim()
        return np.where(self.sensed[:, 2] >= self.stop_proximity, np.int8(1), choice).astype(np.int8)


class ScheduledRule(SteeringRule):
    """The rule's command and stop, on a fixed take-off / landing cycle instead of the
    upper ANN's choice: `takeoff_steps` of take-off, then `landing_steps` of landing,
    then the stand-up (restore_steps, run by the hand-over) and the next take-off."""

    takeoff_steps = 50
    landing_steps = 100

    def choose(self, step, obs, prev):
        handover = self.takeoff_steps + self.landing_steps  # to the stand-up, then the take-off (restore_schedule)
        at = step % (handover + self.restore_steps)
        landing = self.takeoff_steps <= at < handover
        pick = np.full(len(prev), controllers.LANDING if landing else controllers.TAKEOFF, np.int8)
        if at == handover or step == 0:  # aim anew for the next take-off
            self.aim()
        stop = self.sensed[:, 2] >= self.stop_proximity
        self.stopped = stop if step == 0 else (self.stopped | stop)
        pick = np.where(self.stopped, np.int8(controllers.LANDING), pick).astype(np.int8)
        return self._scheduled(step, pick, prev)


def upper_genome(run: Path, cfg) -> np.ndarray:
    return runs.best_genome_so_far(run, "compose", experiments.genome_size(cfg, "compose"))


def rule_policy(kind, cfg, skills: dict, upper: np.ndarray, n: int):
    """(the goal experiment, a `kind` policy (a Seeking subclass) of the compose upper
    ANN made a seeker, on the first n evaluation targets, cycled)."""
    exp = experiments.make(cfg, "goal", skills)
    seeking = controllers.seeking_from_upper(upper, cfg.controller.hidden, "split")
    p = exp.policy(np.repeat(seeking[None], n, axis=0), np.arange(n) % len(exp.targets))
    policy = kind(*p.nets[:2], p.upper, p.switch_every, p.max_delta, p.targets, p.restore_steps)
    policy.mirror = p.mirror
    return exp, policy


def report(
    cfg, skills: dict, upper: np.ndarray, gain_deg: float, max_command: float = 1.0, schedule=None, deadband_deg=None
) -> list[str]:
    n = cfg.goal.eval_targets
    exp, rule = rule_policy(SteeringRule if schedule is None else ScheduledRule, cfg, skills, upper, n)
    if schedule is not None:
        rule.takeoff_steps, rule.landing_steps = schedule
    rule.gain = np.deg2rad(gain_deg)
    rule.max_command = max_command
    rule.deadband = None if deadband_deg is None else np.deg2rad(deadband_deg)
    rule.stop_proximity = 1.0 / (cfg.goal.reach_bl + 1.0)  # tasks.target_inputs' proximity at reach_bl
    creature = creature_mod.build(cfg.physics)
    traj = BatchBackend(creature, nthread=1).rollout(rule, n, exp.steps)
    return evaluate.task_lines(evaluate.targets_report(exp, traj, creature.body_length, cfg.goal.reach_bl))


class HeldCommand(controllers.Seeking):
    """The seeking policy with its turn command held at `held` (n,)."""

    held = None

    def choose(self, step, obs, prev):
        choice = super().choose(step, obs, prev)
        self.command = self.held.copy()
        return choice


class HeldSchedule(ScheduledRule):
    """The fixed cycle with its turn command held at `held` (n,), never stopping."""

    held = None

    def aim(self) -> None:
        self.command = self.held.copy()


def schedule_lines(cfg, skills: dict, upper: np.ndarray, commands, schedule) -> list[str]:
    """The fixed cycle at each command held throughout: per cycle, its lowest S_y and
    the torso heading's turn."""
    u = np.asarray(commands, dtype=float)
    exp, held = rule_policy(HeldSchedule, cfg, skills, upper, len(u))
    held.held, (held.takeoff_steps, held.landing_steps) = u, schedule
    held.stop_proximity = np.inf
    creature = creature_mod.build(cfg.physics)
    traj = BatchBackend(creature, nthread=1).rollout(held, len(u), exp.steps)
    period = sum(schedule) + cfg.controller.restore_steps
    starts = range(0, exp.steps - period + 1, period)
    lines = []
    for i in range(len(u)):
        yaw = np.degrees(np.unwrap(traj.yaw[i]))
        moved = np.linalg.norm(traj.pos[i, -1, :2] - traj.pos[i, 0, :2]) / creature.body_length
        lowest = " ".join(f"{traj.up[i, s : s + period + 1].min():.2f}" for s in starts)
        turns = " ".join(f"{yaw[s + period] - yaw[s]:+.0f}" for s in starts)
        lines.append(f"u={u[i]:+g}: moved {moved:.1f} BL; lowest S_y per cycle {lowest}; turn per cycle (deg) {turns}")
    return lines


def constant_line(cfg, skills: dict, upper: np.ndarray, commands) -> str:
    """The compose at each command held throughout: overturned after how many
    take-offs (or upright, with how many), and the heading's turn to then."""
    u = np.asarray(commands, dtype=float)
    exp, held = rule_policy(HeldCommand, cfg, skills, upper, len(u))
    held.held = u
    traj = BatchBackend(creature_mod.build(cfg.physics), nthread=1).rollout(held, len(u), exp.steps)
    cells = []
    for i in range(len(u)):
        below = np.flatnonzero(traj.up[i] < 0.0)
        end = int(below[0]) if below.size else traj.steps
        ch = traj.choice[i]
        takeoffs = int(np.sum(np.flatnonzero((ch[:-1] == controllers.LANDING) & (ch[1:] != controllers.LANDING)) < end))
        yaw = np.degrees(np.unwrap(traj.yaw[i]))
        state = f"over after {takeoffs}" if below.size else f"upright, {takeoffs}"
        cells.append(f"u={u[i]:+g}: {state} take-offs, heading {yaw[end] - yaw[0]:+.0f} deg")
    return " | ".join(cells)


def main() -> None:
    ap = argparse.ArgumentParser(description="the steering rule's probe of a steerable compose")
    ap.add_argument("run", type=Path)
    ap.add_argument("--gain", type=float, default=30.0)
    ap.add_argument("--max-command", type=float, default=1.0)
    ap.add_argument("--constant", default="")
    ap.add_argument("--dt-divisors", default="1,2,4")
    ap.add_argument("--restore-steps", type=int, default=None, help="controller.restore_steps (default: the run's)")
    ap.add_argument("--schedule", default="", help="T,L: a fixed cycle of T take-off and L landing steps")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a change to the run's config")
    ap.add_argument("--deadband", type=float, default=None, help="DEG: a bang-bang command, 0 within DEG of bearing")
    ap.add_argument("--takeoff", type=Path, default=None, help="a run whose take-off replaces COMPOSE_RUN's")
    ap.add_argument("--landing", type=Path, default=None, help="a run whose landing replaces COMPOSE_RUN's")
    args = ap.parse_args()
    schedule = tuple(int(x) for x in args.schedule.split(",")) if args.schedule else None
    if schedule is not None and (len(schedule) != 2 or min(schedule) < 1):
        raise SystemExit("goal_oracle_probe.py: --schedule needs T,L, both >= 1")
    cfg, genomes = evaluate.load_run(args.run)
    cfg = config.with_overrides(cfg, args.set) if args.set else cfg
    if args.restore_steps is not None:
        if args.restore_steps < 0:
            raise SystemExit("goal_oracle_probe.py: --restore-steps must be >= 0")
        cfg = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, restore_steps=args.restore_steps))
    skills = {s: genomes[s] for s in ("takeoff", "landing")}
    for stage, other in (("takeoff", args.takeoff), ("landing", args.landing)):
        if other is not None:
            theirs = evaluate.load_run(other)[1]
            if stage not in theirs:
                raise SystemExit(f"goal_oracle_probe.py: {other} has no finished {stage} stage")
            skills[stage] = theirs[stage]
    upper = upper_genome(args.run, cfg)
    for k in [int(d) for d in args.dt_divisors.split(",")]:
        c = dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, timestep=cfg.physics.timestep / k))
        if args.constant and schedule is not None:
            commands = [float(u) for u in args.constant.split(",")]
            print("\n".join(f"dt/{k} {line}" for line in schedule_lines(c, skills, upper, commands, schedule)))
            continue
        if args.constant:
            print(f"dt/{k}: " + constant_line(c, skills, upper, [float(u) for u in args.constant.split(",")]))
            continue
        if args.deadband is None:
            print(f"## timestep / {k}: command {args.max_command:g} x clip(bearing / {args.gain:g} degrees, -1, 1)")
        else:
            band = f"+-{args.max_command:g} beyond {args.deadband:g} degrees of bearing, else 0"
            print(f"## timestep / {k}: command {band}")
        print("\n".join(report(c, skills, upper, args.gain, args.max_command, schedule, args.deadband)))
        print()


if __name__ == "__main__":
    main()
