"""Copy run folders into a folder that git keeps, holding only what resuming needs.

A long experiment outlives a session, and a session's machine does not outlive it: what
is not in the repository is gone the next time. This copies each SRC (a run folder, or
any folder of them, such as a study's) to DEST/<name of SRC> and leaves out:
- the lock (RUN/.lock) and the checkpoint kept from the generation before the last;
- the checkpoint of every finished stage (its result.json and best_genome.npy say it all).
A run that a process is training (its lock held) is refused. An unfinished stage keeps
its last checkpoint, so `locustjump resume` (or the study
command, or a pipeline script) goes on from it bit for bit. A folder copied before is
brought up to date: a stage finished since loses its copied checkpoint, other files
that the source no longer has are left in place, and a copy of another run (another
config.toml) is refused.

usage: python3 scripts/keep_runs.py SRC [SRC ...] DEST
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

from locustjump import runs

DROPPED = {".lock", "checkpoint.prev.ckpt"}


def kept(path: Path) -> bool:
    """Whether resuming the run that holds `path` needs this file."""
    if path.name in DROPPED:
        return False
    if path.suffix == ".ckpt":  # a finished stage's checkpoint is never read again
        return not (path.parent / "result.json").exists()
    return True


def keep(src: Path, dest: Path) -> list[Path]:
    """Copy src's kept files under dest / src.name; return the files written."""
    if not src.is_dir():
        raise ValueError(f"{src}: not a folder")
    for lock in src.rglob(".lock"):  # a run still training would be copied between two of its writes
        try:
            with runs.RunLock(lock.parent):
                pass
        except runs.RunError as err:
            raise ValueError(str(err)) from None
    files = sorted(p for p in src.rglob("*") if p.is_file() and kept(p))
    for path in files:  # a copy of another run is never overwritten
        target = dest / src.name / path.relative_to(src)
        if path.name == "config.toml" and target.exists() and target.read_bytes() != path.read_bytes():
            raise ValueError(f"{target}: holds another run (its config differs); nothing copied")
    written = []
    for path in files:
        target = dest / src.name / path.relative_to(src)
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(path, target)
        written.append(target)
        if path.name == "result.json":  # finished since the last copy: its checkpoints are dead weight
            for stale in target.parent.glob("*.ckpt"):
                stale.unlink()
    return written


def main(argv: list[str]) -> None:
    if len(argv) < 2:
        raise ValueError("give at least one SRC and the DEST")
    *sources, dest = (Path(a) for a in argv)
    for src in sources:
        files = keep(src, dest)
        size = sum(f.stat().st_size for f in files)
        print(f"{src} -> {dest / src.name}: {len(files)} files, {size / 1e6:.1f} MB")


if __name__ == "__main__":
    try:
        main(sys.argv[1:])
    except ValueError as err:
        sys.exit(f"keep_runs: {err}")
