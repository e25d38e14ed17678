"""The creature: the MJCF asset, built from the physics config, and its index maps.

The MJCF file beside this module is the single source of truth for sizes,
masses, joint ranges and actuator gains. Everything else reads them from the
compiled model. build() compiles it from the physics config.

The observation (12 inputs: 5 joint angles, 1/(H+1), the torso's tilt ip1..3,
front and hind foot contact, bias) is computed by locustjump.kernels. The steerable
locust (controller.steering = "split") drives each hind joint per side, and reads 3
more inputs before the bias: each hind joint's left-right half-difference, and a
turn command (docs/model.md).
"""

from __future__ import annotations

import dataclasses
import os
from importlib import resources

import mujoco
import numpy as np

from locustjump.config import (
    INTEGRATORS,
    MODEL_CONDIM,
    MODEL_INTEGRATOR,
    MODEL_TIMECONST,
    STEERING,
    PhysicsConfig,
    substeps_for,
)

MODEL_FILE = "locust.xml"
# The five driven joints, in the paper's order; each drives a left/right pair.
JOINTS = ("theta1", "theta2", "theta3", "phi1", "phi2")
HIND_JOINTS = ("phi1", "phi2")
SIDES = ("left", "right")
TORSO = "torso"
TORSO_GEOMS = ("head", "thorax", "abdomen")
FOOT_GEOMS = tuple(f"{leg}_foot_{side}" for leg in ("front", "hind") for side in SIDES)
TOUCH_SENSORS = (("touch_front_left", "touch_front_right"), ("touch_hind_left", "touch_hind_right"))
GROUND_SENSOR = "ground_contacts"
COM_SENSOR = "com_velocity"
N_OBS = 12
N_OBS_SPLIT = N_OBS + len(HIND_JOINTS) + 1  # and the hind joints' asymmetry, and the turn command


class ModelError(ValueError):
    """A model file is missing, does not compile, or lacks a part the locust names."""


def model_path() -> str:
    return str(resources.files(__package__).joinpath(MODEL_FILE))


def load_model(
    timestep: float,
    xml_path: str | None = None,
    integrator: str = PhysicsConfig.integrator,
    foot_condim: int = PhysicsConfig.foot_condim,
    contact_timeconst: float = PhysicsConfig.contact_timeconst,
) -> mujoco.MjModel:
    """Compile the locust; the timestep and integrator (and the feet's condim, unless
    MODEL_CONDIM, and the contacts' time constant, unless MODEL_TIMECONST) come from
    the config, not the file."""
    substeps_for(timestep)
    path = xml_path or model_path()
    try:
        spec = mujoco.MjSpec.from_file(path)
        has_torso = TORSO in [b.name for b in spec.bodies]  # if not, from_model names what is missing
        if has_torso and COM_SENSOR not in [s.name for s in spec.sensors]:
            # The whole creature's centre-of-mass velocity: in flight only gravity changes
            # it, so it gives the launch velocity however the legs still swing. Added
            # here, so that model files written before it existed still load.
            spec.add_sensor(
                name=COM_SENSOR,
                type=mujoco.mjtSensor.mjSENS_SUBTREELINVEL,
                objtype=mujoco.mjtObj.mjOBJ_BODY,
                objname=TORSO,
            )
        if foot_condim != MODEL_CONDIM:
            geoms = {g.name: g for g in spec.geoms}
            missing = [name for name in FOOT_GEOMS if name not in geoms]
            if missing:
                raise ModelError(f"physics.foot_condim: no foot geom named {', '.join(missing)}")
            for name in FOOT_GEOMS:
                geoms[name].condim = foot_condim
        if contact_timeconst != MODEL_TIMECONST:
            for geom in spec.geoms:  # both sides of a contact, so that mixing them keeps it
                geom.solref = [contact_timeconst, geom.solref[1]]
        model = spec.compile()
    except ValueError as err:
        raise ModelError(f"{path}: {err}") from None
    model.opt.timestep = timestep
    if integrator != MODEL_INTEGRATOR:
        if integrator not in INTEGRATORS:
            raise ModelError(f"unknown integrator '{integrator}' (known: {', '.join(INTEGRATORS)})")
        model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
    return model


