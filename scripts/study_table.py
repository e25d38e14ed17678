"""Evaluate finished reproduce runs and print the Markdown tables of docs/results.md.

usage: python3 scripts/study_table.py RUN [RUN ...]
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from locustjump import evaluate, runs
from locustjump.config import STAGES
from locustjump.creature import ModelError


def row(run: Path) -> dict:
    cfg, genomes = evaluate.load_run(run)
    take, _ = evaluate.replay(cfg, "takeoff", genomes)
    comp, _ = evaluate.replay(cfg, "compose", genomes)
    wall = sum(json.loads((run / s / "result.json").read_text())["wall_s"] for s in STAGES)
    d = [j["distance_bl"] for j in comp["jumps"]]
    return {
        "run": run.name,
        "fitness": cfg.compose.fitness,
        "seed": cfg.seed,
        "takeoff_bl": take["jumps"][0]["distance_bl"] if take["jumps"] else 0.0,
        "takeoff_speed": take["jumps"][0]["takeoff_speed_mps"] if take["jumps"] else 0.0,
        "takeoff_angle": take["jumps"][0]["takeoff_angle_deg"] if take["jumps"] else 0.0,
        "takeoff_final_up": take["final_up"],
        "n_jumps": comp["n_jumps"],
        "n_jumps_over_quarter_bl": sum(x >= 0.25 for x in d),
        "distance_bl": comp["distance_bl"],
        "forward_bl": comp["forward_m"] / comp["body_length_m"],
        "min_up": comp["min_up"],
        "overturned": comp["overturned"],
        "fade": comp["last3_over_first3"],
        "wall_min": wall / 60,
    }


def progress(run: Path) -> str:
    """Where an unfinished run stands, e.g. 'compose 364 of 1000'."""
    if not run.exists():
        return "not started"
    cfg = runs.read_config(run)
    stage = next(s for s in STAGES if not runs.stage_done(run, s))
    metrics = run / stage / "metrics.csv"
    done = len(runs.read_metrics(metrics)) if metrics.exists() else 0
    return f"{stage} {done} of {cfg.generations(stage)}"


def main(paths: list[str]) -> None:
    finished = []
    for run in map(Path, paths):
        if runs.stage_done(run, "compose"):
            finished.append(run)
        else:
            print(f"{run}: not finished ({progress(run)})", file=sys.stderr)
    rows = [row(run) for run in finished]
    print(
        "| run | fitness | seed | take-off jump (BL) | take-off speed (m/s) | angle (deg) | S_y end of take-off | "
        "compose jumps | jumps >= 0.25 BL | distance (BL) | forward (BL) | min S_y | overturned | last 3 / first 3 | "
        "wall (min) |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|")
    for r in rows:
        fade = "-" if r["fade"] is None else f"{r['fade']:.2f}"
        print(
            f"| {r['run']} | {r['fitness']} | {r['seed']} | {r['takeoff_bl']:.2f} | {r['takeoff_speed']:.2f} | "
            f"{r['takeoff_angle']:.0f} | "
            f"{r['takeoff_final_up']:.2f} | {r['n_jumps']} | {r['n_jumps_over_quarter_bl']} | {r['distance_bl']:.1f} "
            f"| {r['forward_bl']:.1f} | "
            f"{r['min_up']:.2f} | {'yes' if r['overturned'] else 'no'} | {fade} | {r['wall_min']:.1f} |"
        )
    print()
    print(json.dumps(rows, indent=1), file=sys.stderr)


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except (runs.RunError, ModelError) as err:
        sys.exit(f"study_table: {err}")
