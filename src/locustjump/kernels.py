"""Compiled per-step kernels of the control loop (numba), the GIL released.

Each kernel does, for every simulation at once, what a handful of numpy calls
would do, in the same floating-point operations and the same order (no fused
multiply-adds), so results are bit-identical to the numpy definitions the
shipped genomes were evolved with (tests/reference.py: observe, up_row,
to_delta, advance_command, and the ANN's broadcast sums; tested). The one exception
is tanh: numpy's vectorised tanh rounds differently from the C library's, so
callers run np.tanh between kernels rather than tanh inside them.

Why: at 120 Hz a control step of 25 simulations costs about 2.3 ms of physics,
and the ~100 small numpy calls around it cost about 0.3 ms of interpreter time,
held under the GIL. The kernels and two np.tanh calls cost about 40 us.
"""

from __future__ import annotations

import numba
import numpy as np


def _jit(fn):
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError:  # no writable cache location (a read-only install): compile per process
        return numba.njit(nogil=True)(fn)


@_jit
def observe(angles, qpos, sens, touch_adr, tilt, body_len, obs):
    """obs (N, 12) <- joint angles, 1/(H/body_len + 1), tilt, foot contacts, bias."""
    n, n_joints = angles.shape
    for s in range(n):
        for j in range(n_joints):
            obs[s, j] = angles[s, j]
        h = qpos[s, 2]
        if h < 0.0:  # np.maximum(h, 0.0); NaN stays NaN
            h = 0.0
        obs[s, n_joints] = 1.0 / (h / body_len + 1.0)
        for j in range(3):
            obs[s, n_joints + 1 + j] = tilt[s, j]
        for f in range(touch_adr.shape[0]):
            force = sens[s, touch_adr[f, 0]] + sens[s, touch_adr[f, 1]]
            obs[s, n_joints + 4 + f] = 1.0 if force > 0.0 else 0.0
        obs[s, obs.shape[1] - 1] = 1.0


@_jit
def observe_steering(qpos, hind_qpos, command, obs):
    """The steerable locust's extra inputs, just before the bias: obs[:, -4:-1] <-
    each hind joint's (left - right) / 2, and the turn command."""
    n_hind = hind_qpos.shape[0]
    base = obs.shape[1] - 2 - n_hind
    for s in range(qpos.shape[0]):
        for j in range(n_hind):
            obs[s, base + j] = (qpos[s, hind_qpos[j, 0]] - qpos[s, hind_qpos[j, 1]]) * 0.5
        obs[s, base + n_hind] = command[s]


@_jit
def hidden_preact(x, w1, inv_t, out):
    """out (N, H) <- 0.5 * ((sum_i x_i w1_ih) * inv_t): the argument of the hidden
    layer's tanh, the sum taken input by input, as numpy's sum over axis 1 of
    x[:, :, None] * w1 takes it."""
    n, n_in, n_hidden = w1.shape
    for s in range(n):
        for h in range(n_hidden):
            acc = 0.0
            for i in range(n_in):
                acc += x[s, i] * w1[s, i, h]
            out[s, h] = 0.5 * (acc * inv_t[s, 0])


@_jit
def output_preact(t_hidden, w2, b2, inv_t, out):
    """out (N, O) <- 0.5 * ((sum_h y_h w2_ho + b2_o) * inv_t) with the hidden
    sigmoid y = 0.5 * (1 + tanh) finished here."""
    n, n_hidden, n_out = w2.shape
    for s in range(n):
        for o in range(n_out):
            acc = 0.0
            for h in range(n_hidden):
                acc += (0.5 * (1.0 + t_hidden[s, h])) * w2[s, h, o]
            out[s, o] = 0.5 * ((acc + b2[s, o]) * inv_t[s, 0])


@_jit
def act(t_out, max_delta, low, high, cmd, ctrl, ctrl_joint):
    """Finish the output sigmoid, map it to an angle change, accumulate and hold
    the command in range, and write it to the channel's two actuators (both sides
    of a pair, or one side's twice: creature.Drive)."""
    n, n_joints = cmd.shape
    for s in range(n):
        for j in range(n_joints):
            y = 0.5 * (1.0 + t_out[s, j])
            c = cmd[s, j] + (y * 2.0 - 1.0) * max_delta[j]
            if c < low[j]:
                c = low[j]
            if c > high[j]:
                c = high[j]
            cmd[s, j] = c
            for side in range(ctrl_joint.shape[1]):
                ctrl[s, ctrl_joint[j, side]] = c


@_jit
def record(k, qpos, qvel, sens, qpos_joint, ground_adr, com_adr, tilt, pos, vel, com_vel, up, yaw, angles, contacts):
    """tilt <- up_row of the torso; sample k of the trajectory <- the state."""
    n = qpos.shape[0]
    for s in range(n):
        w, x, y, z = qpos[s, 3], qpos[s, 4], qpos[s, 5], qpos[s, 6]
        tilt[s, 0] = 2 * (x * z - w * y)
        tilt[s, 1] = 2 * (y * z + w * x)
        tilt[s, 2] = 1 - 2 * (x * x + y * y)
        yaw[s, k] = np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))
        for d in range(3):
            pos[s, k, d] = qpos[s, d]
            vel[s, k, d] = qvel[s, d]
            com_vel[s, k, d] = sens[s, com_adr + d]
        up[s, k] = tilt[s, 2]
        for j in range(qpos_joint.shape[0]):
            angles[s, k, j] = (qpos[s, qpos_joint[j, 0]] + qpos[s, qpos_joint[j, 1]]) * 0.5
        contacts[s, k] = np.int32(sens[s, ground_adr])


@_jit
def unstable(warning, watched, qpos, out):
    """out (N,) <- a watched warning was raised, or qpos is not finite."""
    for s in range(qpos.shape[0]):
        bad = False
        for w in watched:
            if warning[s, w, 1] > 0:
                bad = True
        for i in range(qpos.shape[1]):
            if not np.isfinite(qpos[s, i]):
                bad = True
        out[s] = bad
    return out