def build(physics: PhysicsConfig) -> Creature:
    """The creature the physics config describes: the packaged locust, or
    physics.model_file. Any failure is a one-line ModelError naming the file."""
    path = physics.model_file
    if path and not os.path.isfile(path):
        raise ModelError(f"physics.model_file: {path}: file not found")
    if path and not path.lower().endswith(".xml"):
        # MuJoCo picks a decoder by extension: without .xml it prints a warning and
        # leaves MUJOCO_LOG.TXT in the working folder before it fails.
        raise ModelError(f"physics.model_file: {path}: not an MJCF file (the name must end in .xml)")
    try:
        model = load_model(
            physics.timestep, path or None, physics.integrator, physics.foot_condim, physics.contact_timeconst
        )
        return Creature.from_model(model)
    except (ValueError, KeyError) as err:
        msg = str(err).strip().replace("\n", " ")
        if isinstance(err, KeyError):  # compiled, but not a locust: a named part is missing
            msg = f"lacks a part the locust model names: {msg}"
        if path and not msg.startswith(path):
            msg = f"{path}: {msg}"
        raise ModelError(msg) from None


@dataclasses.dataclass(frozen=True)
class Drive:
    """What the lower ANN's outputs drive: channel c commands the actuators ctrl[c]
    (a left/right pair, or one actuator named twice) within [low[c], high[c]], at
    most max_delta[joint[c]] per control step, where joint[c] indexes JOINTS."""

    names: tuple[str, ...]
    ctrl: np.ndarray  # (C, 2) actuator indices
    low: np.ndarray  # (C,) rad
    high: np.ndarray
    joint: np.ndarray  # (C,) index into JOINTS

    def __len__(self) -> int:
        return len(self.names)


def drive_channels(steering: str) -> list[tuple[str, str, tuple[str, str]]]:
    """(channel name, joint, (left actuator side, right actuator side)) of a drive:
    the paper's five mirrored pairs, or the front pairs and each hind joint per side."""
    if steering not in STEERING:
        raise ValueError(f"controller.steering must be one of {', '.join(STEERING)}, got '{steering}'")
    out = []
    for j in JOINTS:
        if steering == "split" and j in HIND_JOINTS:
            out += [(f"{j}_{side}", j, (side, side)) for side in SIDES]
        else:
            out.append((j, j, SIDES))
    return out


def n_channels(steering: str) -> int:
    return len(drive_channels(steering))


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
    com_adr: int  # first of the 3 sensordata values of the centre-of-mass velocity
    body_length: float

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> Creature:
        qpos = np.array([[model.jnt_qposadr[model.joint(f"{j}_{s}").id] for s in SIDES] for j in JOINTS])
        ctrl = np.array([[model.actuator(f"{j}_{s}").id for s in SIDES] for j in JOINTS])
        rng = np.array([model.jnt_range[model.joint(f"{j}_left").id] for j in JOINTS])
        for j in JOINTS:  # the pair must mirror, or one command cannot drive both
            if not np.array_equal(model.joint(f"{j}_left").range, model.joint(f"{j}_right").range):
                raise ValueError(f"joint {j}: left and right ranges differ")
        touch = np.array([[model.sensor_adr[model.sensor(n).id] for n in pair] for pair in TOUCH_SENSORS])
        com = model.sensor(COM_SENSOR)
        if com.type[0] != mujoco.mjtSensor.mjSENS_SUBTREELINVEL or com.dim[0] != 3:
            raise ValueError(f"sensor {COM_SENSOR} must be a subtreelinvel of the torso (3 values)")
        return cls(
            model=model,
            substeps=substeps_for(model.opt.timestep),
            qpos_joint=qpos,
            ctrl_joint=ctrl,
            joint_low=rng[:, 0].copy(),
            joint_high=rng[:, 1].copy(),
            touch_adr=touch,
            ground_adr=int(model.sensor_adr[model.sensor(GROUND_SENSOR).id]),
            com_adr=int(model.sensor_adr[com.id]),
            body_length=body_length(model),
        )

    @property
    def hind_qpos(self) -> np.ndarray:
        """(2, 2) qpos addresses of the hind joints (phi1, phi2), [joint, side]."""
        return self.qpos_joint[[JOINTS.index(j) for j in HIND_JOINTS]]

    def drive(self, steering: str = "none") -> Drive:
        chans = drive_channels(steering)
        ctrl = np.array([[self.model.actuator(f"{j}_{side}").id for side in sides] for _, j, sides in chans])
        joint = np.array([JOINTS.index(j) for _, j, _ in chans])
        return Drive(tuple(c for c, _, _ in chans), ctrl, self.joint_low[joint], self.joint_high[joint], joint)

    def drive_of(self, n_outputs: int) -> Drive:
        """The drive whose channels a policy's n_outputs angle limits cover."""
        for steering in STEERING:
            if n_channels(steering) == n_outputs:
                return self.drive(steering)
        known = ", ".join(f"{n_channels(s)} ({s})" for s in STEERING)
        raise ValueError(f"max_delta: expected one value per drive channel, {known}; got {n_outputs}")


