"""A take-off replayed from the crouch with the hind femur joint (phi1, both sides)
moved first: how far the same ANN jumps if it starts cocked.

usage: python3 scripts/cocked_femur_probe.py RUN|takeoff|longest-takeoff [--phi1 DEG,DEG,...]
                                            [--set KEY=VALUE ...]

Every landing evolved here (the shipped one included) leaves phi1 at its lower
limit, -20 degrees, where the crouch has it at 0; so in a composed gait each take-off
after the first starts from there, a posture the take-off ANN never trained on. This
replays the take-off stage (each of its turn commands, for a steerable one) from the
reset state with phi1 set to each DEG, at the run's timestep over 1, 2 and 4. Nothing
else moves: at the reset only the front feet touch the floor, so a turned femur
starts clear of it. The servo targets start at that posture too, as a composed gait
carries them over from its landing; --targets-from-crouch starts them at 0, where the
servo snaps the femur back unlimited by the ANN's rate limit (how the 23rd session
measured it). --set changes the replay's config as `locustjump train --set`
does (e.g. physics.contact_timeconst=0.004: the same ANN on a stiffer floor). The
crouch is the model's reset state (the paper's Fig. 3 is not available), not a config
option, so the start is set here around the reference loop.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import mujoco
import numpy as np

from locustjump import config, evaluate, experiments, fidelity
from locustjump import creature as creature_mod
from locustjump.backends.reference import SinglePhysics
from locustjump.metrics import jump_metrics
from locustjump.rollout import run_loop

PHI1 = creature_mod.JOINTS.index("phi1")  # the hind body-femur joint
FACTORS = fidelity.FACTORS


class CockedStart(SinglePhysics):
    """The reference physics of one trial, reset with phi1 at `phi1_rad`; it keeps
    the deepest any contact has gone into the floor (m, positive), at every substep."""

    def __init__(self, creature, phi1_rad: float):
        super().__init__(creature)
        self.qpos_phi1 = creature.qpos_joint[PHI1]
        self.phi1_rad = phi1_rad
        self.deepest = 0.0

    def reset(self, ids=None) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.qpos_phi1] = self.phi1_rad
        mujoco.mj_forward(self.model, self.data)
        self.deepest = 0.0

    def step(self, ids) -> np.ndarray:
        if ids is not None and len(ids) == 0:
            return self._failed
        for _ in range(self.substeps):
            mujoco.mj_step(self.model, self.data)
            d = self.data
            if d.ncon:
                self.deepest = max(self.deepest, -float(d.contact.dist[: d.ncon].min()))
        return self._failed


def cocked_takeoff(
    cfg, genome: np.ndarray, phi1_deg: float, command: float | None = None, targets_from_crouch: bool = False
) -> dict:
    """The take-off stage's trial from the crouch with phi1 at phi1_deg: its first
    jump's distance (BL), speed (m/s) and direction (deg), the torso's turn over the
    trial (deg), min S_y, and the deepest any contact went into the floor (mm). The
    servo targets start where the joints are, as in a composed gait after a landing;
    targets_from_crouch starts them at the crouch's 0 instead, so that the servo
    snaps phi1 back to 0 at once, faster than the ANN's rate limit would let it."""
    exp = experiments.make(cfg, "takeoff", {})
    if command is not None:
        exp = dataclasses.replace(exp, commands=(float(command),))
    cr = creature_mod.build(cfg.physics)
    phys = CockedStart(cr, np.deg2rad(phi1_deg))
    phys.reset()
    start_targets = np.zeros(len(creature_mod.JOINTS))
    if not targets_from_crouch:
        start_targets[PHI1] = np.deg2rad(phi1_deg)
    policy = exp.policy(genome[None], np.zeros(1, dtype=np.intp))
    traj = run_loop(phys, cr, policy, 1, exp.steps, start_targets=start_targets)
    jumps = jump_metrics(traj, cr.body_length, gravity=cr.model.opt.gravity)["jumps"]
    first = jumps[0] if jumps else {}
    return {
        "first_jump_bl": float(first.get("distance_bl", 0.0)),
        "takeoff_speed_mps": float(first.get("takeoff_speed_mps", 0.0)),
        "direction_deg": float(first.get("direction_deg", 0.0)),
        "turn_deg": float(np.degrees(traj.yaw[0, -1])),
        "min_up": float(traj.up[0].min()),
        "start_phi1_deg": float(np.degrees(traj.angles[0, 0, PHI1])),
        "deepest_mm": 1000.0 * phys.deepest,
    }


def load(name: str):
    if name in ("takeoff", "longest-takeoff"):
        cfg, genomes, *_ = evaluate.load_named(name)
    else:
        cfg, genomes = evaluate.load_run(Path(name))
    if "takeoff" not in genomes:
        sys.exit(f"cocked_femur_probe.py: {name}: no take-off genome")
    return cfg, genomes["takeoff"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run")
    ap.add_argument("--phi1", default="0,-5,-10,-20", help="start angles of phi1, degrees")
    ap.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], help="a config override")
    ap.add_argument(
        "--targets-from-crouch",
        action="store_true",
        help="start the servo targets at the crouch's 0, not at the moved posture (the 23rd session's start)",
    )
    args = ap.parse_args()
    try:
        angles = [float(a) for a in args.phi1.split(",")]
    except ValueError:
        sys.exit(f"cocked_femur_probe.py: --phi1 must be degrees separated by commas, got {args.phi1!r}")
    try:
        cfg, genome = load(args.run)
        cfg = config.with_overrides(cfg, args.set)
        cr = creature_mod.build(cfg.physics)
    except ValueError as err:  # a missing run, a bad override, a model that does not build
        sys.exit(f"cocked_femur_probe.py: {err}")
    low, high = np.degrees(cr.joint_low[PHI1]), np.degrees(cr.joint_high[PHI1])
    if any(not low <= a <= high for a in angles):
        sys.exit(f"cocked_femur_probe.py: --phi1 must lie in the joint's range [{low:g}, {high:g}]")
    commands = cfg.stage_commands("takeoff") or (None,)
    print(
        f"{args.run}: first jump (BL) / take-off speed (m/s) / direction, turn (deg) / min S_y / deepest contact (mm)"
    )
    print(f"at dt = {cfg.physics.timestep:.6g} s over {', '.join(map(str, FACTORS))}\n")
    print("| command | phi1 at the start (deg) | " + " | ".join(f"dt/{f}" for f in FACTORS) + " |")
    print("|---|---|" + "---|" * len(FACTORS))
    for u in commands:
        for a in angles:
            cells = []
            for f in FACTORS:
                r = cocked_takeoff(fidelity.at_factor(cfg, f), genome, a, u, args.targets_from_crouch)
                cells.append(
                    f"{r['first_jump_bl']:.2f} / {r['takeoff_speed_mps']:.2f} / "
                    f"{r['direction_deg']:+.1f}, {r['turn_deg']:+.1f} / {r['min_up']:.2f} / {r['deepest_mm']:.1f}"
                )
            print(f"| {'-' if u is None else f'{u:+g}'} | {a:+g} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
