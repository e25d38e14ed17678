"""Run folders: resolved config, per-generation metrics, genomes, atomic checkpoints.

RUN/config.toml            the resolved config
RUN/run.json               command, version, where frozen genomes came from
RUN/inputs/<stage>.npy     frozen genomes copied from earlier runs
RUN/<stage>/metrics.csv    per generation: best, mean, worst, diversity, failures
RUN/<stage>/timing.csv     per generation: evaluation and wall seconds (kept
                           apart so that metrics.csv is reproducible byte for byte)
RUN/<stage>/checkpoint.ckpt  GA state after the last complete generation
RUN/<stage>/champions.npy  select_worlds (take-off, compose): each generation's best so far
RUN/<stage>/selection.csv  select_worlds: their scores in held-out worlds
RUN/<stage>/best_genome.npy  best genome of the stage (or the one selected), once it has finished
RUN/<stage>/result.json    summary, written last: its presence means "done"
"""

from __future__ import annotations

import fcntl
import hashlib
import io
import json
import logging
import os
import signal
import time
import tomllib
from pathlib import Path

import numpy as np

from locustjump import config as config_mod
from locustjump.optim.cmaes import CMAState
from locustjump.optim.rcga import GAState

log = logging.getLogger(__name__)
CHECKPOINT_FORMAT = 1
METRICS_HEADER = "generation,best,mean,worst,best_ever,diversity,n_failed\n"
TIMING_HEADER = "generation,eval_s,wall_s\n"


class RunError(ValueError):
    """A run folder or file is missing, mismatched or corrupt; the message names it."""


# Fault injection for the crash tests: LOCUSTJUMP_FAULT="point:n" SIGKILLs this
# process the n-th time it reaches `point` (eval, checkpoint, stage). A real
# kill, at a moment no outside timer could hit reliably.
_FAULT_COUNTS: dict[str, int] = {}


def fault_point(point: str) -> None:
    spec = os.environ.get("LOCUSTJUMP_FAULT")
    if not spec:
        return
    name, _, n = spec.partition(":")
    if name != point:
        return
    _FAULT_COUNTS[point] = _FAULT_COUNTS.get(point, 0) + 1
    if _FAULT_COUNTS[point] == int(n or 1):
        os.kill(os.getpid(), signal.SIGKILL)


# ----- atomic files ----------------------------------------------------------------------


def _fsync_dir(folder: Path) -> None:
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write(path: Path, data: bytes, keep_previous: Path | None = None) -> None:
    """Write to a temporary file, fsync it, rename it over path, fsync the folder.

    With keep_previous, the old file is first renamed there, so that a crash at
    any moment leaves a complete file at path or at keep_previous."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    if keep_previous is not None and path.exists():
        os.replace(path, keep_previous)
        fault_point("checkpoint")  # between the renames: only the previous file exists
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def save_npy(path: Path, array: np.ndarray) -> None:
    buf = io.BytesIO()
    np.save(buf, np.asarray(array), allow_pickle=False)
    atomic_write(path, buf.getvalue())


NUMPY_MAGIC = {"npy": b"\x93NUMPY", "npz": b"PK\x03\x04"}  # np.save's header; np.savez's zip


def load_numpy(path: Path, kind: str):
    """np.load for a file that must be .npy or .npz (`kind`). A file that is neither is a
    ValueError that says so: numpy itself reports any such file as pickled data."""
    with open(path, "rb") as f:
        head = f.read(len(NUMPY_MAGIC[kind]))
    if head != NUMPY_MAGIC[kind]:
        raise ValueError(f"it is not a .{kind} file")
    return np.load(path, allow_pickle=False)


def load_genome(path: Path, expected_size: int | None = None) -> np.ndarray:
    try:
        g = load_numpy(path, "npy")
    except FileNotFoundError:
        raise RunError(f"{path}: genome file not found") from None
    except (ValueError, OSError, EOFError) as err:
        raise RunError(f"{path}: not a readable .npy genome ({err})") from None
    if g.dtype.kind != "f" or g.ndim != 1 or (expected_size is not None and g.size != expected_size):
        raise RunError(f"{path}: expected a float genome of shape ({expected_size},), got {g.dtype} {g.shape}")
    if not np.all(np.isfinite(g)):
        raise RunError(f"{path}: genome holds non-finite values")
    return g


# ----- checkpoints -----------------------------------------------------------------------


def _digest(meta: dict, payload: bytes) -> str:
    """Checksum over the header's fields and the payload: a flipped bit anywhere shows."""
    fields = {k: v for k, v in meta.items() if k != "sha256"}
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode() + payload).hexdigest()


