"""Runs survive real crashes: SIGKILL at several points, SIGINT, corrupt checkpoints.

Each interrupted run is resumed and must end byte for byte where an uninterrupted
run with the same seed ends: final population, best genomes, metrics files.
"""

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from locustjump import runs

STAGES = ("takeoff", "landing", "compose")
# No report: it is three quarters of a run's time, and not what these tests check.
ARGS = ["reproduce", "--preset", "tiny", "--set", "ga.generations=4", "--seed", "5", "--quiet", "--no-report"]


def start(args, env_extra=None):
    env = dict(os.environ, PYTHONUNBUFFERED="1", **(env_extra or {}))
    return subprocess.Popen(
        [sys.executable, "-m", "locustjump.cli", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def run(args, env_extra=None):
    p = start(args, env_extra)
    out, err = p.communicate(timeout=600)
    return p.returncode, out, err


def final_state(folder: Path) -> dict:
    out = {}
    for s in STAGES:
        d = folder / s
        out[f"{s}/metrics"] = (d / "metrics.csv").read_bytes()
        out[f"{s}/best"] = (d / "best_genome.npy").read_bytes()
        out[f"{s}/population"] = runs.load_checkpoint(d / "checkpoint.ckpt").population.tobytes()
    return out


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ref") / "run"
    rc, _, err = run(ARGS + ["--out", folder])
    assert rc == 0, err
    return final_state(folder)


def wait_for_rows(metrics: Path, rows: int, timeout: float = 120) -> None:
    """Wait until metrics.csv holds `rows` lines (header included)."""
    deadline = time.time() + timeout
    while not (metrics.exists() and len(metrics.read_text().splitlines()) >= rows) and time.time() < deadline:
        time.sleep(0.01)


def resume_and_compare(folder, reference):
    rc, _, err = run(["resume", folder, "--quiet"])
    assert rc == 0, err
    assert final_state(folder) == reference


@pytest.mark.parametrize(
    "fault",
    [
        "eval:3",  # mid-generation, in the take-off stage
        "eval:7",  # mid-generation, in the landing stage
        "checkpoint:6",  # between the renames of a checkpoint write
        "stage:1",  # between take-off and landing
        "stage:2",  # between landing and compose
    ],
)
def test_sigkill_then_resume_is_exact(tmp_path, reference, fault):
    folder = tmp_path / "run"
    rc, _, _ = run(ARGS + ["--out", folder], {"LOCUSTJUMP_FAULT": fault})
    assert rc == -signal.SIGKILL
    resume_and_compare(folder, reference)


CMA_ARGS = ARGS + ["--set", 'optimizer.kind="cmaes"']


@pytest.fixture(scope="module")
def cma_reference(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cma_ref") / "run"
    rc, _, err = run(CMA_ARGS + ["--out", folder])
    assert rc == 0, err
    return final_state(folder)


@pytest.mark.parametrize("fault", ["eval:3", "checkpoint:6", "eval:11"])
def test_cmaes_sigkill_then_resume_is_exact(tmp_path, cma_reference, reference, fault):
    """CMA-ES keeps numpy's global generator in its own state: a resume continues the
    same samples, bit for bit, and the run differs from the RCGA's."""
    folder = tmp_path / "run"
    rc, _, _ = run(CMA_ARGS + ["--out", folder], {"LOCUSTJUMP_FAULT": fault})
    assert rc == -signal.SIGKILL
    resume_and_compare(folder, cma_reference)
    assert cma_reference["takeoff/metrics"] != reference["takeoff/metrics"]


def test_sigkill_at_a_random_moment_then_resume_is_exact(tmp_path, reference):
    folder = tmp_path / "run"
    p = start(ARGS + ["--out", folder])
    wait_for_rows(folder / "landing" / "metrics.csv", 2)
    time.sleep(random.Random(7).uniform(0.0, 0.2))
    p.send_signal(signal.SIGKILL)
    p.communicate()
    assert p.returncode == -signal.SIGKILL
    resume_and_compare(folder, reference)


def test_sigint_stops_cleanly_and_says_how_to_resume(tmp_path, reference):
    folder = tmp_path / "run"
    p = start(ARGS + ["--out", folder])
    wait_for_rows(folder / "takeoff" / "metrics.csv", 3)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert f"locustjump resume {folder}" in err and "Traceback" not in err
    resume_and_compare(folder, reference)


def test_corrupt_checkpoint_falls_back_to_the_previous_one(tmp_path, reference):
    folder = tmp_path / "run"
    rc, _, _ = run(ARGS + ["--out", folder], {"LOCUSTJUMP_FAULT": "eval:3"})
    assert rc == -signal.SIGKILL
    ck = folder / "takeoff" / "checkpoint.ckpt"
    assert runs.previous_path(ck).exists()
    ck.write_bytes(ck.read_bytes()[:100])  # truncated
    rc, _, err = run(["resume", folder, "--quiet"])
    assert rc == 0, err
    assert "checkpoint.ckpt" in err and "previous checkpoint" in err
    assert final_state(folder) == reference


def test_corrupt_checkpoint_without_a_previous_one_is_a_clear_error(tmp_path):
    folder = tmp_path / "run"
    rc, _, _ = run(ARGS + ["--out", folder], {"LOCUSTJUMP_FAULT": "eval:2"})
    assert rc == -signal.SIGKILL
    ck = folder / "takeoff" / "checkpoint.ckpt"
    assert not runs.previous_path(ck).exists()
    ck.write_bytes(b"garbage")
    rc, _, err = run(["resume", folder])
    assert rc == 2
    assert err.strip().count("\n") == 0 and "checkpoint.ckpt" in err and "Traceback" not in err


def test_two_processes_cannot_write_one_run(tmp_path):
    folder = tmp_path / "run"
    rc, _, _ = run(ARGS + ["--out", folder], {"LOCUSTJUMP_FAULT": "eval:2"})
    with runs.RunLock(folder):
        rc, _, err = run(["resume", folder])
    assert rc == 2 and "in use by another locustjump process" in err
    rc, _, err = run(["resume", folder, "--quiet"])
    assert rc == 0, err


def test_sigint_stops_a_background_study_cleanly_and_it_goes_on_where_it_stopped(tmp_path, reference):
    """A study started in the background (`nohup ... &`: SIGINT ignored from the start)
    still stops cleanly on SIGINT, tells the user the command that goes on, and that
    command ends its seed where an uninterrupted pipeline of the same seed ends."""
    root = tmp_path / "study"
    args = ["study", "--preset", "tiny", "--set", "ga.generations=4", "--seeds", "5", "--out", root, "--quiet"]
    args += ["--no-robustness"]
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen(
        [sys.executable, "-m", "locustjump.cli", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN),
    )
    wait_for_rows(root / "tiny-s5" / "takeoff" / "metrics.csv", 3)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err
    assert "Continue with: locustjump study --preset tiny" in err and "Traceback" not in err
    assert not (root / "tiny-s5" / "compose" / "result.json").exists()
    rc, _, err = run(args)
    assert rc == 0, err
    assert final_state(root / "tiny-s5") == reference
