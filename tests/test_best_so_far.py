"""runs.best_genome_so_far on kept runs: a finished stage's genome, an unfinished one's
checkpoint best, and a one-line error for neither."""

from pathlib import Path

import numpy as np
import pytest

from locustjump import experiments, runs

KEPT = Path(__file__).parents[1] / "results" / "pivot"


def test_the_best_so_far_is_the_finished_genome_or_the_checkpoints_best():
    done, going = KEPT / "takeoff-c2-r160", KEPT / "takeoff-alt-r160"
    size = experiments.genome_size(runs.read_config(done), "takeoff")
    finished = runs.stage_genome(done, "takeoff", size)
    np.testing.assert_array_equal(runs.best_genome_so_far(done, "takeoff", size), finished)
    ckpt = runs.load_latest_checkpoint(going / "takeoff" / "checkpoint.ckpt")
    np.testing.assert_array_equal(runs.best_genome_so_far(going, "takeoff", size), ckpt.best_genome)
    with pytest.raises(runs.RunError, match="has neither a finished landing stage nor its checkpoint"):
        runs.best_genome_so_far(done, "landing", size)
