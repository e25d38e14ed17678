"""The closed control loop: observe, choose, act, step, record; every array is (n, ...).

This is the function every reader should see first: one definition, run by every
backend over a small physics adapter, so that backends differ only in how they
step MuJoCo. The per-step arithmetic runs in compiled kernels (locustjump.kernels).
"""

from __future__ import annotations

import threading

import numpy as np

from locustjump import controllers as ctl
from locustjump import kernels, tasks
from locustjump.config import CONTROL_DT
from locustjump.creature import JOINTS, N_OBS, Creature
from locustjump.metrics import Trajectory

PHI1 = JOINTS.index("phi1")  # the hind femur joint a landing leaves raised

# Set by the CLI's SIGINT handler: every running control loop stops at its next
# step, and the caller then raises KeyboardInterrupt in its own thread. So Ctrl-C
# never lands in the middle of MuJoCo or of a worker thread.
INTERRUPT = threading.Event()


def record(traj: Trajectory, k: int, cr: Creature, qpos, qvel, sens, tilt) -> None:
    """Store sample k of the state in traj, and the torso's up_row in tilt (N, 3)."""
    kernels.record(
        k,
        qpos,
        qvel,
        sens,
        cr.qpos_joint,
        cr.ground_adr,
        cr.com_adr,
        tilt,
        traj.pos,
        traj.vel,
        traj.com_vel,
        traj.up,
        traj.yaw,
        traj.angles,
        traj.contacts,
    )


def check_start(start, n: int):
    """start as a float array of n per-simulation offsets (or None)."""
    if start is None:
        return None
    start = np.asarray(start, dtype=float)
    if start.shape != (n,):
        raise ValueError(f"start: expected {n} offsets, got shape {start.shape}")
    return start


def start_state(start, worlds, idx):
    """(hind-joint offsets, torso pitches, hind femur angles) of the simulations idx,
    from the fixed worlds' offsets (start) and the randomised worlds (worlds); None
    where none."""
    offsets = None if start is None else np.asarray(start, dtype=float)[idx]
    if worlds is None:
        return offsets, None, None
    drawn = worlds.start_posture[idx]
    return (drawn if offsets is None else offsets + drawn), worlds.start_pitch[idx], worlds.start_femur[idx]


def pitch_quaternions(quat: np.ndarray, pitch: np.ndarray) -> np.ndarray:
    """(n, 4) w-x-y-z orientations rotated by pitch (n,) rad about the world y axis
    (positive: nose down, as the locust faces +x)."""
    c, s = np.cos(pitch / 2), np.sin(pitch / 2)
    w, x, y, z = quat.T
    # (c, 0, s, 0) * (w, x, y, z)
    return np.stack([c * w - s * y, c * x + s * z, c * y + s * w, c * z - s * x], axis=1)


def move_start(qpos: np.ndarray, cr: Creature, start, pitch, femur=None) -> bool:
    """Move the reset states qpos (n, nq) into their worlds: hind joints by start (n,)
    rad, hind femurs (phi1) by femur (n,) rad more, torso pitched by pitch (n,) rad;
    True if anything moved."""
    moved = False
    if start is not None and start.any():
        hind = cr.hind_qpos.ravel()
        qpos[:, hind] += start[:, None]
        moved = True
    if femur is not None and femur.any():
        qpos[:, cr.qpos_joint[PHI1]] += femur[:, None]
        moved = True
    if pitch is not None and pitch.any():
        qpos[:, 3:7] = pitch_quaternions(qpos[:, 3:7], pitch)
        # lifted by what the torso's lower end sank, so that no part starts buried in
        # the floor: the locust drops the rest onto its feet in the first steps
        qpos[:, 2] += 0.5 * cr.body_length * np.abs(np.sin(pitch))
        moved = True
    return moved


