"""`locustjump robustness`: replay a controller in changed worlds, one parameter at a time.

Every point of GRID is the nominal world with one parameter changed: ground
friction, payload, actuator strength, slope, the hind joints' start posture
(locustjump.worlds), or the physics timestep. All the worlds run in one batch
(one simulation per world, mujoco.batch.Batch.expand), each keeping its own
trajectory; a timestep needs a model of its own, so each finer one is a replay
of its own. Per point: the jump metrics (metrics.jump_metrics, with that world's
gravity) and the stage's fitness.

The robustness bar (BAR_*, one definition, used by the command, the report and
the tests) asks the compose controller for at least BAR_MIN_JUMPS jumps, never
overturned, at each of BAR_POINTS.

The sampled part (sample) changes every parameter at once: worlds drawn stratified
over the training ranges ([randomize], from a stream neither training nor the final
choice draws), and how often the controller stays upright in them. A gait can pass
every one-at-a-time point and still tip in a few per cent of such worlds.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path

import numpy as np

from locustjump import creature as creature_mod
from locustjump import experiments, fidelity, rollout, runs, worlds
from locustjump.backends.batch import BatchBackend
from locustjump.config import Config, RandomizeConfig, load
from locustjump.fitness import TAKEOFF_UPRIGHT
from locustjump.metrics import jump_metrics
from locustjump.report import plots

# The grid: values per parameter, each replayed with all others nominal. Units: friction
# and strength are factors, payload a fraction of the torso's mass, slope_deg degrees
# (positive downhill), start_posture rad on both hind joints, timestep_divisor divides
# the physics timestep (fidelity.at_factor).
GRID: dict[str, tuple] = {
    "friction": (0.6, 0.8, 1.0, 1.25, 1.5),
    "payload": (0.0, 0.1, 0.2, 0.3),
    "strength": (0.7, 0.8, 0.9, 1.0, 1.1),
    "slope_deg": (-5.0, -2.5, 0.0, 2.5, 5.0),
    "start_posture": (0.0, 0.005, 0.01, 0.02),
    "timestep_divisor": (1, 2, 4),
}
NOMINAL = {
    "friction": 1.0,
    "payload": 0.0,
    "strength": 1.0,
    "slope_deg": 0.0,
    "start_posture": 0.0,
    "timestep_divisor": 1,
}
NAMES = {"slope_deg": "slope", "start_posture": "start posture", "timestep_divisor": "timestep"}  # in the bar's lines
TITLES = {
    "friction": "ground friction (x nominal)",
    "payload": "payload (fraction of torso mass)",
    "strength": "actuator strength (x nominal)",
    "slope_deg": "slope (degrees, + downhill)",
    "start_posture": "hind-joint start offset (rad)",
    "timestep_divisor": "physics timestep (dt / divisor)",
}

# The robustness bar (issue 14): the compose controller keeps jumping, upright, in
# mildly changed worlds and at half the timestep.
BAR_STAGE = "compose"
BAR_MIN_JUMPS = 10
BAR_POINTS = (("friction", 0.8), ("friction", 1.25), ("payload", 0.1), ("strength", 0.9), ("timestep_divisor", 2))
# The bar a seed of a study must clear in the nominal world (issue 14; locustjump.study
# judges it, and a final choice may ask it of each held-out world: select_bar = "seed").
SEED_TAKEOFF_MIN_BL = 0.8  # first jump, body lengths, upright throughout
SEED_COMPOSE_MIN_JUMPS = 20  # in the 3000-step trial, never overturned
SEED_COMPOSE_MIN_FADE = 0.5  # last three jumps / first three

COLUMNS = (
    "param",
    "value",
    "jumps",
    "distance BL",
    "mean jump BL",
    "first jump BL",
    "min S_y",
    "overturned",
    "fitness",
)


def value_label(param: str, value) -> str:
    """How a grid value reads in the table and the bar's lines."""
    if param in ("friction", "strength"):
        return f"x{value:g}"
    if param == "payload":
        return f"+{100 * value:g}%"
    if param == "slope_deg":
        return f"{value:+g} deg" if value else "0 deg"
    if param == "start_posture":
        return f"{value:g} rad"
    if param == "timestep_divisor":
        return f"dt/{value:g}"
    raise ValueError(f"unknown robustness parameter '{param}' (known: {', '.join(GRID)})")


def point_name(param: str, value) -> str:
    return f"{NAMES.get(param, param)} {value_label(param, value)}"


