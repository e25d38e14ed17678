"""The controllers: genome layout, the batched sigmoid ANN, and the policies.

A genome is a flat vector: W1 (inputs x hidden, the bias input's row included),
W2 (hidden x outputs), output biases, and the sigmoid temperature T. Every unit
computes sigmoid(a / T). The forward pass is batched over the population, and
sums in a fixed order so that a slice of one individual gives bit-identical
results to the whole batch.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from locustjump import kernels
from locustjump.creature import HIND_JOINTS, JOINTS, N_OBS, N_OBS_SPLIT, SIDES, drive_channels, n_channels
from locustjump.tasks import N_TARGET_INPUTS

N_JOINTS = 5  # the paper's drive: one output per mirrored joint pair (creature.drive_channels)
N_SELECT = 2  # the upper ANN's outputs: take-off, landing
TAKEOFF, LANDING, RESTORE = 0, 1, 2  # a composed policy's choices (RESTORE: controller.restore_steps)


@dataclasses.dataclass(frozen=True)
class Layout:
    n_in: int
    n_hidden: int
    n_out: int

    @property
    def size(self) -> int:
        return self.n_in * self.n_hidden + self.n_hidden * self.n_out + self.n_out + 1

    def bounds(self, weight_bound: float, temperature_bounds) -> tuple[np.ndarray, np.ndarray]:
        low = np.full(self.size, -weight_bound)
        high = np.full(self.size, weight_bound)
        low[-1], high[-1] = temperature_bounds
        return low, high

    def init_bounds(self, init_bound: float, temperature_bounds) -> tuple[np.ndarray, np.ndarray]:
        low = np.full(self.size, -init_bound)
        high = np.full(self.size, init_bound)
        t_lo, t_hi = temperature_bounds
        # start near T = 1, inside the allowed range
        low[-1], high[-1] = max(t_lo, 0.5), min(t_hi, 2.0)
        return low, high

    def check(self, genomes: np.ndarray, what: str = "genome") -> np.ndarray:
        g = np.asarray(genomes, dtype=float)
        if g.ndim == 1:
            g = g[None]
        if g.ndim != 2 or g.shape[1] != self.size:
            raise ValueError(
                f"{what}: expected shape (N, {self.size}) for a {self.n_in}-{self.n_hidden}-{self.n_out} ANN, "
                f"got {tuple(np.shape(genomes))}"
            )
        if not np.all(np.isfinite(g)):
            raise ValueError(f"{what}: contains non-finite values")
        return g


def n_inputs(steering: str = "none") -> int:
    return N_OBS if steering == "none" else N_OBS_SPLIT


def lower_layout(hidden: int = 15, steering: str = "none") -> Layout:
    """A skill's ANN: the observation in, one angle change per drive channel out."""
    return Layout(n_inputs(steering), hidden, n_channels(steering))


def upper_layout(hidden: int = 15, steering: str = "none") -> Layout:
    return Layout(n_inputs(steering), hidden, N_SELECT)


def seeking_layout(hidden: int = 15, steering: str = "split") -> Layout:
    """A goal-directed upper ANN: the observation and the target's 3 inputs in; the
    two choices and the turn command out."""
    return Layout(n_inputs(steering) + N_TARGET_INPUTS, hidden, N_SELECT + 1)


def channel_limits(max_delta_deg, steering: str = "none") -> np.ndarray:
    """(C,) rad: each drive channel's largest angle change per control step, its
    joint's (a hind joint split per side keeps the paper's limit on each side)."""
    per_joint = np.deg2rad(np.asarray(max_delta_deg, dtype=float))
    return np.array([per_joint[JOINTS.index(j)] for _, j, _ in drive_channels(steering)])


