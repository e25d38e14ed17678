"""`locustjump study`: one pipeline per seed, run or resumed (each an ordinary run
folder), then per seed the take-off and compose metrics, the robustness replay, the
wall time and whether the seed passes the bar; the pass rate, medians and spreads;
and best-so-far against evaluations for every seed.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import platform
import re
import shutil
import threading
from functools import cache
from pathlib import Path

import numpy as np

from locustjump import evaluate, fidelity, robustness, rollout, runs, train
from locustjump.config import ALL_STAGES, SELECTING_STAGES, STAGES, TASK_STAGES, Config, engine_label, engine_of

# The bar a seed must clear (issue 14), defined once (robustness.SEED_* and seed_bar_shortfalls): judged at the
# training timestep in the nominal world, both stages through the fidelity gate too, and
# the compose over the robustness replay (robustness.bar_shortfalls).

FILES = ("study.json", "study.md", "study.png")
# In each seed's run folder: its judgement, and what it was judged from (judgement_key),
# so that a resumed study does not replay its finished seeds again (minutes each).
JUDGED = "judged.json"
# In a seed's run folder: the stages copied from another study's seed (--reuse), and from where.
REUSED = "reused.json"


MAX_SEEDS = 1000  # a study of more is a typo, not hours well spent


def parse_seeds(text: str) -> list[int]:
    """'1-5', '1,3,7' or '2' -> the seeds, in order, each once."""
    seeds: dict[int, None] = {}  # ordered, and a set
    for part in str(text).split(","):
        m = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not m:
            raise ValueError(f"--seeds: expected e.g. 1-5 or 1,3,5, got {text!r}")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi < lo:
            raise ValueError(f"--seeds: {part.strip()} runs backwards")
        if hi - lo >= MAX_SEEDS:  # before the range is built
            raise ValueError(f"--seeds: {part.strip()} is more than {MAX_SEEDS} seeds")
        seeds.update(dict.fromkeys(range(lo, hi + 1)))
        if len(seeds) > MAX_SEEDS:
            raise ValueError(f"--seeds: {text!r} is more than {MAX_SEEDS} seeds")
    return list(seeds)


def seed_run(root: Path, name: str, seed: int) -> Path:
    return Path(root) / f"{name}-s{seed}"


def check_root(root: Path, name: str) -> None:
    """A study writes only into its own folder: a new or empty one, or one that holds a
    study of this preset (its study.json, or seed folders a study made). Anything else
    is the user's, and is left alone."""
    root = Path(root)
    if not root.exists():
        return
    if not root.is_dir():
        raise runs.RunError(f"{root}: exists and is not a folder; choose another --out")
    if (root / "config.toml").exists():
        raise runs.RunError(f"{root}: is a run folder, not a study's; choose another --out")
    table = root / "study.json"
    if table.exists():
        try:
            rows = json.loads(runs.read_text(table))["rows"]
            others = [r["run"] for r in rows if not Path(r["run"]).name.startswith(f"{name}-s")]
        except (json.JSONDecodeError, KeyError, TypeError):
            raise runs.RunError(f"{table}: not a study's table; choose another --out") from None
        if others:
            raise runs.RunError(f"{root}: holds another preset's study ({Path(others[0]).name}); choose another --out")
        return
    if any(root.iterdir()) and not any(_seed_folder(p, name) for p in root.iterdir()):
        raise runs.RunError(f"{root}: holds files that are not a {name} study's (no study.json); choose another --out")


def _seed_folder(path: Path, name: str) -> bool:
    """Is `path` a seed folder a study of this preset made (even one cut short before
    its run.json was written; check_same_config then checks its config)?"""
    if not (path.is_dir() and re.fullmatch(rf"{re.escape(name)}-s\d+", path.name)):
        return False
    return not any(path.iterdir()) or (path / "config.toml").exists()


def finished(run: Path) -> bool:
    return all(runs.stage_done(run, s) for s in STAGES)