def run_loop(
    phys, cr: Creature, policy, n: int, steps: int, stop=None, start=None, pitch=None, start_targets=None, femur=None
) -> Trajectory:
    """Drive n simulations for `steps` control steps with `policy`; their trajectory.

    phys has live arrays qpos, qvel, ctrl, sensordata (n rows), forward(), step(ids) which
    advances the simulations ids (None: all) by one control step and returns a
    (n,) bool array of those that failed, and unstable() -> (n,) bool, True for
    a simulation that must stop (arrays the adapter may reuse: read them before
    the next step). A failed or unstable simulation is no longer stepped, and is
    marked in traj.failed. The policy carries its output scaling, max_delta. A
    set `stop` event (threading.Event), or INTERRUPT, ends the loop early. start
    (n,), if given, moves each simulation's hind joints (phi1, phi2, both sides)
    that far from the reset state (rad) before the first sample: its world.
    start_targets (len(JOINTS),), if given, are the servo targets (rad, per joint)
    the first control step starts from, as a composed gait carries them over from
    the skill before; by default the crouch's, all 0. femur (n,), if given, raises
    each simulation's hind femurs (phi1) that far (rad) and starts their servo
    targets there with them (a landed posture, not a servo snapping back).
    """
    max_delta = np.asarray(policy.max_delta, dtype=float)
    if max_delta.ndim != 1:
        raise ValueError(f"max_delta: expected one value per drive channel, got shape {max_delta.shape}")
    drive = cr.drive_of(max_delta.size)  # the kernels do not check bounds: this does
    n_obs = policy.nets[0].w1.shape[1]
    steering = n_obs != N_OBS
    if n_obs != ctl.n_inputs("split" if len(drive) != ctl.N_JOINTS else "none"):
        raise ValueError(f"a {n_obs}-input ANN does not drive the {len(drive)}-channel locust")
    no_command = np.zeros(n)

    def turn_command() -> np.ndarray:  # the policy's, which a goal-seeking one may change as it chooses
        c = no_command if policy.command is None else np.asarray(policy.command, dtype=float)
        if c.shape != (n,):
            raise ValueError(f"command: expected {n} values, got shape {c.shape}")
        return c

    command = turn_command()
    targets = policy.targets  # a goal-directed policy's, one per simulation
    if targets is not None and len(targets) != n:
        raise ValueError(f"targets: expected {n}, got {len(targets)}")
    hind_qpos = cr.hind_qpos
    traj = Trajectory.empty(n, steps, CONTROL_DT, sensor_lag=cr.model.opt.timestep)
    qpos, qvel, ctrl, sens = phys.qpos, phys.qvel, phys.ctrl, phys.sensordata
    femur = check_start(femur, n)
    if move_start(qpos, cr, check_start(start, n), check_start(pitch, n), femur):
        phys.forward()  # contacts and sensors of the moved posture, for the first sample
    tilt = np.empty((n, 3))
    hidden = np.empty((n, policy.nets[0].w1.shape[2]))  # every lower net has the same layout
    out = np.empty((n, len(drive)))
    record(traj, 0, cr, qpos, qvel, sens, tilt)
    cmd = np.zeros((n, len(drive)))  # zero is the crouch: every joint starts at 0
    if start_targets is not None:
        start_targets = np.asarray(start_targets, dtype=float)
        if start_targets.shape != (len(JOINTS),):
            raise ValueError(f"start_targets: expected one angle per joint ({len(JOINTS)}), got {start_targets.shape}")
        cmd[:] = start_targets[drive.joint]
    if femur is not None:
        cmd[:, drive.joint == PHI1] += femur[:, None]
    choice = np.zeros(n, dtype=np.int8)
    net = None
    obs = np.empty((n, n_obs))
    mirrored_obs, mirrored_out = np.empty_like(obs), np.empty_like(out)
    alive = np.ones(n, dtype=bool)
    ids = None
    for k in range(steps):
        if INTERRUPT.is_set() or (stop is not None and stop.is_set()):
            break
        kernels.observe(traj.angles[:, k], qpos, sens, cr.touch_adr, tilt, cr.body_length, obs)
        if steering:
            kernels.observe_steering(qpos, hind_qpos, command, obs)
        if targets is not None:
            sense_targets(policy, traj, k, cr.body_length)
        new = policy.choose(k, obs, choice)
        if net is None or (new is not choice and not np.array_equal(new, choice)):
            net = ctl.active_net(policy, new)
        choice = new
        traj.choice[:, k] = choice
        if steering:  # the lower ANN reads the command just chosen
            command = turn_command()
            kernels.observe_steering(qpos, hind_qpos, command, obs)
            traj.command[:, k] = command
            flip = np.flatnonzero(command < 0.0) if policy.mirror == "flip" else ()
            if len(flip):  # a negative command: the mirror image of the positive one
                obs[np.ix_(flip, ctl.MIRROR_OBS)] *= -1.0
        net.output_tanh(obs, hidden, out)
        if steering and len(flip):
            out[flip] = out[np.ix_(flip, ctl.MIRROR_OUT)]
        elif steering and policy.mirror == "average":  # the mean of the action and its mirror image's
            mirrored_obs[:] = obs
            mirrored_obs[:, ctl.MIRROR_OBS] *= -1.0
            net.output_tanh(mirrored_obs, hidden, mirrored_out)
            out += mirrored_out[:, ctl.MIRROR_OUT]
            out *= 0.5
        kernels.act(out, max_delta, drive.low, drive.high, cmd, ctrl, drive.ctrl)
        failed = phys.step(ids)
        bad = (failed | phys.unstable()) & alive
        if bad.any():
            alive &= ~bad
            traj.failed |= bad
            ids = np.flatnonzero(alive)
        record(traj, k + 1, cr, qpos, qvel, sens, tilt)
    if targets is not None:
        traj.target[:, traj.steps] = targets.at(traj.steps * traj.dt)
    return traj


def sense_targets(policy, traj: Trajectory, k: int, body_length: float) -> None:
    """Record where the policy's targets are at sample k, and set what its upper ANN
    senses of them then (tasks.target_inputs) from the recorded torso pose."""
    xy = policy.targets.at(k * traj.dt)
    traj.target[:, k] = xy
    bearing, distance = tasks.bearing_distance(traj.pos[:, k, :2], traj.yaw[:, k], xy)
    policy.sensed = tasks.target_inputs(bearing, distance, body_length)
