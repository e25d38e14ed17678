"""A landing run's landing over several take-off / landing cycles (landing.cycles): per
turn command and timestep (the run's, half and a quarter of it), the landing fitness,
each cycle's lowest S_y and the jumps made.

usage: python3 scripts/landing_cycles_probe.py LANDING_RUN [--set KEY=VALUE ...]
       (default: --set landing.cycles=3 --set controller.restore_steps=40)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from locustjump import config, evaluate, experiments, fidelity, runs


def lines(cfg, genomes: dict) -> list[str]:
    ends = (0, *experiments.landing_ends(cfg))
    out = []
    for u in cfg.stage_commands("landing") or (None,):
        cells = []
        for k in fidelity.FACTORS:
            metrics, traj = evaluate.replay(fidelity.at_factor(cfg, k), "landing", genomes, command=u)
            lowest = " ".join(f"{traj.up[0, a : b + 1].min():+.2f}" for a, b in zip(ends[:-1], ends[1:], strict=True))
            jumps = metrics["n_jumps"]
            cells.append(f"dt/{k}: fitness {metrics['fitness']:.3f}, min S_y per cycle {lowest}, {jumps} jumps")
        out.append(f"u={u}: " + " | ".join(cells))
    return out


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args()
    try:
        cfg, genomes = evaluate.load_run(args.run)
        cfg = config.with_overrides(cfg, args.set or ["landing.cycles=3", "controller.restore_steps=40"])
        print("\n".join(lines(cfg, genomes)))
    except (runs.RunError, config.ConfigError, OSError) as err:
        sys.exit(f"landing_cycles_probe: {err}")
