"""The benchmark's parts: its open-loop replay is the same physics as the closed loop,
and its JSON has the documented keys. (Speed itself is reported, not asserted.)"""

import os

import numpy as np
from mujoco import batch as mjbatch

from locustjump import bench, config, creature
from locustjump.rollout import run_loop


def test_open_loop_replay_reproduces_the_closed_loop():
    cfg = config.load("paper")
    cr = creature.build(cfg.physics)
    exp, rng = bench._compose_experiment(cfg, 60)
    g = bench._genomes(exp, cfg, rng, 4)
    rec = bench.RecordingBatch(cr, 4, 1)
    rec.reset()
    traj = run_loop(rec, cr, exp.policy(g), 4, 60)
    controls = np.repeat(np.stack(rec.ctrl_log, axis=1), cr.substeps, axis=1)
    b = mjbatch.Batch(cr.model, nsim=4, nthread=2)
    b.reset()
    out = b.rollout(60 * cr.substeps, control=controls, record=("qpos",))
    np.testing.assert_array_equal(out["qpos"][:, cr.substeps - 1 :: cr.substeps, 0:3], traj.pos[:, 1:])


def test_measure_reports_the_documented_keys():
    out = bench.measure(config.load("paper"), 6, 30, 3)
    for key in (
        "physics_limit_steps_per_s",
        "closed_loop_steps_per_s",
        "naive_steps_per_s",
        "ratio_to_limit",
        "speedup_vs_naive",
        "cores",
    ):
        assert key in out and out[key] > 0
    # the ratio is the median of the three back-to-back pairs
    assert len(out["ratio_per_repeat"]) == 3
    assert out["ratio_to_limit"] == sorted(out["ratio_per_repeat"])[1]


def test_paper_control_steps_counts_every_stage():
    cfg = config.load("paper")
    # 50 in the first generation, then 45 a generation: the 5 elites keep their fitness
    assert bench.paper_control_steps(cfg) == (50 + 999 * 45) * (100 + 300 + 3000)


def test_linearity_of_an_exact_line():
    fit = bench.linearity([1, 2, 4], [2.0, 4.0, 8.0])
    assert abs(fit["slope_s"] - 2) < 1e-12 and fit["per_unit_spread"] == 1.0
    assert bench.linearity([1, 2], [1.0, 3.0])["per_unit_spread"] == 1.5


def test_the_vector_environment_profile_times_each_side_and_reports_ratios():
    out = bench.vector_env_profile(n=3, steps=5, repeats=2, overrides=["takeoff.steps=4"])
    rates = out["control_steps_per_s"]
    assert set(rates) == {"sync", "batch_1_thread", f"batch_{os.cpu_count()}_threads"}
    assert all(v > 0 for v in rates.values())
    assert out["ratio_to_sync"]["batch_1_thread"] == rates["batch_1_thread"] / rates["sync"]