def check_same_config(cfg: Config, run: Path) -> None:
    """An existing seed folder must hold this config, but for how it is evaluated
    ([eval]: C MuJoCo's backends and threads give the same result) and the
    goal-directed stages' sections (a study trains the paper's stages, which read
    none of them), and on the same engine (config.engine_of: Warp's float32 results
    are its own): a study never mixes two protocols."""
    if not (Path(run) / "config.toml").exists():
        return
    have = runs.read_config(run)
    if engine_of(have) != engine_of(cfg):
        now, then = engine_label(cfg), engine_label(have)
        raise runs.RunError(f"{run}: was trained with {then}, not {now}; move it, or choose another --out")
    if dataclasses.replace(have, eval=cfg.eval, **{s: getattr(cfg, s) for s in TASK_STAGES}) != cfg:
        raise runs.RunError(f"{run}: holds a run of another config; move it, or choose another --out")


# A stage's keys that only its final choice among its bests so far reads (train.select_final)
CHOICE_KEYS = ("select_worlds", "select_candidates", "select_gate", "select_bar")


def _choice_of(cfg: Config, stage: str) -> dict:
    return {k: getattr(getattr(cfg, stage), k) for k in CHOICE_KEYS}


def chooses_again(donor: Config, cfg: Config, stage: str) -> bool:
    """Did a run of `donor` train `stage` as one of `cfg` would, but choose its result
    among its bests so far under other select_* keys? Then its training can be kept and
    only the choice made again: both made a choice (select_worlds > 0), so both kept
    their bests so far, and nothing else reads those keys."""
    d, c = getattr(donor, stage), getattr(cfg, stage)
    return (
        stage in SELECTING_STAGES
        and d.select_worlds > 0
        and c.select_worlds > 0
        and d != c
        and dataclasses.replace(d, **_choice_of(cfg, stage)) == c
    )


def reusable_stages(donor: Config, cfg: Config) -> list[str]:
    """The leading pipeline stages that a run of config `donor` trained exactly as a run
    of `cfg` would: on the same engine, every section the same but [eval] and the later stages' own (a
    stage reads no later stage's section, and its generator is its own: train.stage_rng).
    The last may differ in its final choice alone (chooses_again): its training is
    reused, its choice made again, and what follows it is trained anew."""
    out = []
    if engine_of(donor) != engine_of(cfg):  # C MuJoCo's results are not Warp's
        return out
    for i, stage in enumerate(STAGES):
        later = {s: getattr(cfg, s) for s in ALL_STAGES if s not in STAGES[: i + 1]}
        same = dataclasses.replace(donor, eval=cfg.eval, **later)
        if same == cfg:
            out.append(stage)
            continue
        if chooses_again(same, cfg, stage) and dataclasses.replace(same, **{stage: getattr(cfg, stage)}) == cfg:
            out.append(stage)
        break
    return out


def donor_run(root: Path, seed: int) -> Path | None:
    """Seed `seed`'s run folder in another study's folder, or None; RunError if several."""
    found = [p for p in sorted(Path(root).glob(f"*-s{seed}")) if (p / "config.toml").is_file()]
    if len(found) > 1:
        raise runs.RunError(f"{root}: holds several runs of seed {seed} ({found[0].name}, {found[1].name})")
    return found[0] if found else None


def reuse_stages(cfg: Config, run: Path, donor: Path) -> list[str]:
    """Copy into `run` each leading stage that `donor` finished and trained as `run` would
    (reusable_stages), where `run` has not begun it, making its final choice again where
    only that differs (train.choose_again). Returns the stages copied by this call (a
    resumed seed's earlier copies are not announced again); all are kept in REUSED."""
    run, donor = Path(run), Path(donor)
    path = run / REUSED
    kept = json.loads(runs.read_text(path)) if path.exists() else {}
    donor_cfg = runs.read_config(donor)
    copied = []
    for stage in reusable_stages(donor_cfg, cfg):
        if runs.stage_done(run, stage):
            continue
        if (run / stage).exists() or not runs.stage_done(donor, stage):
            break  # begun here, or not finished there: trained here from now on
        part = run / f".{stage}.reusing"
        shutil.rmtree(part, ignore_errors=True)
        shutil.copytree(donor / stage, part)
        if chooses_again(donor_cfg, cfg, stage):
            train.choose_again(cfg, run, stage, part)
        kept[stage] = str(donor.resolve())
        runs.atomic_write(path, (json.dumps(kept, indent=2, sort_keys=True) + "\n").encode())
        part.rename(run / stage)  # the stage appears whole, or not at all
        copied.append(stage)
    return copied


