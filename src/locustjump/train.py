"""Training: evolve one stage, or several in order, in a run folder.

All randomness flows from cfg.seed: each stage draws its own child generator
from it, so a stage's result does not depend on which stages ran before.
Progress goes to an optional callback, one dict per event (brax's progress_fn):

  {"event": "resume", "stage", "generation"}          continuing from a checkpoint
  {"event": "skip", "stage"}                          already finished
  {"event": "generation", "stage", "total", "eta_s", **metrics}   after each generation
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from locustjump import __version__, creature, experiments, optim, runs
from locustjump import backends as backends_mod
from locustjump import worlds as worlds_mod
from locustjump.config import ALL_STAGES, SELECTING_STAGES, TASK_STAGES, Config, ConfigError
from locustjump.optim.cmaes import CMAES
from locustjump.optim.rcga import RCGA, GAParams

Progress = Callable[[dict], None]


def stage_rng(seed: int, stage: str) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(ALL_STAGES.index(stage),))))


def rescores_best(cfg: Config, stage: str) -> bool:
    """Does the stage's optimiser score its best so far again every generation?"""
    return cfg.optimizer.rescore_best and experiments.varies_by_generation(cfg, stage)


def ga_params(cfg: Config, stage: str) -> GAParams:
    """The RCGA's parameters for a stage: [ga], and what its experiment says."""
    # in freshly drawn worlds, or on fresh targets, an elite's fitness is of other ones: score it again
    fresh = experiments.varies_by_generation(cfg, stage)
    return dataclasses.replace(
        GAParams.from_config(cfg.ga), reevaluate_elites=fresh, rescore_best=rescores_best(cfg, stage)
    )


def best_scored_again(cfg: Config, stage: str) -> bool:
    """Is the stage's best so far scored again each generation (so its curve can fall)?"""
    p = ga_params(cfg, stage)
    return p.reevaluate_elites if cfg.optimizer_kind(stage) == "rcga" else p.rescore_best


def strategy(cfg: Config, exp: experiments.Experiment) -> RCGA | CMAES:
    """The optimiser of a stage's experiment, from the config."""
    if cfg.optimizer_kind(exp.stage) == "cmaes":
        o = cfg.optimizer
        return CMAES(
            cfg.ga.population,
            o.sigma0,
            *exp.bounds(cfg),
            *exp.init_bounds(cfg),
            o.restarts,
            cfg.ga.restart_stagnation,
            cfg.generations(exp.stage),
            rescores_best(cfg, exp.stage),
        )
    return RCGA(ga_params(cfg, exp.stage), *exp.bounds(cfg), *exp.init_bounds(cfg))


def _row(m: dict) -> str:
    values = [runs.fmt(m[k]) for k in ("best", "mean", "worst", "best_ever", "diversity")]
    return ",".join([str(m["generation"]), *values, str(m["n_failed"])]) + "\n"


CHAMPIONS = "champions.npy"  # (rows, 1 + G): a generation, then the genome that was best so far after it
SELECTION = "selection.csv"  # the final choice's scores (select_worlds)


def selects(cfg: Config, stage: str) -> bool:
    """Does the stage end with a choice among its bests so far (select_worlds)?"""
    return stage in SELECTING_STAGES and getattr(cfg, stage).select_worlds > 0


def load_champions(path: Path, size: int) -> np.ndarray:
    return np.load(path, allow_pickle=False) if Path(path).exists() else np.empty((0, 1 + size))


def record_champion(path: Path, generation: int, genome: np.ndarray) -> None:
    """Append the best so far after `generation`, unless it is the last one recorded."""
    rows = load_champions(path, genome.size)
    if len(rows) and np.array_equal(rows[-1, 1:], genome):
        return
    runs.save_npy(path, np.vstack([rows, np.concatenate([[float(generation)], genome])[None]]))


def truncate_champions(path: Path, generation: int) -> None:
    """Keep the bests so far of generations before `generation` (resume, as runs.truncate_rows)."""
    if Path(path).exists():
        rows = np.load(path, allow_pickle=False)
        runs.save_npy(path, rows[rows[:, 0] < generation])


def choose(survives, score, gate=None) -> int:
    """The candidate that survives the most held-out worlds; of those, the one with the
    highest finite score; on a tie, the latest. With gate (bool per candidate: passes
    the fidelity gate), one that fails ranks below every one that passes."""
    score = np.where(np.isfinite(score), score, -np.inf)
    gate = [True] * len(score) if gate is None else list(gate)
    keys = list(zip(gate, survives, score, strict=True))
    return max(i for i, key in enumerate(keys) if key == max(keys))


