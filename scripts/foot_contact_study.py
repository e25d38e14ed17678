"""Which foot-contact setting lets a steering take-off's turn converge? (issue 16)

Each variant changes one contact setting of the packaged model. For each controller
given (a run folder or a controllers file with a take-off stage, an unfinished take-off
run's best so far; a steering one at
its largest turn command), the take-off is replayed at the training timestep, at half
and at a quarter of it, in every variant's physics, with the same genome: its turn
over the trial, first jump, take-off speed, min S_y, and the gate's verdict. The
cost column is each variant's physics cost per control step against the default's,
measured alternately with MuJoCo's timers on the shipped compose trial
(bench.physics_profile).

usage: python3 scripts/foot_contact_study.py OUT SOURCE... [--variants condim4 ...]
(OUT: a folder for the variant model files)
"""

from __future__ import annotations

import argparse
import dataclasses
import re
import statistics
from pathlib import Path

from locustjump import bench, config, creature, evaluate, fidelity, runs

# name: (physics.foot_condim, attributes added to <option>, the creature's default
# solref, the feet's torsional friction coefficient in m)
VARIANTS = {
    "default": (config.MODEL_CONDIM, "", None, None),
    "condim4": (4, "", None, None),
    "condim4-torsion1e-3": (4, "", None, "0.001"),
    "condim6": (6, "", None, None),
    "impratio10": (config.MODEL_CONDIM, 'impratio="10"', None, None),
    "noslip10": (config.MODEL_CONDIM, 'noslip_iterations="10"', None, None),
    "solref0.01": (config.MODEL_CONDIM, "", "0.01 1", None),
}
FOOT_FRICTION = 'friction="1.2 0.005 0.0001"'  # the foot class's, in the packaged model
KEYS = (("turn_deg", "{:+.1f}"), ("first_jump_bl", "{:.2f}"), ("takeoff_speed_mps", "{:.2f}"), ("min_up", "{:.2f}"))


def variant_physics(out: Path, name: str) -> config.PhysicsConfig:
    condim, option, solref, torsion = VARIANTS[name]
    base = dataclasses.replace(config.PhysicsConfig(), foot_condim=condim)
    if not option and solref is None and torsion is None:
        return base
    text = Path(creature.model_path()).read_text()
    if torsion:
        assert text.count(FOOT_FRICTION) == 1, "the packaged feet's friction changed: update FOOT_FRICTION"
        text = text.replace(FOOT_FRICTION, f'friction="1.2 {torsion} 0.0001"')
    text = re.sub(r"<option ", f"<option {option} ", text, count=1) if option else text
    text = text.replace('solref="0.02 1"', f'solref="{solref}"', 1) if solref else text
    path = out / f"contact-{name}.xml"
    path.write_text(text)
    return dataclasses.replace(base, model_file=str(path))


def load(source: Path):
    """A source's config, genomes and turn command; an unfinished take-off run's
    best so far (its checkpoint's)."""
    if source.suffix == ".npz":
        cfg, genomes, _ = evaluate.load_controllers(source)
    elif not runs.stage_done(source, "takeoff") and (source / "takeoff" / "checkpoint.ckpt").exists():
        cfg = runs.read_config(source)
        genomes = {"takeoff": runs.load_checkpoint(source / "takeoff" / "checkpoint.ckpt").best_genome}
    else:
        cfg, genomes = evaluate.load_run(source)
    commands = cfg.stage_commands("takeoff")
    return cfg, genomes, max(commands) if commands else None


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("sources", type=Path, nargs="+")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    controllers = [(s.stem if s.suffix == ".npz" else f"{s.parent.name}/{s.name}", *load(s)) for s in args.sources]
    default = variant_physics(args.out, "default")
    header = " | ".join(f"{k} (dt / dt/2 / dt/4)" for k, _ in KEYS)
    print(f"| variant | cost / default | controller | {header} | gate |")
    print("|---|---:|---|" + "---|" * len(KEYS) + "---|")
    for name in args.variants:
        phys = variant_physics(args.out, name)
        pairs = [(bench.physics_profile(phys, 300), bench.physics_profile(default, 300)) for _ in range(3)]
        ratio = statistics.median(a["us_per_control_step"] / b["us_per_control_step"] for a, b in pairs)
        for label, cfg, genomes, command in controllers:
            cfg = dataclasses.replace(cfg, physics=dataclasses.replace(phys, timestep=cfg.physics.timestep))
            rows = fidelity.replays(cfg, "takeoff", genomes, command=command)
            cells = [" / ".join(fmt.format(rows[f].get(k, float("nan"))) for f in sorted(rows)) for k, fmt in KEYS]
            verdict = "; ".join(fidelity.failures("takeoff", rows)) or "pass"
            turn = "" if command is None else f" (turn {command:+g})"
            print(f"| {name} | {ratio:.2f} | {label}{turn} | {' | '.join(cells)} | {verdict} |", flush=True)


if __name__ == "__main__":
    main()
