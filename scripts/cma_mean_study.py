"""Is CMA-ES's distribution mean a sturdier compose than its rescored best? For each run,
replay the compose's best genome and pycma's xfavorite (the mean, its estimate of the
optimum under noise) from the last two checkpoints: the jump counts at dt, dt/2 and dt/4,
and where each misses the robustness bar.

usage: python3 scripts/cma_mean_study.py RUN...   (runs whose compose kept its checkpoints)
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np

from locustjump import evaluate, fidelity, robustness, runs


def candidates(run: Path, genomes: dict):
    yield "best", genomes["compose"]
    for name in ("checkpoint.ckpt", "checkpoint.prev.ckpt"):
        state = runs.load_checkpoint(run / "compose" / name)
        caller = np.random.get_state()  # unpickling pycma must leave numpy's generator as it was
        try:
            es = pickle.loads(state.es)
            yield f"xfavorite at generation {state.generation}", np.asarray(es.result.xfavorite, dtype=float)
        finally:
            np.random.set_state(caller)


def main(paths: list[str]) -> None:
    for run in map(Path, paths):
        cfg, genomes = evaluate.load_run(run)
        for name, genome in candidates(run, genomes):
            controllers = dict(genomes, compose=genome)
            rows = fidelity.replays(cfg, "compose", controllers)
            below = robustness.run(cfg, "compose", controllers, str(run))["below_bar"]
            jumps = " / ".join(str(rows[f]["n_jumps"]) for f in (1, 2, 4))
            overturned = any(rows[f]["overturned"] for f in (1, 2, 4))
            print(f"{run.name}, {name}: {jumps} jumps, overturned {overturned}; below the bar: {below or 'none'}")


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except runs.RunError as err:
        sys.exit(f"cma_mean_study: {err}")
