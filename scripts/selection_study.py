"""Does the compose's final choice in held-out worlds (compose.select_worlds) pick a
sturdier gait? For each run, every candidate the selection scored: its score in the
held-out worlds, whether it was chosen, whether it was the search's own last best, its
jump counts at dt, dt/2 and dt/4, and where it misses the robustness bar.

usage: python3 scripts/selection_study.py RUN...   (runs trained with compose.select_worlds)
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from locustjump import evaluate, fidelity, robustness, runs, train


def main(paths: list[str]) -> None:
    for run in map(Path, paths):
        cfg, genomes = evaluate.load_run(run)
        folder = run / "compose"
        with open(folder / train.SELECTION) as f:
            scored = list(csv.DictReader(f))
        rows = np.load(folder / train.CHAMPIONS, allow_pickle=False)[-len(scored) :]
        last = runs.load_checkpoint(folder / "checkpoint.ckpt").best_genome
        for line, row in zip(scored, rows, strict=True):
            controllers = dict(genomes, compose=row[1:])
            replays = fidelity.replays(cfg, "compose", controllers)
            below = robustness.run(cfg, "compose", controllers, str(run))["below_bar"]
            jumps = " / ".join(str(replays[k]["n_jumps"]) for k in (1, 2, 4))
            overturned = any(replays[k]["overturned"] for k in (1, 2, 4))
            tags = [
                t for t, on in (("chosen", line["chosen"] == "1"), ("last best", np.array_equal(row[1:], last))) if on
            ]
            print(
                f"{run.name}, best after generation {line['generation']} ({', '.join(tags) or '-'}): "
                f"score {float(line['score']):.4f}; {jumps} jumps, overturned {overturned}; "
                f"below the bar: {'; '.join(below) or 'none'}",
                flush=True,
            )


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except (runs.RunError, FileNotFoundError) as err:
        sys.exit(f"selection_study: {err}")