def check_fits(cr: Creature, randomize) -> None:
    """ModelError if the config's worlds start a joint past the model's range: the
    raised femur (randomize.start_femur_deg) against phi1's lower limit."""
    low = -np.rad2deg(cr.joint_low[JOINTS.index("phi1")])
    if randomize.start_femur_deg > low + 1e-9:
        raise ModelError(
            f"randomize.start_femur_deg = {randomize.start_femur_deg:g} is past phi1's lower limit in the model "
            f"({low:g} degrees)"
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


# ----- randomised worlds: model fields per simulation (locustjump.worlds) -----------------


def world_fields(cr: Creature, worlds) -> dict[str, np.ndarray]:
    """{model field: (K, ...) values} of K worlds, from the nominal model: every geom's
    sliding friction scaled; the torso's mass and inertia scaled by 1 + payload (a
    payload spread like the torso); the servos' gain and force limit scaled by the
    strength and their damping by its square root (the damping ratio holds); gravity
    tilted by the slope about y, so that +x runs downhill for a positive slope."""
    m = cr.model
    k = len(worlds)
    out = {}
    f = np.repeat(m.geom_friction[None], k, axis=0)
    f[:, :, 0] *= worlds.friction[:, None]
    out["geom_friction"] = f
    torso = m.body(TORSO).id
    mass = np.repeat(m.body_mass[None], k, axis=0)
    inertia = np.repeat(m.body_inertia[None], k, axis=0)
    mass[:, torso] *= 1.0 + worlds.payload
    inertia[:, torso] *= (1.0 + worlds.payload)[:, None]
    out["body_mass"], out["body_inertia"] = mass, inertia
    s = worlds.strength[:, None]
    gain = np.repeat(m.actuator_gainprm[None], k, axis=0)
    bias = np.repeat(m.actuator_biasprm[None], k, axis=0)
    gain[:, :, 0] *= s
    bias[:, :, 1] *= s
    bias[:, :, 2] *= np.sqrt(s)
    out["actuator_gainprm"], out["actuator_biasprm"] = gain, bias
    out["actuator_forcerange"] = np.repeat(m.actuator_forcerange[None], k, axis=0) * s[:, :, None]
    g = float(np.linalg.norm(m.opt.gravity))
    out["opt.gravity"] = np.stack([g * np.sin(worlds.slope), np.zeros(k), -g * np.cos(worlds.slope)], axis=1)
    return out


def set_model_fields(model: mujoco.MjModel, fields: dict, i: int) -> None:
    """Write world i of world_fields() into a model (a copy: the reference backend's)."""
    for name, values in fields.items():
        if name.startswith("opt."):
            setattr(model.opt, name[4:], values[i])
        else:
            getattr(model, name)[:] = values[i]