def mirrored_split(genome: np.ndarray, hidden: int = 15) -> np.ndarray:
    """The steerable locust's genome that drives it exactly as the paper's genome
    does (bit for bit): zero weights from the 3 new inputs, and each hind output's
    weights copied to its left and right channel. A start for steering skills."""
    sym, split = lower_layout(hidden), lower_layout(hidden, "split")
    net = MLP.from_genomes(genome, sym)
    w1 = np.zeros((split.n_in, hidden))
    w1[: sym.n_in - 1] = net.w1[0, :-1]
    w1[-1] = net.w1[0, -1]  # the bias input stays last
    cols = [JOINTS.index(j) for _, j, _ in drive_channels("split")]
    temperature = sym.check(genome)[0, -1]
    return np.concatenate([w1.ravel(), net.w2[0][:, cols].ravel(), net.b2[0][cols], [temperature]])


def seeking_from_upper(genome: np.ndarray, hidden: int = 15, steering: str = "none") -> np.ndarray:
    """A seeking upper ANN (seeking_layout) that chooses exactly as the compose upper
    ANN `genome` does (bit for bit) and keeps the turn command at 0: zero weights from
    the new inputs, a third output of zero weights. `genome` is the paper's locust's
    compose (steering "none") or the steerable locust's ("split"). A start for
    goal-directed stages: the composed gait, going straight on."""
    source, seek = upper_layout(hidden, steering), seeking_layout(hidden)
    net = MLP.from_genomes(genome, source)
    w1 = np.zeros((seek.n_in, hidden))
    w1[: source.n_in - 1] = net.w1[0, :-1]  # the observation the two share comes first
    w1[n_inputs("split") - 1] = net.w1[0, -1]  # the bias input: last of the observation, before the target's
    w2 = np.zeros((hidden, seek.n_out))
    w2[:, :N_SELECT] = net.w2[0]
    b2 = np.concatenate([net.b2[0], [0.0]])
    return np.concatenate([w1.ravel(), w2.ravel(), b2, [source.check(genome)[0, -1]]])


@dataclasses.dataclass(frozen=True)
class MLP:
    """Batched parameters of N networks."""

    w1: np.ndarray  # (N, n_in, hidden)
    w2: np.ndarray  # (N, hidden, n_out)
    b2: np.ndarray  # (N, n_out)
    inv_t: np.ndarray  # (N, 1), 1 / temperature

    @classmethod
    def from_genomes(cls, genomes: np.ndarray, layout: Layout) -> MLP:
        g = layout.check(genomes)
        n, i, h, o = g.shape[0], layout.n_in, layout.n_hidden, layout.n_out
        a = i * h
        b = a + h * o
        return cls(
            w1=np.ascontiguousarray(g[:, :a].reshape(n, i, h)),
            w2=np.ascontiguousarray(g[:, a:b].reshape(n, h, o)),
            b2=np.ascontiguousarray(g[:, b : b + o]),
            inv_t=1.0 / g[:, -1:],
        )

    def __len__(self) -> int:
        return self.w1.shape[0]

    def take(self, idx) -> MLP:
        return MLP(self.w1[idx], self.w2[idx], self.b2[idx], self.inv_t[idx])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """x (N, n_in) -> sigmoid outputs in (0, 1), (N, n_out)."""
        t = self.output_tanh(x, np.empty((len(self), self.w1.shape[2])), np.empty((len(self), self.w2.shape[2])))
        return np.multiply(0.5, np.add(1.0, t, out=t), out=t)  # sigmoid(a) = (1 + tanh(a / 2)) / 2

    def output_tanh(self, x: np.ndarray, hidden: np.ndarray, out: np.ndarray) -> np.ndarray:
        """tanh(a / 2) of the output pre-activations a, into out (N, n_out); hidden
        (N, n_hidden) is scratch space.

        Each weighted sum adds the products x_i * w_ih one by one in input order
        (compiled, locustjump.kernels), so an individual's result does not depend
        on the batch around it, and equals numpy's (x[:, :, None] * w1).sum(axis=1),
        the form the shipped genomes were evolved with (tested bit for bit; with a
        single hidden unit numpy would sum pairwise instead). Keep
        this arithmetic exactly: the jumps are chaotic, and a change of the last bit
        (np.matmul, or an einsum that fuses multiply-adds) changes an evolved gait."""
        if x.shape != (len(self), self.w1.shape[1]):
            raise ValueError(f"ANN input: expected shape {(len(self), self.w1.shape[1])}, got {x.shape}")
        kernels.hidden_preact(x, self.w1, self.inv_t, hidden)
        np.tanh(hidden, out=hidden)
        kernels.output_preact(hidden, self.w2, self.b2, self.inv_t, out)
        return np.tanh(out, out=out)

    @classmethod
    def concat(cls, nets: list[MLP]) -> MLP:
        """The networks of every part, in order."""
        return cls(*(np.concatenate([getattr(n, f) for n in nets]) for f in ("w1", "w2", "b2", "inv_t")))

    def select(self, use_other: np.ndarray, other: MLP) -> MLP:
        """Per individual, this network's parameters, or other's where use_other."""
        m = use_other[:, None, None]
        return MLP(
            np.where(m, other.w1, self.w1),
            np.where(m, other.w2, self.w2),
            np.where(m[:, 0], other.b2, self.b2),
            np.where(m[:, 0], other.inv_t, self.inv_t),
        )


