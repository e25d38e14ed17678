"""Targets on the ground and what a locust senses of them (no physics here).

A target (a light, or a goal) is a point on the ground plane. The upper ANN of a
goal-directed stage reads it in the body frame: its bearing from the torso's
heading (metrics.Trajectory.yaw; positive to the left, counter-clockwise seen from
above) and its distance. The inputs are sin and cos of the bearing, smooth across
straight behind, and the proximity 1 / (d / body length + 1), the same form as
the height input, 1 near the target and falling off with distance.
"""

from __future__ import annotations

import dataclasses

import numpy as np

N_TARGET_INPUTS = 3  # sin(bearing), cos(bearing), proximity


def wrap_angle(a):
    """Angles folded into [-pi, pi)."""
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi


def bearing_distance(pos_xy, yaw, target_xy) -> tuple[np.ndarray, np.ndarray]:
    """(bearing, distance) of targets (n, 2) seen from torsos at pos_xy (n, 2)
    heading yaw (n,) rad: bearing in [-pi, pi), 0 dead ahead, +pi/2 to the left."""
    d = np.asarray(target_xy, dtype=float) - np.asarray(pos_xy, dtype=float)
    bearing = wrap_angle(np.arctan2(d[..., 1], d[..., 0]) - np.asarray(yaw, dtype=float))
    return bearing, np.hypot(d[..., 0], d[..., 1])


def target_inputs(bearing, distance, body_length: float) -> np.ndarray:
    """(n, 3) ANN inputs of targets at bearing (n,) and distance (n,) metres."""
    b = np.asarray(bearing, dtype=float)
    prox = 1.0 / (np.asarray(distance, dtype=float) / body_length + 1.0)
    return np.stack([np.sin(b), np.cos(b), prox], axis=-1)


# ----- targets: where they are, and how they are drawn ----------------------------------------

EVAL_STREAM = 20261215  # the evaluation targets' seed: a stream training never draws from


@dataclasses.dataclass(frozen=True)
class Targets:
    """K targets on the ground plane. Each starts at start (K, 2) m; a moving one
    runs at speed (K,) m/s on a circle of radius (K,) m about centre (K, 2), turning
    at `turn` (K,) = +1 counter-clockwise or -1; radius 0 is a target that stays."""

    start: np.ndarray
    centre: np.ndarray
    radius: np.ndarray
    speed: np.ndarray
    turn: np.ndarray

    def __len__(self) -> int:
        return len(self.radius)

    def take(self, idx) -> Targets:
        return Targets(*(getattr(self, f.name)[idx] for f in dataclasses.fields(self)))

    def at(self, t: float) -> np.ndarray:
        """(K, 2) positions at time t s."""
        moving = self.radius > 0
        if not moving.any():
            return self.start
        r = np.where(moving, self.radius, 1.0)
        a0 = np.arctan2(self.start[:, 1] - self.centre[:, 1], self.start[:, 0] - self.centre[:, 0])
        a = a0 + self.turn * self.speed / r * t
        on_circle = self.centre + r[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
        return np.where(moving[:, None], on_circle, self.start)


def place(distance, bearing, radius: float = 0.0, speed: float = 0.0, turn=None) -> Targets:
    """Targets at distance (K,) m and bearing (K,) rad from a locust at the origin
    facing +x (the model's start). A moving one's circle has the target's start on
    it and its centre off to the side, so that it sets off straight away from the
    locust, turning left (turn +1) or right (-1)."""
    d, b = np.asarray(distance, dtype=float), np.asarray(bearing, dtype=float)
    k = d.size
    start = np.stack([d * np.cos(b), d * np.sin(b)], axis=1)
    turn = np.ones(k) if turn is None else np.asarray(turn, dtype=float)
    side = np.stack([-np.sin(b), np.cos(b)], axis=1) * turn[:, None]  # the away direction, turned left or right
    return Targets(start, start + radius * side, np.full(k, float(radius)), np.full(k, float(speed)), turn)


def draw(section, rng: np.random.Generator, k: int) -> Targets:
    """k targets of a task stage's section (config.TaskConfig), uniformly in its
    distance and bearing ranges; a moving one turns either way."""
    d = rng.uniform(*section.distance, k)
    b = np.deg2rad(rng.uniform(*section.bearing_deg, k))
    turn = rng.choice([-1.0, 1.0], k)
    return place(d, b, section.radius, section.speed, turn)


def training_targets(section, seed: int, stage_index: int, generation: int) -> Targets:
    """One generation's targets: a function of (seed, stage, generation) alone, so
    a resumed run draws what it would have."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, stage_index, generation, 11])))
    return draw(section, rng, section.targets)


def eval_targets(section, stage_index: int) -> Targets:
    """The fixed evaluation set of a stage: the same for every run and seed."""
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([EVAL_STREAM, stage_index])))
    return draw(section, rng, section.eval_targets)
