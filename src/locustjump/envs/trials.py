"""Trials stepped from outside: the control loop of locustjump.rollout, one control
step per call, with the action in place of the ANN's output. No Gymnasium here.

Every row is a trial at its own step, so a vector environment can reset some rows
while the others go on. Each call does for its rows exactly what run_loop does for
a step (observe, act, step the physics, record), through the same kernels, so an
agent that outputs the ANN's tanh values gets the ANN's trajectory, bit for bit.

The reward: a stage's fitness is a function of the whole trajectory, not a sum
over steps. So each step earns the change in what the trial has earned so far,
the fitness of the trajectory held still from the current sample on
(Trajectory.held). The rewards of a whole episode add up to its fitness, less
what was earned when the agent took over (0 for take-off and continuous jumping;
for landing, what the frozen take-off earned).
"""

from __future__ import annotations

import numpy as np

from locustjump import controllers as ctl
from locustjump import experiments, kernels
from locustjump.config import CONTROL_DT, Config
from locustjump.creature import N_OBS, Creature
from locustjump.metrics import STATE, Trajectory

N_SENSORS = N_OBS - 1  # what the ANN reads, less its constant bias input


class Trials:
    """n trials of one stage on a physics adapter (backends: SinglePhysics,
    BatchPhysics) whose reset, forward and step take simulation ids.

    takeoff_genome drives the first cfg.takeoff.steps steps of each landing trial
    inside reset, as the landing stage's frozen take-off does."""

    def __init__(self, cfg: Config, stage: str, creature: Creature, phys, takeoff_genome=None):
        self.stage = stage
        self.creature = cr = creature
        self.phys = phys
        self.steps = experiments.trial_steps(cfg, stage)
        self.fitness = experiments.fitness_fn(cfg, stage)
        self.settled = experiments.settled_fn(cfg, stage)
        self.max_delta = np.deg2rad(np.asarray(cfg.controller.max_delta_deg, dtype=float))
        self.first_step = 0
        self.takeoff_net = None
        if stage == "landing":
            if takeoff_genome is None:
                raise ValueError("the landing trials need a take-off genome")
            self.first_step = cfg.takeoff.steps
            self.takeoff_net = ctl.MLP.from_genomes(takeoff_genome, experiments.layout(cfg, "takeoff"))
        n = phys.qpos.shape[0]
        self.n = n
        self.traj = Trajectory.empty(n, self.steps, CONTROL_DT, sensor_lag=cr.model.opt.timestep)
        self._sample = Trajectory.empty(n, 0, CONTROL_DT)  # one sample of every row, scratch
        self.k = np.zeros(n, dtype=np.intp)  # each row's current sample
        self.cmd = np.zeros((n, ctl.N_JOINTS))
        self.tilt = np.zeros((n, 3))
        self.earned = np.zeros(n)
        self._hind = cr.hind_qpos.ravel()

    # ----- the steps of run_loop, for some rows --------------------------------------------

    def _record(self, rows: np.ndarray) -> None:
        cr, p, s = self.creature, self.phys, self._sample
        kernels.record(
            0,
            p.qpos,
            p.qvel,
            p.sensordata,
            cr.qpos_joint,
            cr.ground_adr,
            cr.com_adr,
            self.tilt,
            s.pos,
            s.vel,
            s.com_vel,
            s.up,
            s.yaw,
            s.angles,
            s.contacts,
        )
        k = self.k[rows]
        for a in STATE:
            getattr(self.traj, a)[rows, k] = getattr(s, a)[rows, 0]

    def observe(self, rows: np.ndarray) -> np.ndarray:
        """(len(rows), N_SENSORS): what the ANN reads at each row's current sample."""
        cr, p = self.creature, self.phys
        obs = np.empty((len(rows), N_OBS))
        angles = self.traj.angles[rows, self.k[rows]]
        kernels.observe(angles, p.qpos[rows], p.sensordata[rows], cr.touch_adr, self.tilt[rows], cr.body_length, obs)
        return obs[:, :N_SENSORS]

    def _act_and_step(self, rows: np.ndarray, t_out: np.ndarray) -> np.ndarray:
        """Apply t_out (len(rows), 5) in (-1, 1) and step those rows, less any that has
        failed: as in run_loop, a failed simulation is no longer stepped, and its
        samples repeat its last state. (len(rows),) bool: failed, now or before."""
        cr, p = self.creature, self.phys
        alive = ~self.traj.failed[rows]
        live = rows[alive]
        if len(live):
            cmd, ctrl = self.cmd[live], p.ctrl[live]
            t = np.ascontiguousarray(t_out[alive], dtype=float)
            kernels.act(t, self.max_delta, cr.joint_low, cr.joint_high, cmd, ctrl, cr.ctrl_joint)
            self.cmd[live], p.ctrl[live] = cmd, ctrl
            failed = p.step(live)
            self.traj.failed[live] |= (failed | p.unstable())[live]
        self.k[rows] += 1
        self._record(rows)
        return self.traj.failed[rows].copy()

    def _earned(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        held = self.traj.held(self.k[rows], rows)
        settled = np.zeros(len(rows), dtype=bool) if self.settled is None else self.settled(held)
        return self.fitness(held), settled

    # ----- what the environments call ------------------------------------------------------

    def reset(self, rows, start_offsets=None) -> np.ndarray:
        """Start the trials of rows afresh, each row's hind joints moved start_offsets
        (rad) from the crouch; run the frozen take-off of a landing trial. Their
        observations."""
        rows = np.asarray(rows, dtype=np.intp)
        p = self.phys
        p.reset(rows)
        if start_offsets is not None and np.any(start_offsets):
            q = p.qpos[rows]
            q[:, self._hind] += np.asarray(start_offsets, dtype=float)[:, None]
            p.qpos[rows] = q
            p.forward(rows)
        self.k[rows] = 0
        self.cmd[rows] = 0.0
        for a in (*STATE, "choice", "command"):
            getattr(self.traj, a)[rows] = 0
        self.traj.failed[rows] = False
        self._record(rows)
        if self.takeoff_net is not None:
            net = self.takeoff_net.take(np.zeros(len(rows), dtype=np.intp))
            hidden, out = np.empty((len(rows), net.w1.shape[2])), np.empty((len(rows), ctl.N_JOINTS))
            for _ in range(self.first_step):
                obs = np.empty((len(rows), N_OBS))
                obs[:, :N_SENSORS] = self.observe(rows)
                obs[:, N_SENSORS] = 1.0
                net.output_tanh(obs, hidden, out)
                self._act_and_step(rows, out)  # a landing trial whose take-off fails is scored as it lies
            self.traj.choice[rows, self.first_step :] = 1  # the landing ANN's steps, as Sequence records
        self.earned[rows] = self._earned(rows)[0]
        return self.observe(rows)

    def step(self, rows, actions):
        """One control step of rows with actions (len(rows), 5) in [-1, 1] (clipped):
        (observations, rewards, terminated, truncated, failed)."""
        rows = np.asarray(rows, dtype=np.intp)
        actions = np.clip(np.asarray(actions, dtype=float).reshape(len(rows), ctl.N_JOINTS), -1.0, 1.0)
        failed = self._act_and_step(rows, actions)
        fitness, settled = self._earned(rows)  # NaN where failed, as evaluate scores it
        reward = np.where(failed, 0.0, fitness - self.earned[rows])
        self.earned[rows] = fitness
        terminated = failed | settled
        truncated = (self.k[rows] >= self.steps) & ~terminated
        return self.observe(rows), reward, terminated, truncated, failed
