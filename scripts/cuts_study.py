"""Which solver settings can be cut without changing the converged result? (issue 13, item 5)

For each cut (a change to the packaged model's <option>): its physics cost per
control step against the default's, measured alternately with MuJoCo's timers on
the shipped compose trial (bench.physics_profile), and for each controller given,
its gate figures in the cut physics next to the default physics's: a cut may stay
only if every controller's take-off speed and first jump move by less than the
gate's tolerance, and every gate verdict stays as it was.

usage: python3 scripts/cuts_study.py OUT RUN... [--cuts tol1e-6 ...]
(each RUN a run folder with a take-off stage, trained in the default physics)
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
from pathlib import Path

from locustjump import bench, config, creature, evaluate, fidelity

CUTS = {
    "tol1e-6": {"tolerance": "1e-6"},
    "tol1e-5": {"tolerance": "1e-5"},
    "iter4": {"iterations": "4", "ls_iterations": "8"},
    "cg": {"solver": "CG"},
    "pgs": {"solver": "PGS"},
}


def cut_model(out: Path, name: str) -> Path:
    text = Path(creature.model_path()).read_text()
    attrs = " ".join(f'{k}="{v}"' for k, v in CUTS[name].items())
    text = re.sub(r"<option ", f"<option {attrs} ", text, count=1)
    path = out / f"cut-{name}.xml"
    path.write_text(text)
    return path


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--cuts", nargs="+", default=list(CUTS))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    base = config.PhysicsConfig()
    controllers = [(r.name, *evaluate.load_run(r)) for r in args.runs]
    ref = {name: fidelity.replays(cfg, "takeoff", g) for name, cfg, g in controllers}
    print("| cut | cost / default (median of 3 pairs) | controllers kept | worst change at dt |")
    print("|---|---:|---:|---|")
    for cut in args.cuts:
        phys = dataclasses.replace(base, model_file=str(cut_model(args.out, cut)))
        pairs = [(bench.physics_profile(phys, 300), bench.physics_profile(base, 300)) for _ in range(3)]
        ratio = statistics.median(a["us_per_control_step"] / b["us_per_control_step"] for a, b in pairs)
        kept, worst = 0, (0.0, "")
        for name, cfg, g in controllers:
            rows = fidelity.replays(dataclasses.replace(cfg, physics=phys), "takeoff", g)
            same_verdict = bool(fidelity.failures("takeoff", rows)) == bool(fidelity.failures("takeoff", ref[name]))
            moves = [
                (abs(rows[1][k] - ref[name][1][k]) / max(abs(ref[name][1][k]), 1e-9), f"{name} {k}")
                for k in ("takeoff_speed_mps", "first_jump_bl")
            ]
            move = max(moves)
            worst = max(worst, move)
            kept += same_verdict and move[0] < fidelity.TAKEOFF_TOL
        print(f"| {cut} | {ratio:.2f} | {kept} / {len(controllers)} | {100 * worst[0]:.1f}% ({worst[1]}) |", flush=True)


if __name__ == "__main__":
    main()
