"""Does the compose's final choice in held-out worlds (compose.select_worlds) pick a
sturdier gait? For each run, every candidate the selection scored: its score in the
held-out worlds, whether it was chosen, whether it was the search's own last best, in
how many held-out worlds it makes the bar's 10 jumps without overturning, its jump
counts at dt, dt/2 and dt/4, and where it misses the robustness bar.

usage: python3 scripts/selection_study.py [--held-out-only] RUN...   (runs trained with
       compose.select_worlds; --held-out-only: no replays at other timesteps nor the bar)
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from locustjump import evaluate, fidelity, robustness, runs, train


def main(args: list[str]) -> None:
    held_out_only = "--held-out-only" in args
    for run in (Path(a) for a in args if a != "--held-out-only"):
        cfg, genomes = evaluate.load_run(run)
        folder = run / "compose"
        with open(folder / train.SELECTION) as f:
            scored = list(csv.DictReader(f))
        champions = np.load(folder / train.CHAMPIONS, allow_pickle=False)
        rows, last = champions[-len(scored) :], champions[-1, 1:]  # the last: the search's own last best
        for line, row in zip(scored, rows, strict=True):
            controllers = dict(genomes, compose=row[1:])
            tags = [
                t for t, on in (("chosen", line["chosen"] == "1"), ("last best", np.array_equal(row[1:], last))) if on
            ]
            text = (
                f"{run.name}, best after generation {line['generation']} ({', '.join(tags) or '-'}): "
                f"score {float(line['score']):.4f}; "
                f"survives {line['survives']} of {cfg.compose.select_worlds} held-out worlds"
            )
            if not held_out_only:
                replays = fidelity.replays(cfg, "compose", controllers)
                below = robustness.run(cfg, "compose", controllers, str(run))["below_bar"]
                jumps = " / ".join(str(replays[k]["n_jumps"]) for k in (1, 2, 4))
                overturned = any(replays[k]["overturned"] for k in (1, 2, 4))
                text += f"; {jumps} jumps, overturned {overturned}; below the bar: {'; '.join(below) or 'none'}"
            print(text, flush=True)


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except (runs.RunError, FileNotFoundError, KeyError) as err:
        sys.exit(f"selection_study: {err}")
