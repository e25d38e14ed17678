"""The reference backend: one MjData, one individual at a time, plain mj_step.

Slow and simple on purpose: it is what the fast backends are checked against,
and the "naive loop" of the benchmark.
"""

from __future__ import annotations

import copy

import mujoco
import numpy as np

from locustjump.backends.base import UNSTABLE_WARNINGS, Backend
from locustjump.creature import Creature, set_model_fields, world_fields
from locustjump.metrics import Trajectory
from locustjump.rollout import check_start, run_loop, start_state


class SinglePhysics:
    def __init__(self, creature: Creature, model: mujoco.MjModel | None = None):
        self.model = creature.model if model is None else model  # model: a randomised world's copy
        self.data = d = mujoco.MjData(self.model)
        self.substeps = creature.substeps
        # (1, ...) views, so the shared control loop sees a batch of one
        self.qpos, self.qvel, self.ctrl = d.qpos[None], d.qvel[None], d.ctrl[None]
        self.sensordata = d.sensordata[None]
        self._failed = np.zeros(1, dtype=bool)

    def reset(self, ids=None) -> None:  # ids: the one simulation there is
        mujoco.mj_resetData(self.model, self.data)
        mujoco.mj_forward(self.model, self.data)

    def forward(self, ids=None) -> None:
        mujoco.mj_forward(self.model, self.data)

    def step(self, ids) -> np.ndarray:
        if ids is not None and len(ids) == 0:
            return self._failed
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)
        return self._failed

    def unstable(self) -> np.ndarray:
        warned = any(self.data.warning[w].number > 0 for w in UNSTABLE_WARNINGS)
        return np.array([warned or not np.isfinite(self.data.qpos).all()])


class ReferenceBackend(Backend):
    def rollout(self, policy, n: int, steps: int, start=None, worlds=None) -> Trajectory:
        start = check_start(start, n)
        fields = None if worlds is None else world_fields(self.creature, worlds)
        phys = SinglePhysics(self.creature)
        parts = []
        for i in range(n):
            if fields is not None:  # its own copy of the model, with world i's fields
                model = copy.copy(self.creature.model)
                set_model_fields(model, fields, i)
                phys = SinglePhysics(self.creature, model)
                mujoco.mj_setConst(model, phys.data)
            phys.reset()
            s, pitch, femur = start_state(start, worlds, [i])
            parts.append(run_loop(phys, self.creature, policy.take([i]), 1, steps, start=s, pitch=pitch, femur=femur))
        return Trajectory.concat(parts)


class RecordingPhysics(SinglePhysics):
    """SinglePhysics that keeps the full qpos after every control step, for rendering."""

    def reset(self) -> None:
        super().reset()
        self.qpos_log = [self.data.qpos.copy()]

    def step(self, ids) -> np.ndarray:
        failed = super().step(ids)
        self.qpos_log.append(self.data.qpos.copy())
        return failed


def rollout_with_qpos(creature: Creature, policy, steps: int) -> tuple[Trajectory, np.ndarray]:
    """One trial (a policy of one individual): its trajectory and qpos (steps+1, nq)."""
    phys = RecordingPhysics(creature)
    phys.reset()
    traj = run_loop(phys, creature, policy, 1, steps)
    return traj, np.array(phys.qpos_log)
