"""Copy a finished run's three genomes into the package's pretrained file. Given a
study folder (one holding study.json), the run is the study's best seed
(locustjump.study.best_seed: it passes the bar, its compose keeps jumping in the most
sampled worlds, then at the most robustness grid points, then goes furthest).

usage: python3 scripts/ship_pretrained.py RUN|STUDY
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from locustjump import evaluate, runs


def study_best_run(study: Path) -> Path:
    data = json.loads((study / "study.json").read_text())
    best = data["summary"].get("best_seed")
    if best is None:
        raise runs.RunError(f"{study}: no seed of the study passes the bar (or study.json predates best_seed)")
    return Path(next(r["run"] for r in data["rows"] if r["seed"] == best))


def main(path: Path) -> None:
    run = study_best_run(path) if (path / "study.json").exists() else path
    cfg, genomes = evaluate.load_run(run)
    missing = [s for s in ("takeoff", "landing", "compose") if s not in genomes]
    if missing:
        raise runs.RunError(f"{run}: no finished {', '.join(missing)} stage")
    info = runs.read_info(run)
    provenance = {"command": info.get("command"), "seed": cfg.seed, "version": info.get("version"), "run": run.name}
    if "assembled" in info:  # a seed put together from stage runs of the same config
        provenance["assembled"] = info["assembled"]
    evaluate.save_controllers(evaluate.pretrained_path(), cfg, genomes, provenance)
    print(f"wrote {evaluate.pretrained_path()} from {run}: {' '.join(provenance['command'])}")


if __name__ == "__main__":
    try:
        main(Path(sys.argv[1]))
    except (IndexError, runs.RunError, OSError, KeyError, json.JSONDecodeError) as err:
        sys.exit(f"ship_pretrained: {err}")
