"""Replay a saved controller and measure its jumps."""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from pathlib import Path

import numpy as np

from locustjump import backends, experiments, rollout, runs
from locustjump import config as config_mod
from locustjump import creature as creature_mod
from locustjump.backends.batch import BatchBackend
from locustjump.backends.reference import rollout_with_qpos
from locustjump.config import ALL_STAGES, ENGINES, PRETRAINED_FILE, PRETRAINED_NAMES, STAGES, TASK_STAGES, Config
from locustjump.metrics import BOUNCE_BL, jump_metrics, target_metrics, target_summary


def load_run(run: Path) -> tuple[Config, dict]:
    """The config and every stage genome a run has (its own or frozen inputs)."""
    run = Path(run)
    if run.exists() and not run.is_dir():
        raise runs.RunError(f"{run}: a file, not a run folder (a controllers file ends in .npz)")
    if not run.is_dir():
        raise runs.RunError(f"{run}: run folder not found")
    cfg = runs.read_config(run)
    genomes = {}
    for stage in ALL_STAGES:
        if runs.stage_done(run, stage) or (run / "inputs" / f"{stage}.npy").exists():
            # a bad file is an error, not a gap
            genomes[stage] = runs.stage_genome(run, stage, experiments.genome_size(cfg, stage))
    return cfg, genomes


def pretrained_path(file: str = PRETRAINED_FILE) -> Path:
    return Path(str(resources.files("locustjump").joinpath("data", file)))


def load_named(name: str) -> tuple[Config, dict, dict, str]:
    """A shipped controller by its --pretrained name: (config, genomes, provenance,
    stage); a name whose file or stage is not installed is a one-line RunError."""
    if name not in PRETRAINED_NAMES:
        raise runs.RunError(f"--pretrained: unknown name '{name}' (known: {', '.join(PRETRAINED_NAMES)})")
    file, stage = PRETRAINED_NAMES[name]
    if file == PRETRAINED_FILE:
        cfg, genomes, provenance = load_pretrained()
        return cfg, genomes, provenance, stage
    path = pretrained_path(file)
    if not path.exists():
        raise runs.RunError(f"--pretrained {name}: not installed ({path.name} is not shipped in this version)")
    cfg, genomes, provenance = load_controllers(path)
    needed = (stage, *experiments.needs(stage))
    if any(s not in genomes for s in needed):
        raise runs.RunError(f"{path}: has no {name} controller (holds: {', '.join(genomes)})")
    return cfg, genomes, provenance, stage


def load_pretrained() -> tuple[Config, dict, dict]:
    path = pretrained_path()
    if not path.exists():
        raise runs.RunError(f"{path}: no pretrained controllers are installed")
    cfg, genomes, provenance = load_controllers(path)
    missing = [s for s in STAGES if s not in genomes]
    if missing:
        raise runs.RunError(f"{path}: lacks the {', '.join(missing)} genome")
    return cfg, genomes, provenance


def load_controllers(path: Path) -> tuple[Config, dict, dict]:
    """A controllers file (.npz): the config they were evolved in, their provenance,
    and the genome of each stage it holds. The pretrained file is one."""
    path = Path(path)
    try:
        with runs.load_numpy(path, "npz") as z:
            cfg = config_mod.loads_toml(str(z["config"]))
            provenance = json.loads(str(z["provenance"]))
            genomes = {s: z[s] for s in ALL_STAGES if s in z.files}
    except FileNotFoundError:
        raise runs.RunError(f"{path}: controllers file not found") from None
    except (OSError, ValueError, KeyError, EOFError) as err:  # ConfigError is a ValueError
        raise runs.RunError(f"{path}: not a controllers file ({err})") from None
    for stage, genome in genomes.items():
        size = experiments.genome_size(cfg, stage)
        if genome.shape != (size,) or not np.all(np.isfinite(genome)):
            raise runs.RunError(f"{path}: {stage} genome has shape {genome.shape}, expected ({size},) and finite")
    return cfg, genomes, provenance


