"""Assemble one study seed's folder from stages already trained elsewhere under the same
config, rather than training them again. A stage is taken only where everything that
decides it is the same: the source's config but for the other stages' sections and
[eval], and the genomes it was trained on (the compose's frozen take-off and landing).
The study then finds the stages finished and trains only what is missing.

usage: python3 scripts/assemble_seed.py DEST --preset P --seed N [--set K=V]... STAGE=RUN...
   e.g. python3 scripts/assemble_seed.py results/study-r5/randomized-s2 --preset randomized \\
            --seed 2 takeoff=results/study-r4/randomized-s2 landing=results/study-r4/randomized-s2
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
from pathlib import Path

import numpy as np

from locustjump import config, experiments, runs, train
from locustjump.config import ALL_STAGES, STAGES


def same_for(stage: str, have: config.Config, want: config.Config) -> bool:
    """Does `have` train `stage` as `want` does (its other stages and [eval] aside)?"""
    others = {s: getattr(want, s) for s in ALL_STAGES if s != stage}
    return dataclasses.replace(have, eval=want.eval, **others) == want


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser()
    p.add_argument("dest")
    p.add_argument("--preset", required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--set", action="append", default=[])
    p.add_argument("stages", nargs="+", metavar="STAGE=RUN")
    args = p.parse_args(argv)
    cfg = config.load(args.preset, overrides=[*args.set, f"seed={args.seed}"])
    dest = Path(args.dest)
    taken = dict(item.split("=", 1) for item in args.stages)
    if not set(taken) <= set(STAGES):
        raise runs.RunError(f"stages are {', '.join(STAGES)}; got {', '.join(taken)}")
    for stage, src in taken.items():
        if not runs.stage_done(Path(src), stage):
            raise runs.RunError(f"{src}: its {stage} stage is not finished")
        if not same_for(stage, runs.read_config(Path(src)), cfg):
            raise runs.RunError(
                f"{src}: trains {stage} under another config than --preset {args.preset} --seed {args.seed}"
            )
    for stage in [s for s in STAGES if s in taken]:  # in order: the genomes each was trained on
        for need in experiments.needs(stage):
            size = experiments.genome_size(cfg, need)
            used = runs.stage_genome(Path(taken[stage]), need, size)
            mine = runs.stage_genome(Path(taken[need]), need, size) if need in taken else None
            if mine is None or not np.array_equal(used, mine):
                raise runs.RunError(f"{taken[stage]}: its {stage} was trained on another {need} than the one taken")
    runs.prepare_run_dir(dest, force=False)
    note = "; ".join(f"{s} from {src}" for s, src in taken.items())
    info = train.run_info(["locustjump", "study", "--preset", args.preset], {"stages": list(STAGES), "study": True})
    runs.write_run(dest, cfg, dict(info, assembled=note + " (the same config: scripts/assemble_seed.py)"))
    for stage, src in taken.items():
        shutil.copytree(Path(src) / stage, dest / stage, ignore=shutil.ignore_patterns(".lock"))
    print(f"{dest}: {note}")


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except (runs.RunError, config.ConfigError) as err:
        sys.exit(f"assemble_seed: {err}")
