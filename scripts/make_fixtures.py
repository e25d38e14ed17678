"""Copy the best genomes of finished runs into controllers files, as test fixtures.

usage: python3 scripts/make_fixtures.py OUT_DIR RUN... [--prefix P] [--stages S...]
Each RUN becomes OUT_DIR/<prefix><run name>.npz: the run's config, every stage
genome it has, and where they came from (the run's own command). The tests in
tests/test_fixtures.py replay every file there through the fidelity gate.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from locustjump import evaluate


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--prefix", default="")
    ap.add_argument("--stages", nargs="+", help="only these stages (default: every one the run has)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for run in args.runs:
        cfg, genomes = evaluate.load_run(run)
        genomes = {s: g for s, g in genomes.items() if not args.stages or s in args.stages}
        command = json.loads((run / "run.json").read_text()).get("command")
        path = args.out / f"{args.prefix}{run.name}.npz"
        evaluate.save_controllers(path, cfg, genomes, {"run": run.name, "command": command, "stages": list(genomes)})
        print(f"{path}: {', '.join(genomes)}")


if __name__ == "__main__":
    main()
