"""How many of issue 16's goal targets could a steering take-off reach, if every hop
it makes were perfectly steered? A kinematic bound, before hours of compose and goal
evolution are spent on a take-off (no physics here beyond its evaluation).

usage: python3 scripts/turn_reach_bound.py TAKEOFF_RUN [--hops N] [--gain DEG] [--sample K]
           [--what-if DEG,DEG,...] [--dt-divisors 1,2,4] [--planned]
TAKEOFF_RUN: a turning take-off run (takeoff.turn_commands including -1, 0 and 1).
Replayed once per command (as `locustjump evaluate`; at the run's timestep over
each divisor), it gives a hop: where the jump went from the
heading, how far, and how far the torso turned: by touchdown, and by the trial's
end (the take-off ANN still driving). A locust here is a point that hops N times
(default 18, the steerable compose's take-offs in the goal's 1,500 steps at command
0); before each hop a rule sets the command to clip(bearing / DEG, -1, 1), and the
hop's numbers are interpolated between the trained commands. A target counts as
reached once a hop's straight segment passes within goal.reach_bl of it. Printed:
the share reached of the goal's 20 evaluation targets and of K more drawn alike,
with the body turn read at touchdown and at the trial's end, and with --what-if, as
if the command-1 hop turned the torso DEG (-1 the mirror image, in between linear).
With --planned, also the share reached when every hop's command is chosen by a
search over all sequences (planned_hop_to), not by the greedy rule: a target
inside the rule's turning circle may still be reached by first turning away. The
real locust does no better than the planned bound (to within its grid) unless its
landing or its rhythm turns it more.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

from locustjump import evaluate, fidelity, runs, tasks
from locustjump.config import ALL_STAGES

DRAWN_STREAM = 20261224  # the bound's extra targets: apart from training's and evaluation's streams


@dataclasses.dataclass(frozen=True)
class Hops:
    """Measured hops, one per command (ascending): direction from the heading (rad),
    distance (m) and the torso's turn (rad) over the hop."""

    commands: np.ndarray
    direction: np.ndarray
    distance: np.ndarray
    turn: np.ndarray

    def at(self, command: float) -> tuple[float, float, float]:
        return tuple(float(np.interp(command, self.commands, v)) for v in (self.direction, self.distance, self.turn))