def save_controllers(path: Path, cfg: Config, genomes: dict, provenance: dict) -> None:
    import io

    buf = io.BytesIO()
    np.savez(
        buf,
        config=np.array(config_mod.dumps_toml(cfg)),
        provenance=np.array(json.dumps(provenance, sort_keys=True)),
        **{s: np.asarray(genomes[s], dtype=float) for s in ALL_STAGES if s in genomes},
    )
    runs.atomic_write(Path(path), buf.getvalue())


def replay(
    cfg: Config,
    stage: str,
    genomes: dict,
    steps: int | None = None,
    with_qpos: bool = False,
    command=None,
    engine: str = "mujoco",
):
    """Run one trial of `stage` with the given genomes; (metrics, trajectory), and
    the full qpos of every control step as a third value if with_qpos. A stage
    trained on turn commands (a steering take-off, or a landing or compose on one)
    replays its first, or `command` (its fitness then that command's alone).
    engine: "mujoco" (C MuJoCo) or "warp" (MuJoCo Warp, on eval.device)."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == "warp" and with_qpos:
        raise ValueError("with_qpos replays on C MuJoCo only")
    if stage not in genomes:
        raise runs.RunError(f"no {stage} genome to replay (have: {', '.join(genomes) or 'none'})")
    frozen = {s: genomes[s] for s in experiments.needs(stage) if s in genomes}
    exp = experiments.make(cfg, stage, frozen)
    if steps is not None:
        exp = dataclasses.replace(exp, steps=steps)
    if command is not None:
        if cfg.controller.steering == "none":
            raise runs.RunError("a turn command needs the steerable locust (controller.steering = split)")
        if stage in TASK_STAGES:
            raise runs.RunError(f"a turn command is the skills'; the {stage} stage sets its own")
        exp = dataclasses.replace(exp, commands=(float(command),))
    creature = creature_mod.build(cfg.physics)
    if with_qpos:  # the reference loop, bit-identical to the batch one
        policy = exp.policy(genomes[stage][None], np.zeros(1, dtype=np.intp))  # the first command or target
        traj, qpos = rollout_with_qpos(creature, policy, exp.steps)
        if rollout.INTERRUPT.is_set():  # cut short by Ctrl-C: not a whole trial
            raise KeyboardInterrupt
        fitness = exp.fitness(traj)
        if exp.worlds > 1 or len(exp.commands) > 1 or exp.targets is not None:  # all of them, as in training
            fitness = BatchBackend(creature, nthread=1).evaluate(exp, genomes[stage][None])[0]
    else:  # one trial: a single-threaded batch (or one Warp world), whatever the run trained with
        if engine == "mujoco":
            backend = BatchBackend(creature, nthread=1)
        else:
            backend = backends.make(dataclasses.replace(cfg.eval, backend="warp"), creature)
        fitness, traj = backend.evaluate(exp, genomes[stage][None])
    out = {"stage": stage, "fitness": float(fitness[0]), "fitness_kind": getattr(cfg, stage).fitness}
    out.update(jump_metrics(traj, creature.body_length, gravity=creature.model.opt.gravity))
    # from the landing to the take-off, or to the stand-up before it (controller.restore_steps)
    out["switches_to_takeoff"] = int(((traj.choice[0, 1:] != 1) & (traj.choice[0, :-1] == 1)).sum())
    if cfg.controller.steering != "none":
        out["command"] = float(traj.command[0, 0]) if traj.steps else 0.0
    if with_qpos:
        return out, traj, qpos
    return out, traj


def task_report(cfg: Config, stage: str, genomes: dict):
    """A goal-directed stage's controller on its fixed evaluation targets (never
    drawn in training), all in one batch: (the report, per target and in summary
    (metrics.target_metrics, target_summary), and the trajectory of every target)."""
    if stage not in genomes:
        raise runs.RunError(f"no {stage} genome to evaluate (have: {', '.join(genomes) or 'none'})")
    frozen = {s: genomes[s] for s in experiments.needs(stage) if s in genomes}
    exp = experiments.make(cfg, stage, frozen)
    creature = creature_mod.build(cfg.physics)
    n = len(exp.targets)
    policy = exp.policy(np.repeat(genomes[stage][None], n, axis=0), np.arange(n))
    traj = BatchBackend(creature, nthread=1).rollout(policy, n, exp.steps)
    if rollout.INTERRUPT.is_set():
        raise KeyboardInterrupt
    return targets_report(exp, traj, creature.body_length, getattr(cfg, stage).reach_bl), traj


def targets_report(exp, traj, body_length: float, reach_bl: float) -> dict:
    """The report of a trajectory of one trial per target of exp.targets, in order."""
    rows = [target_metrics(traj, body_length, reach_bl, i) for i in range(len(exp.targets))]
    for row, start in zip(rows, exp.targets.start, strict=True):
        row["target_m"] = [float(start[0]), float(start[1])]
    return {
        "stage": exp.stage,
        "steps": exp.steps,
        "moving": bool(np.any(exp.targets.radius > 0)),
        "targets": rows,
        "summary": target_summary(rows),
    }


def task_lines(report: dict) -> list[str]:
    s = report["summary"]
    t = "-" if s["median_time_to_reach_s"] is None else f"{s['median_time_to_reach_s']:.2f} s"
    p = "-" if s["median_path_over_straight"] is None else f"{s['median_path_over_straight']:.2f}"
    lines = [
        f"stage {report['stage']}: {s['targets']} evaluation targets, {report['steps']} steps each",
        f"reached: {s['reached']} of {s['targets']} ({100 * s['success_rate']:.0f}%)   median time {t}   "
        f"median path / straight line {p}   overturns {s['overturns']}",
        f"distance to the target: mean {s['mean_distance_bl']:.2f} BL, worst {s['worst_distance_bl']:.2f} BL",
        "| target (m) | start (BL) | reached | time (s) | path / straight | overturns | final (BL) | mean (BL) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in report["targets"]:
        time = "-" if r["time_to_reach_s"] is None else f"{r['time_to_reach_s']:.2f}"
        lines.append(
            f"| ({r['target_m'][0]:+.2f}, {r['target_m'][1]:+.2f}) | {r['start_distance_bl']:.2f} | "
            f"{'yes' if r['reached'] else 'no'} | {time} | {r['path_over_straight']:.2f} | {r['overturns']} | "
            f"{r['final_distance_bl']:.2f} | {r['mean_distance_bl']:.2f} |"
        )
    return lines


def summary_lines(m: dict) -> list[str]:
    bl = m["body_length_m"]
    overturned = f"yes, at {m['overturned_at_s']:.2f} s" if m["overturned"] else "no"
    turn = f", turn command {m['command']:+g}" if "command" in m else ""
    lines = [
        f"stage {m['stage']}{turn}: {m['steps']} steps ({m['duration_s']:.2f} s), fitness {m['fitness']:.5g} "
        f"({m['fitness_kind']})",
        f"jumps: {m['n_jumps']}   total distance {m['distance_m']:.3f} m = {m['distance_bl']:.2f} body lengths (body "
        f"{bl * 1000:.1f} mm)",
        f"min S_y {m['min_up']:.3f}   final S_y {m['final_up']:.3f}   overturned: {overturned}",
    ]
    if "command" in m:
        lines.append(f"heading: turned {m['heading_change_deg']:+.1f} deg over the trial (+: left)")
    for k, j in enumerate(m["jumps"]):
        way = f", {j['direction_deg']:+.1f} deg from the heading" if "command" in m else ""
        lines.append(
            f"  jump {k + 1:2d} at {j['takeoff_s']:6.2f} s: {j['distance_m'] * 100:6.1f} cm ({j['distance_bl']:.2f} "
            "BL), "
            f"apex {j['apex_m'] * 100:5.1f} cm, flight {j['flight_s'] * 1000:4.0f} ms{way}"
        )
    if m.get("last3_over_first3") is not None:
        lines.append(f"last three jumps / first three: {m['last3_over_first3']:.2f}")
    if m["n_jumps"] >= 2:
        cv = "n/a" if m["interval_cv"] is None else f"{m['interval_cv']:.2f}"
        lines.append(
            f"mean jump {m['mean_jump_bl']:.2f} BL   interval CV {cv}   bounces (under {BOUNCE_BL} BL): {m['bounces']}"
        )
    return lines