# ----- policies: what drives the joints at each control step --------------------------------
#
# A policy holds the lower ANNs it may run (nets), chooses one per individual at
# each step, and carries the output scaling: max_delta (C,) radians, one per drive
# channel (5 for the paper's locust, 7 for the steerable one), the largest angle
# change per control step, so that each output y in (0, 1) becomes
# (2y - 1) * max_delta. A steerable locust's lower ANNs also read a turn command
# in [-1, 1] per individual: the policy's `command` (None: 0, straight on).


# The mirror image of the steerable locust's observation and outputs (controller.mirror_turns):
# what changes sign (the torso's lateral tilt, each hind joint's left-right asymmetry, the
# turn command), and which drive channels trade places (each hind joint's left and right).
MIRROR_OBS = (N_JOINTS + 2, N_OBS - 1, N_OBS, N_OBS + 1)
MIRROR_OUT = (0, 1, 2, 4, 3, 6, 5)


def _taken(command, idx):
    return None if command is None else command[idx]


def _mirrored(policy, like):
    """policy, with `like`'s left-right symmetry (mirror)."""
    policy.mirror = like.mirror
    return policy


class Restore:
    """The scripted stand-up of controller.restore_steps, in a lower ANN's place: each
    drive channel's servo target moves toward the crouch (0) by the measured angle of
    its joint (its side's, where the steerable locust drives a side alone), at most
    its rate limit a step. Mirror-symmetric: the mirror image of a posture gets the
    mirror image of the action."""

    def __init__(self, max_delta: np.ndarray):
        max_delta = np.asarray(max_delta, dtype=float)
        steering = "split" if max_delta.size != N_JOINTS else "none"
        channels = drive_channels(steering)
        if len(channels) != max_delta.size:
            raise ValueError(f"Restore: {max_delta.size} rate limits drive no locust")
        n_obs = n_inputs(steering)
        self.max_delta = max_delta
        self.joint = np.array([JOINTS.index(j) for _, j, _ in channels])
        # the steerable locust's observation: each hind joint's (left - right) / 2 just
        # before the turn command and the bias (kernels.observe_steering); a left
        # channel's angle is the mean + that, a right's the mean - that
        self.asym = np.full(len(channels), -1)
        self.sign = np.zeros(len(channels))
        for c, (_, j, sides) in enumerate(channels):
            if sides[0] == sides[1]:  # one side's channel
                self.asym[c] = n_obs - 2 - len(HIND_JOINTS) + HIND_JOINTS.index(j)
                self.sign[c] = 1.0 if sides[0] == SIDES[0] else -1.0
        self.n_obs = n_obs

    def output_tanh(self, x: np.ndarray, hidden, out: np.ndarray) -> np.ndarray:
        """out (N, C) <- the action in the ANN's tanh units: -angle / max_delta, clipped
        to [-1, 1] (hidden, the ANN's scratch space, is unused)."""
        if x.shape[1] != self.n_obs:
            raise ValueError(f"Restore: expected {self.n_obs} inputs, got {x.shape[1]}")
        angle = x[:, self.joint]
        side = self.asym >= 0
        if side.any():
            angle[:, side] += self.sign[side] * x[:, self.asym[side]]
        np.clip(-angle / self.max_delta, -1.0, 1.0, out=out)
        return out


