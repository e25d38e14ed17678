"""Copy a finished reproduce run's three genomes into the package's pretrained file.

usage: python3 scripts/ship_pretrained.py RUN
"""

from __future__ import annotations

import sys
from pathlib import Path

from locustjump import evaluate, runs


def main(run: Path) -> None:
    cfg, genomes = evaluate.load_run(run)
    missing = [s for s in ("takeoff", "landing", "compose") if s not in genomes]
    if missing:
        raise runs.RunError(f"{run}: no finished {', '.join(missing)} stage")
    info = runs.read_info(run)
    provenance = {"command": info.get("command"), "seed": cfg.seed, "version": info.get("version"), "run": run.name}
    evaluate.save_controllers(evaluate.pretrained_path(), cfg, genomes, provenance)
    print(f"wrote {evaluate.pretrained_path()} from {run}: {' '.join(provenance['command'])}")


if __name__ == "__main__":
    try:
        main(Path(sys.argv[1]))
    except (IndexError, runs.RunError) as err:
        sys.exit(f"ship_pretrained: {err}")
