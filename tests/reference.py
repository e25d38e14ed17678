"""Numpy definitions of the control loop's per-step arithmetic, for the tests only.

Production runs the compiled kernels (locustjump.kernels); these are the plain
numpy forms the shipped genomes were evolved with, and the kernels must equal
them bit for bit (test_kernels.py).
"""

import numpy as np

N_OBS = 12


def up_row(quat: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Body axes dotted with the world's up axis: the third row of R(quat), (..., 3).

    ip1 = forward . up (pitch), ip2 = left . up (roll), ip3 = up . up = S_y.
    """
    w, x, y, z = quat[..., 0], quat[..., 1], quat[..., 2], quat[..., 3]
    if out is None:
        out = np.empty(quat.shape[:-1] + (3,))
    out[..., 0] = 2 * (x * z - w * y)
    out[..., 1] = 2 * (y * z + w * x)
    out[..., 2] = 1 - 2 * (x * x + y * y)
    return out


def observe(angles, height, quat, touch, body_len, out=None, tilt=None):
    """The 12 ANN inputs: 5 joint angles, 1/(H+1), ip1..3, touch1, touch2, bias.

    angles (N, 5) radians; height (N,) metres, made dimensionless in body
    lengths; quat (N, 4) torso orientation (or tilt, its up_row, if already
    computed); touch (N, 2) contact forces of the front and hind feet, read as 0/1.
    """
    n = angles.shape[0]
    if out is None:
        out = np.empty((n, N_OBS))
    out[:, 0:5] = angles
    inv_h = out[:, 5]  # 1 / (max(H, 0) / body_len + 1), in place
    np.maximum(height, 0.0, out=inv_h)
    np.divide(inv_h, body_len, out=inv_h)
    np.add(inv_h, 1.0, out=inv_h)
    np.divide(1.0, inv_h, out=inv_h)
    out[:, 6:9] = up_row(quat) if tilt is None else tilt
    out[:, 9:11] = touch > 0
    out[:, 11] = 1.0
    return out


def sigmoid(a: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * a))  # the logistic function, without overflow


def to_delta(y: np.ndarray, max_delta: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Map sigmoid outputs (0, 1) to angle changes in [-max_delta, max_delta]."""
    out = np.multiply(y, 2.0, out=out)
    np.subtract(out, 1.0, out=out)
    return np.multiply(out, max_delta, out=out)


def advance_command(cmd: np.ndarray, delta: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """The commanded angle is the running sum of changes, held inside the joint range."""
    np.add(cmd, delta, out=cmd)
    np.maximum(cmd, low, out=cmd)  # as np.clip, at a fraction of its call overhead
    return np.minimum(cmd, high, out=cmd)
