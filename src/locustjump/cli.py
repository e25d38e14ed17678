"""The command line: a thin layer over train, evaluate and the model table."""

from __future__ import annotations

import argparse
import json
import logging
import os
import shlex
import sys
from pathlib import Path

from locustjump import __version__, gl
from locustjump.config import (
    ALL_STAGES,
    BACKENDS,
    LONGEST_FILE,
    MAX_STEPS,
    MAX_SUBSTEPS,
    PRESETS,
    PRETRAINED_NAMES,
    STAGES,
    STEERING_FILE,
    TASK_STAGES,
    ConfigError,
    substeps_for,
    with_overrides,
)

EXIT_USAGE = 2
EXIT_BROKEN_PIPE = 141  # 128 + SIGPIPE, what a shell tool killed by a closed pipe returns
_interrupt_hint: list[str] = []  # what a Ctrl-C at this moment should tell the user


def _training(run: Path) -> None:
    _interrupt_hint[:] = [f"the last complete generation is checkpointed. Continue with: locustjump resume {run}"]


def _config_source_args(p: argparse.ArgumentParser) -> None:
    """Where a config comes from: preset, file, overrides, backend."""
    p.add_argument("--preset", default=None, choices=sorted(PRESETS), help="named preset (default: paper)")
    p.add_argument("--config", metavar="FILE.toml", help="TOML file merged over the preset")
    p.add_argument(
        "--set", metavar="KEY=VALUE", action="append", default=[], help="dotted override, e.g. ga.generations=20"
    )
    p.add_argument("--backend", choices=BACKENDS, help="shorthand for --set eval.backend=NAME")


