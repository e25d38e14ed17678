"""The fidelity gate: does a controller's gait survive a finer physics timestep?

Each controller is replayed at the training timestep and at finer ones (the
timestep divided by each factor), and its jump metrics are compared with the
finest replay, which stands in for converged physics. A gait whose numbers move
with the timestep is an artefact of the integrator, not a gait.

The bars (one source of truth, used by `locustjump fidelity` and the tests); the
training timestep's figures are judged against the finest's; those between are
shown, not judged:
  take-off  take-off speed and first-jump distance within TAKEOFF_TOL of the finest,
            and so is the torso's turn over the trial (a steering take-off's turn),
            or within TURN_FLOOR_DEG of it, for the straight jumps that barely turn;
            the same upright verdict (S_y >= fitness.TAKEOFF_UPRIGHT all trial long,
            what the robust take-off fitness pays for) and the same overturned
            verdict at every timestep: a gait upright only at the training step
            is an exploit too
  landing   the same as take-off, for its first jump (the frozen take-off)
  compose   jump count and mean jump distance within COMPOSE_TOL of the finest, and
            the same overturned verdict at every timestep
The engine axis (`locustjump fidelity --engine warp`) holds a replay in MuJoCo Warp
(float32) against C MuJoCo's at the training timestep, under the same bars.
"""

from __future__ import annotations

import dataclasses

from locustjump import evaluate
from locustjump.config import TASK_STAGES, Config
from locustjump.fitness import TAKEOFF_UPRIGHT

FACTORS = (1, 2, 4)  # timestep divisors: the training step, half and a quarter of it
TAKEOFF_TOL = 0.10
COMPOSE_TOL = 0.15
TURN_FLOOR_DEG = 2.0  # a trial's turn may differ by this much, whatever TAKEOFF_TOL allows
COLUMNS = (
    "takeoff_speed_mps",
    "first_jump_bl",
    "apex_bl",
    "n_jumps",
    "mean_jump_bl",
    "turn_deg",
    "min_up",
    "overturned",
)
# a goal-directed stage: its success rate may differ by 2 of 20 targets, its mean distance by COMPOSE_TOL
TASK_COLUMNS = ("success_rate", "mean_distance_bl", "median_path_over_straight", "overturns", "overturned")
TASK_SUCCESS_TOL = 0.10

# The bar a shipped controller must clear, beyond the gate (issue 13), at every
# timestep the gate replays. One definition: the pretrained tests use it.
SHIPPED_TAKEOFF_MIN_BL = 1.0  # first jump, body lengths
SHIPPED_COMPOSE_MIN_JUMPS = 15  # in the 3000-step trial
SHIPPED_COMPOSE_MIN_FADE = 0.5  # last three jumps / first three


def summary(m: dict) -> dict:
    """The gate's columns from a replay's jump metrics (evaluate.replay)."""
    jumps = m["jumps"]
    first = jumps[0] if jumps else None
    return {
        "takeoff_speed_mps": first["takeoff_speed_mps"] if first else 0.0,
        "first_jump_bl": first["distance_bl"] if first else 0.0,
        "apex_bl": max((j["apex_bl"] for j in jumps), default=0.0),
        "n_jumps": m["n_jumps"],
        "mean_jump_bl": m["mean_jump_bl"],
        "turn_deg": m["heading_change_deg"],
        "min_up": m["min_up"],
        "overturned": m["overturned"],
        "last3_over_first3": m.get("last3_over_first3"),
        "interval_cv": m["interval_cv"],
        "bounces": m["bounces"],
    }


def at_factor(cfg: Config, factor: int) -> Config:
    """cfg with its physics timestep divided by factor."""
    return dataclasses.replace(cfg, physics=dataclasses.replace(cfg.physics, timestep=cfg.physics.timestep / factor))


def task_summary(report: dict) -> dict:
    """The gate's columns of a goal-directed stage (evaluate.task_report)."""
    s = report["summary"]
    return {
        "success_rate": s["success_rate"],
        "mean_distance_bl": s["mean_distance_bl"],
        "median_path_over_straight": s["median_path_over_straight"],
        "overturns": s["overturns"],
        "overturned": s["overturns"] > 0,
    }


def replays(cfg: Config, stage: str, genomes: dict, factors=FACTORS, command=None) -> dict[int, dict]:
    """{factor: summary} of one controller replayed at each timestep: a goal-directed
    stage on its evaluation targets, a steering take-off at one turn command."""
    if stage in TASK_STAGES:
        return {f: task_summary(evaluate.task_report(at_factor(cfg, f), stage, genomes)[0]) for f in factors}
    return {f: summary(evaluate.replay(at_factor(cfg, f), stage, genomes, command=command)[0]) for f in factors}


def engine_replays(cfg: Config, stage: str, genomes: dict, rows: dict | None = None, command=None) -> dict:
    """{engine: summary} of one controller at its training timestep, in C MuJoCo and in
    MuJoCo Warp (float32, on eval.device). rows: replays()'s, whose dt/1 row is C MuJoCo's."""
    if stage in TASK_STAGES:
        raise ValueError(f"the engine axis replays take-off, landing and compose controllers, not {stage}")
    c = rows[1] if rows and 1 in rows else summary(evaluate.replay(cfg, stage, genomes, command=command)[0])
    return {"mujoco": c, "warp": summary(evaluate.replay(cfg, stage, genomes, command=command, engine="warp")[0])}


def engine_failures(stage: str, rows: dict) -> list[str]:
    """The gate's bars between the engines: Warp's replay held against C MuJoCo's."""
    return failures(stage, rows, test="warp", ref="mujoco", label=str)


