"""Matplotlib figures: filmstrip, trajectory locus (the paper's Fig. 7), fitness curves, robustness."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from locustjump.metrics import Trajectory, flights, min_flight_steps  # noqa: E402


def frame_labels(times: list[float], names: list[str] | None = None, decimals: int = 2) -> list[str]:
    """The caption under each frame: its time, under its name where it has one."""
    names = names or [""] * len(times)
    return [
        f"{n}\nt = {t:.{decimals}f} s" if n else f"t = {t:.{decimals}f} s" for t, n in zip(times, names, strict=True)
    ]


def filmstrip(path: Path, images: list, labels: list[str], title: str) -> list[str]:
    """Save the frames side by side, each captioned; returns the captions as drawn."""
    n = len(images)
    fig, axes = plt.subplots(1, n, figsize=(2.2 * n, 2.3))
    axes = np.atleast_1d(axes)
    for ax, img, label in zip(axes, images, labels, strict=True):
        ax.imshow(img)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_xlabel(label, fontsize=10)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=90, bbox_inches="tight", pad_inches=0.08)  # tight: a two-line caption is not cut off
    drawn = [ax.get_xlabel() for ax in axes]
    plt.close(fig)
    return drawn


def locus_data(traj: Trajectory, i: int = 0) -> dict:
    """What the trajectory plot draws, in metres: the torso's height against its
    forward distance from the start, touchdowns, and the upper ANN's switches."""
    x = traj.pos[i, :, 0] - traj.pos[i, 0, 0]
    z = traj.pos[i, :, 2]
    touch = [e for _, e in flights(traj.contacts[i] == 0, min_flight_steps(traj.dt))]
    ch = traj.choice[i]
    k = np.flatnonzero(np.diff(ch) != 0) + 1  # step k starts with the new choice
    return {
        "x": x,
        "z": z,
        "touchdowns": np.array(touch, dtype=int),
        "to_takeoff": k[ch[k] == 0],
        "to_landing": k[ch[k] == 1],
    }


def trajectory(path: Path, traj: Trajectory, title: str, i: int = 0) -> dict:
    """Save the locus plot; returns the (x, y) data of every line as drawn, by label."""
    d = locus_data(traj, i)
    fig, ax = plt.subplots(figsize=(10, 3.2))
    ax.plot(d["x"], d["z"], color="0.2", lw=1.2, label="torso")
    if d["touchdowns"].size:
        ax.plot(d["x"][d["touchdowns"]], d["z"][d["touchdowns"]], "o", ms=4, color="tab:red", label="touchdown")
    if d["to_takeoff"].size:
        ax.plot(
            d["x"][d["to_takeoff"]],
            d["z"][d["to_takeoff"]],
            "^",
            ms=6,
            color="tab:green",
            label="switch to take-off ANN",
        )
    if d["to_landing"].size:
        ax.plot(
            d["x"][d["to_landing"]], d["z"][d["to_landing"]], "v", ms=6, color="tab:blue", label="switch to landing ANN"
        )
    ax.set_xlabel("distance travelled, forward (m)")
    ax.set_ylabel("torso height (m)")
    ax.set_title(title)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8, ncols=4)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    drawn = {line.get_label(): np.asarray(line.get_xydata()) for line in ax.lines}
    plt.close(fig)
    return drawn


