"""RCGA against CMA-ES, stage by stage, from finished pipeline run folders.

usage: python3 scripts/compare_optimizers.py OUT.png RUN... [--json OUT.json] [--stages S...]
Per stage: best fitness at the evaluation budget both optimisers reached (the RCGA
re-evaluates no elite outside randomised worlds, so its generations cost fewer
evaluations than CMA-ES's),
median and range over seeds; the final choice's score in the held-out worlds, where a
stage makes one (the same worlds for a seed's two runs); the median and range of the
stage's jump metrics at the training timestep and the finest one; each final best's
jump metrics at the training timestep; and its fidelity-gate verdict. Plots best-so-far
against evaluations for every run. Prints Markdown.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from locustjump import evaluate, fidelity, runs, study  # noqa: E402
from locustjump.config import STAGES  # noqa: E402


def curve(run: Path, stage: str, cfg) -> tuple[np.ndarray, np.ndarray]:
    """(evaluations so far, best fitness so far) after each generation of a stage."""
    return study.curve(run, stage, cfg)


def spread(values) -> str:
    return f"{np.median(values):.3g} [{min(values):.3g}, {max(values):.3g}]"


# the jump metrics each stage is judged by, at the training timestep and the finest (a
# landing trial's first jump is its frozen take-off's: what the landing adds is whether
# it hops or bounces again, and whether it stays upright)
STAGE_METRICS = {
    "takeoff": ("first_jump_bl", "takeoff_speed_mps", "min_up"),
    "landing": ("n_jumps", "bounces", "min_up"),
    "compose": ("n_jumps", "mean_jump_bl", "min_up"),
}


def metrics_table(data: list[dict], stages: list[str]) -> str:
    """Median [min, max] over seeds of each stage's jump metrics, per optimiser, at the
    training timestep / the finest replayed."""
    lines = [
        "| stage | optimiser | seeds | metric | at dt: median [min, max] | at the finest dt |",
        "|---|---|---:|---|---|---|",
    ]
    for stage in stages:
        for opt in ("rcga", "cmaes"):
            mine = [d for d in data if d["stage"] == stage and d["optimizer"] == opt]
            if not mine:
                continue
            for key in STAGE_METRICS[stage]:
                coarse = spread([d["at_dt"][key] for d in mine])
                fine = spread([d["at_finest"][key] for d in mine])
                lines.append(f"| {stage} | {opt} | {len(mine)} | {key} | {coarse} | {fine} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("png", type=Path)
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--stages", nargs="+", choices=STAGES, default=STAGES, help="only these stages (default: all)")
    args = ap.parse_args()
    data = []
    for run in args.runs:
        cfg = runs.read_config(run)
        _, genomes = evaluate.load_run(run)
        for stage in args.stages:
            if not runs.stage_done(run, stage):
                continue
            evals, best = curve(run, stage, cfg)
            gate = fidelity.replays(cfg, stage, genomes)
            data.append(
                {
                    "run": run.name,
                    "optimizer": cfg.optimizer_kind(stage),
                    "seed": cfg.seed,
                    "stage": stage,
                    "evals": evals.tolist(),
                    "best": best.tolist(),
                    "at_dt": gate[1],
                    "at_finest": gate[max(gate)],
                    # the final choice's score in held-out worlds (the same for a seed's two runs), if made
                    "held_out": runs.read_result(run, stage).get("selected", {}).get("score"),
                    "failures": fidelity.failures(stage, gate),
                }
            )
    stages = [s for s in STAGES if any(d["stage"] == s for d in data)]
    fig, axes = plt.subplots(1, len(stages), figsize=(4.4 * len(stages), 3.4), squeeze=False)
    colors = {"rcga": "tab:blue", "cmaes": "tab:red"}
    print(
        "| stage | optimiser | budget (evaluations) | best fitness: median [min, max] | "
        "final choice in held-out worlds | seeds passing the gate |"
    )
    print("|---|---|---:|---|---|---|")
    for ax, stage in zip(axes[0], stages, strict=True):
        rows = [d for d in data if d["stage"] == stage]
        budget = min(d["evals"][-1] for d in rows)
        for opt in ("rcga", "cmaes"):
            mine = [d for d in rows if d["optimizer"] == opt]
            if not mine:
                continue
            at = [max(b for e, b in zip(d["evals"], d["best"], strict=True) if e <= budget) for d in mine]
            passing = [f"s{d['seed']}" for d in mine if not d["failures"]]
            held = [d["held_out"] for d in mine]
            print(
                f"| {stage} | {opt} | {budget:,} | {np.median(at):.4g} [{min(at):.4g}, {max(at):.4g}] | "
                f"{spread(held) if None not in held else '-'} | "
                f"{len(passing)} of {len(mine)} ({', '.join(passing) or 'none'}) |"
            )
            for d in mine:
                ax.plot(d["evals"], d["best"], color=colors[opt], alpha=0.8, label=f"{opt} s{d['seed']}")
        ax.set_title(stage)
        ax.set_xlabel("evaluations")
        ax.set_ylabel("best fitness so far")
        ax.grid(alpha=0.3)
        if stage == "landing":
            ax.set_yscale("symlog", linthresh=1.0)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.png, dpi=90)
    print()
    print(metrics_table(data, stages))
    print()
    print("| run | stage | first jump (BL) | speed (m/s) | jumps | mean jump (BL) | min S_y | overturned | gate |")
    print("|---|---|---:|---:|---:|---:|---:|---|---|")
    for d in data:
        r = d["at_dt"]
        print(
            f"| {d['run']} | {d['stage']} | {r['first_jump_bl']:.2f} | {r['takeoff_speed_mps']:.2f} | {r['n_jumps']} | "
            f"{r['mean_jump_bl']:.2f} | {r['min_up']:.2f} | {'yes' if r['overturned'] else 'no'} | "
            f"{'pass' if not d['failures'] else 'FAIL: ' + '; '.join(d['failures'])} |"
        )
    if args.json:
        args.json.write_text(json.dumps(data, indent=1))


if __name__ == "__main__":
    main()
