"""Training: evolve one stage with the RCGA, or all three in order.

All randomness flows from cfg.seed: each stage draws its own child generator
from it, so a stage's result does not depend on which stages ran before.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from locustjump import __version__, experiments, rcga, runs
from locustjump import backends as backends_mod
from locustjump.config import STAGES, Config
from locustjump.creature import Creature, load_model


def ga_params(cfg: Config) -> rcga.GAParams:
    g = cfg.ga
    return rcga.GAParams(
        population=g.population,
        elite_frac=g.elite_frac,
        crossover_frac=g.crossover_frac,
        blx_frac=g.blx_frac,
        mutation_rate=g.mutation_rate,
        blx_alpha=g.blx_alpha,
        tournament_size=g.tournament_size,
        mutation_sigma=g.mutation_sigma,
    )


def stage_rng(seed: int, stage: str) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(STAGES.index(stage),))))


def make_creature(cfg: Config) -> Creature:
    """Compile the creature; a model that does not compile or lacks the locust's
    named parts is a ConfigError naming the file."""
    from locustjump.config import ConfigError

    try:
        return Creature.from_model(load_model(cfg.physics.timestep, cfg.physics.model_file or None))
    except (ValueError, KeyError) as err:
        msg = str(err).strip().replace("\n", " ")
        if isinstance(err, KeyError):  # compiled, but not a locust: a named part is missing
            msg = f"lacks a part the locust model names: {msg}"
        if cfg.physics.model_file and not msg.startswith(cfg.physics.model_file):
            msg = f"{cfg.physics.model_file}: {msg}"
        raise ConfigError(msg) from None


def _eta(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def train_stage(cfg: Config, stage: str, run: Path, frozen: dict, backend, log=sys.stderr) -> np.ndarray:
    """Evolve `stage` in run/<stage>, resuming from its checkpoint if there is one."""
    exp = experiments.make(cfg, stage, frozen)
    params = ga_params(cfg)
    low, high = exp.bounds(cfg)
    folder = Path(run) / stage
    folder.mkdir(parents=True, exist_ok=True)
    ckpt = folder / "checkpoint.ckpt"
    metrics, timing = folder / "metrics.csv", folder / "timing.csv"
    if ckpt.exists() or runs.previous_path(ckpt).exists():
        state = runs.load_latest_checkpoint(ckpt, log=log or sys.stderr)
        runs.truncate_rows(metrics, state.generation)
        runs.truncate_rows(timing, state.generation)
        prior = runs.read_metrics(timing)
        wall0 = prior[-1]["wall_s"] if prior else 0.0
        if log:
            print(f"[{stage}] resuming at generation {state.generation}", file=log)
    else:
        state = rcga.init(params, stage_rng(cfg.seed, stage), *exp.init_bounds(cfg))
        wall0 = 0.0
    total = cfg.generations(stage)
    start = time.perf_counter()
    done_here = 0
    while state.generation < total:
        runs.fault_point("eval")
        t0 = time.perf_counter()
        pop = rcga.ask(state)
        todo = state.unknown()  # elites keep the fitness they were ranked by
        fitness = state.complete(backend.evaluate(exp, pop[todo])[0])
        eval_s = time.perf_counter() - t0
        gen = state.generation
        state = rcga.tell(state, fitness, params, low, high)
        fin = fitness[np.isfinite(fitness)]
        best = fin.max() if fin.size else np.nan
        mean = fin.mean() if fin.size else np.nan
        worst = fin.min() if fin.size else np.nan
        row = [gen, best, mean, worst, state.best_fitness, rcga.diversity(pop, low, high), int((~np.isfinite(fitness)).sum())]
        runs.append_line(metrics, runs.METRICS_HEADER, ",".join([str(gen)] + [runs.fmt(v) for v in row[1:6]] + [str(row[6])]) + "\n")
        wall = wall0 + time.perf_counter() - start
        runs.append_line(timing, runs.TIMING_HEADER, f"{gen},{eval_s:.4f},{wall:.3f}\n")
        runs.save_checkpoint(ckpt, state)
        done_here += 1
        if log:
            per = (time.perf_counter() - start) / done_here
            print(
                f"[{stage}] gen {gen + 1}/{total}  best {best:.4g}  mean {mean:.4g}  "
                f"best-ever {state.best_fitness:.4g}  {eval_s:.2f}s/gen  eta {_eta(per * (total - state.generation))}",
                file=log,
                flush=True,
            )
    runs.save_npy(folder / "best_genome.npy", state.best_genome)
    result = {
        "stage": stage,
        "generations": state.generation,
        "best_fitness": state.best_fitness,
        "fitness": getattr(cfg, stage).fitness,
        "wall_s": round(wall0 + time.perf_counter() - start, 3),
    }
    runs.atomic_write(folder / "result.json", (json.dumps(result, indent=2) + "\n").encode())
    return state.best_genome


def frozen_for(stage: str, run: Path, cfg: Config) -> dict:
    from locustjump.controllers import lower_layout

    size = lower_layout(cfg.controller.hidden).size
    return {s: runs.stage_genome(run, s, size) for s in experiments.NEEDS[stage]}


def run_stages(cfg: Config, run: Path, stages, log=sys.stderr) -> dict:
    """Train the given stages in order in one run folder, skipping finished ones."""
    creature = make_creature(cfg)
    backend = backends_mod.make(cfg, creature)
    with runs.RunLock(run):
        try:
            for stage in stages:
                if runs.stage_done(run, stage):
                    if log:
                        print(f"[{stage}] already finished, skipped", file=log)
                    continue
                train_stage(cfg, stage, run, frozen_for(stage, run, cfg), backend, log)
                runs.fault_point("stage")
        finally:
            backend.close()
    return {s: json.loads((Path(run) / s / "result.json").read_text()) for s in stages}


def import_frozen(run: Path, stage: str, sources: dict, cfg: Config) -> dict:
    """Copy the earlier stages' genomes from other runs into run/inputs, after
    checking that those runs are compatible with this config."""
    from locustjump.controllers import lower_layout

    size = lower_layout(cfg.controller.hidden).size
    copied = {}
    for need in experiments.NEEDS[stage]:
        src = sources.get(need)
        if src is None:
            raise runs.RunError(f"train {stage} needs --{need} RUN (a run with a finished {need} stage)")
        other = runs.read_config(src)
        check_compatible(other, cfg, Path(src))
        genome = runs.stage_genome(Path(src), need, size)
        copied[need] = (genome, str(src))
    (Path(run) / "inputs").mkdir(exist_ok=True)
    for need, (genome, src) in copied.items():
        runs.save_npy(Path(run) / "inputs" / f"{need}.npy", genome)
    return {k: v[1] for k, v in copied.items()}


def check_compatible(other: Config, cfg: Config, where: Path) -> None:
    for key in ("physics", "controller"):
        if getattr(other, key) != getattr(cfg, key):
            raise runs.RunError(f"{where}: its [{key}] differs from this run's; the genomes would not mean the same")
    if other.takeoff.steps != cfg.takeoff.steps:
        raise runs.RunError(f"{where}: its takeoff.steps={other.takeoff.steps} differs from this run's {cfg.takeoff.steps}")


def run_info(command: list[str], extra: dict | None = None) -> dict:
    info = {"command": command, "version": __version__}
    info.update(extra or {})
    return info
