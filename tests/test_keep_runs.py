"""scripts/keep_runs.py: a kept copy of a half-trained run resumes bit for bit."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from train_helpers import Interrupting

from locustjump import backends, config, creature, runs, train

_spec = importlib.util.spec_from_file_location("keep_runs", Path(__file__).parents[1] / "scripts" / "keep_runs.py")
keep_runs = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(keep_runs)


def _landing(cfg, run, backend):
    return train.train_stage(cfg, "landing", run, train.frozen_for("landing", run, cfg), backend)


def test_kept_copy_drops_what_resume_never_reads_and_resumes_exactly(tmp_path):
    cfg = config.load("tiny", overrides=["ga.generations=5"])
    be = backends.make(cfg.eval, creature.build(cfg.physics))
    run = tmp_path / "src" / "run-s0"
    train.train_stage(cfg, "takeoff", run, {}, be)
    with pytest.raises(KeyboardInterrupt):
        _landing(cfg, run, Interrupting(be, 4))
    (run / ".lock").write_text("")

    kept = keep_runs.keep(tmp_path / "src", tmp_path / "kept")
    names = {p.relative_to(tmp_path / "kept" / "src").as_posix() for p in kept}
    assert "run-s0/takeoff/result.json" in names and "run-s0/takeoff/best_genome.npy" in names
    assert "run-s0/takeoff/checkpoint.ckpt" not in names  # finished: never read again
    assert "run-s0/landing/checkpoint.ckpt" in names  # unfinished: where resume starts
    assert not any(n.endswith((".lock", "checkpoint.prev.ckpt")) for n in names)

    copy = tmp_path / "kept" / "src" / "run-s0"
    assert runs.load_checkpoint(copy / "landing" / "checkpoint.ckpt").generation == 3
    resumed = _landing(cfg, copy, be)
    reference = tmp_path / "ref"
    train.train_stage(cfg, "takeoff", reference, {}, be)
    uninterrupted = _landing(cfg, reference, be)
    assert np.array_equal(resumed, uninterrupted)
    metrics = "landing/metrics.csv"
    assert (copy / metrics).read_bytes() == (reference / metrics).read_bytes()
    # the source finishes too; kept again, the copy's landing sheds its checkpoint
    _landing(cfg, run, be)
    keep_runs.keep(tmp_path / "src", tmp_path / "again")
    keep_runs.keep(tmp_path / "src", tmp_path / "kept")
    assert sorted(p.name for p in (copy / "landing").iterdir()) == sorted(
        p.name for p in (tmp_path / "again" / "src" / "run-s0" / "landing").iterdir()
    )
    assert not list((copy / "landing").glob("*.ckpt"))


def test_keep_refuses_a_missing_source_in_one_line(tmp_path):
    script = Path(__file__).parents[1] / "scripts" / "keep_runs.py"
    res = subprocess.run(
        [sys.executable, script, tmp_path / "nowhere", tmp_path / "kept"], capture_output=True, text=True
    )
    assert res.returncode == 1 and res.stderr.strip().endswith("nowhere: not a folder")
    assert "Traceback" not in res.stderr and not (tmp_path / "kept").exists()


def test_keep_never_overwrites_a_copy_of_another_run(tmp_path):
    for name, seed in (("a", 0), ("b", 1)):
        run = tmp_path / name / "run"
        run.mkdir(parents=True)
        (run / "config.toml").write_text(f"seed = {seed}\n")
        (run / "notes.txt").write_text(name)
    keep_runs.keep(tmp_path / "a" / "run", tmp_path / "kept")
    with pytest.raises(ValueError, match="holds another run"):
        keep_runs.keep(tmp_path / "b" / "run", tmp_path / "kept")
    assert (tmp_path / "kept" / "run" / "notes.txt").read_text() == "a"
    (tmp_path / "a" / "run" / "notes.txt").write_text("a, later")  # the same run, further on: updated
    keep_runs.keep(tmp_path / "a" / "run", tmp_path / "kept")
    assert (tmp_path / "kept" / "run" / "notes.txt").read_text() == "a, later"


def test_keep_refuses_a_run_that_is_training(tmp_path):
    run = tmp_path / "src" / "run"
    run.mkdir(parents=True)
    (run / "config.toml").write_text("seed = 0\n")
    with runs.RunLock(run), pytest.raises(ValueError, match="in use by another locustjump process"):
        keep_runs.keep(tmp_path / "src", tmp_path / "kept")
    assert not (tmp_path / "kept").exists()
    keep_runs.keep(tmp_path / "src", tmp_path / "kept")  # released: copied
    assert (tmp_path / "kept" / "src" / "run" / "config.toml").exists()
