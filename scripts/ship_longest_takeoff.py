"""Ship the longest converged take-off among finished runs into the package's file of it
(config.LONGEST_FILE, replayed by --pretrained longest-takeoff). Each run's take-off is
replayed at the training timestep, half and a quarter of it (fidelity.replays). A
take-off is a candidate only if it passes the fidelity gate and stays upright (S_y >= 0.5,
never overturned) at all three; the longest is the one whose shortest first jump over
the three timesteps is longest. The paper's symmetric locust in the default physics only:
it is the take-off the shipped pipeline's bar is about (issue 13). A landing and compose
shipped beside the take-off (scripts/ship_pretrained.py --longest) stay if the take-off
chosen is the same genome, and are dropped if it is not.

usage: python3 scripts/ship_longest_takeoff.py [RUN ...] [--under DIR ...] [--out FILE.npz] [--dry-run]
       (--under DIR: every run below DIR with a finished take-off of the paper's locust in
       the default physics; others below it are passed over, not refused)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from locustjump import evaluate, fidelity, runs
from locustjump.config import LONGEST_FILE, ConfigError, PhysicsConfig
from locustjump.fitness import TAKEOFF_UPRIGHT


def shortfall(rows: dict[int, dict]) -> str | None:
    """Why a take-off's replays make it no candidate, or None if they do not."""
    gate = fidelity.failures("takeoff", rows)
    if gate:
        return gate[0]
    for f, row in rows.items():
        if row["overturned"] or row["min_up"] < TAKEOFF_UPRIGHT or row["n_jumps"] < 1:
            return f"dt/{f}: min S_y {row['min_up']:.2f}, {row['n_jumps']} jumps, overturned {row['overturned']}"
    return None


def reach(rows: dict[int, dict]) -> float:
    """The first jump a take-off makes at every timestep replayed: the shortest of them."""
    return min(row["first_jump_bl"] for row in rows.values())


def longest(candidates: list[tuple[str, dict[int, dict]]]) -> tuple[str, dict[int, dict]]:
    """The candidate (name, rows) of greatest reach; the first given wins a tie, so that
    runs that reuse one genome ship the first named."""
    kept = [c for c in candidates if shortfall(c[1]) is None]
    if not kept:
        raise runs.RunError("no take-off given passes the gate and stays upright at every timestep")
    return max(kept, key=lambda c: reach(c[1]))


def eligible(cfg, genomes, run: Path) -> str | None:
    """Why a run's take-off cannot be shipped here, or None if it can."""
    if "takeoff" not in genomes or not runs.stage_done(run, "takeoff"):
        return f"{run}: no finished take-off stage"
    if cfg.controller.steering != "none" or cfg.physics != PhysicsConfig():
        return f"{run}: not the paper's symmetric locust in the default physics"
    return None


def found_under(root: Path) -> list[Path]:
    """Every run below `root` whose take-off could be shipped, in sorted order."""
    if not root.is_dir():
        raise runs.RunError(f"{root}: not a folder")
    found = []
    for result in sorted(root.rglob("takeoff/result.json")):
        run = result.parent.parent
        try:
            cfg, genomes = evaluate.load_run(run)
        except (runs.RunError, ConfigError, OSError):
            continue  # a folder that is not a readable run is not a candidate
        if eligible(cfg, genomes, run) is None:
            found.append(run)
    return found


def main(paths: list[Path], out: Path | None, dry_run: bool) -> None:
    if not paths:
        raise runs.RunError("give at least one run with a finished take-off")
    loaded, candidates = {}, []
    for run in paths:
        cfg, genomes = evaluate.load_run(run)
        why = eligible(cfg, genomes, run)
        if why:
            raise runs.RunError(why)
        rows = fidelity.replays(cfg, "takeoff", {"takeoff": genomes["takeoff"]})
        loaded[str(run)] = (cfg, genomes["takeoff"])
        candidates.append((str(run), rows))
        why = shortfall(rows)
        figures = " / ".join(f"{rows[f]['first_jump_bl']:.3f}" for f in sorted(rows))
        at = " / ".join(f"dt/{f}" for f in sorted(rows))
        print(f"{run}: first jump {figures} BL at {at}" + (f"; no: {why}" if why else ""))
    name, rows = longest(candidates)
    print(f"longest: {name} (its shortest first jump over the timesteps: {reach(rows):.3f} BL)")
    if dry_run:
        return
    cfg, genome = loaded[name]
    info = runs.read_info(Path(name))
    provenance = {
        "command": info.get("command"),
        "seed": cfg.seed,
        "version": info.get("version"),
        "run": Path(name).name,
        "chosen_from": len(candidates),
        "first_jump_bl": {f"dt/{f}": rows[f]["first_jump_bl"] for f in sorted(rows)},
    }
    path = out or evaluate.pretrained_path(LONGEST_FILE)
    genomes = {"takeoff": genome}
    if path.exists():  # a landing and compose shipped beside the same take-off stay (ship_pretrained.py --longest)
        old_cfg, old, old_provenance = evaluate.load_controllers(path)
        pipeline = old_provenance.get("pipeline")
        if pipeline and np.array_equal(old["takeoff"], genome):
            cfg, genomes, provenance["pipeline"] = old_cfg, old, pipeline
            print(f"kept the landing and compose shipped beside it ({pipeline['run']})")
        elif pipeline:
            print(f"dropped the landing and compose of {pipeline['run']}: they were built on another take-off")
    evaluate.save_controllers(path, cfg, genomes, provenance)
    print(f"wrote {path} from {name}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="*", type=Path)
    parser.add_argument("--under", type=Path, action="append", default=[], help="also every eligible run below DIR")
    parser.add_argument("--out", type=Path, help="the file to write (default: the package's)")
    parser.add_argument("--dry-run", action="store_true", help="rank the take-offs, write nothing")
    args = parser.parse_args()
    try:
        under = [run for root in args.under for run in found_under(root)]
        main(list(dict.fromkeys([*args.runs, *under])), args.out, args.dry_run)
    except (runs.RunError, OSError) as err:
        sys.exit(f"ship_longest_takeoff: {err}")
