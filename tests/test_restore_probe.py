"""scripts/restore_probe.py: the landed posture put back to the crouch before the next take-off."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from locustjump import controllers, evaluate

SCRIPT = Path(__file__).parents[1] / "scripts" / "restore_probe.py"
_spec = importlib.util.spec_from_file_location("restore_probe", SCRIPT)
probe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(probe)


def test_the_schedule_runs_takeoff_landing_restore_takeoff_landing():
    class Seq:
        nets, max_delta, command, mirror = ("t", "l"), np.ones(5), None, "none"

    s = probe.Schedule(Seq(), controllers.Restore(np.ones(5)), 3, 2, 1)
    got = [int(s.choose(k, np.zeros((1, 12)), None)[0]) for k in range(10)]
    assert got == [0, 0, 0, 1, 1, 2, 0, 0, 0, 1]


@pytest.fixture(scope="module")
def shipped():
    cfg, genomes, _ = evaluate.load_pretrained()
    return cfg, genomes


def test_without_a_restore_the_next_takeoff_starts_from_the_landed_femur(shipped):
    """The shipped landing leaves phi1 at its -20-degree limit (docs/model.md); 40
    steps of the restore put it back to the crouch's 0."""
    cfg, genomes = shipped
    landed = probe.replay(cfg, genomes, 0.0, 100, 0)
    restored = probe.replay(cfg, genomes, 0.0, 100, 40)
    assert landed["phi1_deg_at_retakeoff"] == pytest.approx(-20.0, abs=0.5)
    assert abs(restored["phi1_deg_at_retakeoff"]) < 1.0
    assert restored["second_jump_bl"] != landed["second_jump_bl"]


def test_bad_numbers_are_one_line():
    res = subprocess.run(
        [sys.executable, str(SCRIPT), "somewhere", "--restore", "ten"], capture_output=True, text=True, timeout=60
    )
    assert res.returncode != 0 and res.stderr.strip().splitlines() == [
        "restore_probe.py: --restore and --command take numbers separated by commas"
    ]