def restore_schedule(pick: np.ndarray, prev: np.ndarray, left: np.ndarray, restore_steps: int) -> np.ndarray:
    """A composed policy's choice this step with the stand-up of controller.restore_steps.

    pick (N,): TAKEOFF or LANDING, what the upper ANN wants now; prev (N,): last step's
    choice; left (N,): stand-up steps still to run, updated in place. A hand-over from
    the landing to the take-off starts restore_steps of RESTORE, which then hands over
    to the take-off; a landing chosen meanwhile ends it."""
    start = (pick == TAKEOFF) & (prev == LANDING)
    left[start] = restore_steps
    left[pick == LANDING] = 0
    restoring = left > 0
    left[restoring] -= 1
    return np.where(restoring, np.int8(RESTORE), pick).astype(np.int8)


class _Switching:
    """What Composed and Seeking share: the upper ANN's choice every switch_every
    steps, and the stand-up between a landing and a take-off (restore_steps)."""

    def _init_switching(self, takeoff: MLP, landing: MLP, upper: MLP, switch_every: int, max_delta, restore_steps):
        if restore_steps < 0:
            raise ValueError(f"restore_steps must be >= 0, got {restore_steps}")
        self.nets = (takeoff, landing) + ((Restore(max_delta),) if restore_steps else ())
        self.upper = upper
        self.switch_every = switch_every
        self.max_delta = max_delta
        self.restore_steps = restore_steps
        self._left = None

    def _scheduled(self, step, pick, prev):
        """pick, the upper ANN's choice (a switching step) or None (hold it), as
        this step's choice."""
        if pick is None:
            pick = np.where(prev == RESTORE, np.int8(TAKEOFF), prev)
        if not self.restore_steps:
            return pick
        if step == 0:  # a trial starts in the crouch: nothing to stand up from
            self._left = np.zeros(len(pick), dtype=np.int64)
            return pick
        return restore_schedule(pick, prev, self._left, self.restore_steps)


class Single:
    """One lower ANN for the whole trial."""

    targets = None  # no target to seek (Seeking has one)
    mirror = "none"  # controller.mirror_turns: set by the experiment

    def __init__(self, net: MLP, max_delta: np.ndarray, command: np.ndarray | None = None):
        self.nets = (net,)
        self.max_delta = max_delta
        self.command = command

    def choose(self, step: int, obs: np.ndarray, prev: np.ndarray) -> np.ndarray:
        return np.zeros(obs.shape[0], dtype=np.int8)

    def take(self, idx):
        return _mirrored(Single(self.nets[0].take(idx), self.max_delta, _taken(self.command, idx)), self)