def select_final(cfg: Config, exp: experiments.Experiment, folder: Path, frozen: dict) -> tuple[np.ndarray, dict]:
    """The stage's result: of its latest bests so far, the one that survives the most
    worlds training never drew (a held-out set, so that a best of lucky draws does not
    win; select_bar: what a world asks, robustness.SELECT_BARS); the score (the stage's
    aggregate there) breaks a tie; with select_gate, one that fails the fidelity gate
    ranks below every one that passes. Writes selection.csv."""
    from locustjump import fidelity, robustness

    c = getattr(cfg, exp.stage)
    counts = robustness.SELECT_BARS[c.select_bar]
    rows = load_champions(folder / CHAMPIONS, exp.layout.size)[-c.select_candidates :]
    held_out = experiments.for_selection(exp, cfg, c.select_worlds)
    survives, score, gate = [], [], []
    for genome in rows[:, 1:]:
        genomes = dict(frozen, **{exp.stage: genome})
        trials = robustness.measure_worlds(cfg, exp.stage, genomes, held_out.draws, nthread=cfg.eval.nthread)
        survives.append(sum(counts(exp.stage, t) for t in trials))
        score.append(float(worlds_mod.aggregate(np.array([[t["fitness"]] for t in trials]), held_out.aggregate)[0]))
        if c.select_gate:  # the nominal world at the training timestep and finer ones
            gate.append(not fidelity.failures(exp.stage, fidelity.replays(cfg, exp.stage, genomes)))
    i = choose(survives, score, gate if c.select_gate else None)
    header = "generation,survives,score,chosen" + (",gate" if c.select_gate else "")
    lines = [
        f"{int(g)},{n},{runs.fmt(f)},{int(k == i)}" + (f",{int(gate[k])}" if c.select_gate else "") + "\n"
        for k, (g, n, f) in enumerate(zip(rows[:, 0], survives, score, strict=True))
    ]
    runs.atomic_write(folder / SELECTION, (header + "\n" + "".join(lines)).encode())
    info = {"generation": int(rows[i, 0]), "survives": survives[i], "score": score[i], "candidates": len(rows)}
    if c.select_gate:
        info |= {"gate": gate[i], "gate_passed": sum(gate)}
    return rows[i, 1:].copy(), dict(info, worlds=c.select_worlds, trials=len(rows) * c.select_worlds)


def write_result(folder: Path, result: dict) -> None:
    runs.atomic_write(Path(folder) / "result.json", (json.dumps(result, indent=2) + "\n").encode())


def choose_again(cfg: Config, run: Path, stage: str, folder: Path) -> None:
    """Make the final choice (select_final) of a stage trained elsewhere, whose folder
    was copied to `folder`, under cfg's select_* keys: its best genome, selection and
    result are replaced, its wall time is its training's (timing.csv) and this choice's."""
    t0 = time.perf_counter()
    folder = Path(folder)
    frozen = frozen_for(stage, run, cfg)
    exp = experiments.make(cfg, stage, frozen)
    result = json.loads(runs.read_text(folder / "result.json"))
    trained_s = runs.read_metrics(folder / "timing.csv")[-1]["wall_s"]
    for name in ("result.json", "best_genome.npy", SELECTION):  # the donor's choice, not this one's
        (folder / name).unlink(missing_ok=True)
    best, selected = select_final(cfg, exp, folder, frozen)
    runs.save_npy(folder / "best_genome.npy", best)
    result |= {"selected": selected, "wall_s": round(trained_s + time.perf_counter() - t0, 3), "chosen_again": True}
    write_result(folder, result)


