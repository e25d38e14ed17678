"""Copy the steerable locust's controllers into the package's steering file
(config.STEERING_FILE, replayed by --pretrained turn | goal | light | follow): the
turning take-off and its landing, and the seeking upper ANN of each finished
goal-directed run given. Every run must have been evolved on the same frozen skills,
in the same physics and controller.

usage: python3 scripts/ship_steering.py RUN [RUN ...] [--out FILE.npz]
       (e.g. the goal, light and follow runs; default: the package's steering file)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from locustjump import evaluate, runs
from locustjump.config import STEERING_FILE, TASK_STAGES


def replayed(cfg) -> tuple:
    """What a replay of the shipped file reads from its one config."""
    return (cfg.physics, cfg.controller, cfg.takeoff, cfg.landing, *(getattr(cfg, t) for t in TASK_STAGES))


def task_of(run: Path) -> str:
    done = [s for s in TASK_STAGES if runs.stage_done(run, s)]
    if len(done) != 1:
        raise runs.RunError(f"{run}: expected one finished goal-directed stage, found {', '.join(done) or 'none'}")
    return done[0]


def main(paths: list[Path], out: Path | None = None) -> None:
    if not paths:
        raise runs.RunError("give at least one finished goal, light or follow run")
    genomes: dict = {}
    provenance: dict = {}
    cfg0 = None
    for run in paths:
        cfg, have = evaluate.load_run(run)
        task = task_of(run)
        if cfg.controller.steering != "split":
            raise runs.RunError(f"{run}: not the steerable locust (controller.steering = {cfg.controller.steering})")
        if task in genomes:
            raise runs.RunError(f"{run}: a second {task} run")
        if cfg0 is None:
            cfg0 = cfg
        elif replayed(cfg) != replayed(cfg0):
            raise runs.RunError(f"{run}: other physics, controller or task settings than {paths[0]}")
        for skill in ("takeoff", "landing"):
            if skill in genomes and not np.array_equal(genomes[skill], have[skill]):
                raise runs.RunError(f"{run}: its frozen {skill} differs from {paths[0]}'s")
            genomes[skill] = have[skill]
        genomes[task] = have[task]
        info = runs.read_info(run)
        provenance[task] = {k: info.get(k) for k in ("command", "version")} | {"seed": cfg.seed, "run": run.name}
    path = out or evaluate.pretrained_path(STEERING_FILE)
    # The file holds one config, the first run's: what a replay reads is the same in every run (replayed).
    evaluate.save_controllers(path, cfg0, genomes, provenance)
    print(f"wrote {path}: {', '.join(genomes)}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, help="the file to write (default: the package's steering file)")
    args = parser.parse_args()
    try:
        main(args.runs, args.out)
    except runs.RunError as err:
        sys.exit(f"ship_steering: {err}")
