"""PPO beside the RCGA and CMA-ES on the take-off, against simulated control steps.

usage: python3 scripts/rl_vs_evolution.py OUT.png --ppo PPO_OUT... --runs RUN...
PPO_OUT: folders of examples/ppo_takeoff.py (progress.csv: the deterministic policy's
fitness in the nominal world every so many steps). RUN: take-off run folders; an
evaluation costs takeoff.steps control steps in each of its worlds, and the curve is
the best fitness so far (the worst of the worlds, as training scored it). Prints
Markdown: per run the control steps spent, the best fitness, and the final
controller replayed in the nominal world (fitness, first jump, min S_y).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from compare_optimizers import curve  # noqa: E402

from locustjump import evaluate, fidelity  # noqa: E402


def ppo_curve(folder: Path) -> tuple[np.ndarray, np.ndarray, dict]:
    with open(folder / "progress.csv") as f:
        rows = list(csv.DictReader(f))
    steps = np.array([int(r["control_steps"]) for r in rows])
    fit = np.array([float(r["fitness"]) for r in rows])
    return steps, fit, rows[-1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--ppo", type=Path, nargs="+", default=[])
    ap.add_argument("--runs", type=Path, nargs="+", default=[])
    args = ap.parse_args()
    fig, ax = plt.subplots(figsize=(7, 4))
    print(
        "| controller | control steps | best fitness in training | nominal world: fitness / first jump (BL) / min S_y |"
    )
    print("|---|---:|---:|---|")
    colours = {"rcga": "tab:blue", "cmaes": "tab:orange"}
    for run in args.runs:
        cfg, genomes = evaluate.load_run(run)
        evals, best = curve(run, "takeoff", cfg)
        steps = evals * cfg.takeoff.steps * cfg.worlds.count
        ax.plot(steps, best, color=colours[cfg.optimizer_kind("takeoff")], alpha=0.7, lw=1)
        one = dataclasses.replace(cfg, worlds=dataclasses.replace(cfg.worlds, count=1))
        m, _ = evaluate.replay(one, "takeoff", genomes)
        s = fidelity.summary(m)
        print(
            f"| {run.name} ({cfg.optimizer_kind('takeoff')}) | {steps[-1]:,} | {best[-1]:.5f} | "
            f"{m['fitness']:.5f} / {s['first_jump_bl']:.2f} / {s['min_up']:.2f} |"
        )
    for folder in args.ppo:
        steps, fit, last = ppo_curve(folder)
        ax.plot(steps, np.maximum.accumulate(fit), color="tab:green", lw=1.5)
        print(
            f"| {folder.name} (PPO) | {steps[-1]:,} | {fit.max():.5f} (best evaluation) | "
            f"{float(last['fitness']):.5f} / {float(last['first_jump_bl']):.2f} / {float(last['min_up']):.2f} |"
        )
    for name, c in [("RCGA", colours["rcga"]), ("CMA-ES", colours["cmaes"]), ("PPO (nominal world)", "tab:green")]:
        ax.plot([], [], color=c, label=name)
    ax.set_xlabel("simulated control steps")
    ax.set_ylabel("take-off fitness (robust), best so far")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)


if __name__ == "__main__":
    main()
