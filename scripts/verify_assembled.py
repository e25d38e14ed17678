"""Check that an assembled study seed (scripts/assemble_seed.py) is what the study
command itself trains: each stage is trained afresh by `locustjump train` with the
preset and seed, on the seed folder's own frozen skills, stopped after its first K
generations (SIGINT), and its metrics.csv must be the assembled stage's first rows,
byte for byte. Every row holds the generation's best, mean, worst and diversity, so
equal rows mean the same search.

usage: python3 scripts/verify_assembled.py SEED_DIR --preset P --seed N [--generations K] [--set K=V]...
   e.g. python3 scripts/verify_assembled.py results/study-r5/randomized-s1 --preset randomized --seed 1
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from locustjump import experiments
from locustjump.config import STAGES


def rows(path: Path) -> list[str]:
    return path.read_text().splitlines() if path.exists() else []


def train_prefix(stage: str, seed_dir: Path, args, out: Path) -> list[str]:
    """The header and first K rows of `stage`'s metrics.csv, trained afresh into `out`."""
    cmd = ["locustjump", "train", stage, "--preset", args.preset, "--seed", str(args.seed), "--out", str(out)]
    cmd += [a for need in experiments.needs(stage) for a in (f"--{need}", str(seed_dir))]  # its frozen skills
    cmd += [a for kv in args.set for a in ("--set", kv)] + ["--quiet"]
    metrics = out / stage / "metrics.csv"
    with subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True) as p:
        while len(rows(metrics)) < 1 + args.generations and p.poll() is None:
            time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=600)
    got = rows(metrics)
    if len(got) < 1 + args.generations:
        sys.exit(f"{stage}: the fresh run stopped after {len(got) - 1} generations: {err.strip()}")
    return got[: 1 + args.generations]


def main(argv: list[str]) -> None:
    p = argparse.ArgumentParser()
    p.add_argument("seed_dir", type=Path)
    p.add_argument("--preset", required=True)
    p.add_argument("--seed", type=int, required=True)
    p.add_argument(
        "--generations", type=int, default=2, help="generations to compare per stage (a compose generation is minutes)"
    )
    p.add_argument("--set", action="append", default=[])
    args = p.parse_args(argv)
    same = True
    with tempfile.TemporaryDirectory() as tmp:
        for stage in STAGES:
            want = rows(args.seed_dir / stage / "metrics.csv")[: 1 + args.generations]
            got = train_prefix(stage, args.seed_dir, args, Path(tmp) / stage)
            ok = got == want
            same &= ok
            print(f"{stage}: {'the same' if ok else 'DIFFERENT'} in generations 0-{args.generations - 1}")
    sys.exit(0 if same else 1)


if __name__ == "__main__":
    main(sys.argv[1:])
