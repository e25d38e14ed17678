"""Each run's best so far after a generation, replayed at the training timestep and a
quarter of it: runs of different lengths (or physics) compared at one budget.

usage: python3 scripts/best_at_generation.py RUN... [--generation N] [--stage takeoff]
A run's STAGE/champions.npy holds the best so far after each generation where it
changed (train.record_champion); this takes the last row at or before generation N
(0-based, default 99: the first 100 generations), and prints its first jump (BL) and
take-off speed (m/s) at dt and dt/4, with min S_y, as Markdown.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from locustjump import evaluate, fidelity, train

FACTORS = (1, 4)


def champion_at(rows: np.ndarray, generation: int) -> tuple[int, np.ndarray]:
    """The generation and genome of the last best so far recorded at or before
    `generation`; ValueError if none was."""
    before = rows[rows[:, 0] <= generation] if len(rows) else rows
    if not len(before):
        raise ValueError(f"no best so far recorded by generation {generation}")
    return int(before[-1, 0]), before[-1, 1:]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--generation", type=int, default=99)
    ap.add_argument("--stage", default="takeoff")
    args = ap.parse_args()
    print(f"best so far at generation {args.generation}: first jump (BL) / take-off speed (m/s) / min S_y\n")
    print("| run | recorded at | " + " | ".join(f"dt/{f}" for f in FACTORS) + " |")
    print("|---|---|" + "---|" * len(FACTORS))
    for run in args.runs:
        path = run / args.stage / train.CHAMPIONS
        if not path.exists():
            sys.exit(f"best_at_generation.py: {path}: no such file (not a run with a {args.stage} stage?)")
        try:
            cfg, genomes = evaluate.load_run(run)  # an unfinished stage has no genome here: its champions do
            generation, genome = champion_at(train.load_champions(path, 0), args.generation)
            rows = fidelity.replays(cfg, args.stage, {**genomes, args.stage: genome}, factors=FACTORS)
        except ValueError as err:
            sys.exit(f"best_at_generation.py: {run}: {err}")
        cells = [
            f"{rows[f]['first_jump_bl']:.2f} / {rows[f]['takeoff_speed_mps']:.2f} / {rows[f]['min_up']:.2f}"
            for f in FACTORS
        ]
        print(f"| {run} | {generation} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