class Sequence:
    """Take-off ANN before handover_step, landing ANN from it on. With cycle_steps, the
    landing's cycle repeats after each cycle_steps: restore_steps of stand-up (Restore),
    then take-off and landing as before (landing.cycles). cycle_steps equal to
    handover_step: take-offs alone, each after a stand-up (takeoff.cycles).
    alternate: the turn command set on the policy runs in even cycles and 0 in odd
    ones (takeoff.cycle_commands), so that each skill starts from where the other left it."""

    targets = None
    mirror = "none"

    def __init__(
        self,
        takeoff: MLP,
        landing: MLP,
        handover_step: int,
        max_delta: np.ndarray,
        command: np.ndarray | None = None,
        cycle_steps: int | None = None,
        restore_steps: int = 0,
        alternate: bool = False,
    ):
        if cycle_steps is not None and cycle_steps < handover_step:
            raise ValueError(f"cycle_steps ({cycle_steps}) must be at least handover_step ({handover_step})")
        if restore_steps < 0 or (restore_steps and cycle_steps is None):
            raise ValueError(f"restore_steps ({restore_steps}) must be >= 0, and needs cycle_steps")
        self.nets = (takeoff, landing) + ((Restore(max_delta),) if restore_steps else ())
        self.handover_step = handover_step
        self.max_delta = max_delta
        self.command = command
        self.cycle_steps = cycle_steps
        self.restore_steps = restore_steps
        self.alternate = alternate
        self._cycle = 0

    @property
    def command(self):
        """The turn command the skills read now: the one set, or 0 in an odd cycle (alternate)."""
        if self.alternate and self._command is not None and self._cycle % 2:
            return self._zero
        return self._command

    @command.setter
    def command(self, value):
        self._command = value
        self._zero = None if value is None else np.zeros(np.shape(value))  # odd cycles' command, made once

    def choose(self, step, obs, prev):
        self._cycle = cycle_of(step, self.cycle_steps, self.restore_steps)
        return np.full(obs.shape[0], sequence_choice(step, self.handover_step, self.cycle_steps, self.restore_steps))

    def take(self, idx):
        nets = [net.take(idx) for net in self.nets[:2]]
        command = _taken(self._command, idx)
        taken = Sequence(
            *nets, self.handover_step, self.max_delta, command, self.cycle_steps, self.restore_steps, self.alternate
        )
        return _mirrored(taken, self)


def cycle_of(step: int, cycle_steps: int | None, restore_steps: int = 0) -> int:
    """Which cycle of a Sequence's trial a control step is in (0 without cycles); a
    stand-up belongs to the cycle it begins."""
    if cycle_steps is None or step < cycle_steps:
        return 0
    return 1 + (step - cycle_steps) // (restore_steps + cycle_steps)


def sequence_choice(step: int, handover_step: int, cycle_steps: int | None = None, restore_steps: int = 0):
    """A Sequence's choice at a control step (an int8): TAKEOFF before handover_step,
    then LANDING; with cycle_steps, from then on each cycle of restore_steps + cycle_steps
    is RESTORE for restore_steps, then the first cycle's schedule again."""
    if cycle_steps is not None and step >= cycle_steps:
        step = (step - cycle_steps) % (restore_steps + cycle_steps) - restore_steps
        if step < 0:
            return np.int8(RESTORE)
    return np.int8(TAKEOFF if step < handover_step else LANDING)


class Composed(_Switching):
    """Behavior Composed: every `switch_every` steps the upper ANN's larger output
    picks take-off (0) or landing (1) for the next `switch_every` steps."""

    command = None  # the composed gait goes straight on
    targets = None
    mirror = "none"

    def __init__(
        self, takeoff: MLP, landing: MLP, upper: MLP, switch_every: int, max_delta: np.ndarray, restore_steps: int = 0
    ):
        self._init_switching(takeoff, landing, upper, switch_every, max_delta, restore_steps)

    def choose(self, step, obs, prev):
        if step % self.switch_every:
            return self._scheduled(step, None, prev) if self.restore_steps else prev
        out = self.upper(obs)
        return self._scheduled(step, (out[:, 1] > out[:, 0]).astype(np.int8), prev)  # a tie picks take-off

    def take(self, idx):
        nets = [net.take(idx) for net in (*self.nets[:2], self.upper)]
        return _mirrored(Composed(*nets, self.switch_every, self.max_delta, self.restore_steps), self)