def _world(param: str, value) -> worlds.Worlds:
    """The nominal world with one parameter changed (Worlds holds the slope in radians)."""
    w = worlds.nominal(1)
    if param == "slope_deg":
        return dataclasses.replace(w, slope=np.array([np.deg2rad(value)]))
    return dataclasses.replace(w, **{param: np.array([float(value)])})


def _one_world(cfg: Config) -> Config:
    # the fixed worlds (worlds.count) would each add a start offset: one world per point
    return dataclasses.replace(cfg, worlds=dataclasses.replace(cfg.worlds, count=1))


def measure_worlds(cfg: Config, stage: str, genomes: dict, w: worlds.Worlds, steps=None, nthread: int = 0) -> list:
    """Jump metrics and fitness of one trial of `stage` in each world of w, all in one
    batch rollout; list of dicts, one per world."""
    frozen = {s: genomes[s] for s in experiments.needs(stage) if s in genomes}
    exp = experiments.make(_one_world(cfg), stage, frozen)  # its worlds go to the rollout itself
    if steps is not None:
        exp = dataclasses.replace(exp, steps=steps)
    cr = creature_mod.build(cfg.physics)
    n = len(w)
    # not Backend.evaluate: it aggregates over draws and keeps only the first world's trajectory
    policy = exp.policy(np.repeat(genomes[stage][None], n, axis=0))
    traj = BatchBackend(cr, nthread=nthread).rollout(policy, n, exp.steps, None, w)
    if rollout.INTERRUPT.is_set():  # stopped early: not whole trials
        raise KeyboardInterrupt
    fitness = exp.fitness(traj)
    gravity = creature_mod.world_fields(cr, w)["opt.gravity"]  # a slope tilts it: the launch velocity needs it
    return [
        jump_metrics(traj, cr.body_length, i, gravity=gravity[i]) | {"fitness": float(fitness[i])} for i in range(n)
    ]


def check_grid(grid: dict) -> None:
    for param, values in grid.items():
        if param not in GRID:
            raise ValueError(f"unknown robustness parameter '{param}' (known: {', '.join(GRID)})")
        if param == "timestep_divisor" and any(int(v) != v or v < 1 for v in values):
            raise ValueError(f"timestep_divisor: divisors must be whole numbers >= 1, got {list(values)}")


def measure(cfg: Config, stage: str, genomes: dict, grid: dict = GRID, steps=None, nthread: int = 0) -> list:
    """[(param, value, metrics)] for every point of the grid, in its order: the world
    axes in one batch (the nominal world once, shared by every axis and by divisor 1),
    then one replay per finer timestep."""
    check_grid(grid)
    keys: dict = {}  # world -> its index in the batch; every nominal point is one world
    for param, values in grid.items():
        for v in values:
            key = "nominal" if v == NOMINAL[param] else (param, v)
            if param != "timestep_divisor" or key == "nominal":
                keys.setdefault(key, len(keys))
    batch = []
    if keys:
        ws = [worlds.nominal(1) if k == "nominal" else _world(*k) for k in keys]
        w = worlds.Worlds.concat(ws)
        batch = measure_worlds(cfg, stage, genomes, w, steps, nthread)
    out = []
    for param, values in grid.items():
        for v in values:
            key = "nominal" if v == NOMINAL[param] else (param, v)
            if key in keys:
                m = batch[keys[key]]
            else:  # a finer timestep: another model, so a batch of its own
                finer = fidelity.at_factor(cfg, int(v))
                m = measure_worlds(finer, stage, genomes, worlds.nominal(1), steps, nthread)[0]
            out.append((param, v, m))
    return out


def _finite(x: float):
    return x if math.isfinite(x) else None  # JSON has no NaN: a failed trial's fitness is null


def row(param: str, value, m: dict) -> dict:
    """One grid point's figures (a row of the table) from its metrics."""
    s = fidelity.summary(m)
    return {
        "param": param,
        "value": value,
        "label": value_label(param, value),
        "nominal": value == NOMINAL[param],
        "n_jumps": s["n_jumps"],
        "distance_bl": m["distance_bl"],
        "mean_jump_bl": s["mean_jump_bl"],
        "first_jump_bl": s["first_jump_bl"],
        "min_up": m["min_up"],
        "overturned": m["overturned"],
        "overturned_at_s": m["overturned_at_s"],
        "failed": m["failed"],
        "fitness": _finite(m["fitness"]),
    }


