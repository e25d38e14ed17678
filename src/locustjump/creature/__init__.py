"""The creature: the MJCF asset, its named physical accessors and the observation.

The MJCF file beside this module is the single source of truth for sizes,
masses, joint ranges and actuator gains. Everything else reads them from the
compiled model.
"""

from __future__ import annotations

import dataclasses
from importlib import resources

import mujoco
import numpy as np

CONTROL_DT = 1.0 / 120.0  # the paper's control step
MODEL_FILE = "locust.xml"
# The five driven joints, in the paper's order; each drives a left/right pair.
JOINTS = ("theta1", "theta2", "theta3", "phi1", "phi2")
SIDES = ("left", "right")
TORSO = "torso"
TORSO_GEOMS = ("head", "thorax", "abdomen")
TOUCH_SENSORS = (("touch_front_left", "touch_front_right"), ("touch_hind_left", "touch_hind_right"))
GROUND_SENSOR = "ground_contacts"
N_OBS = 12


def substeps_for(timestep: float, control_dt: float = CONTROL_DT) -> int:
    """Physics steps per control step; raises if timestep does not divide control_dt."""
    if not timestep > 0:
        raise ValueError(f"physics.timestep must be positive, got {timestep}")
    n = round(control_dt / timestep)
    if n < 1 or abs(n * timestep - control_dt) > 1e-12 * max(1.0, control_dt):
        raise ValueError(
            f"physics.timestep={timestep!r} does not divide the control step 1/120 s "
            f"(use 1/(120*k), e.g. {control_dt / max(n, 1)!r})"
        )
    return n


def model_path() -> str:
    return str(resources.files(__package__).joinpath(MODEL_FILE))


def load_model(timestep: float, xml_path: str | None = None) -> mujoco.MjModel:
    """Compile the locust; the timestep comes from the config, not the file."""
    substeps_for(timestep)
    path = xml_path or model_path()
    try:
        model = mujoco.MjModel.from_xml_path(path)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
    model.opt.timestep = timestep
    return model


@dataclasses.dataclass(frozen=True)
class Creature:
    """Index maps into qpos/qvel/ctrl/sensordata, read once from a compiled model."""

    model: mujoco.MjModel
    substeps: int
    qpos_joint: np.ndarray  # (5, 2) qpos addresses, [joint, side]
    ctrl_joint: np.ndarray  # (5, 2) actuator indices
    joint_low: np.ndarray  # (5,) radians, from the model's joint ranges
    joint_high: np.ndarray
    touch_adr: np.ndarray  # (2, 2) sensordata addresses, [front/hind, side]
    ground_adr: int
    body_length: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "Creature":
        qpos = np.array([[model.jnt_qposadr[model.joint(f"{j}_{s}").id] for s in SIDES] for j in JOINTS])
        ctrl = np.array([[model.actuator(f"{j}_{s}").id for s in SIDES] for j in JOINTS])
        rng = np.array([model.jnt_range[model.joint(f"{j}_left").id] for j in JOINTS])
        for j in JOINTS:  # the pair must mirror, or one command cannot drive both
            if not np.array_equal(model.joint(f"{j}_left").range, model.joint(f"{j}_right").range):
                raise ValueError(f"joint {j}: left and right ranges differ")
        touch = np.array([[model.sensor_adr[model.sensor(n).id] for n in pair] for pair in TOUCH_SENSORS])
        return cls(
            model=model,
            substeps=substeps_for(model.opt.timestep),
            qpos_joint=qpos,
            ctrl_joint=ctrl,
            joint_low=rng[:, 0].copy(),
            joint_high=rng[:, 1].copy(),
            touch_adr=touch,
            ground_adr=int(model.sensor_adr[model.sensor(GROUND_SENSOR).id]),
            body_length=body_length(model),
        )


def body_length(model: mujoco.MjModel) -> float:
    """Length of the torso along its x axis, head tip to abdomen tip."""
    ends = []
    for name in TORSO_GEOMS:
        g = model.geom(name)
        pos, size = g.pos, g.size
        if g.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE:
            ends += [pos[0] - size[0], pos[0] + size[0]]
        elif g.type[0] == mujoco.mjtGeom.mjGEOM_CAPSULE:
            half = size[1]
            ends += [pos[0] - half - size[0], pos[0] + half + size[0]]
    return float(max(ends) - min(ends))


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
