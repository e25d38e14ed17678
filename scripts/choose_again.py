"""Make a finished stage's final choice again, under other select_* keys, in a copy.

The study command does this for the stages it reuses (`--reuse`); this does it for a
single run folder, such as one of the optimiser comparison's. SRC is copied to OUT,
which must not exist (nothing is overwritten) and appears only once the choice is
made. OUT's STAGE makes its choice among its latest bests so far again
(`train.choose_again`) under SRC's config with each --set applied, e.g. `--set
compose.select_gate=true --set compose.select_bar=seed` (the randomized-gated
preset's). Prints selection.csv and the choice.

usage: python3 scripts/choose_again.py SRC OUT STAGE [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
from pathlib import Path

from locustjump import config, runs, train


def main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("src", type=Path)
    p.add_argument("out", type=Path)
    p.add_argument("stage", choices=sorted(config.SELECTING_STAGES))
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides")
    args = p.parse_args(argv)
    try:
        if not (args.src / args.stage / "result.json").exists():
            raise runs.RunError(f"{args.src}: has no finished {args.stage} stage")
        if args.out.exists():
            raise runs.RunError(f"{args.out}: exists; choose a new folder")
        cfg = config.load(path=str(args.src / "config.toml"), overrides=args.overrides)
        config.validate(cfg)
        if not train.selects(cfg, args.stage):
            raise config.ConfigError(f"{args.stage}.select_worlds is 0: there is no choice to make")
        # made in a sibling and renamed when done: an interrupted choice leaves no OUT
        args.out.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=f".{args.out.name}.", dir=args.out.parent))
        try:
            copy = work / args.out.name
            shutil.copytree(args.src, copy, ignore=shutil.ignore_patterns(".lock"))
            runs.atomic_write(copy / "config.toml", config.dumps_toml(cfg).encode())
            train.choose_again(cfg, copy, args.stage, copy / args.stage)
            copy.rename(args.out)
        finally:
            shutil.rmtree(work)
    except (config.ConfigError, runs.RunError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    folder = args.out / args.stage
    print((folder / train.SELECTION).read_text(), end="")
    print(json.dumps(json.loads((folder / "result.json").read_text())["selected"]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