def _checkpoint_parts(state) -> tuple[dict, dict]:
    """The header fields and the arrays of an optimiser state. An RCGA state has no
    "kind" field, as in the checkpoints written before there were two optimisers."""
    if isinstance(state, CMAState):
        name, keys, pos, has_gauss, cached = state.np_state
        meta = {
            "kind": "cmaes",
            "np_state": [name, int(pos), int(has_gauss), float(cached)],
            "improved_at": state.improved_at,
            "restarts": state.restarts,
        }
        es = np.frombuffer(state.es, dtype=np.uint8)
        return meta, {"population": state.population, "best_genome": state.best_genome, "es": es, "np_keys": keys}
    known = state.known_fitness if state.known_fitness is not None else np.full(len(state.population), np.nan)
    meta = {"rng_state": state.rng_state, "improved_at": state.improved_at, "restarts": state.restarts}
    return meta, {"population": state.population, "best_genome": state.best_genome, "known_fitness": known}


def _state_from(meta: dict, arrays) -> GAState | CMAState:
    common = (arrays["population"], int(meta["generation"]))
    # improved_at and restarts came with opt-in restarts; older checkpoints ran without
    restart = (int(meta.get("improved_at", 0)), int(meta.get("restarts", 0)))
    if meta.get("kind", "rcga") == "cmaes":
        name, pos, has_gauss, cached = meta["np_state"]
        np_state = (name, arrays["np_keys"], pos, has_gauss, cached)
        es = arrays["es"].tobytes()
        return CMAState(*common, es, np_state, arrays["best_genome"], float(meta["best_fitness"]), *restart)
    known = arrays["known_fitness"] if "known_fitness" in arrays.files else None
    return GAState(*common, meta["rng_state"], arrays["best_genome"], float(meta["best_fitness"]), known, *restart)


def checkpoint_kind(state) -> str:
    return "cmaes" if isinstance(state, CMAState) else "rcga"


def save_checkpoint(path: Path, state: GAState | CMAState) -> None:
    fields, arrays = _checkpoint_parts(state)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    payload = buf.getvalue()
    meta = {
        "format": CHECKPOINT_FORMAT,
        "generation": state.generation,
        "best_fitness": state.best_fitness,
        **fields,
        "payload_bytes": len(payload),
    }
    meta["sha256"] = _digest(meta, payload)
    header = json.dumps(meta, sort_keys=True).encode() + b"\n"
    atomic_write(path, header + payload, keep_previous=previous_path(path))


def load_checkpoint(path: Path) -> GAState | CMAState:
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise RunError(f"{path}: checkpoint not found") from None
    head, sep, payload = raw.partition(b"\n")
    try:
        meta = json.loads(head)
        ok = (
            bool(sep)
            and isinstance(meta, dict)
            and meta.get("format") == CHECKPOINT_FORMAT
            and isinstance(meta.get("sha256"), str)
        )
    except (json.JSONDecodeError, UnicodeDecodeError):
        ok = False
    if not ok:
        raise RunError(f"{path}: not a locustjump checkpoint of format {CHECKPOINT_FORMAT}")
    if _digest(meta, payload) != meta["sha256"]:
        raise RunError(f"{path}: checkpoint is truncated or corrupted (checksum mismatch)")
    try:
        return _state_from(meta, np.load(io.BytesIO(payload), allow_pickle=False))
    except Exception as err:  # checksummed yet unreadable: written by another version
        raise RunError(f"{path}: checkpoint cannot be read ({type(err).__name__}: {err})") from None


def previous_path(path: Path) -> Path:
    path = Path(path)
    return path.with_name(path.stem + ".prev" + path.suffix)


