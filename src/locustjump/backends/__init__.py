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
from locustjump.creature import CONTROL_DT, Creature, observe, up_row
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
    """Store sample k of the state arrays; tilt is up_row of the torso (N, 3)."""
    traj.pos[:, k] = qpos[:, 0:3]
    traj.vel[:, k] = qvel[:, 0:3]
    traj.up[:, k] = tilt[:, 2]
    np.add(qpos[:, cr.qpos_joint[:, 0]], qpos[:, cr.qpos_joint[:, 1]], out=traj.angles[:, k])
    traj.angles[:, k] *= 0.5  # mean of left and right
    traj.contacts[:, k] = sens[:, cr.ground_adr]


def run_loop(phys, cr: Creature, policy, n: int, steps: int, max_delta: np.ndarray, stop=None) -> Trajectory:
    """The closed loop: observe, choose, act, step; every array is (n, ...).

    phys has live arrays qpos, qvel, ctrl, sensordata (n rows), step(ids) which
    advances the simulations ids (None: all) by one control step, and
    unstable() -> (n,) bool, True for a simulation that must stop. A set `stop`
    event (threading.Event) ends the loop early, for a clean interrupt.
    """
    traj = Trajectory.empty(n, steps, CONTROL_DT)
    qpos, qvel, ctrl, sens = phys.qpos, phys.qvel, phys.ctrl, phys.sensordata
    tilt = up_row(qpos[:, 3:7])
    record(traj, 0, cr, qpos, qvel, sens, tilt)
    cmd = np.zeros((n, ctl.N_JOINTS))  # zero is the crouch: every joint starts at 0
    choice = np.zeros(n, dtype=np.int8)
    net = None
    obs = np.empty((n, 12))
    alive = np.ones(n, dtype=bool)
    ids = None
    left, right = cr.ctrl_joint[:, 0], cr.ctrl_joint[:, 1]
    for k in range(steps):
        if INTERRUPT.is_set() or (stop is not None and stop.is_set()):
            break
        touch = sens[:, cr.touch_adr].sum(axis=2)
        observe(traj.angles[:, k], qpos[:, 2], None, touch, cr.body_length, out=obs, tilt=tilt)
        new = policy.choose(k, obs, choice)
        if net is None or not np.array_equal(new, choice):
            net = ctl.active_net(policy, new)
        choice = new
        traj.choice[:, k] = choice
        ctl.advance_command(cmd, ctl.to_delta(net(obs), max_delta), cr.joint_low, cr.joint_high)
        ctrl[:, left] = cmd
        ctrl[:, right] = cmd
        failed = phys.step(ids)
        bad = (failed | phys.unstable()) & alive
        if bad.any():
            alive &= ~bad
            traj.failed |= bad
            ids = np.flatnonzero(alive)
        up_row(qpos[:, 3:7], out=tilt)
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
