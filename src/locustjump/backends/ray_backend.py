"""The Ray backend: the population split across Ray actors, each running its own batch.

Each actor receives the creature once, when it starts, with its compiled model
(MjModel pickles through MuJoCo's own binary format, meshes and all), so no node
needs the model file; it keeps its batches across generations. Genomes travel
through the object store once per generation. An
actor that dies mid-generation is replaced and its share re-run: evaluation is
deterministic, so the generation's result is the same.

Ray is optional: pip install 'locustjump[ray]'.
"""

from __future__ import annotations

import numpy as np

from locustjump.backends.base import Backend, BackendError
from locustjump.backends.batch import split_sizes
from locustjump.metrics import Trajectory
from locustjump.rollout import INTERRUPT


def _ray():
    try:
        import ray
    except ImportError:
        raise BackendError("the ray backend needs Ray: pip install 'locustjump[ray]'") from None
    return ray


def ensure_token() -> str:
    """Token authentication stays on: use RAY_AUTH_TOKEN or RAY_AUTH_TOKEN_PATH where
    set, else `ray get-auth-token --generate` (~/.ray/auth_token). Returns where it is."""
    import os
    import subprocess

    os.environ.setdefault("RAY_AUTH_MODE", "token")
    if os.environ.get("RAY_AUTH_TOKEN"):
        return "RAY_AUTH_TOKEN"
    path = os.environ.get("RAY_AUTH_TOKEN_PATH")
    if path:
        if not os.path.isfile(path) or not open(path).read().strip():
            raise BackendError(
                f"RAY_AUTH_TOKEN_PATH={path}: no token there (create one: ray get-auth-token --generate)"
            )
        return path
    subprocess.run(["ray", "get-auth-token", "--generate"], check=True, capture_output=True)
    return os.path.expanduser("~/.ray/auth_token")


class _Worker:
    """Runs inside a Ray actor process."""

    def __init__(self, creature):
        from locustjump.backends.batch import BatchBackend

        self.backend = BatchBackend(creature, nthread=1)

    def evaluate(self, experiment, genomes, lo: int, hi: int):
        return self.backend.evaluate(experiment, genomes[lo:hi])

    def pid(self) -> int:
        import os

        return os.getpid()


class RayBackend(Backend):
    def __init__(self, creature, address: str = "", max_retries: int = 3):
        super().__init__(creature)
        ray = _ray()
        ensure_token()
        self._own = not ray.is_initialized()
        if self._own:
            ray.init(address=address or None, include_dashboard=False, log_to_driver=False, configure_logging=False)
        self._creature_ref = ray.put(creature)  # once; every actor, restarts too, reads it
        # one actor per free CPU of the cluster (others may hold some)
        n = max(1, int(ray.available_resources().get("CPU", 1)))
        self._actor_cls = ray.remote(num_cpus=1)(_Worker)
        self.workers = [self._actor_cls.remote(self._creature_ref) for _ in range(n)]
        self.max_retries = max_retries
        self.restarts = 0
        ready, waiting = ray.wait([w.pid.remote() for w in self.workers], num_returns=n, timeout=300)
        if waiting:
            self.close()
            raise BackendError(
                f"ray: only {len(ready)} of {n} workers started within 300 s; is the cluster short of CPUs?"
            )

    def evaluate(self, experiment, genomes):
        ray = _ray()
        genomes = np.asarray(genomes, dtype=float)
        experiment.layout.check(genomes, f"{experiment.stage} genomes")
        sizes = split_sizes(len(genomes), len(self.workers))
        bounds = np.cumsum([0] + sizes)
        g_ref, e_ref = ray.put(genomes), ray.put(experiment)  # once per generation, shared
        pending = {
            k: self.workers[k].evaluate.remote(e_ref, g_ref, int(bounds[k]), int(bounds[k + 1]))
            for k in range(len(sizes))
        }
        results: dict[int, tuple] = {}
        tries = dict.fromkeys(pending, 0)
        while pending:
            k, ref = next(iter(pending.items()))
            try:
                results[k] = ray.get(ref)
                del pending[k]
            except (
                ray.exceptions.RayActorError,
                ray.exceptions.WorkerCrashedError,
                ray.exceptions.ActorUnavailableError,
            ):
                tries[k] += 1
                if tries[k] > self.max_retries:
                    raise BackendError(f"ray worker {k} died {tries[k]} times; giving up") from None
                self.workers[k] = self._actor_cls.remote(self._creature_ref)  # a fresh actor re-runs the share
                self.restarts += 1
                pending[k] = self.workers[k].evaluate.remote(e_ref, g_ref, int(bounds[k]), int(bounds[k + 1]))
        if INTERRUPT.is_set():
            raise KeyboardInterrupt
        fitness = np.concatenate([results[k][0] for k in range(len(sizes))])
        return fitness, Trajectory.concat([results[k][1] for k in range(len(sizes))])

    def rollout(self, policy, n, steps, start=None, worlds=None):
        raise NotImplementedError("the ray backend evaluates experiments; use evaluate()")

    def close(self) -> None:
        ray = _ray()
        for w in self.workers:
            ray.kill(w)
        self.workers = []
        if self._own:
            ray.shutdown()
