"""scripts/best_at_generation.py: a run's best so far at one generation."""

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).parents[1] / "scripts" / "best_at_generation.py"
_spec = importlib.util.spec_from_file_location("best_at_generation", SCRIPT)
probe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(probe)


def test_it_takes_the_last_best_recorded_at_or_before_the_generation():
    rows = np.array([[0.0, 1.0, 1.0], [3.0, 2.0, 2.0], [7.0, 3.0, 3.0]])
    assert probe.champion_at(rows, 3)[0] == 3
    assert probe.champion_at(rows, 6)[1].tolist() == [2.0, 2.0]
    assert probe.champion_at(rows, 100)[0] == 7
    with pytest.raises(ValueError, match="by generation -1"):
        probe.champion_at(rows, -1)
    with pytest.raises(ValueError):
        probe.champion_at(np.empty((0, 3)), 5)


def test_a_folder_without_champions_is_a_one_line_error(tmp_path):
    out = subprocess.run([sys.executable, str(SCRIPT), str(tmp_path)], capture_output=True, text=True)
    assert out.returncode != 0
    assert out.stderr.strip().splitlines() == [
        f"best_at_generation.py: {tmp_path}/takeoff/champions.npy: no such file (not a run with a takeoff stage?)"
    ]


def test_an_unfinished_run_is_replayed_from_its_champions(tmp_path):
    # a kept run's config and champions, without the best genome and result of a finished stage
    kept = Path(__file__).parents[1] / "results" / "stiff-floor" / "rcga-takeoff-s1"
    run = tmp_path / "unfinished"
    (run / "takeoff").mkdir(parents=True)
    for name in ("config.toml", "run.json", "takeoff/champions.npy"):
        shutil.copy(kept / name, run / name)
    out = subprocess.run([sys.executable, str(SCRIPT), str(run), "--generation", "15"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    (row,) = [line for line in out.stdout.splitlines() if line.startswith(f"| {run} |")]
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert int(cells[1]) <= 15
    assert all(float(c.split(" / ")[0]) > 0 for c in cells[2:])  # a take-off that jumps, at dt and dt/4