def segment_distance(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> float:
    """The closest distance from point p to the segment a-b (2-D)."""
    return float(segment_distances(a[None], b[None], p)[0])


def hop_to(target: np.ndarray, hops: Hops, n_hops: int, gain: float, reach: float) -> int | None:
    """The hop (1-based) on which a rule-steered locust starting at the origin facing
    +x first passes within `reach` m of target (2,), or None within n_hops."""
    pos, heading = np.zeros(2), 0.0
    if np.hypot(*target) < reach:
        return 0
    for k in range(1, n_hops + 1):
        bearing = float(tasks.wrap_angle(np.arctan2(target[1] - pos[1], target[0] - pos[0]) - heading))
        direction, distance, turn = hops.at(float(np.clip(bearing / gain, -1.0, 1.0)))
        a = heading + direction
        nxt = pos + distance * np.array([np.cos(a), np.sin(a)])
        if segment_distance(pos, nxt, target) < reach:
            return k
        pos, heading = nxt, heading + turn
    return None


def reached_share(targets: np.ndarray, hops: Hops, n_hops: int, gain: float, reach: float) -> float:
    return float(np.mean([hop_to(t, hops, n_hops, gain, reach) is not None for t in targets]))


PLAN_COMMANDS = 9  # commands a planned hop chooses among, evenly over [-1, 1]
PLAN_CELL_M = 0.01  # the planner's grid: positions this close ...
PLAN_CELL_RAD = np.deg2rad(3.0)  # ... and headings this close count as one state


def segment_distances(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The closest distance from point p to each segment a-b ((n, 2) each) at once."""
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(length2 > 0, length2, 1.0), 0.0, 1.0)
    return np.hypot(*(a + t[:, None] * ab - p).T)


def planned_hop_to(target: np.ndarray, hops: Hops, n_hops: int, reach: float) -> int | None:
    """As hop_to, but each hop's command chosen by a search over every sequence of
    PLAN_COMMANDS commands (states on a grid of PLAN_CELL_M and PLAN_CELL_RAD merged,
    those too far to reach the target in the hops left dropped): what perfect
    planning, not only a greedy rule, could reach with these hops."""
    if np.hypot(*target) < reach:
        return 0
    moves = [hops.at(u) for u in np.linspace(-1.0, 1.0, PLAN_COMMANDS)]
    longest = max(m[1] for m in moves)
    states = np.zeros((1, 3))  # x, y, heading
    for k in range(1, n_hops + 1):
        grown = []
        for direction, distance, turn in moves:
            a = states[:, 2] + direction
            nxt = states[:, :2] + distance * np.stack([np.cos(a), np.sin(a)], axis=1)
            if (segment_distances(states[:, :2], nxt, target) < reach).any():
                return k
            grown.append(np.column_stack([nxt, states[:, 2] + turn]))
        states = np.concatenate(grown)
        near = np.hypot(*(states[:, :2] - target).T) < (n_hops - k) * longest + reach
        states = states[near]
        cells = np.round(states[:, :2] / PLAN_CELL_M).astype(np.int64) + 2**20  # 21 bits each: within +-10 km
        turns = np.round(np.mod(states[:, 2], 2 * np.pi) / PLAN_CELL_RAD).astype(np.int64)
        keys = (cells[:, 0] << 42) | (cells[:, 1] << 21) | turns
        states = states[np.unique(keys, return_index=True)[1]]
        if not len(states):
            return None
    return None


def planned_share(targets: np.ndarray, hops: Hops, n_hops: int, reach: float) -> float:
    return float(np.mean([planned_hop_to(t, hops, n_hops, reach) is not None for t in targets]))


def measured_hops(cfg, genomes: dict) -> tuple[dict[str, Hops], float]:
    """({"touchdown": ..., "end": ...}, the body length in m): the take-off's hops, one
    replay per trained command (as `locustjump evaluate RUN`), the body turn read at
    its first touchdown and at the trial's end."""
    rows = [evaluate.replay(cfg, "takeoff", genomes, command=u)[0] for u in sorted(cfg.stage_commands("takeoff"))]
    rows = [r for r in rows if r["jumps"]]
    if len(rows) < 2:
        sys.exit("turn_reach_bound.py: the take-off jumps at fewer than two of its turn commands")
    first = [r["jumps"][0] for r in rows]
    common = {
        "commands": np.array([r["command"] for r in rows]),
        "direction": np.deg2rad([j["direction_deg"] for j in first]),
        "distance": np.array([j["distance_m"] for j in first]),
    }
    return {
        "touchdown": Hops(**common, turn=np.deg2rad([j["heading_change_deg"] for j in first])),
        "end": Hops(**common, turn=np.deg2rad([r["heading_change_deg"] for r in rows])),
    }, rows[0]["body_length_m"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--hops", type=int, default=18)
    ap.add_argument("--gain", type=float, default=30.0, help="degrees of bearing for a full command")
    ap.add_argument("--sample", type=int, default=500, help="more targets drawn as the goal's")
    ap.add_argument("--what-if", default="", help="body turns (deg) of the command-1 hop to try instead")
    ap.add_argument("--dt-divisors", default="1", help="replay the take-off at the timestep over each")
    ap.add_argument("--planned", action="store_true", help="also the share a perfect planner reaches")
    args = ap.parse_args()
    if args.hops < 1 or args.gain <= 0 or args.sample < 0:
        sys.exit("turn_reach_bound.py: --hops must be >= 1, --gain > 0 and --sample >= 0")
    try:
        what_if = [float(d) for d in args.what_if.split(",")] if args.what_if else []
        divisors = [int(k) for k in args.dt_divisors.split(",")]
    except ValueError:
        sys.exit("turn_reach_bound.py: --what-if and --dt-divisors must be numbers separated by commas")
    if min(divisors) < 1:
        sys.exit("turn_reach_bound.py: --dt-divisors must be >= 1")
    try:
        cfg, genomes = evaluate.load_run(args.run)
    except (runs.RunError, OSError) as e:
        sys.exit(f"turn_reach_bound.py: {e}")
    if "takeoff" not in genomes or len(cfg.stage_commands("takeoff")) < 2:
        sys.exit(f"turn_reach_bound.py: {args.run} has no finished take-off trained on turn commands")
    measured = {}
    for k in divisors:
        hops, body_length = measured_hops(fidelity.at_factor(cfg, k), genomes)
        measured.update({f"{at}, dt/{k}": h for at, h in hops.items()})
    for deg in what_if:
        h = measured[f"touchdown, dt/{divisors[0]}"]
        measured[f"what if {deg:g}"] = dataclasses.replace(h, turn=np.deg2rad(deg) * h.commands)
    reach = cfg.goal.reach_bl * body_length
    evaluation = tasks.eval_targets(cfg.goal, ALL_STAGES.index("goal")).start
    drawn = tasks.draw(cfg.goal, np.random.default_rng(DRAWN_STREAM), args.sample).start
    print(f"{args.run}: a point hopping {args.hops} times, steered by clip(bearing / {args.gain:g} deg, -1, 1)")
    planned = f" planned: evaluation targets | {args.sample} drawn |" if args.planned else ""
    print(
        "| body turn read at | hops: command: direction (deg), distance (BL), turn (deg) | "
        f"evaluation targets reached | {args.sample} drawn |{planned}"
    )
    print("|---|---|---|---|" + ("---|---|" if args.planned else ""))
    for at, hops in measured.items():
        rows = ", ".join(
            f"{c:+g}: {np.rad2deg(d):+.1f}, {m / body_length:.2f}, {np.rad2deg(t):+.1f}"
            for c, d, m, t in zip(hops.commands, hops.direction, hops.distance, hops.turn, strict=True)
        )
        ev = reached_share(evaluation, hops, args.hops, np.deg2rad(args.gain), reach)
        dr = reached_share(drawn, hops, args.hops, np.deg2rad(args.gain), reach) if args.sample else float("nan")
        line = f"| {at} | {rows} | {100 * ev:.0f}% | {100 * dr:.0f}% |"
        if args.planned:
            pe = planned_share(evaluation, hops, args.hops, reach)
            pd = planned_share(drawn, hops, args.hops, reach) if args.sample else float("nan")
            line += f" {100 * pe:.0f}% | {100 * pd:.0f}% |"
        print(line)


if __name__ == "__main__":
    main()