def run_seed(
    cfg: Config,
    run: Path,
    command: list[str],
    progress=None,
    reuse: Path | None = None,
    on_reuse=None,
    backend=None,
) -> dict:
    """Run the seed's pipeline in `run`, or resume it there; with `reuse` (another
    study's folder), its stages that this config would train the same are copied first
    (on_reuse(stage, source, chosen_again) for each: chosen_again, whether its final
    choice was made again here). backend: as train.run_stages's."""
    run = Path(run)
    check_same_config(cfg, run)
    if not (run / "config.toml").exists():
        runs.prepare_run_dir(run, force=False)
        runs.write_run(run, cfg, train.run_info(command, {"stages": list(STAGES), "study": True}))
    donor = donor_run(reuse, cfg.seed) if reuse is not None else None
    if donor is not None:
        for stage in reuse_stages(cfg, run, donor):
            if on_reuse:
                on_reuse(stage, donor, bool(runs.read_result(run, stage).get("chosen_again")))
    return train.run_stages(cfg, run, list(STAGES), progress, backend)


def run_seeds_pooled(seeds: list, progress=None, reuse: Path | None = None, on_reuse=None) -> None:
    """Run several seeds' pipelines at once, each in its own thread, every generation's
    evaluations of all of them in one batch (backends.pool): seeds is [(seed, cfg, run,
    command)], of one physics and eval config. Each seed's folder ends as run_seed alone
    would leave it. progress(seed, event) and on_reuse(seed, stage, source, again)."""
    from locustjump import backends, creature
    from locustjump.backends.pool import Pool

    _, cfg0, _, _ = seeds[0]
    for _, cfg, _, _ in seeds:
        if cfg.physics != cfg0.physics or cfg.eval != cfg0.eval:
            raise ValueError("pooled seeds must share their physics and eval configs")
    pool = Pool(backends.make(cfg0.eval, creature.build(cfg0.physics)))
    errors: list[BaseException] = []

    def work(seed, cfg, run, command, member) -> None:
        try:
            run_seed(
                cfg,
                run,
                command,
                None if progress is None else (lambda event: progress(seed, event)),
                reuse,
                None if on_reuse is None else (lambda *a: on_reuse(seed, *a)),
                member,
            )
        except BaseException as err:  # re-raised in the caller's thread
            errors.append(err)
        finally:
            member.close()  # idempotent: the others no longer wait for this seed

    members = [pool.member() for _ in seeds]  # all joined before the first evaluates
    threads = [threading.Thread(target=work, args=(*s, m), daemon=True) for s, m in zip(seeds, members, strict=True)]
    try:
        for t in threads:
            t.start()
        try:
            for t in threads:
                t.join()
        except BaseException:  # a second Ctrl-C: stop every seed's loop, never exit while one is in Warp
            rollout.INTERRUPT.set()
            for t in threads:
                t.join()
            raise
    finally:
        pool.close()
    if errors:
        raise errors[0]


def bar_failures(
    takeoff: dict, compose: dict, below_robustness: list[str] | None, gate=(), compose_gate=()
) -> list[str]:
    """Where a seed misses the bar, one line each; empty when it passes. gate and
    compose_gate: the take-off's and the compose's fidelity-gate failures (a gait true
    only at the training timestep); below_robustness None: not replayed, so not passed."""
    out = [f"take-off gate: {line}" for line in gate] + [f"compose gate: {line}" for line in compose_gate]
    out += [f"take-off: {line}" for line in robustness.seed_bar_shortfalls("takeoff", takeoff)]
    out += [f"compose: {line}" for line in robustness.seed_bar_shortfalls("compose", compose)]
    if below_robustness is None:
        out.append("robustness: not replayed (--no-robustness)")
    else:
        out += [f"robustness: {line}" for line in below_robustness]
    return out


