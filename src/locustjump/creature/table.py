"""Tables of the creature's parts, sizes and masses, read from the compiled model.

docs/model.md embeds the output of `locustjump model-table`; a test checks
that it is current.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from locustjump.config import CONTROL_DT, ControllerConfig
from locustjump.creature import JOINTS, Creature, load_model

DENSITY = 300.0  # kg/m^3, the paper's; every geom has it (tested)


def geom_volume(gtype: int, size: np.ndarray) -> float:
    """Analytic volume of a sphere, capsule, cylinder, box or ellipsoid geom."""
    r = size[0]
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        return 4.0 / 3.0 * math.pi * r**3
    if gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return math.pi * r**2 * 2 * size[1] + 4.0 / 3.0 * math.pi * r**3
    if gtype == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return math.pi * r**2 * 2 * size[1]
    if gtype == mujoco.mjtGeom.mjGEOM_BOX:
        return 8.0 * size[0] * size[1] * size[2]
    if gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return 4.0 / 3.0 * math.pi * size[0] * size[1] * size[2]
    raise ValueError(f"no volume formula for geom type {gtype}")


def creature_geoms(model: mujoco.MjModel) -> list[int]:
    return [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0]


def markdown(model: mujoco.MjModel | None = None) -> str:
    model = model or load_model(CONTROL_DT / 4)
    cr = Creature.from_model(model)
    shapes = {mujoco.mjtGeom.mjGEOM_SPHERE: "sphere", mujoco.mjtGeom.mjGEOM_CAPSULE: "capsule"}
    rows = [
        "| part (geom) | body | shape | radius (mm) | length (mm) | volume (cm^3) | mass (g) |",
        "|---|---|---|---:|---:|---:|---:|",
    ]
    total_v = 0.0
    for g in creature_geoms(model):
        gt, size = int(model.geom_type[g]), model.geom_size[g]
        v = geom_volume(gt, size)
        total_v += v
        length = 2 * size[1] * 1e3 if gt == mujoco.mjtGeom.mjGEOM_CAPSULE else 0.0
        rows.append(
            f"| {model.geom(g).name} | {model.body(model.geom_bodyid[g]).name} | {shapes.get(gt, gt)} | "
            f"{size[0] * 1e3:.1f} | {length:.1f} | {v * 1e6:.3f} | {DENSITY * v * 1e3:.3f} |"
        )
    mass = float(model.body_subtreemass[model.body("torso").id])
    rows += [
        "",
        f"Total mass: **{mass * 1e3:.2f} g** (density {DENSITY:g} kg/m^3 x {total_v * 1e6:.3f} cm^3 of geoms). "
        f"Body length (head tip to abdomen tip): **{cr.body_length * 1e3:.1f} mm**.",
        "",
        "| joint pair | range (deg) | max change per step (deg) | actuator kp (N m/rad) | force limit (N m) | "
        "armature (kg m^2) |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for j, name in enumerate(JOINTS):
        a = model.actuator(f"{name}_left")
        jid = model.joint(f"{name}_left").id
        lo, hi = np.rad2deg(model.jnt_range[jid])
        rows.append(
            f"| {name} | {lo:.0f} .. {hi:.0f} | {ControllerConfig().max_delta_deg[j]:g} | {a.gainprm[0]:g} | "
            f"{a.forcerange[1]:g} | {model.dof_armature[model.jnt_dofadr[jid]]:g} |"
        )
    return "\n".join(rows)
