"""Targets on the ground and what a locust senses of them (no physics here).

A target (a light, or a goal) is a point on the ground plane. The upper ANN of a
goal-directed stage reads it in the body frame: its bearing from the torso's
heading (metrics.Trajectory.yaw; positive to the left, counter-clockwise seen from
above) and its distance. The inputs are sin and cos of the bearing, smooth across
straight behind, and the proximity 1 / (d / body length + 1), the same form as
the height input, 1 near the target and falling off with distance.
"""

from __future__ import annotations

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
