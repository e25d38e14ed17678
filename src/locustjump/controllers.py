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
from locustjump.creature import N_OBS

N_JOINTS = 5
N_SELECT = 2  # the upper ANN's outputs: take-off, landing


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


def lower_layout(hidden: int = 15) -> Layout:
    return Layout(N_OBS, hidden, N_JOINTS)


def upper_layout(hidden: int = 15) -> Layout:
    return Layout(N_OBS, hidden, N_SELECT)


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
# each step, and carries the output scaling: max_delta (5,) radians, the largest
# angle change per control step, so that each output y in (0, 1) becomes
# (2y - 1) * max_delta.


class Single:
    """One lower ANN for the whole trial."""

    def __init__(self, net: MLP, max_delta: np.ndarray):
        self.nets = (net,)
        self.max_delta = max_delta

    def choose(self, step: int, obs: np.ndarray, prev: np.ndarray) -> np.ndarray:
        return np.zeros(obs.shape[0], dtype=np.int8)

    def take(self, idx):
        return Single(self.nets[0].take(idx), self.max_delta)


class Sequence:
    """Take-off ANN before handover_step, landing ANN from it on."""

    def __init__(self, takeoff: MLP, landing: MLP, handover_step: int, max_delta: np.ndarray):
        self.nets = (takeoff, landing)
        self.handover_step = handover_step
        self.max_delta = max_delta

    def choose(self, step, obs, prev):
        return np.full(obs.shape[0], 0 if step < self.handover_step else 1, dtype=np.int8)

    def take(self, idx):
        return Sequence(self.nets[0].take(idx), self.nets[1].take(idx), self.handover_step, self.max_delta)


class Composed:
    """Behavior Composed: every `switch_every` steps the upper ANN's larger output
    picks take-off (0) or landing (1) for the next `switch_every` steps."""

    def __init__(self, takeoff: MLP, landing: MLP, upper: MLP, switch_every: int, max_delta: np.ndarray):
        self.nets = (takeoff, landing)
        self.upper = upper
        self.switch_every = switch_every
        self.max_delta = max_delta

    def choose(self, step, obs, prev):
        if step % self.switch_every:
            return prev
        out = self.upper(obs)
        return (out[:, 1] > out[:, 0]).astype(np.int8)  # a tie picks take-off

    def take(self, idx):
        return Composed(
            self.nets[0].take(idx), self.nets[1].take(idx), self.upper.take(idx), self.switch_every, self.max_delta
        )


def active_net(policy, choice: np.ndarray) -> MLP:
    """The lower ANN each individual's choice selects, as one batched network.

    Built only when the choices change (at most every switch_every steps), so each
    control step runs a single forward pass whatever the mix of choices."""
    first = int(choice[0])
    if len(policy.nets) == 1 or np.all(choice == first):
        return policy.nets[first]
    return policy.nets[0].select(choice == 1, policy.nets[1])