def judge(
    cfg: Config, genomes: dict, source: str = "", robust: bool = True, sampled: int = robustness.SAMPLED_WORLDS
) -> dict:
    """A pipeline's controllers against the bar: the take-off and compose metrics at
    the training timestep, the fidelity gates, the robustness replay, and the failures.
    The study's rows and the pretrained acceptance tests both judge this way. With the
    robustness replay, both stages in `sampled` worlds drawn over the training ranges
    too (robustness.sample): not part of the bar, but what picks the seed to ship."""
    takeoff_rows = fidelity.replays(cfg, "takeoff", genomes)  # the training timestep, and finer for the gate
    compose_rows = fidelity.replays(cfg, "compose", genomes)
    take, comp = takeoff_rows[1], compose_rows[1]
    rob = robustness.run(cfg, "compose", genomes, source, sampled=sampled) if robust else None
    take_drawn = robustness.sample(cfg, "takeoff", genomes, sampled) if robust and sampled else None
    below = rob["below_bar"] if rob else None
    gate = fidelity.failures("takeoff", takeoff_rows)
    compose_gate = fidelity.failures("compose", compose_rows)
    failures = bar_failures(take, comp, below, gate, compose_gate)
    return {
        "takeoff": take,
        "compose": comp,
        "below_robustness_bar": below or [],
        "takeoff_gate_failures": gate,
        "compose_gate_failures": compose_gate,
        "robustness_checked": robust,
        # the robustness summary: grid points kept (robustness.kept_points) of all replayed
        "robustness_kept": robustness.kept_points(rob["rows"]) if rob else None,
        "robustness_points": len(rob["rows"]) if rob else None,
        # of the sampled worlds: the take-off upright throughout, the compose still jumping
        "takeoff_sampled_upright": take_drawn["upright"] if take_drawn else None,
        "compose_sampled_kept": rob["sampled"]["kept_jumping"] if rob and rob["sampled"] else None,
        "sampled_worlds": sampled if take_drawn else 0,
        "failures": failures,
        "passes": not failures,
    }


def choices(run: Path) -> dict:
    """Each stage's final choice among its bests so far (select_worlds), where it made
    one: the generation chosen and the held-out worlds it survives, beside those of the
    last best so far (what the stage would have kept without the choice)."""
    out = {}
    for stage in SELECTING_STAGES:
        path = Path(run) / stage / train.SELECTION
        if not (runs.stage_done(run, stage) and path.exists()):
            continue
        rows = runs.read_metrics(path)
        chosen = next((r for r in rows if r["chosen"] == 1), None)
        if chosen is None:
            raise runs.RunError(f"{path}: no candidate is marked chosen")
        out[stage] = {
            "generation": int(chosen["generation"]),
            "survives": int(chosen["survives"]),
            "last_best_generation": int(rows[-1]["generation"]),
            "last_best_survives": int(rows[-1]["survives"]),
            "worlds": int(runs.read_result(run, stage)["selected"]["worlds"]),
        }
    return out


def choice_lines(row: dict) -> list[str]:
    """What the table says under it of a seed's final choices."""
    return [
        f"seed {row['seed']}: {stage} chose generation {c['generation']}'s best: it survives {c['survives']} of "
        f"{c['worlds']} held-out worlds, the last best so far (generation {c['last_best_generation']}) "
        f"{c['last_best_survives']}"
        for stage, c in row.get("choices", {}).items()
    ]


@cache
def code_digest() -> str:
    """A digest of this package's files: any change to the code or the model may change
    a judgement, so each one judges again."""
    h = hashlib.sha256()
    root = Path(__file__).parent
    for path in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def judgement_key(cfg: Config, genomes: dict, robust: bool, sampled: int) -> str:
    """What a seed's judgement depends on: its config and controllers, how it is judged,
    the code and the libraries that replay it, and the machine's kind."""
    import mujoco

    h = hashlib.sha256()
    h.update(json.dumps(dataclasses.asdict(dataclasses.replace(cfg, eval=Config().eval)), sort_keys=True).encode())
    for stage in sorted(genomes):
        h.update(stage.encode() + np.ascontiguousarray(genomes[stage], dtype=np.float64).tobytes())
    libs = (mujoco.__version__, np.__version__, platform.python_version(), platform.machine())
    h.update(json.dumps([robust, sampled, code_digest(), *libs]).encode())
    return h.hexdigest()


