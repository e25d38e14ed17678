"""Copy a finished run's three genomes into the package's pretrained file. Given a
study folder (one holding study.json), the run is the study's best seed
(locustjump.study.best_seed: it passes the bar, its compose keeps jumping in the most
sampled worlds, then at the most robustness grid points, then goes furthest).

With --longest, the run's landing and compose go into the longest take-off's file
(config.LONGEST_FILE) beside it, as --pretrained longest-landing and longest-compose.
The run's take-off must be the one shipped there (scripts/ship_longest_takeoff.py chose
it): a compose switches between frozen skills, so it is only that take-off's compose.

usage: python3 scripts/ship_pretrained.py [--longest] RUN|STUDY [--out FILE.npz]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from locustjump import evaluate, runs
from locustjump.config import LONGEST_FILE


def study_best_run(study: Path) -> Path:
    data = json.loads((study / "study.json").read_text())
    best = data["summary"].get("best_seed")
    if best is None:
        raise runs.RunError(f"{study}: no seed of the study passes the bar (or study.json predates best_seed)")
    return Path(next(r["run"] for r in data["rows"] if r["seed"] == best))


def run_provenance(run: Path, cfg) -> dict:
    info = runs.read_info(run)
    provenance = {"command": info.get("command"), "seed": cfg.seed, "version": info.get("version"), "run": run.name}
    if "assembled" in info:  # a seed put together from stage runs of the same config
        provenance["assembled"] = info["assembled"]
    return provenance


def longest_with_pipeline(path: Path, run: Path, cfg, genomes: dict) -> tuple[dict, dict]:
    """The longest take-off's file (path) with this run's landing and compose beside it:
    its genomes and provenance (the take-off's choice, and the pipeline's run under
    "pipeline")."""
    if not path.exists():
        raise runs.RunError(f"{path}: no longest take-off is shipped (scripts/ship_longest_takeoff.py ships one)")
    _, shipped, provenance = evaluate.load_controllers(path)
    if not np.array_equal(shipped["takeoff"], genomes["takeoff"]):
        raise runs.RunError(f"{run}: its take-off is not the shipped longest take-off ({provenance['run']})")
    choice = {k: v for k, v in provenance.items() if k != "pipeline"}
    return {s: genomes[s] for s in ("takeoff", "landing", "compose")}, {**choice, "pipeline": run_provenance(run, cfg)}


def main(path: Path, longest: bool, out: Path | None = None) -> None:
    run = study_best_run(path) if (path / "study.json").exists() else path
    cfg, genomes = evaluate.load_run(run)
    missing = [s for s in ("takeoff", "landing", "compose") if s not in genomes]
    if missing:
        raise runs.RunError(f"{run}: no finished {', '.join(missing)} stage")
    if longest:
        out = out or evaluate.pretrained_path(LONGEST_FILE)
        genomes, provenance = longest_with_pipeline(out, run, cfg, genomes)
    else:
        provenance, out = run_provenance(run, cfg), out or evaluate.pretrained_path()
    evaluate.save_controllers(out, cfg, genomes, provenance)
    print(f"wrote {out} from {run}: {' '.join(run_provenance(run, cfg)['command'] or ())}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("path", type=Path, metavar="RUN|STUDY")
    parser.add_argument("--longest", action="store_true", help="beside the longest take-off (config.LONGEST_FILE)")
    parser.add_argument("--out", type=Path, help="the file to write (default: the package's)")
    args = parser.parse_args()
    try:
        main(args.path, args.longest, args.out)
    except (runs.RunError, OSError, KeyError, json.JSONDecodeError) as err:
        sys.exit(f"ship_pretrained: {err}")