def _config_args(p: argparse.ArgumentParser) -> None:
    _config_source_args(p)
    p.add_argument("--seed", type=int, help="shorthand for --set seed=N")
    p.add_argument("--out", metavar="DIR", help="run folder (default: runs/<kind>-s<seed>-<time>)")
    p.add_argument("--force", action="store_true", help="move an existing run folder aside instead of refusing")
    p.add_argument("--quiet", action="store_true", help="no per-generation progress")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="locustjump", description="Evolve a simulated locust that jumps, lands and jumps again."
    )
    parser.add_argument("--version", action="version", version=f"locustjump {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("train", help="run one stage (the later stages take earlier runs)")
    p.add_argument("stage", choices=ALL_STAGES)
    p.add_argument("--takeoff", metavar="RUN", help="run with a finished take-off stage (every later stage)")
    p.add_argument("--landing", metavar="RUN", help="run with a finished landing stage (compose, goal, light, follow)")
    p.add_argument(
        "--init-from",
        metavar="RUN",
        help="start the search from this run's genome of the stage (or a controllers .npz file, or 'pretrained'); "
        "a paper locust's skill is made steerable; a goal-directed stage starts from the run's seeking "
        "upper ANN, or else its compose upper ANN",
    )
    p.add_argument(
        "--init-any-physics",
        action="store_true",
        help="let --init-from start from a run of another [physics] (another timestep, integrator, "
        "foot_condim or contact_timeconst): its genome only starts the search, and will not behave there as it did",
    )
    _config_args(p)

    p = sub.add_parser("reproduce", help="run take-off, landing and compose in order into one run folder")
    _config_args(p)
    p.add_argument("--no-report", action="store_true", help="skip the HTML report (and its rendering) at the end")

    p = sub.add_parser("study", help="one pipeline per seed, run or resumed; a table of every seed against the bar")
    _config_source_args(p)
    p.add_argument("--seeds", required=True, help="e.g. 1-5 or 1,3,5")
    p.add_argument(
        "--out", metavar="DIR", help="study folder: a run folder per seed, and the tables (default: runs/study-PRESET)"
    )
    p.add_argument("--no-robustness", action="store_true", help="skip the robustness replay of each seed")
    p.add_argument(
        "--reuse",
        metavar="STUDY",
        help="another study's folder: copy each seed's finished stages that this config trains the same "
        "(every section equal but [eval] and the later stages'), and train the rest",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--quiet", action="store_true", help="no per-generation progress")

    p = sub.add_parser("render", help="write video, filmstrip, trajectory plot, fitness curves and jump table")
    p.add_argument("run", metavar="RUN", nargs="?")
    p.add_argument("--stage", choices=ALL_STAGES, action="append", help="stage(s) to render (default: all the run has)")
    p.add_argument(
        "--pretrained", choices=PRETRAINED_NAMES, metavar="NAME", help="render a shipped controller instead of a run"
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default: RUN/render, or render-pretrained)")
    p.add_argument("--force", action="store_true", help="replace the files of an earlier render where they exist")

    p = sub.add_parser("report", help="write RUN/report.html, one self-contained page")
    p.add_argument("run", metavar="RUN")

    p = sub.add_parser("view", help="watch a controller in MuJoCo's interactive viewer (needs a display)")
    p.add_argument("run", metavar="RUN", nargs="?")
    p.add_argument("--stage", choices=STAGES)
    p.add_argument("--pretrained", choices=PRETRAINED_NAMES, metavar="NAME")

    p = sub.add_parser("resume", help="continue an interrupted train or reproduce run from its checkpoints")
    p.add_argument("run", metavar="RUN")
    p.add_argument("--quiet", action="store_true")

    p = sub.add_parser("evaluate", help="replay a saved controller and print its jump metrics")
    p.add_argument("run", metavar="RUN", nargs="?")
    p.add_argument("--stage", choices=ALL_STAGES, help="which stage to replay (default: the last one the run has)")
    p.add_argument(
        "--pretrained",
        choices=PRETRAINED_NAMES,
        metavar="NAME",
        help=f"replay a shipped controller: {', '.join(PRETRAINED_NAMES)}",
    )
    p.add_argument("--steps", type=int, help="trial length in control steps (default: the stage's)")
    p.add_argument(
        "--command",
        dest="turn_command",  # args.command names the subcommand
        type=float,
        metavar="U",
        help="a steerable take-off's turn command in [-1, 1] (default: one replay per command it was trained on)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser(
        "fidelity",
        help="replay controllers at the training timestep and finer ones; fail if a gait depends on it",
        description="Exit status 0 when every controller holds its gait at the finer timesteps, 1 when one does not.",
    )
    p.add_argument("runs", metavar="RUN", nargs="*", help="run folders (every stage each has)")
    p.add_argument("--controllers", metavar="FILE.npz", action="append", default=[], help="a controllers file")
    p.add_argument("--pretrained", action="store_true", help="the shipped controllers")
    p.add_argument("--stage", choices=ALL_STAGES, action="append", help="stage(s) to check (default: all there are)")
    p.add_argument("--factors", type=int, nargs="+", default=None, help="timestep divisors (default: 1 2 4)")
    p.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="replay in a changed config, e.g. physics.contact_timeconst=0.004 (the same controllers on a stiffer "
        "floor); the timestep it sets is the one divided by --factors",
    )
    p.add_argument(
        "--engine",
        choices=["warp"],
        help="also replay at the training timestep in MuJoCo Warp (on eval.device), held to the same bars",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")

    p = sub.add_parser(
        "robustness",
        help="replay a controller in changed worlds (friction, payload, strength, slope, start posture, timestep)",
        description="One world parameter changed at a time; prints a table and where the compose stage misses the "
        "robustness bar; then worlds drawn over the training ranges, every parameter at once, and how often the "
        "controller stays upright in them. Writes robustness.json and robustness.png. Exit status 0 whatever the "
        "figures.",
    )
    p.add_argument("run", metavar="RUN", nargs="?")
    p.add_argument("--stage", metavar="STAGE", help="takeoff, landing or compose (default: compose)")
    p.add_argument(
        "--pretrained",
        metavar="NAME",
        help="a shipped controller instead of a run: takeoff, landing, compose, or longest-takeoff, -landing, -compose",
    )
    p.add_argument(
        "--out", metavar="DIR", help="output folder (default: RUN/robustness, or robustness-pretrained-NAME)"
    )
    p.add_argument("--force", action="store_true", help="replace robustness.json and robustness.png where they exist")
    p.add_argument(
        "--sample",
        type=int,
        metavar="N",
        help="also replay in N worlds drawn over the training ranges, every parameter at once (default: 100; 0: none)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")

    p = sub.add_parser("bench", help="measure evaluation speed against the physics limit and the naive loop")
    p.add_argument("--repeats", type=int, default=5, help="repeats per measurement; medians are reported")
    p.add_argument(
        "--gym", action="store_true", help="instead: the vector environment against SyncVectorEnv (needs [gym])"
    )
    p.add_argument("--num-envs", type=int, default=None, help="--gym: locusts per vector environment (default: 50)")
    p.add_argument(
        "--quick", action="store_true", help="short episodes and fewer sizes (a smoke run, not the reported figures)"
    )
    p.add_argument(
        "--backend",
        choices=["warp"],
        help="instead: the warp backend's closed loops (the controller on the host, on the device) "
        "against MuJoCo Warp's open loop, per number of worlds",
    )
    p.add_argument(
        "--worlds", type=int, nargs="+", default=None, help="--backend warp: world counts (default: 1k 4k 16k 64k)"
    )
    p.add_argument("--steps", type=int, default=None, help="--backend warp: control steps per trial (default: 50)")
    p.add_argument("--device", default="", help="--backend warp: the Warp device (default: a GPU where there is one)")
    p.add_argument(
        "--check-generations",
        type=int,
        default=20,
        help="compose generations run to check the wall-time estimate (0: skip)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")

    sub.add_parser("model-table", help="print the creature's parts, sizes and masses (Markdown)")

    p = sub.add_parser("config", help="print the resolved config as TOML")
    _config_args(p)
    return parser


def _load_config(args):
    from locustjump import config

    sets = list(args.set)
    if args.seed is not None:
        sets.append(f"seed={args.seed}")
    if args.backend is not None:
        sets.append(f'eval.backend="{args.backend}"')
    return config.load(args.preset or "paper", args.config, sets)


def _eta(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


def progress_line(event: dict) -> str:
    """One line of training progress (train's progress events)."""
    stage = event["stage"]
    if event["event"] == "resume":
        return f"[{stage}] resuming at generation {event['generation']}"
    if event["event"] == "skip":
        return f"[{stage}] already finished, skipped"
    e = event
    return (
        f"[{stage}] gen {e['generation'] + 1}/{e['total']}  best {e['best']:.4g}  mean {e['mean']:.4g}  "
        f"best-ever {e['best_ever']:.4g}  {e['eval_s']:.2f}s/gen  eta {_eta(e['eta_s'])}"
    )


def _say(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _training_progress(args):
    return None if args.quiet else (lambda event: _say(progress_line(event)))


def cmd_train(args, argv) -> int:
    from locustjump import backends, creature, runs, train

    cfg = _load_config(args)
    # check every input, and compile the model, before anything is written
    found = train.check_sources(args.stage, {"takeoff": args.takeoff, "landing": args.landing}, cfg)
    if args.init_any_physics and args.init_from is None:
        raise ConfigError("--init-any-physics needs --init-from")
    warm = (
        None
        if args.init_from is None
        else train.check_warm_start(args.stage, args.init_from, cfg, any_physics=args.init_any_physics)
    )
    creature.check_fits(creature.build(cfg.physics), cfg.randomize)
    backends.check_reachable(cfg.eval)
    run = Path(args.out) if args.out else runs.default_run_dir(args.stage, cfg)
    runs.prepare_run_dir(run, args.force)
    _training(run)
    inputs = train.import_frozen(run, found)
    if warm is not None:
        runs.save_npy(train.warm_path(run, args.stage), warm)
        inputs[f"init_{args.stage}"] = str(args.init_from)
    runs.write_run(run, cfg, train.run_info(["locustjump"] + argv, {"stages": [args.stage], "inputs": inputs}))
    print(f"run folder: {run}", file=sys.stderr)
    result = train.run_stages(cfg, run, [args.stage], _training_progress(args))
    print(json.dumps(result, indent=2))
    return 0


def cmd_reproduce(args, argv) -> int:
    from locustjump import backends, creature, runs, train

    cfg = _load_config(args)
    creature.check_fits(creature.build(cfg.physics), cfg.randomize)  # a model that does not compile fails here
    backends.check_reachable(cfg.eval)
    run = Path(args.out) if args.out else runs.default_run_dir(f"reproduce-{args.preset or 'paper'}", cfg)
    runs.prepare_run_dir(run, args.force)
    _training(run)
    runs.write_run(run, cfg, train.run_info(["locustjump"] + argv, {"stages": list(STAGES)}))
    print(f"run folder: {run}", file=sys.stderr)
    no_gl = getattr(args, "gl_unavailable", None)
    if no_gl:  # said now, so that it can be fixed while training runs
        print(f"locustjump: warning: the report at the end will fail: {no_gl}", file=sys.stderr)
    result = train.run_stages(cfg, run, list(STAGES), _training_progress(args))
    print(json.dumps(result, indent=2))
    if not args.no_report:
        from locustjump.report import build

        _interrupt_hint[:] = [f"training is complete; write the report with: locustjump report {run}"]
        try:
            if no_gl:
                raise gl.GLUnavailable(no_gl)
            build.write_report(run, progress=None if args.quiet else _say)
        except gl.GLUnavailable as err:  # the training itself is complete and saved
            raise gl.GLUnavailable(
                f"{err}; the training is complete and kept in {run}: once OpenGL is installed, write its report "
                f"with: locustjump report {run}"
            ) from None
    print(f"evaluate it: locustjump evaluate {run}", file=sys.stderr)
    return 0


def _source_args(args):
    if (args.run is None) == (args.pretrained is None):
        raise ConfigError(f"{args.command} needs either a RUN folder or --pretrained NAME, not both")


def _prepare_gl(args) -> None:
    """For the commands that render, before mujoco is imported (it binds its GL backend
    then): pin the backend that opens a context here. Where none does, render and
    report stop (GLUnavailable) and reproduce keeps why in args.gl_unavailable: it
    trains first."""
    args.gl_unavailable = None
    if args.command in ("render", "report"):
        gl.ensure()
    elif args.command == "reproduce" and not args.no_report:
        try:
            gl.ensure()
        except gl.GLUnavailable as err:
            args.gl_unavailable = str(err)


def cmd_render(args, argv) -> int:
    from locustjump import evaluate
    from locustjump.report import build

    _source_args(args)
    stages = [evaluate.PRETRAINED_NAMES[args.pretrained][1]] if args.pretrained else args.stage
    out = (
        Path(args.out)
        if args.out
        else (Path(f"render-pretrained-{args.pretrained}") if args.pretrained else Path(args.run) / "render")
    )
    if args.run is not None and not Path(args.run).is_dir():
        raise build.runs.RunError(f"{args.run}: run folder not found")
    build.check_out(out, stages, curves=not args.pretrained, force=args.force)
    metrics = build.render_all(
        Path(args.run) if args.run else None, stages, out, pretrained=args.pretrained, progress=_say
    )
    for stage, m in metrics.items():
        print(
            f"{stage}: {', '.join(m['render']['files'].values())} in {out} (video rendered in "
            f"{m['render']['video_s']:.1f} s)"
        )
    return 0


def cmd_report(args, argv) -> int:
    from locustjump import runs
    from locustjump.report import build

    if not Path(args.run).is_dir():
        raise runs.RunError(f"{args.run}: run folder not found")
    print(build.write_report(Path(args.run), progress=_say))
    return 0


def cmd_view(args, argv) -> int:
    from locustjump.report import view

    _source_args(args)
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        print(
            "locustjump: view needs a display (DISPLAY is not set); use 'locustjump render' for a video instead",
            file=sys.stderr,
        )
        return EXIT_USAGE
    view.show(Path(args.run) if args.run else None, args.stage, args.pretrained)
    return 0


def cmd_resume(args, argv) -> int:
    from locustjump import runs, train

    run = Path(args.run)
    cfg = runs.read_config(run)
    _training(run)
    stages = runs.read_info(run).get("stages", list(STAGES))
    result = train.run_stages(cfg, run, stages, _training_progress(args))
    print(json.dumps(result, indent=2))
    return 0


def cmd_study(args, argv) -> int:
    from locustjump import study

    try:
        seeds = study.parse_seeds(args.seeds)
    except ValueError as err:
        raise ConfigError(str(err)) from None
    args.seed = None
    _load_config(args)  # a bad config is an error before anything runs
    name = args.preset or "paper"
    root = Path(args.out) if args.out else Path("runs") / f"study-{name}"
    study.check_root(root, name)
    reuse = None
    if args.reuse is not None:
        reuse = Path(args.reuse)
        if reuse.resolve() == root.resolve():
            raise ConfigError(f"--reuse {reuse}: is the study's own --out folder")
        if not reuse.is_dir():
            raise ConfigError(f"--reuse {reuse}: is not a folder")
    plan = []
    for seed in seeds:  # every seed's folder checked before any seed's hours are spent
        cfg = _load_config(argparse.Namespace(**{**vars(args), "seed": seed}))
        if not plan:
            from locustjump import creature

            creature.check_fits(creature.build(cfg.physics), cfg.randomize)
        run = study.seed_run(root, name, seed)
        study.check_same_config(cfg, run)
        if reuse is not None:
            study.donor_run(reuse, seed)  # several candidates is an error now, not hours later
        plan.append((seed, cfg, run))
    if not all(study.finished(run) for _, _, run in plan):  # Ray is needed only to train
        from locustjump import backends

        backends.check_reachable(plan[0][1].eval)
    again = shlex.join(["locustjump", *argv])
    hint = f"the last complete generation is checkpointed. Continue with: {again}"

    def reused(stage, src, chosen_again):
        made = "; its final choice made again here" if chosen_again else ""
        print(f"[{stage}] reused from {src}{made}", file=sys.stderr)

    unfinished = [(seed, cfg, run) for seed, cfg, run in plan if not study.finished(run)]
    if plan[0][1].eval.backend == "warp" and len(unfinished) > 1:
        # one batch for every seed's generation: the GPU filled, each seed's result its own
        print(f"seeds {', '.join(str(s) for s, _, _ in unfinished)}: trained together, in one batch", file=sys.stderr)
        _interrupt_hint[:] = [hint]
        line = _training_progress(args)
        study.run_seeds_pooled(
            [(seed, cfg, run, ["locustjump"] + argv) for seed, cfg, run in unfinished],
            None if line is None else (lambda seed, event: _say(f"seed {seed}: {progress_line(event)}")),
            reuse,
            lambda seed, stage, src, chosen_again: reused(f"seed {seed}: {stage}", src, chosen_again),
        )
    rows = []
    for seed, cfg, run in plan:
        print(f"seed {seed}: {run}", file=sys.stderr)
        if not study.finished(run):
            # a Ctrl-C goes on with the study, not with this one seed
            _interrupt_hint[:] = [hint]
            study.run_seed(cfg, run, ["locustjump"] + argv, _training_progress(args), reuse=reuse, on_reuse=reused)
        rows.append(study.seed_row(run, seed, robust=not args.no_robustness))
        verdict = "passes" if rows[-1]["passes"] else "fails: " + "; ".join(rows[-1]["failures"])
        print(f"seed {seed}: {verdict}", file=sys.stderr)
        files = study.write(rows, root, seeds)  # after every seed: a long study's table so far
    if args.json:
        print(json.dumps({"rows": rows, "summary": study.summary(rows)}))
    else:
        print(study.table(rows, study.summary(rows)))
    print("wrote " + ", ".join(str(f) for f in files), file=sys.stderr)
    return 0


def cmd_evaluate(args, argv) -> int:
    from locustjump import evaluate

    if (args.run is None) == (args.pretrained is None):
        raise ConfigError("evaluate needs either a RUN folder or --pretrained NAME, not both")
    if args.steps is not None and not 1 <= args.steps <= MAX_STEPS:
        raise ConfigError(f"--steps must lie in [1, {MAX_STEPS}], got {args.steps}")
    if args.pretrained:
        cfg, genomes, provenance, stage = evaluate.load_named(args.pretrained)
        if args.stage is not None and args.stage != stage:
            raise ConfigError(f"--stage {args.stage} and --pretrained {args.pretrained} name different stages")
    else:
        cfg, genomes = evaluate.load_run(Path(args.run))
        stage = args.stage or next((s for s in reversed(ALL_STAGES) if s in genomes), None)
        if stage is None:
            raise evaluate.runs.RunError(f"{args.run}: has no finished stage to evaluate")
    if stage in TASK_STAGES and args.steps is None and args.turn_command is None:
        report, _ = evaluate.task_report(cfg, stage, genomes)
        print(json.dumps(report) if args.json else "\n".join(evaluate.task_lines(report)))
        return 0
    if args.turn_command is not None and not -1.0 <= args.turn_command <= 1.0:
        raise ConfigError(f"--command must lie in [-1, 1], got {args.turn_command}")
    commands = cfg.stage_commands(stage) if args.turn_command is None else ()
    if len(commands) > 1:  # trained on turn commands: one trial per command
        turns = [evaluate.replay(cfg, stage, genomes, args.steps, command=u)[0] for u in commands]
        if args.json:
            print(json.dumps({"stage": stage, "turns": turns}))
        else:
            print("\n\n".join("\n".join(evaluate.summary_lines(m)) for m in turns))
        return 0
    metrics, _ = evaluate.replay(cfg, stage, genomes, args.steps, command=args.turn_command)
    if args.json:
        print(json.dumps(metrics))
    else:
        print("\n".join(evaluate.summary_lines(metrics)))
    return 0


def cmd_fidelity(args, argv) -> int:
    from locustjump import evaluate, fidelity

    factors = tuple(args.factors or fidelity.FACTORS)
    if len(factors) < 2 or any(f < 1 for f in factors) or 1 not in factors:
        raise ConfigError(f"--factors needs 1 and at least one finer divisor, all >= 1, got {list(factors)}")
    if args.engine == "warp":  # its package and device, before the first replay
        from locustjump.backends.warp_backend import device_of

        device_of("")
    sources = [(str(r), *evaluate.load_run(Path(r))) for r in args.runs]
    sources += [(str(c), *evaluate.load_controllers(Path(c))[:2]) for c in args.controllers]
    if args.pretrained:
        sources.append(("pretrained", *evaluate.load_pretrained()[:2]))
        for label, file in (("pretrained longest", LONGEST_FILE), ("pretrained steering", STEERING_FILE)):
            extra = evaluate.pretrained_path(file)
            if extra.exists():  # and the other shipped files'
                sources.append((label, *evaluate.load_controllers(extra)[:2]))
    if not sources:
        raise ConfigError("fidelity needs a RUN, --controllers FILE.npz or --pretrained")
    if args.set:  # every source's own config, changed, before the first replay
        sources = [(name, with_overrides(cfg, args.set), genomes) for name, cfg, genomes in sources]
    for name, cfg, _ in sources:  # every source checked before the first replay
        if substeps_for(cfg.physics.timestep) * max(factors) > MAX_SUBSTEPS:
            raise ConfigError(
                f"--factors: {max(factors)} x {name}'s {substeps_for(cfg.physics.timestep)} physics steps per control "
                f"step is more than {MAX_SUBSTEPS}"
            )
    for stage in args.stage or ():  # a stage no source has is a typo, not a pass
        if not any(stage in genomes for _, _, genomes in sources):
            names = ", ".join(name for name, _, _ in sources)
            raise evaluate.runs.RunError(f"no {stage} stage in {names}")
    results = []
    for name, cfg, genomes in sources:
        for stage in [s for s in (args.stage or ALL_STAGES) if s in genomes]:
            # a stage trained on turn commands: each of them
            commands = cfg.stage_commands(stage)
            for command in commands or (None,):
                rows = fidelity.replays(cfg, stage, genomes, factors, command=command)
                result = {
                    "name": name if command is None else f"{name} (turn {command:+g})",
                    "stage": stage,
                    "rows": rows,
                    "failures": fidelity.failures(stage, rows),
                    "below_shipped_bar": fidelity.shipped_shortfalls(stage, rows),  # shown; the gate decides
                }
                if args.engine and stage not in TASK_STAGES:
                    engines = fidelity.engine_replays(cfg, stage, genomes, rows, command=command)
                    result.update(engines=engines, engine_failures=fidelity.engine_failures(stage, engines))
                results.append(result)
    if args.json:
        print(json.dumps(results))
    else:
        print(fidelity.table(results))
        for r in results:
            for line in r["failures"]:
                print(f"{r['name']} {r['stage']}: {line}")
            for line in r.get("engine_failures", ()):
                print(f"{r['name']} {r['stage']}: engine: {line}")
            for line in r["below_shipped_bar"]:
                print(f"{r['name']} {r['stage']}: below the shipped bar: {line}")
    return 1 if any(r["failures"] or r.get("engine_failures") for r in results) else 0


def cmd_robustness(args, argv) -> int:
    from locustjump import evaluate, robustness

    _source_args(args)
    # checked here, not by argparse: one line, not a usage block
    if args.stage is not None and args.stage not in STAGES:
        raise ConfigError(f"--stage: unknown stage '{args.stage}' (known: {', '.join(STAGES)})")
    names = [name for name, (_, stage) in PRETRAINED_NAMES.items() if stage in STAGES]
    if args.pretrained is not None and args.pretrained not in names:
        raise ConfigError(f"--pretrained: unknown name '{args.pretrained}' (known: {', '.join(names)})")
    named = PRETRAINED_NAMES[args.pretrained][1] if args.pretrained else None
    if named and args.stage and args.stage != named:
        raise ConfigError(f"--stage {args.stage} and --pretrained {args.pretrained} name different stages")
    stage = named or args.stage or "compose"
    if args.pretrained:
        cfg, genomes, _, _ = evaluate.load_named(args.pretrained)
        source, out = "pretrained", Path(args.out or f"robustness-pretrained-{args.pretrained}")
    else:
        cfg, genomes = evaluate.load_run(Path(args.run))
        source, out = str(args.run), Path(args.out) if args.out else Path(args.run) / "robustness"
    if stage not in genomes:
        raise evaluate.runs.RunError(f"{source}: has no {stage} genome (have: {', '.join(genomes) or 'none'})")
    sampled = robustness.SAMPLED_WORLDS if args.sample is None else args.sample
    if sampled < 0:
        raise ConfigError(f"--sample: need 0 or more worlds, got {sampled}")
    robustness.check_out(out, args.force)  # before the replays, which take a while
    result = robustness.run(cfg, stage, genomes, source=source, sampled=sampled)
    files = robustness.write(result, out, force=args.force)
    if args.json:
        print(json.dumps(result))
    else:
        print(robustness.table(result))
        print("\n".join(robustness.bar_lines(result) + robustness.sampled_lines(result["sampled"])))
    drawn = f" and {sampled} sampled worlds" if sampled else ""
    _say(
        f"{len(result['rows'])} grid points{drawn} replayed in {result['wall_s']:.1f} s; "
        f"wrote {', '.join(map(str, files))}"
    )
    return 0


def cmd_bench(args, argv) -> int:
    from locustjump import bench

    if args.repeats < 1 or args.check_generations < 0:
        raise ConfigError("--repeats must be >= 1 and --check-generations >= 0")
    if args.num_envs is not None and not args.gym:
        raise ConfigError("--num-envs sizes the --gym benchmark; pass --gym with it")
    if args.backend is None and (args.worlds is not None or args.device or args.steps is not None):
        raise ConfigError("--worlds, --steps and --device size the --backend warp benchmark; pass --backend warp")
    if args.backend == "warp":
        if args.gym or args.quick:
            raise ConfigError("--backend warp is a benchmark of its own: leave out --gym and --quick")
        from locustjump.backends.warp_backend import device_of

        steps = 50 if args.steps is None else args.steps
        worlds = tuple(args.worlds or bench.WARP_WORLDS)
        if min(worlds) < 1 or steps < 1:
            raise ConfigError(f"--worlds and --steps must be at least 1, got {list(worlds)} and {steps}")
        if args.worlds is None and device_of(args.device).is_cpu:
            raise ConfigError(
                "the default --worlds (1k-64k) are for a GPU; on Warp's CPU pass a few, e.g. --worlds 4 16"
            )
        out = bench.warp_profile(worlds, steps, args.repeats, args.device)
        if args.json:
            print(json.dumps(out))
        else:
            print(f"warp backend on {out['device']}, {out['steps']} control steps, median of {out['repeats']}:")
            for r in out["rows"]:
                print(
                    f"  {r['worlds']:>6} worlds, control steps/s: open loop {r['open_loop_steps_per_s']:12,.0f}; "
                    f"controller on the host {r['host_loop_steps_per_s']:12,.0f} "
                    f"({r['host_ratio_to_open_loop']:.2f} x), "
                    f"on the device {r['device_loop_steps_per_s']:12,.0f} ({r['device_ratio_to_open_loop']:.2f} x); "
                    f"device / host {r['device_over_host']:.2f}"
                )
        return 0
    if args.gym:
        num_envs = 50 if args.num_envs is None else args.num_envs
        if num_envs < 1:
            raise ConfigError(f"--num-envs must be at least 1, got {num_envs}")
        try:
            out = bench.vector_env_profile(n=num_envs, repeats=args.repeats)
        except ImportError as err:  # the [gym] extra is not installed
            raise ConfigError(str(err)) from None
        if args.json:
            print(json.dumps(out))
        else:
            r = out["control_steps_per_s"]
            print(f"{out['env']}, {out['num_envs']} locusts, {out['steps']} steps, median of {out['repeats']}:")
            print("\n".join(f"  {k}: {v:,.0f} control steps/s ({v / r['sync']:.2f} x sync)" for k, v in r.items()))
        return 0
    out = bench.run(args.repeats, args.quick, args.check_generations, progress=_say)
    if args.json:
        print(json.dumps(out))
    else:
        print("\n".join(bench.summary_lines(out)))
    return 0


def cmd_model_table(args, argv) -> int:
    from locustjump.creature import table

    print(table.markdown())
    return 0


def cmd_config(args, argv) -> int:
    from locustjump import config

    print(config.dumps_toml(_load_config(args)), end="")
    return 0


COMMANDS = {
    "train": cmd_train,
    "reproduce": cmd_reproduce,
    "study": cmd_study,
    "resume": cmd_resume,
    "evaluate": cmd_evaluate,
    "render": cmd_render,
    "report": cmd_report,
    "view": cmd_view,
    "fidelity": cmd_fidelity,
    "robustness": cmd_robustness,
    "bench": cmd_bench,
    "model-table": cmd_model_table,
    "config": cmd_config,
}


def _install_interrupt_handler() -> None:
    """First Ctrl-C: finish cleanly at the next control step (the last complete
    generation is already checkpointed). A second one interrupts at once."""
    import signal

    from locustjump.rollout import INTERRUPT

    def on_sigint(signum, frame):
        INTERRUPT.set()
        signal.signal(signal.SIGINT, signal.default_int_handler)

    signal.signal(signal.SIGINT, on_sigint)


class _OneLine(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"locustjump: {record.levelname.lower()}: {record.getMessage()}"


def _log_warnings_to_stderr() -> None:
    """The library warns through logging; the command line shows each warning as one line."""
    logger = logging.getLogger("locustjump")
    if not any(isinstance(h.formatter, _OneLine) for h in logger.handlers):
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(_OneLine())
        logger.addHandler(handler)
    logger.setLevel(logging.WARNING)
    logger.propagate = False  # shown once, here, whatever the root logger does


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        _prepare_gl(args)  # before the imports below, which import mujoco
    except gl.GLUnavailable as err:
        print(f"locustjump: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    try:
        import mujoco  # noqa: F401  (first here: it reads MUJOCO_GL once, and refuses a bad one)
    except RuntimeError as err:
        print(f"locustjump: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    from locustjump.backends.base import BackendError
    from locustjump.creature import ModelError
    from locustjump.runs import RunError

    _log_warnings_to_stderr()
    if args.command in ("train", "reproduce", "resume", "study"):
        _install_interrupt_handler()
    try:
        code = COMMANDS[args.command](args, argv)
        sys.stdout.flush()  # inside the try, so that a closed pipe is caught below
        return code
    except BrokenPipeError:
        # the reader went away (`locustjump evaluate ... | head`): stop quietly, as
        # shell tools do, and keep the interpreter's last flush off the closed pipe
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
    except (ConfigError, RunError, ModelError, BackendError, gl.GLUnavailable) as err:
        print(f"locustjump: error: {err}", file=sys.stderr)
        return EXIT_USAGE
    except OSError as err:  # a path the checks above did not foresee: still one line that names it
        where = f"{err.filename}: " if err.filename else ""
        print("; ".join([f"locustjump: error: {where}{err.strerror or err}", *_interrupt_hint]), file=sys.stderr)
        return 1 if _interrupt_hint else EXIT_USAGE  # 1: it failed in training (a full disk), not on its input
    except MemoryError as err:
        print(f"locustjump: error: out of memory ({err}); use a smaller population, trial or network", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("; ".join(["locustjump: interrupted", *_interrupt_hint]), file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
