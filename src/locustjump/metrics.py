"""Trajectories and the jump metrics computed from them (no physics here).

A trajectory samples the state at every control step, index 0 being the
initial state. A jump is a flight phase: no part of the creature touches the
ground (the contact sensor counts belly and knee contacts too) for at least
MIN_FLIGHT_S, ending in an observed touchdown.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from locustjump.tasks import wrap_angle

MIN_FLIGHT_S = 0.050
BOUNCE_BL = 0.25  # a jump shorter than this (body lengths) is a bounce, not a stride
STANDARD_GRAVITY = (0.0, 0.0, -9.81)  # for hand-made trajectories; replays pass the model's


@dataclasses.dataclass
class Trajectory:
    pos: np.ndarray  # (N, T+1, 3) torso position, m
    vel: np.ndarray  # (N, T+1, 3) torso linear velocity, m/s
    com_vel: np.ndarray  # (N, T+1, 3) the whole creature's centre-of-mass velocity, m/s
    up: np.ndarray  # (N, T+1) S_y: vertical component of the torso's up axis
    yaw: np.ndarray  # (N, T+1) heading, rad: the torso's x axis (head forward) about the vertical, from +x
    angles: np.ndarray  # (N, T+1, 5) joint angles (mean of left and right), rad
    contacts: np.ndarray  # (N, T+1) number of creature-floor contacts
    choice: np.ndarray  # (N, T) lower ANN in charge at each step (0 take-off, 1 landing)
    command: np.ndarray  # (N, T) the turn command the steerable locust's ANNs read at each step (else 0)
    target: np.ndarray  # (N, T+1, 2) where a goal-directed stage's target was at each sample, m (else 0)
    failed: np.ndarray  # (N,) simulation went non-finite or unstable
    dt: float  # control step, s
    sensor_lag: float = 0.0  # s: sensors (contacts, com_vel) are from the start of a sample's last physics step

    @classmethod
    def empty(cls, n: int, steps: int, dt: float, sensor_lag: float = 0.0) -> Trajectory:
        return cls(
            pos=np.zeros((n, steps + 1, 3)),
            vel=np.zeros((n, steps + 1, 3)),
            com_vel=np.zeros((n, steps + 1, 3)),
            up=np.zeros((n, steps + 1)),
            yaw=np.zeros((n, steps + 1)),
            angles=np.zeros((n, steps + 1, 5)),
            contacts=np.zeros((n, steps + 1), dtype=np.int32),
            choice=np.zeros((n, steps), dtype=np.int8),
            command=np.zeros((n, steps)),
            target=np.zeros((n, steps + 1, 2)),
            failed=np.zeros(n, dtype=bool),
            dt=dt,
            sensor_lag=sensor_lag,
        )

    @classmethod
    def concat(cls, parts: list[Trajectory]) -> Trajectory:
        """Trajectories of disjoint groups of individuals, stacked in order."""
        if len(parts) == 1:
            return parts[0]
        return dataclasses.replace(parts[0], **{a: np.concatenate([getattr(p, a) for p in parts]) for a in ARRAYS})

    @property
    def steps(self) -> int:
        return self.choice.shape[1]

    def take(self, i: int) -> Trajectory:
        return self.select(slice(i, i + 1))

    def select(self, rows) -> Trajectory:
        """The trajectories of the individuals `rows` (a slice or index array)."""
        return dataclasses.replace(self, **{a: getattr(self, a)[rows] for a in ARRAYS})

    def window(self, start: int, end: int) -> Trajectory:
        """Samples start..end (and the steps between) of every individual, as a trial
        of its own that begins at sample start."""
        out = {a: getattr(self, a)[:, start : end + 1] for a in (*STATE, "target")}
        out["choice"], out["command"] = self.choice[:, start:end], self.command[:, start:end]
        return dataclasses.replace(self, **out)

    def held(self, k, rows=None) -> Trajectory:
        """The whole trial of the individuals rows (None: all) as if individual i had
        frozen at sample k[i]: every later sample repeats that one, at rest (zero
        velocities), and later choices and commands repeat the last. A stage's fitness of it is
        what the trial has earned so far (the per-step reward of locustjump.envs)."""
        rows = np.arange(len(self.failed)) if rows is None else np.asarray(rows, dtype=np.intp)
        k = np.broadcast_to(np.asarray(k, dtype=np.intp), rows.shape)
        t = np.arange(self.up.shape[1])
        idx = np.minimum(t[None, :], k[:, None])  # (N, T+1)
        later = t[None, :] > k[:, None]
        r = rows[:, None]
        out = {a: getattr(self, a)[r, idx] for a in (*STATE, "target")}
        for a in ("vel", "com_vel"):
            out[a][later] = 0.0
        last = np.minimum(t[None, :-1], np.maximum(k[:, None] - 1, 0))
        out["choice"], out["command"] = self.choice[r, last], self.command[r, last]
        return dataclasses.replace(self, failed=self.failed[rows], **out)


# the per-individual fields; dt and sensor_lag are shared by all
ARRAYS = tuple(f.name for f in dataclasses.fields(Trajectory) if f.name not in ("dt", "sensor_lag"))
# the state recorded at every sample (kernels.record)
STATE = ("pos", "vel", "com_vel", "up", "yaw", "angles", "contacts")


def flights(airborne: np.ndarray, min_steps: int) -> list[tuple[int, int]]:
    """(start, end) index pairs of airborne runs of at least min_steps samples that
    began after a contact and ended in one: airborne[start:end] is all True."""
    a = np.asarray(airborne, dtype=bool)
    edges = np.diff(np.concatenate([[0], a.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return [(s, e) for s, e in zip(starts, ends, strict=True) if s > 0 and e < a.size and e - s >= min_steps]


def min_flight_steps(dt: float) -> int:
    return int(np.ceil(MIN_FLIGHT_S / dt - 1e-9))


def launch_velocity(com_vel: np.ndarray, start: int, end: int, dt: float, gravity, lag: float = 0.0) -> np.ndarray:
    """The take-off velocity of the flight com_vel[start:end], at the time of sample
    `start`: the centre of mass's mid-flight velocity (read `lag` s before its
    sample, as MuJoCo's sensors are), less what gravity added since. It does not
    depend on where inside a control step the feet left, nor on a foot grazing the
    ground between two samples, nor (through the lag) on the physics timestep."""
    mid = start + (end - start) // 2
    return com_vel[mid] - np.asarray(gravity, dtype=float) * ((mid - start) * dt - lag)


def jump_metrics(traj: Trajectory, body_length: float, i: int = 0, gravity=STANDARD_GRAVITY) -> dict:
    """Jump metrics of individual i, in metres and body lengths; gravity is the
    model's (m/s^2), for the launch velocity."""
    pos, up = traj.pos[i], traj.up[i]
    airborne = traj.contacts[i] == 0
    jumps, starts = [], []
    yaw = np.unwrap(traj.yaw[i])
    for s, e in flights(airborne, min_flight_steps(traj.dt)):
        starts.append((s - 1) * traj.dt)
        step = pos[e, :2] - pos[s - 1, :2]
        d = float(np.linalg.norm(step))
        apex = float(pos[s:e, 2].max())
        v = launch_velocity(traj.com_vel[i], s, e, traj.dt, gravity, traj.sensor_lag)
        vh = float(np.linalg.norm(v[:2]))
        jumps.append(
            {
                "takeoff_s": round((s - 1) * traj.dt, 6),
                "distance_m": d,
                "distance_bl": d / body_length,
                "apex_m": apex,
                "apex_bl": apex / body_length,
                "flight_s": (e - s) * traj.dt,
                "takeoff_speed_mps": float(np.linalg.norm(v)),
                "takeoff_angle_deg": float(np.degrees(np.arctan2(v[2], vh))),
                # the turn over the jump, and where it went relative to the heading at take-off (+: left)
                "heading_change_deg": float(np.degrees(yaw[e] - yaw[s - 1])),
                "direction_deg": float(np.degrees(wrap_angle(np.arctan2(step[1], step[0]) - yaw[s - 1]))),
            }
        )
    total = float(np.linalg.norm(pos[-1, :2] - pos[0, :2]))
    dists = [j["distance_m"] for j in jumps]
    upside_down = np.flatnonzero(up < 0.0)
    fade = None
    if len(dists) >= 6:
        fade = float(np.mean(dists[-3:]) / max(np.mean(dists[:3]), 1e-12))
    smooth = smoothness(starts, [d / body_length for d in dists])
    return {
        "steps": traj.steps,
        "duration_s": traj.steps * traj.dt,
        "failed": bool(traj.failed[i]),
        "n_jumps": len(jumps),
        "jumps": jumps,
        "distance_m": total,
        "distance_bl": total / body_length,
        "forward_m": float(pos[-1, 0] - pos[0, 0]),
        "heading_change_deg": float(np.degrees(yaw[-1] - yaw[0])),  # the whole trial's turn, +: left
        "body_length_m": body_length,
        "min_up": float(up.min()),
        "final_up": float(up[-1]),
        "overturned": bool(upside_down.size),
        # when S_y first fell below 0 (None: never), to tell a fall from a last-moment flip
        "overturned_at_s": round(float(upside_down[0] * traj.dt), 6) if upside_down.size else None,
        "last3_over_first3": fade,
        **smooth,
    }


