"""How a take-off depends on its start state, at the training timestep and finer.

usage: python3 scripts/start_state_study.py [RUN]   (default: the shipped controllers)

The trial starts from the model's reset state, which does not rest: with the crouch
held, the torso sinks 0.85 mm onto its feet over the first 33 ms (2 contacts at the
reset, 4 at rest), the time an evolved take-off takes to leave the ground. So each row
replays the take-off from another start: the reset state lifted by a few tenths of a
millimetre (the feet then start clear of the floor; a start pitch lifts the torso the
same way, rollout.move_start), pitched as [randomize] pitches it, and settled (the crouch
held for SETTLE_S first, at that timestep). The start state is not a config option, so
the script moves the start itself, around rollout.move_start.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import mujoco
import numpy as np

from locustjump import evaluate, fidelity, robustness, rollout, worlds

LIFTS_MM = (0.0, 0.1, 0.33, 1.3, 3.0)
PITCHES_DEG = (0.25, 0.5, 1.0, -1.0)
SETTLE_S = 0.5
FACTORS = (1, 2, 4)

_move_start = rollout.move_start
start = {"lift_m": 0.0, "settled": False}
_settled: dict = {}


def settled_qpos(model: mujoco.MjModel) -> np.ndarray:
    """The reset state after SETTLE_S of the crouch held (ctrl 0), at the model's timestep."""
    key = model.opt.timestep
    if key not in _settled:
        data = mujoco.MjData(model)
        mujoco.mj_resetData(model, data)
        for _ in range(round(SETTLE_S / model.opt.timestep)):
            mujoco.mj_step(model, data)
        _settled[key] = data.qpos.copy()
    return _settled[key]


def moved_start(qpos, cr, offsets, pitch, femur=None):
    moved = _move_start(qpos, cr, offsets, pitch, femur)
    if start["settled"]:
        qpos[:] = settled_qpos(cr.model)[None]
        return True
    if start["lift_m"]:
        qpos[:, 2] += start["lift_m"]
        return True
    return moved


def pitch_lift_m(cfg, pitch: float) -> float:
    """How far rollout.move_start lifts the torso of a start pitched by `pitch` rad."""
    cr = robustness.creature_mod.build(cfg.physics)
    qpos = cr.model.qpos0.copy()[None]
    _move_start(qpos, cr, None, np.array([pitch]))
    return float(qpos[0, 2] - cr.model.qpos0[2])


def row(cfg, genomes, w) -> str:
    cells = []
    for f in FACTORS:
        m = robustness.measure_worlds(fidelity.at_factor(cfg, f), "takeoff", genomes, w)[0]
        s = fidelity.summary(m)
        cells.append(f"{s['first_jump_bl']:.3f} / {s['takeoff_speed_mps']:.3f} / {s['min_up']:.2f}")
    return " | ".join(cells)


def main() -> None:
    if len(sys.argv) > 1:
        cfg, genomes = evaluate.load_run(Path(sys.argv[1]))
    else:
        cfg, genomes, _ = evaluate.load_pretrained()
    rollout.move_start = moved_start
    nominal = worlds.nominal(1)
    heads = " | ".join(f"dt/{f}" for f in FACTORS)
    print(f"first jump (BL) / take-off speed (m/s) / min S_y at dt = {cfg.physics.timestep:.6g} s and finer\n")
    print(f"| start | {heads} |\n|---{'|---' * len(FACTORS)}|")
    for lift in LIFTS_MM:
        start["lift_m"] = lift / 1000
        print(f"| reset, lifted {lift:g} mm | {row(cfg, genomes, nominal)} |")
    start["lift_m"] = 0.0
    for deg in PITCHES_DEG:
        w = dataclasses.replace(nominal, start_pitch=np.array([np.deg2rad(deg)]))
        lift = pitch_lift_m(cfg, np.deg2rad(deg))
        print(f"| pitched {deg:+g} deg (lifted {1000 * lift:.2f} mm) | {row(cfg, genomes, w)} |")
    start["settled"] = True
    print(f"| settled ({SETTLE_S:g} s of the crouch) | {row(cfg, genomes, nominal)} |")


if __name__ == "__main__":
    main()
