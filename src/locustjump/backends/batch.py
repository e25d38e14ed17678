"""The default backend: the whole population in one mujoco.batch.Batch.

Physics runs on MuJoCo's C++ thread pool with the GIL released; the
controller runs once per control step for the whole batch.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from locustjump.backends import UNSTABLE_WARNINGS, Backend, run_loop
from locustjump.creature import Creature


class BatchPhysics:
    def __init__(self, creature: Creature, n: int, nthread: int):
        self.batch = b = mjbatch.Batch(creature.model, nsim=n, nthread=nthread)
        self.n = n
        self.substeps = creature.substeps
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.sensordata = b.bind("sensordata")
        self._failed = np.zeros(n, dtype=bool)

    def reset(self) -> None:
        self.batch.reset()  # the model's defaults: the crouch, at rest
        self._failed[:] = False

    def step(self, ids) -> np.ndarray:
        self._failed[:] = False
        if ids is not None and len(ids) == 0:
            return self._failed
        try:
            self.batch.step(ids=ids, nstep=self.substeps)
        except mjbatch.SimulationError as err:
            self._failed[err.ids] = True
        return self._failed

    def unstable(self) -> np.ndarray:
        warned = (self.batch.warning[:, UNSTABLE_WARNINGS, 1] > 0).any(axis=1)
        return warned | ~np.isfinite(self.qpos).all(axis=1)


class BatchBackend(Backend):
    name = "batch"

    def __init__(self, creature: Creature, max_delta_deg, nthread: int = 0):
        super().__init__(creature, max_delta_deg)
        self.nthread = nthread
        self._physics: dict[int, BatchPhysics] = {}  # one batch per population size, reused

    def physics(self, n: int) -> BatchPhysics:
        if n not in self._physics:
            self._physics[n] = BatchPhysics(self.creature, n, self.nthread)
        return self._physics[n]

    def rollout(self, policy, n: int, steps: int):
        phys = self.physics(n)
        phys.reset()
        return run_loop(phys, self.creature, policy, n, steps, self.max_delta)
