"""Evaluation backends: physics adapters that run an experiment over a population.

Every backend has rollout(policy, n, steps, start=None) -> Trajectory and therefore
evaluate(experiment, genomes) -> (fitness, trajectory); the GA never knows
which one ran. The control loop itself is locustjump.rollout.run_loop; a
backend only says how MuJoCo is stepped.

  batch      mujoco.batch.Batch, one per core (the default)
  reference  one MjData, one individual at a time (what the others are checked against)
  ray        the population split across Ray actors, each running a batch
  warp       every simulation a world of one MuJoCo Warp batch, on a GPU (or Warp's CPU)
"""

from __future__ import annotations

from locustjump.backends.base import UNSTABLE_WARNINGS, Backend, BackendError
from locustjump.config import BACKENDS, EvalConfig
from locustjump.creature import Creature

__all__ = ["UNSTABLE_WARNINGS", "Backend", "BackendError", "check_reachable", "make"]

RAY_CONNECT_TIMEOUT_S = 5.0


def check_reachable(cfg: EvalConfig, timeout: float = RAY_CONNECT_TIMEOUT_S) -> None:
    """BackendError if eval.ray_address names a host:port that does not answer, or the
    warp backend's package or eval.device is missing, said before any run folder is
    written (Ray itself would retry for minutes)."""
    if cfg.backend == "warp":
        from locustjump.backends.warp_backend import device_of

        device_of(cfg.device)
        return
    address = cfg.ray_address
    if cfg.backend != "ray" or not address or address in ("auto", "local"):
        return
    if "://" in address and not address.startswith("ray://"):  # another client scheme: Ray's to resolve
        return
    import socket

    address = address.removeprefix("ray://")
    host, sep, port = address.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        known = "host:port, ray://host:port, auto or local"
        raise BackendError(f"eval.ray_address must be {known}, got {cfg.ray_address!r}")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as err:
        raise BackendError(f"eval.ray_address: cannot reach Ray at {cfg.ray_address} ({err.strerror or err})") from None


def make(cfg: EvalConfig, creature: Creature) -> Backend:
    """The backend the eval config names (eval.backend)."""
    if cfg.backend == "batch":
        from locustjump.backends.batch import BatchBackend

        return BatchBackend(creature, nthread=cfg.nthread)
    if cfg.backend == "reference":
        from locustjump.backends.reference import ReferenceBackend

        return ReferenceBackend(creature)
    if cfg.backend == "ray":
        from locustjump.backends.ray_backend import RayBackend

        return RayBackend(creature, address=cfg.ray_address)
    if cfg.backend == "warp":
        from locustjump.backends.warp_backend import WarpBackend

        return WarpBackend(creature, device=cfg.device, control=cfg.control)
    raise ValueError(f"eval.backend '{cfg.backend}' is not available (known: {', '.join(BACKENDS)})")