def train_stage(
    cfg: Config, stage: str, run: Path, frozen: dict, backend, progress: Progress | None = None
) -> np.ndarray:
    """Evolve `stage` in run/<stage>, resuming from its checkpoint if there is one."""
    say = progress or (lambda event: None)
    exp = experiments.make(cfg, stage, frozen)
    opt = strategy(cfg, exp)
    folder = Path(run) / stage
    folder.mkdir(parents=True, exist_ok=True)
    ckpt = folder / "checkpoint.ckpt"
    metrics, timing = folder / "metrics.csv", folder / "timing.csv"
    if ckpt.exists() or runs.previous_path(ckpt).exists():
        start_state = runs.load_latest_checkpoint(ckpt)
        if runs.checkpoint_kind(start_state) != cfg.optimizer_kind(stage):
            raise runs.RunError(
                f"{ckpt}: written by {runs.checkpoint_kind(start_state)}, but the config asks for "
                f"{cfg.optimizer_kind(stage)}"
            )
        runs.truncate_rows(metrics, start_state.generation)
        runs.truncate_rows(timing, start_state.generation)
        truncate_champions(folder / CHAMPIONS, start_state.generation)
        prior = runs.read_metrics(timing)
        wall0 = prior[-1]["wall_s"] if prior else 0.0
        say({"event": "resume", "stage": stage, "generation": start_state.generation})
    else:
        start_state = opt.init(stage_rng(cfg.seed, stage), warm_genome(run, stage, cfg))
        wall0 = 0.0
    total = cfg.generations(stage)
    start = time.perf_counter()
    done_here = 0

    current = [start_state]  # the state whose ask() evolve is evaluating

    def evaluate(genomes):
        runs.fault_point("eval")
        # randomised worlds: this generation's draws (a function of seed, stage, generation)
        return backend.evaluate(experiments.for_generation(exp, cfg, current[0].generation), genomes)[0]

    state = start_state
    for state, m in optim.evolve(opt, start_state, evaluate, total):
        current[0] = state
        runs.append_line(metrics, runs.METRICS_HEADER, _row(m))
        wall = wall0 + time.perf_counter() - start
        runs.append_line(timing, runs.TIMING_HEADER, f"{m['generation']},{m['eval_s']:.4f},{wall:.3f}\n")
        if selects(cfg, stage):
            record_champion(folder / CHAMPIONS, m["generation"], state.best_genome)
        runs.save_checkpoint(ckpt, state)
        done_here += 1
        per = (time.perf_counter() - start) / done_here
        say({"event": "generation", "stage": stage, "total": total, "eta_s": per * (total - state.generation), **m})
    best, selected = state.best_genome, None
    if selects(cfg, stage):
        best, selected = select_final(cfg, exp, folder, frozen)
    runs.save_npy(folder / "best_genome.npy", best)
    result = {
        "stage": stage,
        "generations": state.generation,
        "best_fitness": state.best_fitness,
        "fitness": getattr(cfg, stage).fitness,
        "wall_s": round(wall0 + time.perf_counter() - start, 3),
    }
    if getattr(state, "restarts", 0):  # the RCGA's opt-in restarts (ga.restart_*)
        result["restarts"] = state.restarts
    if selected:
        result["selected"] = selected
    write_result(folder, result)
    return best


def frozen_for(stage: str, run: Path, cfg: Config) -> dict:
    return {s: runs.stage_genome(run, s, experiments.genome_size(cfg, s)) for s in experiments.needs(stage)}


def run_stages(cfg: Config, run: Path, stages, progress: Progress | None = None, backend=None) -> dict:
    """Train the given stages in order in one run folder, skipping finished ones; with
    `backend` (a pool's member: backends.pool), on it, else on the config's, closed after."""
    say = progress or (lambda event: None)
    if backend is None:
        backend = backends_mod.make(cfg.eval, creature.build(cfg.physics))
    with runs.RunLock(run):
        try:
            for stage in stages:
                if runs.stage_done(run, stage):
                    say({"event": "skip", "stage": stage})
                    continue
                train_stage(cfg, stage, run, frozen_for(stage, run, cfg), backend, progress)
                runs.fault_point("stage")
        finally:
            backend.close()
    return {s: runs.read_result(run, s) for s in stages}


def check_sources(stage: str, sources: dict, cfg: Config) -> dict:
    """The earlier stages' genomes that `train stage` takes from other runs, read
    and checked against this config before anything is written: need -> (genome, run)."""
    experiments.check_stage(cfg, stage)
    extra = [s for s, v in sources.items() if v is not None and s not in experiments.needs(stage)]
    if extra:
        raise ConfigError(f"train {stage} takes no --{extra[0]} run")
    found = {}
    for need in experiments.needs(stage):
        src = sources.get(need)
        if src is None:
            raise runs.RunError(f"train {stage} needs --{need} RUN (a run with a finished {need} stage)")
        check_compatible(runs.read_config(src), cfg, Path(src))
        found[need] = (runs.stage_genome(Path(src), need, experiments.genome_size(cfg, need)), str(src))
    for need, (_, src) in found.items():  # e.g. compose: the landing run must have used this take-off
        for earlier in experiments.needs(need):
            if earlier in found:
                used = runs.stage_genome(Path(src), earlier, experiments.genome_size(cfg, earlier))
                if not np.array_equal(used, found[earlier][0]):
                    raise runs.RunError(
                        f"{src}: its {need} stage was evolved after a different {earlier} genome than "
                        f"{found[earlier][1]}'s; pass the {earlier} run it was trained with"
                    )
    return found


