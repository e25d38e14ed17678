"""Randomised worlds: what differs from the nominal world, per simulation, and how
a generation's draws follow from the run's seed. No physics here: the backends
turn a Worlds into model fields (creature.world_fields) and start states.

A generation's draws depend only on (seed, stage, generation), never on an RNG
state carried along, so a resumed run draws what it would have, bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from locustjump.config import ALL_STAGES, RandomizeConfig

FIELDS = ("friction", "payload", "strength", "start_posture", "start_pitch", "slope", "start_femur")


@dataclasses.dataclass(frozen=True)
class Worlds:
    """(K,) arrays, one value per world: factors of ground friction and actuator
    strength, payload as a fraction of the torso's mass, the hind joints' start
    offset (rad), the torso's start pitch (rad), the ground's slope (rad,
    positive downhill along +x) and the hind femurs' (phi1's) start angle, with their
    servo targets (rad, 0 or negative: raised)."""

    friction: np.ndarray
    payload: np.ndarray
    strength: np.ndarray
    start_posture: np.ndarray
    start_pitch: np.ndarray
    slope: np.ndarray
    start_femur: np.ndarray

    def __len__(self) -> int:
        return len(self.friction)

    def take(self, idx) -> Worlds:
        return Worlds(**{f: getattr(self, f)[idx] for f in FIELDS})

    @classmethod
    def concat(cls, parts: list[Worlds]) -> Worlds:
        """The worlds of every part, in order."""
        return cls(**{f: np.concatenate([getattr(p, f) for p in parts]) for f in FIELDS})

    def is_nominal(self) -> bool:
        return bool(
            np.all(self.friction == 1.0)
            and np.all(self.strength == 1.0)
            and not np.any(self.payload)
            and not np.any(self.start_posture)
            and not np.any(self.start_pitch)
            and not np.any(self.slope)
            and not np.any(self.start_femur)
        )


def nominal(k: int) -> Worlds:
    one, zero = np.ones(k), np.zeros(k)
    return Worlds(one, zero, one.copy(), zero.copy(), zero.copy(), zero.copy(), zero.copy())


def stratified(rng: np.random.Generator, k: int) -> np.ndarray:
    """k draws in [0, 1), one in each of the k equal strata, in random order (a Latin
    hypercube, field by field): every generation then reaches both ends of a range."""
    return (rng.permutation(k) + rng.uniform(0.0, 1.0, k)) / k


TRAINING_STREAM = 7  # the generations' draws
SELECTION_STREAM = 11  # the final choice's worlds (select_worlds): never drawn in training
SAMPLED_STREAM = 13  # robustness's sampled worlds: drawn neither in training nor by the final choice


def draw(r: RandomizeConfig, seed: int, stage: str, generation: int, stream: int = TRAINING_STREAM) -> Worlds:
    """The r.draws worlds of one generation of one stage (or of another stream)."""
    rng = np.random.Generator(
        np.random.PCG64(np.random.SeedSequence([seed, ALL_STAGES.index(stage), generation, stream]))
    )
    k = r.draws

    def within(lo, hi):
        if r.sampling == "stratified":
            return lo + (hi - lo) * stratified(rng, k)
        return rng.uniform(lo, hi, k)

    return Worlds(
        friction=within(*r.friction),
        payload=within(*r.payload),
        strength=within(*r.strength),
        start_posture=within(0.0, r.start_posture),  # the crouch folds phi2 to its limit: only outward
        start_pitch=np.deg2rad(within(-r.start_pitch_deg, r.start_pitch_deg)),
        slope=np.deg2rad(within(-r.slope_deg, r.slope_deg)),
        # drawn last, so that every other field's draws are those of runs before it
        start_femur=-np.deg2rad(within(0.0, r.start_femur_deg)),
    )


def aggregate(fitness: np.ndarray, how: str) -> np.ndarray:
    """(K, N) fitness of N genomes in K worlds -> (N,); NaN (a failed world) fails the
    genome. mean_worst, the half-sum of the two: the worst world still costs, and the
    others still grade genomes that all stall somewhere (min alone is then flat)."""
    if how == "min":
        return np.min(fitness, axis=0)
    if how == "mean_worst":
        return 0.5 * np.mean(fitness, axis=0) + 0.5 * np.min(fitness, axis=0)
    return np.mean(fitness, axis=0)