def survives(stage: str, trial: dict) -> bool:
    """Does one trial (measure_worlds's) survive its world, as a final choice counts
    (train.select_final)? A compose makes the bar's BAR_MIN_JUMPS jumps without
    overturning; a take-off stays upright throughout (min S_y >= TAKEOFF_UPRIGHT)."""
    if stage == "takeoff":
        return not trial["failed"] and trial["min_up"] >= TAKEOFF_UPRIGHT
    return trial["n_jumps"] >= BAR_MIN_JUMPS and not trial["overturned"]


def seed_bar_shortfalls(stage: str, s: dict) -> list[str]:
    """Where one stage's figures (fidelity.summary's keys) miss the seed bar, one line
    each; empty when they meet it. A take-off jumps SEED_TAKEOFF_MIN_BL first, upright
    throughout; a compose makes SEED_COMPOSE_MIN_JUMPS jumps, never overturned, its
    last three / first three at least SEED_COMPOSE_MIN_FADE."""
    out = []
    if stage == "takeoff":
        if s["first_jump_bl"] < SEED_TAKEOFF_MIN_BL:
            out.append(f"first jump {s['first_jump_bl']:.3f} BL < {SEED_TAKEOFF_MIN_BL}")
        if s["min_up"] < TAKEOFF_UPRIGHT:
            out.append(f"min S_y {s['min_up']:.3f} < {TAKEOFF_UPRIGHT}")
        return out
    if s["n_jumps"] < SEED_COMPOSE_MIN_JUMPS:
        out.append(f"{s['n_jumps']} jumps < {SEED_COMPOSE_MIN_JUMPS}")
    if s["overturned"]:
        out.append("overturned")
    fade = s["last3_over_first3"]
    if fade is None or fade < SEED_COMPOSE_MIN_FADE:
        shown = "fewer than 6 jumps" if fade is None else f"{fade:.3f}"
        out.append(f"last three / first three {shown} < {SEED_COMPOSE_MIN_FADE}")
    return out


def meets_seed_bar(stage: str, trial: dict) -> bool:
    """Does one trial (measure_worlds's) meet the seed bar's own figures in its world?"""
    if trial["failed"]:
        return False
    first = trial["jumps"][0]["distance_bl"] if trial["jumps"] else 0.0
    return not seed_bar_shortfalls(stage, trial | {"first_jump_bl": first})


SELECT_BARS = {"robustness": survives, "seed": meets_seed_bar}  # config.SELECT_BARS: select_bar's


def bar_shortfalls(rows: list[dict]) -> list[str]:
    """Where the rows miss the robustness bar, one line each; empty when they meet it."""
    out = []
    for param, value in BAR_POINTS:
        name = point_name(param, value)
        r = next((r for r in rows if r["param"] == param and math.isclose(r["value"], value)), None)
        if r is None:
            out.append(f"{name}: not replayed")
            continue
        if r["failed"]:
            out.append(f"{name}: the simulation failed (went unstable)")
        if r["n_jumps"] < BAR_MIN_JUMPS:
            out.append(f"{name}: {r['n_jumps']} jumps < {BAR_MIN_JUMPS}")
        if r["overturned"]:
            out.append(f"{name}: overturned at {r['overturned_at_s']:.2f} s")
    return out


def keeps_jumping(r: dict) -> bool:
    """A trial (or grid row) that makes the bar's BAR_MIN_JUMPS jumps, never overturned,
    the simulation stable."""
    return r["n_jumps"] >= BAR_MIN_JUMPS and not r["overturned"] and not r["failed"]


def kept_points(rows: list[dict]) -> int:
    """How many grid points the controller keeps jumping upright at: at least
    BAR_MIN_JUMPS jumps, never overturned, the simulation stable. The bar asks this
    of BAR_POINTS; the whole grid's count says how far past them it goes."""
    return sum(keeps_jumping(r) for r in rows)


SAMPLED_WORLDS = 100  # the sampled part's worlds, by default
SAMPLED_WORST = 5  # the sampled worlds listed, lowest min S_y first
SAMPLED_RANGES_PRESET = "randomized"  # whose ranges a run trained without [randomize] is sampled over


def sampled_ranges(cfg: Config) -> tuple[RandomizeConfig, str]:
    """The ranges the sampled worlds are drawn over, and whose they are: the run's own
    [randomize], or for a run trained without one the randomized preset's."""
    if cfg.randomize.draws:
        return cfg.randomize, "the run's [randomize]"
    return load(SAMPLED_RANGES_PRESET).randomize, f"the {SAMPLED_RANGES_PRESET} preset's [randomize]"