def fitness_curves(path: Path, metrics_by_stage: dict) -> None:
    stages = [s for s, rows in metrics_by_stage.items() if rows]
    fig, axes = plt.subplots(1, len(stages), figsize=(4.2 * len(stages), 3.2), squeeze=False)
    for ax, stage in zip(axes[0], stages, strict=True):
        rows = metrics_by_stage[stage]
        g = [r["generation"] for r in rows]
        for key, color in (("best", "tab:red"), ("mean", "tab:blue"), ("worst", "0.6")):
            ax.plot(g, [r[key] for r in rows], color=color, label=key)
        ax.set_title(stage)
        ax.set_xlabel("generation")
        ax.set_ylabel("fitness E")
        ax.grid(alpha=0.3)
        if stage == "landing":
            ax.set_yscale("symlog", linthresh=1.0)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def robustness(path: Path, panels: list[dict], title: str, bar_jumps: int | None = None) -> dict:
    """One panel per parameter (locustjump.robustness.panels): the jump count (left
    axis) and the mean jump (right axis) against the value, overturned trials crossed
    in red, the nominal value dotted, and the bar's jump count dashed where given.
    Returns the (x, y) data of every line drawn, by panel title and label."""
    cols = min(3, len(panels))
    nrows = -(-len(panels) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.4 * cols, 3.1 * nrows), squeeze=False)
    drawn = {}
    for ax, p in zip(axes.flat, panels, strict=False):
        x = np.asarray(p["x"], dtype=float)
        jumps = np.asarray(p["jumps"], dtype=float)
        over = np.asarray(p["overturned"], dtype=bool)
        right = ax.twinx()
        ax.plot(x, jumps, "o-", color="tab:blue", label="jumps")
        right.plot(x, p["mean_jump_bl"], "s--", color="tab:orange", label="mean jump (body lengths)")
        if over.any():
            ax.plot(x[over], jumps[over], "x", ms=11, mew=2.5, color="tab:red", label="overturned")
        if bar_jumps is not None:
            ax.axhline(bar_jumps, color="0.5", lw=0.8, ls="--", label=f"bar: {bar_jumps} jumps")
        ax.axvline(p["nominal"], color="0.6", lw=0.8, ls=":")
        if p.get("log2"):
            ax.set_xscale("log", base=2)
            ax.set_xticks(x, [f"dt/{v:g}" for v in x])
            ax.minorticks_off()
        ax.set_xlabel(p["title"])
        ax.set_ylabel("jumps", color="tab:blue")
        right.set_ylabel("mean jump (BL)", color="tab:orange")
        ax.set_ylim(bottom=0, top=max(1.0, jumps.max() * 1.15, (bar_jumps or 0) * 1.15))
        right.set_ylim(bottom=0, top=max(0.1, float(np.max(p["mean_jump_bl"])) * 1.15))
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(alpha=0.3)
        drawn[p["title"]] = {line.get_label(): np.asarray(line.get_xydata()) for line in ax.lines + right.lines}
    for ax in axes.flat[len(panels) :]:
        ax.set_visible(False)
    handles = {}
    for a in fig.axes:  # one legend for the figure: every label once
        for h, label in zip(*a.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    fig.legend(handles.values(), handles.keys(), loc="lower center", ncols=len(handles), fontsize=8)
    fig.suptitle(title, fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return drawn


def target_paths(path: Path, traj: Trajectory, report: dict, title: str) -> dict:
    """Top-down view of a goal-directed stage's evaluation: each trial's torso path
    from the start (a triangle, facing +x) to where it ended, its target (a star;
    a moving light's path dashed), reached ones in colour, missed ones grey.
    Returns the (x, y) data of every path as drawn, by target index."""
    fig, ax = plt.subplots(figsize=(6.4, 6.0))
    drawn = {}
    for i, row in enumerate(report["targets"]):
        colour = plt.cm.viridis(i / max(1, len(report["targets"]) - 1)) if row["reached"] else "0.65"
        xy = traj.pos[i, :, :2]
        (line,) = ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.0)
        drawn[i] = np.asarray(line.get_xydata())
        tgt = traj.target[i]
        if report["moving"]:
            ax.plot(tgt[:, 0], tgt[:, 1], "--", color=colour, lw=0.8)
        ax.plot(tgt[-1, 0], tgt[-1, 1], "*", ms=11, color=colour, mec="k", mew=0.4)
        ax.plot(xy[-1, 0], xy[-1, 1], "o", ms=3, color=colour)
    ax.plot([0.0], [0.0], ">", ms=10, color="k", label="start, facing +x")
    s = report["summary"]
    ax.set_title(f"{title}\nreached {s['reached']} of {s['targets']}, overturns {s['overturns']}", fontsize=10)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return drawn
