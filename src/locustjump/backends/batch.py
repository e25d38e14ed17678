"""The default backend: the population in mujoco.batch.Batch objects.

Physics runs in MuJoCo's C++ code with the GIL released; the controller runs
once per control step for a whole batch, in compiled kernels that release the
GIL too (locustjump.kernels). The population is split into one batch per core,
each driven by its own Python thread, so each core alternates physics and its
own batch's controller, and the threads seldom wait for each other. Simulations
are independent, so results are bit-identical for any split.
"""

from __future__ import annotations

import os
import threading

import numpy as np
from mujoco import batch as mjbatch

from locustjump import kernels
from locustjump.backends.base import UNSTABLE_WARNINGS, Backend
from locustjump.creature import Creature, world_fields
from locustjump.metrics import Trajectory
from locustjump.rollout import check_start, run_loop, start_state


class BatchPhysics:
    def __init__(self, creature: Creature, n: int, nthread: int):
        self.batch = b = mjbatch.Batch(creature.model, nsim=n, nthread=nthread)
        self.n = n
        self.substeps = creature.substeps
        self.qpos, self.qvel, self.ctrl = b.bind("qpos"), b.bind("qvel"), b.bind("ctrl")
        self.sensordata = b.bind("sensordata")
        self._failed = np.zeros(n, dtype=bool)
        self._unstable = np.zeros(n, dtype=bool)

    def set_worlds(self, fields: dict) -> None:
        """Per-simulation model fields ({name: (n, ...)}, creature.world_fields), and the
        constants derived from them. A batch that ever gets them keeps them: nominal
        trials run in batches of their own (BatchBackend.physics)."""
        for name, values in fields.items():
            self.batch.expand(name)[:] = values
        self.batch.set_const()

    def reset(self, ids=None) -> None:
        self.batch.reset(ids=ids)  # the model's defaults: the crouch, at rest
        self._failed[:] = False

    def forward(self, ids=None) -> None:
        self.batch.forward(ids=ids)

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
        return kernels.unstable(self.batch.warning, UNSTABLE_WARNINGS, self.qpos, self._unstable)


def split_sizes(n: int, parts: int) -> list[int]:
    """Sizes of `parts` contiguous slices of n, as equal as possible, none empty."""
    parts = max(1, min(parts, n))
    return [len(a) for a in np.array_split(np.arange(n), parts)]


class BatchBackend(Backend):
    def __init__(self, creature: Creature, nthread: int = 0):
        super().__init__(creature)
        self.nthread = nthread or os.cpu_count() or 1
        self._physics: dict[tuple[int, int, bool], BatchPhysics] = {}  # reused across generations

    def physics(self, n: int, part: int = 0, randomised: bool = False) -> BatchPhysics:
        key = (n, part, randomised)
        if key not in self._physics:
            self._physics[key] = BatchPhysics(self.creature, n, 1)
        return self._physics[key]

    def rollout(self, policy, n: int, steps: int, start=None, worlds=None) -> Trajectory:
        start = check_start(start, n)
        fields = None if worlds is None else world_fields(self.creature, worlds)
        sizes = split_sizes(n, self.nthread)
        starts = np.cumsum([0] + sizes[:-1])
        results: list[Trajectory | None] = [None] * len(sizes)
        errors: list[BaseException] = []
        stop = threading.Event()

        def work(k: int) -> None:
            try:
                idx = np.arange(starts[k], starts[k] + sizes[k])
                phys = self.physics(sizes[k], k, fields is not None)
                if fields is not None:
                    phys.set_worlds({name: v[idx] for name, v in fields.items()})
                phys.reset()
                part = policy if len(sizes) == 1 else policy.take(idx)
                part_start, pitch, femur = start_state(start, worlds, idx)
                results[k] = run_loop(phys, self.creature, part, sizes[k], steps, stop, part_start, pitch, femur=femur)
            except BaseException as err:  # re-raised in the caller's thread
                errors.append(err)

        if len(sizes) == 1:
            work(0)
        else:
            threads = [threading.Thread(target=work, args=(k,), daemon=True) for k in range(len(sizes))]
            for t in threads:
                t.start()
            try:
                for t in threads:
                    t.join()
            except BaseException:  # Ctrl-C: stop the workers before leaving, never
                stop.set()  # exit while they are inside MuJoCo
                for t in threads:
                    t.join()
                raise
        if errors:
            raise errors[0]
        return Trajectory.concat(results)