class Seeking(_Switching):
    """Behavior Composed toward a target: every `switch_every` steps the upper ANN
    reads the observation and the target (`sensed`, tasks.target_inputs, which the
    control loop sets from `targets` before each choice), picks take-off (0) or
    landing (1) by its larger first two outputs, and sets the turn command the
    steerable skills read to 2 y - 1 of its third, until its next choice."""

    mirror = "none"

    def __init__(
        self,
        takeoff: MLP,
        landing: MLP,
        upper: MLP,
        switch_every: int,
        max_delta: np.ndarray,
        targets=None,
        restore_steps: int = 0,
    ):
        self._init_switching(takeoff, landing, upper, switch_every, max_delta, restore_steps)
        self.targets = targets  # tasks.Targets, one per individual
        self.command = np.zeros(len(upper))
        self.sensed = None

    def choose(self, step, obs, prev):
        if step % self.switch_every:
            return self._scheduled(step, None, prev) if self.restore_steps else prev
        if self.sensed is None:
            raise ValueError("a seeking policy needs targets (policy.targets) to sense")
        out = self.upper(np.concatenate([obs, self.sensed], axis=1))
        self.command = 2.0 * out[:, 2] - 1.0
        return self._scheduled(step, (out[:, 1] > out[:, 0]).astype(np.int8), prev)

    def take(self, idx):
        nets = [net.take(idx) for net in (*self.nets[:2], self.upper)]
        targets = None if self.targets is None else self.targets.take(idx)
        return _mirrored(Seeking(*nets, self.switch_every, self.max_delta, targets, self.restore_steps), self)


def concat(policies: list):
    """One policy over the individuals of several, in order: the same kind, output
    scaling, switching and mirroring (several runs of one config, pooled into one
    batch). Goal-seeking policies, whose targets the control loop senses, are not pooled."""
    first = policies[0]
    if len(policies) == 1:
        return first
    kind = type(first)
    same = ("switch_every", "handover_step", "mirror", "restore_steps", "cycle_steps", "alternate")
    for p in policies[1:]:
        if type(p) is not kind or not np.array_equal(p.max_delta, first.max_delta):
            raise ValueError("policies of different kinds or output scalings cannot share a batch")
        if any(getattr(p, a, None) != getattr(first, a, None) for a in same):
            raise ValueError(f"{kind.__name__} policies that differ in {', '.join(same)} cannot share a batch")
    n_nets = 2 if kind in (Composed, Sequence) else len(first.nets)  # a Restore is rebuilt, not pooled
    nets = [MLP.concat([p.nets[i] for p in policies]) for i in range(n_nets)]
    commands = [p.command for p in policies]
    command = (
        None
        if all(c is None for c in commands)
        else np.concatenate(
            [np.zeros(len(p.nets[0])) if c is None else c for p, c in zip(policies, commands, strict=True)]
        )
    )
    if kind is Single:
        out = Single(nets[0], first.max_delta, command)
    elif kind is Sequence:
        out = Sequence(*nets, first.handover_step, first.max_delta, command, first.cycle_steps, first.restore_steps)
    elif kind is Composed:
        out = Composed(
            *nets, MLP.concat([p.upper for p in policies]), first.switch_every, first.max_delta, first.restore_steps
        )
    else:
        raise ValueError(f"{kind.__name__} policies are not pooled into one batch")
    return _mirrored(out, first)


def active_net(policy, choice: np.ndarray) -> MLP:
    """The lower ANN each individual's choice selects, as one batched network.

    Built only when the choices change (at most every switch_every steps), so each
    control step runs a single forward pass whatever the mix of choices."""
    first = int(choice[0])
    if len(policy.nets) == 1 or np.all(choice == first):
        return policy.nets[first]
    net = policy.nets[0].select(choice == LANDING, policy.nets[1])
    restoring = choice == RESTORE
    return Overlay(net, policy.nets[RESTORE], restoring) if restoring.any() else net


class Overlay:
    """An ANN's outputs, with another lower net's (a Restore's) on the rows `rows`."""

    def __init__(self, net: MLP, over, rows: np.ndarray):
        self.net, self.over, self.rows = net, over, np.flatnonzero(rows)
        self._part = np.empty((len(self.rows), net.w2.shape[2]))  # built when choices change, not every step

    def output_tanh(self, x: np.ndarray, hidden: np.ndarray, out: np.ndarray) -> np.ndarray:
        self.net.output_tanh(x, hidden, out)
        out[self.rows] = self.over.output_tanh(x[self.rows], None, self._part)
        return out
