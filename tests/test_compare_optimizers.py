"""scripts/compare_optimizers.py: the spread of each optimiser's jump metrics over seeds."""

import importlib.util
from pathlib import Path

_spec = importlib.util.spec_from_file_location(
    "compare_optimizers", Path(__file__).parents[1] / "scripts" / "compare_optimizers.py"
)
compare = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(compare)


def run(optimizer, stage, jump, fine_jump, speed=1.1, up=0.9):
    row = {"first_jump_bl": jump, "takeoff_speed_mps": speed, "min_up": up, "n_jumps": 1, "mean_jump_bl": jump}
    return {"optimizer": optimizer, "stage": stage, "at_dt": row, "at_finest": dict(row, first_jump_bl=fine_jump)}


def test_the_metrics_table_gives_median_and_range_per_optimiser_at_both_timesteps():
    data = [
        run("rcga", "takeoff", 0.80, 0.70),
        run("rcga", "takeoff", 0.90, 0.95),
        run("rcga", "takeoff", 0.85, 0.90),
        run("cmaes", "takeoff", 1.00, 0.99),
    ]
    lines = compare.metrics_table(data, ["takeoff"]).splitlines()
    assert "| takeoff | rcga | 3 | first_jump_bl | 0.85 [0.8, 0.9] | 0.9 [0.7, 0.95] |" in lines
    assert "| takeoff | cmaes | 1 | first_jump_bl | 1 [1, 1] | 0.99 [0.99, 0.99] |" in lines
    assert sum("takeoff_speed_mps" in line for line in lines) == 2
    assert not any("landing" in line for line in lines)  # no run of it, no row