def warm_path(run: Path, stage: str) -> Path:
    return Path(run) / "inputs" / f"init_{stage}.npy"


def warm_genome(run: Path, stage: str, cfg: Config) -> np.ndarray | None:
    """The genome a stage's search starts from (`train --init-from`), or None."""
    path = warm_path(run, stage)
    return runs.load_genome(path, experiments.genome_size(cfg, stage)) if path.exists() else None


def check_warm_start(stage: str, source: str, cfg: Config, any_physics: bool = False) -> np.ndarray:
    """The `stage` genome of run `source`, as this config's genome: the same layout,
    or the paper's locust's skill made steerable (controllers.mirrored_split), which
    drives the steerable locust exactly as it drove the paper's; for a goal-directed
    stage, the source's own upper ANN of another goal-directed stage (the last in
    TASK_STAGES' order), or else its compose upper ANN (controllers.seeking_from_upper).
    A source of another [physics] is refused unless any_physics."""
    from locustjump import controllers, evaluate

    if source == "pretrained" or str(source).endswith(".npz"):  # the shipped controllers, or a controllers file
        path = evaluate.pretrained_path() if source == "pretrained" else Path(source)
        other, genomes, _ = evaluate.load_controllers(path)
    else:
        other, genomes = evaluate.load_run(Path(source))
    if other.physics != cfg.physics and not any_physics:
        raise runs.RunError(
            f"{source}: its [physics] differs from this run's; its {stage} would not start the same "
            "(--init-any-physics starts from it anyway)"
        )
    if other.controller.max_delta_deg != cfg.controller.max_delta_deg:
        raise runs.RunError(
            f"{source}: its controller.max_delta_deg differs from this run's; its {stage} would not "
            "drive the locust the same"
        )
    seeking = [s for s in TASK_STAGES if s in genomes]
    if stage in TASK_STAGES and stage not in genomes and seeking:
        # another goal-directed stage's upper ANN: the same layout, a seeker already
        stage_of_source = seeking[-1]
        if experiments.layout(other, stage_of_source) != experiments.layout(cfg, stage):
            raise runs.RunError(f"{source}: its {stage_of_source} upper ANN does not fit this run's {stage} stage")
        return genomes[stage_of_source]
    if stage in TASK_STAGES and stage not in genomes and "compose" in genomes:
        # a goal-directed upper ANN from the composed gait: it goes straight on, as compose did
        if other.controller.hidden != cfg.controller.hidden:
            raise runs.RunError(f"{source}: its compose upper ANN does not fit this run's {stage} stage")
        return controllers.seeking_from_upper(genomes["compose"], cfg.controller.hidden, other.controller.steering)
    if stage not in genomes:
        raise runs.RunError(f"{source}: has no {stage} genome")
    genome = genomes[stage]
    mine, theirs = experiments.layout(cfg, stage), experiments.layout(other, stage)
    if mine == theirs:
        return genome
    steerable = (other.controller.steering, cfg.controller.steering) == ("none", "split")
    if steerable and stage in ("takeoff", "landing") and other.controller.hidden == cfg.controller.hidden:
        return controllers.mirrored_split(genome, cfg.controller.hidden)
    raise runs.RunError(
        f"{source}: its {stage} genome is a {theirs.n_in}-{theirs.n_hidden}-{theirs.n_out} ANN; this run evolves "
        f"{mine.n_in}-{mine.n_hidden}-{mine.n_out}"
    )


def import_frozen(run: Path, found: dict) -> dict:
    """Copy checked genomes (check_sources) into run/inputs; need -> source run."""
    (Path(run) / "inputs").mkdir(exist_ok=True)
    for need, (genome, _) in found.items():
        runs.save_npy(Path(run) / "inputs" / f"{need}.npy", genome)
    return {need: src for need, (_, src) in found.items()}


def check_compatible(other: Config, cfg: Config, where: Path) -> None:
    # the stand-up is the composed gait's, not a skill's: skills trained without it compose with it
    other = dataclasses.replace(
        other, controller=dataclasses.replace(other.controller, restore_steps=cfg.controller.restore_steps)
    )
    for key in ("physics", "controller"):
        if getattr(other, key) != getattr(cfg, key):
            raise runs.RunError(f"{where}: its [{key}] differs from this run's; the genomes would not mean the same")
    if other.takeoff.steps != cfg.takeoff.steps:
        raise runs.RunError(
            f"{where}: its takeoff.steps={other.takeoff.steps} differs from this run's {cfg.takeoff.steps}"
        )


def run_info(command: list[str], extra: dict | None = None) -> dict:
    info = {"command": command, "version": __version__}
    info.update(extra or {})
    return info
