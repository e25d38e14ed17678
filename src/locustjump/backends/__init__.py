"""Evaluation backends: run an experiment over a population.

Every backend has rollout(policy, n, steps) -> Trajectory and therefore
evaluate(experiment, genomes) -> (fitness, trajectory); the GA never knows
which one ran. The control loop itself lives here once, in run_loop(), over a
small physics adapter, so that backends differ only in how they step MuJoCo.
"""

from __future__ import annotations

import threading

import mujoco as _mj
import numpy as np

from locustjump import controllers as ctl
from locustjump import kernels
from locustjump.creature import CONTROL_DT, N_OBS, Creature
from locustjump.metrics import Trajectory

# Set by the CLI's SIGINT handler: every running control loop stops at its next
# step, and evaluate() then raises KeyboardInterrupt in the caller's thread. So
# Ctrl-C never lands in the middle of MuJoCo or of a worker thread.
INTERRUPT = threading.Event()

# Warnings after which a simulation's state cannot be trusted.
UNSTABLE_WARNINGS = np.array(
    [
        _mj.mjtWarning.mjWARN_CONTACTFULL,
        _mj.mjtWarning.mjWARN_CNSTRFULL,
        _mj.mjtWarning.mjWARN_BADQPOS,
        _mj.mjtWarning.mjWARN_BADQVEL,
        _mj.mjtWarning.mjWARN_BADQACC,
    ],
    dtype=int,
)


class Backend:
    name = "base"

    def __init__(self, creature: Creature, max_delta_deg):
        self.creature = creature
        self.max_delta = np.deg2rad(np.asarray(max_delta_deg, dtype=float))

    def rollout(self, policy, n: int, steps: int) -> Trajectory:
        raise NotImplementedError

    def evaluate(self, experiment, genomes: np.ndarray):
        genomes = np.asarray(genomes, dtype=float)
        policy = experiment.policy(genomes)
        traj = self.rollout(policy, genomes.shape[0], experiment.steps)
        if INTERRUPT.is_set():  # the rollout stopped early: its result is not a generation
            raise KeyboardInterrupt
        return experiment.fitness(traj), traj

    def close(self) -> None:
        pass


def record(traj: Trajectory, k: int, cr: Creature, qpos, qvel, sens, tilt) -> None:
    """Store sample k of the state in traj, and the torso's up_row in tilt (N, 3)."""
    kernels.record(k, qpos, qvel, sens, cr.qpos_joint, cr.ground_adr, tilt, traj.pos, traj.vel, traj.up, traj.angles, traj.contacts)


def run_loop(phys, cr: Creature, policy, n: int, steps: int, max_delta: np.ndarray, stop=None) -> Trajectory:
    """The closed loop: observe, choose, act, step; every array is (n, ...).

    phys has live arrays qpos, qvel, ctrl, sensordata (n rows), step(ids) which
    advances the simulations ids (None: all) by one control step, and
    unstable() -> (n,) bool, True for a simulation that must stop (an array the
    adapter may reuse: read it before the next step). A set `stop` event
    (threading.Event) ends the loop early, for a clean interrupt. The per-step
    arithmetic runs in compiled kernels (locustjump.kernels), which match the
    numpy definitions in controllers and creature bit for bit.
    """
    if max_delta.shape != (ctl.N_JOINTS,):  # the kernels do not check bounds
        raise ValueError(f"max_delta: expected {ctl.N_JOINTS} values, got shape {max_delta.shape}")
    traj = Trajectory.empty(n, steps, CONTROL_DT)
    qpos, qvel, ctrl, sens = phys.qpos, phys.qvel, phys.ctrl, phys.sensordata
    tilt = np.empty((n, 3))
    hidden = np.empty((n, policy.nets[0].w1.shape[2]))  # every lower net has the same layout
    out = np.empty((n, ctl.N_JOINTS))
    record(traj, 0, cr, qpos, qvel, sens, tilt)
    cmd = np.zeros((n, ctl.N_JOINTS))  # zero is the crouch: every joint starts at 0
    choice = np.zeros(n, dtype=np.int8)
    net = None
    obs = np.empty((n, N_OBS))
    alive = np.ones(n, dtype=bool)
    ids = None
    for k in range(steps):
        if INTERRUPT.is_set() or (stop is not None and stop.is_set()):
            break
        kernels.observe(traj.angles[:, k], qpos, sens, cr.touch_adr, tilt, cr.body_length, obs)
        new = policy.choose(k, obs, choice)
        if net is None or (new is not choice and not np.array_equal(new, choice)):
            net = ctl.active_net(policy, new)
        choice = new
        traj.choice[:, k] = choice
        net.output_tanh(obs, hidden, out)
        kernels.act(out, max_delta, cr.joint_low, cr.joint_high, cmd, ctrl, cr.ctrl_joint)
        failed = phys.step(ids)
        bad = (failed | phys.unstable()) & alive
        if bad.any():
            alive &= ~bad
            traj.failed |= bad
            ids = np.flatnonzero(alive)
        record(traj, k + 1, cr, qpos, qvel, sens, tilt)
    return traj


def make(cfg, creature: Creature) -> Backend:
    """The backend the config names (eval.backend)."""
    kind = cfg.eval.backend
    if kind == "batch":
        from locustjump.backends.batch import BatchBackend

        return BatchBackend(creature, cfg.controller.max_delta_deg, nthread=cfg.eval.nthread)
    if kind == "reference":
        from locustjump.backends.reference import ReferenceBackend

        return ReferenceBackend(creature, cfg.controller.max_delta_deg)
    if kind == "ray":
        from locustjump.backends.ray_backend import RayBackend

        return RayBackend(creature, cfg, address=cfg.eval.ray_address)
    raise ValueError(f"eval.backend '{kind}' is not available (known: batch, reference)")