def load_latest_checkpoint(path: Path) -> GAState:
    """The checkpoint at path or, if it is missing or corrupt, the previous one
    (with a logged warning)."""
    path = Path(path)
    prev = previous_path(path)
    try:
        return load_checkpoint(path)
    except RunError as err:
        if not prev.exists():
            raise
        if path.exists():
            log.warning("%s; using the previous checkpoint %s", err, prev)
        return load_checkpoint(prev)


# ----- metrics ---------------------------------------------------------------------------


def fmt(x: float) -> str:
    return repr(float(x))


def append_line(path: Path, header: str, line: str) -> None:
    new = not path.exists()
    with open(path, "a") as f:
        if new:
            f.write(header)
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


def truncate_rows(path: Path, generation: int) -> None:
    """Keep the header and the data lines of generations before `generation` (their
    first field; resume after a crash). One line a generation, except where a
    generation counts several budget units (IPOP's doubled populations)."""
    if not path.exists():
        return
    lines = path.read_text().splitlines(keepends=True)
    kept = [line for line in lines[1:] if line.strip() and int(line.split(",", 1)[0]) < generation]
    atomic_write(path, "".join(lines[:1] + kept).encode())


def read_metrics(path: Path) -> list[dict]:
    """A stage's metrics.csv, one dict of floats per generation; RunError naming the
    line where one does not read."""
    import csv

    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        rows = []
        for row in reader:
            try:
                rows.append({k: float(v) for k, v in row.items()})
            except (TypeError, ValueError):  # a cut-off row (None) or text
                raise RunError(f"{path} line {reader.line_num}: not a row of numbers") from None
        return rows


# ----- run folders -----------------------------------------------------------------------


class RunLock:
    """An exclusive lock on a run folder, so two processes never write one at once."""

    def __init__(self, run: Path):
        self.path = Path(run) / ".lock"
        self.fd = None

    def __enter__(self):
        self.fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self.fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(self.fd, 32, 0).decode(errors="replace").strip() or "?"
            os.close(self.fd)
            self.fd = None
            raise RunError(
                f"{self.path.parent}: in use by another locustjump process (pid {holder}); wait for it or stop it"
            ) from None
        os.ftruncate(self.fd, 0)
        os.pwrite(self.fd, str(os.getpid()).encode(), 0)
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None


def default_run_dir(kind: str, cfg, root: str = "runs") -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path(root) / f"{kind}-s{cfg.seed}-{stamp}"


class HeldRuns:
    """The locks of `path` and of the run folders directly inside it (a study's), held
    while the folder is moved: a RunError if a process trains in one, and none can
    start to until they are released. Only existing lock files are taken (nothing is
    added to a folder that is not a run's); a flock moves with its folder."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.fds: list[int] = []

    def __enter__(self):
        runs = [self.path, *(p for p in self.path.iterdir() if p.is_dir())] if self.path.is_dir() else []
        for run in runs:
            try:
                fd = os.open(run / ".lock", os.O_RDWR)
            except OSError:  # no lock file: never trained in
                continue
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "?"
                os.close(fd)
                self.__exit__()
                raise RunError(
                    f"{run}: in use by another locustjump process (pid {holder}); wait for it or stop it"
                ) from None
            self.fds.append(fd)
        return self

    def __exit__(self, *exc):
        for fd in self.fds:
            fcntl.flock(fd, fcntl.LOCK_UN)
            os.close(fd)
        self.fds = []


def aside_path(path: Path) -> Path:
    """Where --force moves `path`: a name no file has yet."""
    stem = f"{path.name}.replaced-{time.strftime('%Y%m%d-%H%M%S')}"
    aside, k = path.with_name(stem), 1
    while aside.exists() or aside.is_symlink():
        k += 1
        aside = path.with_name(f"{stem}-{k}")
    return aside


def prepare_run_dir(path: Path, force: bool) -> Path:
    """Create an empty run folder. An existing non-empty one is never overwritten:
    without force it is an error; with force it is moved aside, not deleted, unless
    a process is training in it."""
    path = Path(path)
    if path.exists() and (not path.is_dir() or any(path.iterdir())):
        what = "run folder exists" if path.is_dir() else "exists and is not a folder"
        if not force:
            raise RunError(f"{path}: {what}; pass --force to move it aside, or choose another --out")
        with HeldRuns(path):
            try:
                path.rename(aside_path(path))
            except OSError as err:
                raise RunError(f"{path}: cannot move it aside ({err.strerror})") from None
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RunError(f"{path}: cannot create the run folder ({err.strerror})") from None
    return path


def write_run(path: Path, cfg, info: dict) -> None:
    atomic_write(path / "config.toml", config_mod.dumps_toml(cfg).encode())
    atomic_write(path / "run.json", (json.dumps(info, indent=2, sort_keys=True) + "\n").encode())


def read_text(path: Path) -> str:
    """A run file's text; RunError if it is a folder, unreadable or not UTF-8."""
    try:
        return config_mod.read_text(path)
    except config_mod.ConfigError as err:
        raise RunError(str(err)) from None


