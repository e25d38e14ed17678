"""Each take-off cycle of a steering take-off, replayed at dt, dt/2 and dt/4: the torso's
net move (body lengths), its turn and its lowest S_y over that cycle.

usage: python3 scripts/takeoff_cycles_probe.py TAKEOFF_RUN [U,U,...] [--set KEY=VALUE ...]
The run's best genome (its finished stage, or its checkpoint's best so far), at each
turn command U (default 0,1), over the run's take-off cycles (takeoff.cycles,
controller.restore_steps and takeoff.cycle_commands; --set changes them).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from locustjump import config, evaluate, experiments, fidelity, runs
from locustjump import creature as creature_mod


def main() -> None:
    ap = argparse.ArgumentParser(description="each take-off cycle of a steering take-off, at three timesteps")
    ap.add_argument("run", type=Path)
    ap.add_argument("commands", nargs="?", default="0,1")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="a change to the run's config")
    args = ap.parse_args()
    try:
        cfg = runs.read_config(args.run)
        cfg = config.with_overrides(cfg, args.set) if args.set else cfg
        genome = runs.best_genome_so_far(args.run, "takeoff", experiments.genome_size(cfg, "takeoff"))
    except (runs.RunError, config.ConfigError, OSError) as e:
        raise SystemExit(f"takeoff_cycles_probe.py: {e}") from None
    body_length = creature_mod.build(cfg.physics).body_length
    steps = cfg.takeoff.steps
    for u in (float(x) for x in args.commands.split(",")):
        for k in fidelity.FACTORS:
            m, tr = evaluate.replay(fidelity.at_factor(cfg, k), "takeoff", {"takeoff": genome}, command=u)
            yaw = np.degrees(np.unwrap(tr.yaw[0]))
            cells = []
            for s in experiments.takeoff_starts(cfg):
                moved = np.linalg.norm(tr.pos[0, s + steps, :2] - tr.pos[0, s, :2]) / body_length
                lowest = tr.up[0, s : s + steps + 1].min()
                cells.append(f"{moved:.2f} BL {yaw[s + steps] - yaw[s]:+.1f} deg S_y>={lowest:.2f}")
            print(f"u={u:+g} dt/{k}: fitness {m['fitness']:.5f} | " + " | ".join(cells))


if __name__ == "__main__":
    main()
