"""Which physics keeps evolved take-offs honest? A measured experiment per variant.

For each physics variant: evolve take-off adversaries (CMA-ES and the RCGA, a few
seeds, a short budget) in that physics, then replay each adversary and the
shipped take-off at the training timestep, half and a quarter of it (the
fidelity gate). Prints one Markdown row per controller, and the cost of the
variant's physics (control steps per second of one batch, measured here).

usage: python3 scripts/fidelity_study.py OUT [VARIANT ...] [--seeds 1 2 3] [--generations 100]
Resumable: a finished training run in OUT is reused, an interrupted one resumed.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from locustjump import config, creature, evaluate, experiments, fidelity
from locustjump.backends.batch import BatchBackend

BASE_DT = 1.0 / 480.0


def _xml(edit) -> str:
    return edit(Path(creature.model_path()).read_text())


def _set_option(text: str, **attrs) -> str:
    def repl(m):
        tag = m.group(0)
        for k, v in attrs.items():
            tag = (
                re.sub(rf'{k}="[^"]*"', f'{k}="{v}"', tag)
                if f'{k}="' in tag
                else tag.replace("<option", f'<option {k}="{v}"')
            )
        return tag

    return re.sub(r"<option[^>]*/>", repl, text, count=1)


def _scale_armature(text: str, k: float) -> str:
    return re.sub(r'armature="([0-9.e-]+)"', lambda m: f'armature="{float(m.group(1)) * k:g}"', text)


def _scale_kp(text: str, k: float) -> str:
    return re.sub(r'<position kp="([0-9.e-]+)"', lambda m: f'<position kp="{float(m.group(1)) * k:g}"', text)


# name -> (timestep, integrator, model text or None for the packaged one)
VARIANTS = {
    "base": (BASE_DT, "implicitfast", None),
    "dt960": (BASE_DT / 2, "implicitfast", None),
    "dt1920": (BASE_DT / 4, "implicitfast", None),
    "rk4": (BASE_DT, "RK4", None),
    "rk4_720": (1.0 / 720.0, "RK4", None),
    "rk4_960": (BASE_DT / 2, "RK4", None),
    "rk4_240": (BASE_DT * 2, "RK4", None),
    "rk4_kp_half": (BASE_DT, "RK4", lambda: _xml(lambda t: _scale_kp(t, 0.5))),
    "implicit": (BASE_DT, "implicit", None),
    "armature4": (BASE_DT, "implicitfast", lambda: _xml(lambda t: _scale_armature(t, 4.0))),
    "kp_half": (BASE_DT, "implicitfast", lambda: _xml(lambda t: _scale_kp(t, 0.5))),
    "solref4ms": (BASE_DT, "implicitfast", lambda: _xml(lambda t: t.replace('solref="0.02 1"', 'solref="0.004 1"'))),
    "pyramidal": (BASE_DT, "implicitfast", lambda: _xml(lambda t: _set_option(t, cone="pyramidal"))),
}


def variant_sets(name: str, out: Path) -> list[str]:
    dt, integrator, text = VARIANTS[name]
    sets = [f"physics.timestep={dt!r}", f'physics.integrator="{integrator}"']
    if text is not None:
        path = out / "models" / f"{name}.xml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text())
        sets.append(f'physics.model_file="{path}"')
    return sets


def train(run: Path, sets: list[str], optimizer: str, seed: int, generations: int, fitness: str) -> None:
    if (run / "takeoff" / "result.json").exists():
        return
    common = ["--set", f"ga.generations={generations}", "--set", f'optimizer.kind="{optimizer}"', "--quiet"]
    common += [x for s in sets for x in ("--set", s)]
    if run.exists():
        cmd = ["resume", str(run), "--quiet"]
    else:
        cmd = ["train", "takeoff", "--preset", fitness, "--seed", str(seed), "--out", str(run), *common]
    res = subprocess.run([sys.executable, "-m", "locustjump.cli", *cmd], capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"{run}: {res.stderr.strip()[-500:]}")


def physics_rate(cfg: config.Config, genome: np.ndarray, n: int = 50, repeats: int = 3) -> float:
    """Control steps per second of one single-threaded batch running the take-off of `genome`."""
    exp = dataclasses.replace(experiments.make(cfg, "takeoff"), steps=100)
    backend = BatchBackend(creature.build(cfg.physics), nthread=1)
    g = np.repeat(genome[None], n, axis=0)
    backend.evaluate(exp, g)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        backend.evaluate(exp, g)
        times.append(time.perf_counter() - t)
    return n * exp.steps / float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("variants", nargs="*", default=list(VARIANTS))
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--generations", type=int, default=100)
    ap.add_argument("--optimizers", nargs="+", default=["cmaes", "rcga"])
    ap.add_argument("--fitness", default="robust", choices=["paper", "robust"])
    args = ap.parse_args()
    shipped_cfg, shipped, _ = evaluate.load_pretrained()
    rows = []
    for name in args.variants:
        sets = variant_sets(name, args.out)
        vcfg = config.load(args.fitness, overrides=sets)
        rate = physics_rate(vcfg, shipped["takeoff"])
        print(f"[{name}] {rate:,.0f} control steps/s (one core, shipped take-off)", file=sys.stderr, flush=True)
        controllers = [("shipped", dataclasses.replace(shipped_cfg, physics=vcfg.physics), shipped)]
        for opt in args.optimizers:
            for seed in args.seeds:
                run = args.out / f"{name}-{opt}-{args.fitness}-s{seed}"
                t0 = time.perf_counter()
                train(run, sets, opt, seed, args.generations, args.fitness)
                cfg, genomes = evaluate.load_run(run)
                print(f"[{name}] {run.name} ready ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
                controllers.append((run.name, cfg, genomes))
        for label, cfg, genomes in controllers:
            reps = fidelity.replays(cfg, "takeoff", genomes)
            fails = fidelity.failures("takeoff", reps)
            rows.append({"variant": name, "controller": label, "rate": rate, "rows": reps, "failures": fails})
            r1, r4 = reps[1], reps[4]
            print(
                f"| {name} | {label} | {r1['takeoff_speed_mps']:.2f} / {r4['takeoff_speed_mps']:.2f} | "
                f"{r1['first_jump_bl']:.2f} / {reps[2]['first_jump_bl']:.2f} / {r4['first_jump_bl']:.2f} | "
                f"{r1['min_up']:.2f} | {'pass' if not fails else 'FAIL'} |",
                flush=True,
            )
    (args.out / "fidelity_study.json").write_text(json.dumps(rows, indent=1, default=str))


if __name__ == "__main__":
    main()