# The tables every run's config.toml has held since the first: later ones ([optimizer],
# [worlds], ...) may be missing from an older run, and take their defaults. [eval] is
# written last, so a file cut short lacks it.
CORE_SECTIONS = ("physics", "controller", "ga", "takeoff", "landing", "compose", "eval")


def read_config(run: Path):
    """A run's config.toml. Its core tables must be there: a file without them is
    damaged (emptied, cut short), and is never read as the defaults."""
    p = Path(run) / "config.toml"
    if not p.exists():
        raise RunError(f"{run}: not a run folder (no config.toml)")
    text = read_text(p)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise RunError(f"{p}: not valid TOML: {err}") from None
    missing = ["seed"] * ("seed" not in data) + [f"[{name}]" for name in CORE_SECTIONS if name not in data]
    if missing:
        raise RunError(f"{p}: incomplete (missing {', '.join(missing)}); it is not the config the run was written with")
    try:
        return config_mod.loads_toml(text)
    except config_mod.ConfigError as err:
        raise RunError(f"{p}: {err}") from None


def read_info(run: Path) -> dict:
    """A run's run.json ({} where there is none); RunError if it is damaged."""
    p = Path(run) / "run.json"
    if not p.exists():
        return {}
    try:
        info = json.loads(read_text(p))
    except json.JSONDecodeError:
        raise RunError(f"{p}: not valid JSON") from None
    if not isinstance(info, dict):
        raise RunError(f"{p}: not a JSON object")
    stages = info.get("stages", [])
    if not isinstance(stages, list) or any(s not in config_mod.ALL_STAGES for s in stages):
        known = ", ".join(config_mod.ALL_STAGES)
        raise RunError(f"{p}: 'stages' must be a list of stage names ({known}), got {stages!r}")
    return info


def read_result(run: Path, stage: str) -> dict:
    """A finished stage's result.json; RunError if it is damaged."""
    p = Path(run) / stage / "result.json"
    try:
        result = json.loads(read_text(p))
    except json.JSONDecodeError:
        raise RunError(f"{p}: not valid JSON") from None
    if not isinstance(result, dict) or not all(k in result for k in ("generations", "wall_s")):
        raise RunError(f"{p}: not a stage's result (expected generations and wall_s)")
    return result


def stage_done(run: Path, stage: str) -> bool:
    return (Path(run) / stage / "result.json").exists()


def stage_genome(run: Path, stage: str, size: int) -> np.ndarray:
    """A stage's best genome from a run: its own result, or a frozen input copy."""
    run = Path(run)
    own = run / stage / "best_genome.npy"
    if stage_done(run, stage):
        return load_genome(own, size)
    copy = run / "inputs" / f"{stage}.npy"
    if copy.exists():
        return load_genome(copy, size)
    raise RunError(f"{run}: has no finished {stage} stage")


def best_genome_so_far(run: Path, stage: str, size: int) -> np.ndarray:
    """A stage's best genome: its finished one, or its checkpoint's best so far."""
    run = Path(run)
    if stage_done(run, stage):
        return stage_genome(run, stage, size)
    ckpt = run / stage / "checkpoint.ckpt"
    if not ckpt.exists():
        raise RunError(f"{run}: has neither a finished {stage} stage nor its checkpoint")
    return load_latest_checkpoint(ckpt).best_genome