def world_label(w: worlds.Worlds, i: int) -> str:
    """One world's parameters, as the sampled part lists them."""
    return (
        f"friction x{w.friction[i]:.2f}, payload +{100 * w.payload[i]:.0f}%, strength x{w.strength[i]:.2f}, "
        f"start posture {w.start_posture[i]:.4f} rad, pitch {np.rad2deg(w.start_pitch[i]):+.2f} deg, "
        f"slope {np.rad2deg(w.slope[i]):+.2f} deg"
        + (f", femur {np.rad2deg(w.start_femur[i]):+.1f} deg" if w.start_femur[i] else "")
    )


def sampled_summary(trials: list[dict], w: worlds.Worlds, stage: str) -> dict:
    """What the sampled worlds show: the shares upright throughout (min S_y >=
    TAKEOFF_UPRIGHT, stable), overturned, and for the bar's stage kept jumping (the
    bar's BAR_MIN_JUMPS jumps, never overturned, stable); the spread of the jump
    figures; the worst worlds."""
    stable = np.array([not t["failed"] for t in trials])
    min_up = np.array([t["min_up"] for t in trials])
    over = np.array([t["overturned"] for t in trials])
    jumps = np.array([t["n_jumps"] for t in trials])
    upright = [survives("takeoff", t) for t in trials]  # the take-off's rule: upright throughout, stable
    first = np.array([fidelity.summary(t)["first_jump_bl"] for t in trials])

    def spread(v):
        return {"median": float(np.median(v)), "p10": float(np.percentile(v, 10)), "p90": float(np.percentile(v, 90))}

    worst = np.argsort(min_up, kind="stable")[:SAMPLED_WORST]
    return {
        "upright": float(np.mean(upright)),
        "overturned": float(np.mean(over | ~stable)),
        "kept_jumping": float(np.mean([keeps_jumping(t) for t in trials])) if stage == BAR_STAGE else None,
        "first_jump_bl": spread(first),
        "n_jumps": spread(jumps),
        "min_up": spread(min_up),
        "worst": [
            {"world": world_label(w, int(i)), "min_up": float(min_up[i]), "n_jumps": int(jumps[i])} for i in worst
        ],
    }


def sample(cfg: Config, stage: str, genomes: dict, n: int = SAMPLED_WORLDS, steps=None, nthread: int = 0) -> dict:
    """One trial of `stage` in each of n worlds drawn stratified over the training
    ranges (sampled_ranges), all parameters at once, from worlds.SAMPLED_STREAM of the
    run's seed; sampled_summary of them, with the ranges and the count."""
    if n < 1:
        raise ValueError(f"sampled worlds: need at least 1, got {n}")
    ranges, whose = sampled_ranges(cfg)
    r = dataclasses.replace(ranges, draws=n, sampling="stratified")
    w = worlds.draw(r, cfg.seed, stage, 0, stream=worlds.SAMPLED_STREAM)
    trials = measure_worlds(cfg, stage, genomes, w, steps, nthread)
    ranges_shown = {  # JSON's form: lists, not tuples
        k: list(v) if isinstance(v, tuple) else v
        for k, v in dataclasses.asdict(r).items()
        if k not in ("draws", "aggregate", "sampling")
    }
    return {"worlds": n, "ranges": whose, "range_values": ranges_shown, **sampled_summary(trials, w, stage)}


def sampled_lines(s: dict | None) -> list[str]:
    """What the command prints of the sampled part."""
    if s is None:
        return []
    kept = ""
    if s["kept_jumping"] is not None:
        kept = f", kept jumping ({BAR_MIN_JUMPS} jumps, never overturned) in {100 * s['kept_jumping']:.0f}%"
    out = [
        f"in {s['worlds']} worlds drawn over {s['ranges']} ranges, every parameter at once: "
        f"upright throughout (min S_y >= {TAKEOFF_UPRIGHT}) in {100 * s['upright']:.0f}%, "
        f"overturned in {100 * s['overturned']:.0f}%{kept}",
        "  median [10th, 90th percentile]: "
        + "; ".join(
            f"{name} {s[key]['median']:.3g} [{s[key]['p10']:.3g}, {s[key]['p90']:.3g}]"
            for key, name in (("first_jump_bl", "first jump (BL)"), ("n_jumps", "jumps"), ("min_up", "min S_y"))
        ),
    ]
    out += [f"  lowest min S_y {x['min_up']:+.2f} ({x['n_jumps']} jumps): {x['world']}" for x in s["worst"]]
    return out


def bar_text() -> str:
    points = ", ".join(point_name(p, v) for p, v in BAR_POINTS)
    return f"at least {BAR_MIN_JUMPS} jumps, never overturned, at {points}"