def cached_judgement(path: Path, key: str) -> dict | None:
    """The judgement written at `path` for `key`; None if there is none, or it was
    judged from anything else, or it cannot be read (it is then judged again)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("key") != key or not isinstance(data.get("judgement"), dict):
        return None
    return data["judgement"]


def seed_row(run: Path, seed: int, robust: bool = True) -> dict:
    """A finished seed's row: its judgement (kept in its run folder, and judged again
    only when anything it depends on changed), wall time and final choices."""
    run = Path(run)
    cfg, genomes = evaluate.load_run(run)
    key = judgement_key(cfg, genomes, robust, robustness.SAMPLED_WORLDS)
    verdict = cached_judgement(run / JUDGED, key)
    if verdict is None:
        # as read back, so that a judged and a cached row are the same
        verdict = json.loads(json.dumps(judge(cfg, genomes, str(run), robust)))
        runs.atomic_write(run / JUDGED, (json.dumps({"key": key, "judgement": verdict}, indent=2) + "\n").encode())
    wall = sum(runs.read_result(run, s)["wall_s"] for s in STAGES)
    row = {"seed": seed, "run": str(run), **verdict, "wall_s": wall}
    return row | {"choices": choices(run)}


def compose_distance_bl(row: dict) -> float:
    """The compose trial's summed jump distances, in body lengths."""
    return row["compose"]["n_jumps"] * row["compose"]["mean_jump_bl"]


def best_seed(rows: list[dict]) -> dict | None:
    """The seed to ship: of those that pass the bar, the one whose compose keeps jumping
    in the most sampled worlds, then at the most robustness grid points, then the
    longest compose; None if none passes."""
    passing = [r for r in rows if r["passes"]]

    def key(r):
        kept = r.get("compose_sampled_kept")  # rows of a table written before the sampled worlds: none
        return (-1.0 if kept is None else kept, r["robustness_kept"], compose_distance_bl(r))

    return max(passing, key=key, default=None)


def summary(rows: list[dict]) -> dict:
    """Pass rate; median, min and max of the headline figures over the seeds."""

    def spread(values):
        v = np.asarray(values, dtype=float)
        return {"median": float(np.median(v)), "min": float(v.min()), "max": float(v.max())}

    best = best_seed(rows)
    return {
        "seeds": [r["seed"] for r in rows],
        "best_seed": best["seed"] if best else None,
        "passed": sum(r["passes"] for r in rows),
        "pass_rate": sum(r["passes"] for r in rows) / len(rows),
        "takeoff_first_jump_bl": spread([r["takeoff"]["first_jump_bl"] for r in rows]),
        "takeoff_speed_mps": spread([r["takeoff"]["takeoff_speed_mps"] for r in rows]),
        "compose_jumps": spread([r["compose"]["n_jumps"] for r in rows]),
        "compose_mean_jump_bl": spread([r["compose"]["mean_jump_bl"] for r in rows]),
        "wall_h": spread([r["wall_s"] / 3600 for r in rows]),
    }