def _off_by(value: float, reference: float) -> float:
    """Relative difference; two zeros agree, a zero against a value is 100% off."""
    if reference == value:
        return 0.0
    return abs(value - reference) / max(abs(reference), 1e-12)


def failures(stage: str, rows: dict, test=None, ref=None, label=lambda f: f"dt/{f}") -> list[str]:
    """What breaks the stage's bars, one line each; empty when the gait holds. rows:
    {factor: summary}, the training timestep's (test; default the smallest key) held
    against the finest's (ref; default the largest). The engine axis passes
    {engine: summary} and names both (engine_failures)."""
    test = min(rows) if test is None else test
    finest = max(rows) if ref is None else ref
    ref = rows[finest]
    out = []

    def within(key: str, tol: float) -> None:  # the training timestep against the finest
        f = test
        off = _off_by(rows[f][key], ref[key])
        if off > tol:
            out.append(
                f"{key} at {label(f)}: {rows[f][key]:.4g} vs {ref[key]:.4g} at {label(finest)} "
                f"({100 * off:.0f}% > {tol:.0%})"
            )

    def same_verdict(name: str, verdict) -> None:
        verdicts = {f: verdict(row) for f, row in rows.items()}
        if len(set(verdicts.values())) > 1:
            out.append(
                f"{name} differs: " + ", ".join(f"{label(f)} {'yes' if v else 'no'}" for f, v in verdicts.items())
            )

    if stage in ("takeoff", "landing"):
        within("takeoff_speed_mps", TAKEOFF_TOL)
        within("first_jump_bl", TAKEOFF_TOL)
        # (rows stored before the turn was gated have none)
        if stage == "takeoff" and "turn_deg" in ref and abs(rows[test]["turn_deg"] - ref["turn_deg"]) > TURN_FLOOR_DEG:
            within("turn_deg", TAKEOFF_TOL)
        same_verdict(f"upright (min S_y >= {TAKEOFF_UPRIGHT})", lambda row: row["min_up"] >= TAKEOFF_UPRIGHT)
    if stage == "compose":
        within("n_jumps", COMPOSE_TOL)
        within("mean_jump_bl", COMPOSE_TOL)
    if stage in TASK_STAGES:
        f = test
        off = abs(rows[f]["success_rate"] - ref["success_rate"])
        if off > TASK_SUCCESS_TOL + 1e-12:
            out.append(
                f"success_rate at {label(f)}: {rows[f]['success_rate']:.2f} vs {ref['success_rate']:.2f} "
                f"at {label(finest)} "
                f"({off:.2f} > {TASK_SUCCESS_TOL})"
            )
        within("mean_distance_bl", COMPOSE_TOL)
    same_verdict("overturned", lambda row: row["overturned"])
    return out


def table(results: list[dict]) -> str:
    """Markdown: one row per controller and timestep, then the verdict; the
    goal-directed stages in a table of their own columns."""
    out = []
    for columns in (COLUMNS, TASK_COLUMNS):
        some = [r for r in results if (r["stage"] in TASK_STAGES) == (columns is TASK_COLUMNS)]
        if some:
            out.append(_table(some, columns))
    return "\n\n".join(out)


def _cell(v) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if v is None:
        return "-"
    return f"{v:.3f}" if isinstance(v, float) else str(v)


def _table(results: list[dict], columns) -> str:
    lines = ["| controller | stage | dt | " + " | ".join(columns) + " | gate |", "|---" * (len(columns) + 4) + "|"]
    for r in results:
        for f, row in r["rows"].items():
            cells = [_cell(row[c]) for c in columns]
            verdict = ("pass" if not r["failures"] else "FAIL") if f == max(r["rows"]) else ""
            lines.append(f"| {r['name']} | {r['stage']} | dt/{f} | " + " | ".join(cells) + f" | {verdict} |")
        if r.get("engines"):  # the engine axis: Warp at the training timestep, against dt/1 above
            cells = [_cell(r["engines"]["warp"][c]) for c in columns]
            verdict = "pass" if not r["engine_failures"] else "FAIL"
            lines.append(f"| {r['name']} | {r['stage']} | dt/1 warp | " + " | ".join(cells) + f" | {verdict} |")
    return "\n".join(lines)


def shipped_shortfalls(stage: str, rows: dict[int, dict]) -> list[str]:
    """Where a controller misses the shipped bar at any of the replayed timesteps,
    one line each; the gate's own failures are not repeated here."""
    out = []
    for f, r in rows.items():
        if stage == "takeoff":
            if r["first_jump_bl"] < SHIPPED_TAKEOFF_MIN_BL:
                out.append(f"dt/{f}: first jump {r['first_jump_bl']:.3f} BL < {SHIPPED_TAKEOFF_MIN_BL}")
            if r["min_up"] < TAKEOFF_UPRIGHT:
                out.append(f"dt/{f}: min S_y {r['min_up']:.3f} < {TAKEOFF_UPRIGHT}")
        if stage == "compose":
            if r["n_jumps"] < SHIPPED_COMPOSE_MIN_JUMPS:
                out.append(f"dt/{f}: {r['n_jumps']} jumps < {SHIPPED_COMPOSE_MIN_JUMPS}")
            if r["overturned"]:
                out.append(f"dt/{f}: overturned")
            fade = r["last3_over_first3"]
            if fade is None:
                out.append(f"dt/{f}: fewer than 6 jumps, so no last three / first three")
            elif fade < SHIPPED_COMPOSE_MIN_FADE:
                out.append(f"dt/{f}: last three / first three {fade:.3f} < {SHIPPED_COMPOSE_MIN_FADE}")
    return out