def run(
    cfg: Config,
    stage: str,
    genomes: dict,
    source: str = "",
    grid: dict = GRID,
    steps=None,
    nthread: int = 0,
    sampled: int = SAMPLED_WORLDS,
):
    """The robustness replay of one controller, as one JSON-ready dict: the grid, a
    row per point, (for the compose stage) where it misses the bar, and the sampled
    worlds' summary (sampled: how many; 0, none)."""
    if stage not in genomes:
        raise runs.RunError(f"{source or 'controllers'}: no {stage} genome (have: {', '.join(genomes) or 'none'})")
    t0 = time.perf_counter()
    measured = measure(cfg, stage, genomes, grid, steps, nthread)
    rows = [row(p, v, m) for p, v, m in measured]
    drawn = sample(cfg, stage, genomes, sampled, steps, nthread) if sampled else None
    return {
        "source": source,
        "stage": stage,
        "steps": measured[0][2]["steps"] if measured else 0,
        "fitness_kind": getattr(cfg, stage).fitness,
        "body_length_m": measured[0][2]["body_length_m"] if measured else None,
        "grid": {p: list(v) for p, v in grid.items()},
        "rows": rows,
        "bar": {"stage": BAR_STAGE, "min_jumps": BAR_MIN_JUMPS, "points": [list(p) for p in BAR_POINTS]},
        "below_bar": bar_shortfalls(rows) if stage == BAR_STAGE else None,
        "sampled": drawn,
        "wall_s": round(time.perf_counter() - t0, 2),
    }


def cells(r: dict) -> list[str]:
    """A row's table cells, as COLUMNS names them."""
    over = f"yes, at {r['overturned_at_s']:.2f} s" if r["overturned"] else "no"
    if r["failed"]:
        over += " (failed)"
    fitness = "nan" if r["fitness"] is None else f"{r['fitness']:.4g}"
    return [
        r["param"],
        r["label"] + (" (nominal)" if r["nominal"] else ""),
        str(r["n_jumps"]),
        f"{r['distance_bl']:.2f}",
        f"{r['mean_jump_bl']:.3f}",
        f"{r['first_jump_bl']:.3f}",
        f"{r['min_up']:.3f}",
        over,
        fitness,
    ]


def table(result: dict) -> str:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|---" * len(COLUMNS) + "|"]
    lines += ["| " + " | ".join(cells(r)) + " |" for r in result["rows"]]
    return "\n".join(lines)


def bar_lines(result: dict) -> list[str]:
    """What the command prints under the table about the bar."""
    if result["below_bar"] is None:
        return [f"the robustness bar judges the {BAR_STAGE} stage only ({bar_text()})"]
    if not result["below_bar"]:
        return [f"meets the robustness bar: {bar_text()}"]
    return [f"below the robustness bar: {line}" for line in result["below_bar"]]


FILES = ("robustness.json", "robustness.png")


def check_out(out: Path, force: bool) -> None:
    """Refuse, before any replay, to overwrite earlier results unless forced."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise runs.RunError(f"{out}: exists and is not a folder")
    there = [f for f in FILES if (out / f).exists()]
    if there and not force:
        raise runs.RunError(f"{out}: {', '.join(there)} exist; pass --force to replace them, or --out DIR")


def panels(result: dict) -> list[dict]:
    """What the plot draws, one panel per parameter."""
    out = []
    for param in result["grid"]:
        rs = [r for r in result["rows"] if r["param"] == param]
        out.append(
            {
                "title": TITLES[param],
                "x": [r["value"] for r in rs],
                "jumps": [r["n_jumps"] for r in rs],
                "mean_jump_bl": [r["mean_jump_bl"] for r in rs],
                "overturned": [r["overturned"] for r in rs],
                "nominal": NOMINAL[param],
                "log2": param == "timestep_divisor",
            }
        )
    return out


def write(result: dict, out: Path, force: bool = False) -> list[Path]:
    """robustness.json and robustness.png in out."""
    out = Path(out)
    check_out(out, force)
    out.mkdir(parents=True, exist_ok=True)
    runs.atomic_write(out / FILES[0], (json.dumps(result, indent=1) + "\n").encode())
    title = f"{result['source'] or 'controller'}: {result['stage']}, one world parameter changed at a time"
    bar = BAR_MIN_JUMPS if result["stage"] == BAR_STAGE else None
    plots.robustness(out / FILES[1], panels(result), title, bar_jumps=bar)
    return [out / f for f in FILES]