def table(rows: list[dict], summ: dict, requested: list[int] | None = None) -> str:
    """The study's table; `requested`: every seed asked for, so that a table written
    while seeds remain to run says so."""
    lines = [
        "| seed | take-off first jump (BL) | at (m/s) | min S_y | compose jumps | mean jump (BL) | overturned "
        "| last3/first3 | interval CV | bounces | robustness (points kept) | sampled worlds: take-off upright "
        "/ compose kept | wall (h) | passes |",
        "|---" * 14 + "|",
    ]
    for r in rows:
        t, c = r["takeoff"], r["compose"]
        fade = "-" if c["last3_over_first3"] is None else f"{c['last3_over_first3']:.2f}"
        cv = "-" if c["interval_cv"] is None else f"{c['interval_cv']:.2f}"
        rob = "not run"
        if r["robustness_checked"]:
            verdict = "ok" if not r["below_robustness_bar"] else "below"
            rob = f"{verdict}, {r['robustness_kept']}/{r['robustness_points']}"  # grid points kept
        drawn = "not run"
        if r.get("sampled_worlds"):
            drawn = f"{100 * r['takeoff_sampled_upright']:.0f}% / {100 * r['compose_sampled_kept']:.0f}%"
        lines.append(
            f"| {r['seed']} | {t['first_jump_bl']:.3f} | {t['takeoff_speed_mps']:.3f} | {t['min_up']:.3f} "
            f"| {c['n_jumps']} | {c['mean_jump_bl']:.3f} | {'yes' if c['overturned'] else 'no'} | {fade} | {cv} "
            f"| {c['bounces']} | {rob} | {drawn} "
            f"| {r['wall_s'] / 3600:.2f} | {'yes' if r['passes'] else 'no'} |"
        )
    s = summ
    lines += [
        "",
        f"passed: {s['passed']} of {len(rows)} seeds ({100 * s['pass_rate']:.0f}%)",
        "best seed: "
        + (
            f"{s['best_seed']} (of those that pass, the compose kept jumping in the most sampled worlds, then at "
            "the most robustness grid points, then the longest compose)"
            if s["best_seed"] is not None
            else "none passes"
        ),
        *(
            f"{name}: median {s[key]['median']:.3g} [{s[key]['min']:.3g}, {s[key]['max']:.3g}]"
            for key, name in (
                ("takeoff_first_jump_bl", "take-off first jump (BL)"),
                ("compose_jumps", "compose jumps"),
                ("compose_mean_jump_bl", "compose mean jump (BL)"),
                ("wall_h", "wall time per seed (h)"),
            )
        ),
    ]
    for r in rows:
        lines += [f"seed {r['seed']}: {f}" for f in r["failures"]]
    for r in rows:
        lines += choice_lines(r)
    left = [seed for seed in requested or () if seed not in summ["seeds"]]
    if left:
        lines.append(f"partial: {len(rows)} of {len(requested)} seeds so far; still to run: {left}")
    return "\n".join(lines)


def curve(run: Path, stage: str, cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """(evaluations so far, best fitness so far) after each generation of a stage."""
    data = runs.read_metrics(Path(run) / stage / "metrics.csv")
    gen = np.array([int(r["generation"]) for r in data])
    best = np.array([r["best_ever"] for r in data])
    if cfg.optimizer_kind(stage) == "rcga":  # in randomised worlds, or on fresh targets, the elites are scored again
        params = train.ga_params(cfg, stage)
        evals = np.array([params.evaluations(int(g) + 1) for g in gen])
    else:  # generations count budget units of ga.population (IPOP's larger ones count more)
        done = runs.read_result(run, stage)["generations"]
        again = np.arange(len(gen)) if train.rescores_best(cfg, stage) else 0  # the best so far, from the second on
        evals = np.r_[gen[1:], done] * cfg.ga.population + again
    return evals, best


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(STAGES), figsize=(4 * len(STAGES), 3.2))
    rescored = set()
    for r in rows:
        cfg = runs.read_config(Path(r["run"]))
        for ax, stage in zip(axes, STAGES, strict=True):
            evals, best = curve(Path(r["run"]), stage, cfg)
            ax.plot(evals, best, lw=1, label=f"seed {r['seed']}")
            if train.best_scored_again(cfg, stage):
                rescored.add(stage)
    for ax, stage in zip(axes, STAGES, strict=True):
        # A best scored again in each generation's fresh worlds rises and falls with them.
        ax.set_title(f"{stage}: best so far, scored again in each generation's worlds" if stage in rescored else stage)
        if stage in rescored:
            ax.title.set_fontsize(8)
        ax.set_xlabel("evaluations")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("best fitness so far")
    axes[-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(rows: list[dict], root: Path, requested: list[int] | None = None) -> list[Path]:
    """The study's files for the seeds done so far (written again after each seed)."""
    summ = summary(rows)
    root.mkdir(parents=True, exist_ok=True)
    data = {"rows": rows, "summary": summ, "requested": requested or summ["seeds"]}
    runs.atomic_write(root / "study.json", (json.dumps(data, indent=2) + "\n").encode())
    runs.atomic_write(root / "study.md", (table(rows, summ, requested) + "\n").encode())
    plot(rows, root / "study.png")
    return [root / f for f in FILES]