def smoothness(takeoff_s, distances_bl) -> dict:
    """How even a run of jumps is (the paper's "smoother continuous jumps"): the mean
    jump, the coefficient of variation (population std / mean) of the times between
    take-offs, None with fewer than two intervals, and the count of bounces."""
    d = np.asarray(distances_bl, dtype=float)
    gaps = np.diff(np.asarray(takeoff_s, dtype=float))
    cv = float(gaps.std() / gaps.mean()) if gaps.size >= 2 and gaps.mean() > 0 else None
    return {
        "mean_jump_bl": float(d.mean()) if d.size else 0.0,
        "interval_cv": cv,
        "bounces": int((d < BOUNCE_BL).sum()),
    }


def target_metrics(traj: Trajectory, body_length: float, reach_bl: float = 1.0, i: int = 0) -> dict:
    """How individual i did at its target (traj.target): reached it (within reach_bl
    body lengths, upright (S_y >= 0.5) and not overturned before), when, by how long
    a path (the torso's horizontal path to there, or the whole trial's, over the
    start distance), how often it overturned (separate spells of S_y < 0), and its
    distance to the target over the trial, in body lengths."""
    d = np.linalg.norm(traj.pos[i, :, :2] - traj.target[i], axis=1)
    up = traj.up[i]
    fell = np.logical_or.accumulate(up < 0.0)
    near = (d <= reach_bl * body_length) & (up >= 0.5) & ~fell
    reached = int(np.argmax(near)) if near.any() else None
    end = traj.up.shape[1] - 1 if reached is None else reached
    path = float(np.linalg.norm(np.diff(traj.pos[i, : end + 1, :2], axis=0), axis=1).sum())
    below = (up < 0.0).astype(np.int8)
    return {
        "start_distance_bl": float(d[0] / body_length),
        "reached": reached is not None,
        "time_to_reach_s": None if reached is None else round(reached * traj.dt, 6),
        "path_over_straight": path / max(float(d[0]), 1e-12),
        "overturns": int((np.diff(np.concatenate([[0], below])) == 1).sum()),
        "final_distance_bl": float(d[-1] / body_length),
        "mean_distance_bl": float(d.mean() / body_length),
        "worst_distance_bl": float(d.max() / body_length),
        "failed": bool(traj.failed[i]),
    }


def target_summary(rows: list[dict]) -> dict:
    """Over a set of targets: the success rate; medians of the time to reach and
    path ratio of those reached; overturns in all; mean and worst distance."""
    hit = [r for r in rows if r["reached"]]
    return {
        "targets": len(rows),
        "reached": len(hit),
        "success_rate": len(hit) / len(rows),
        "median_time_to_reach_s": float(np.median([r["time_to_reach_s"] for r in hit])) if hit else None,
        "median_path_over_straight": float(np.median([r["path_over_straight"] for r in hit])) if hit else None,
        "overturns": sum(r["overturns"] for r in rows),
        "mean_distance_bl": float(np.mean([r["mean_distance_bl"] for r in rows])),
        "worst_distance_bl": float(np.max([r["worst_distance_bl"] for r in rows])),
        "failed": sum(r["failed"] for r in rows),
    }
