"""The warp backend on Warp's CPU device, against the batch backend (C MuJoCo).

Warp computes in float32 and the batch backend in float64, so the two agree within
tolerances, stated here, and not bit for bit; on one device, Warp gives the same result
every time. Short trials and small batches: Warp on the CPU is for tests, not speed.
LOCUSTJUMP_WARP_TEST_DEVICE=cuda:0 runs them on a GPU instead (scripts/gpu_check.sh).
"""

import dataclasses
import json
import os

import numpy as np
import pytest
from backend_helpers import assert_only_it_failed, drive_unstable
from cli_helpers import cli

pytest.importorskip("mujoco_warp", reason="the warp extra is not installed: pip install -e '.[warp]'")

from locustjump import config, evaluate, experiments, runs, study  # noqa: E402
from locustjump.backends import BackendError, make, warp_loop  # noqa: E402
from locustjump.backends.batch import BatchBackend, BatchPhysics  # noqa: E402
from locustjump.backends.warp_backend import WarpBackend, WarpPhysics  # noqa: E402
from locustjump.creature import build, world_fields  # noqa: E402
from locustjump.optim import rcga  # noqa: E402
from locustjump.rollout import run_loop  # noqa: E402
from locustjump.worlds import Worlds  # noqa: E402

DEVICE = os.environ.get("LOCUSTJUMP_WARP_TEST_DEVICE", "cpu")

# Over a whole 100-step take-off, the torso's position stays within this of C MuJoCo's
# (metres; measured about 3e-5), and the fitness within this relative difference.
POS_TOL_M = 2e-4
FITNESS_RTOL = 1e-3
# The controller on the device against the same on the host, both on Warp: bit for bit
# on Warp's CPU device (measured: the shipped skills, and 40 random take-offs and
# composes); on a GPU, whose tanh and atan2 round otherwise, the torsos within this (m)
LOOP_POS_TOL_M = 1e-4


def _genomes(exp, cfg, n, seed):
    lo, hi = exp.init_bounds(cfg)
    return rcga.make_rng(seed).uniform(lo, hi, size=(n, exp.layout.size))


@pytest.fixture(scope="module")
def warp(creature):
    return WarpBackend(creature, device=DEVICE)


def test_a_takeoff_on_warp_follows_c_mujoco_and_ranks_the_same(cfg, creature, warp):
    exp = experiments.make(cfg, "takeoff")
    g = _genomes(exp, cfg, 6, 11)
    fb, tb = BatchBackend(creature, nthread=1).evaluate(exp, g)
    fw, tw = warp.evaluate(exp, g)
    assert not tw.failed.any()
    assert np.abs(tw.pos - tb.pos).max() < POS_TOL_M
    assert np.abs(tw.pos - tb.pos)[:, :10].max() < 1e-6  # the first steps all but alike
    np.testing.assert_allclose(fw, fb, rtol=FITNESS_RTOL, atol=1e-7)
    assert np.array_equal(np.argsort(fw), np.argsort(fb))
    assert np.mean(tw.contacts == tb.contacts) > 0.99  # a contact at the margin may count on one only


def test_warp_gives_the_same_result_every_time(cfg, creature, warp):
    exp = experiments.make(cfg, "takeoff")
    g = _genomes(exp, cfg, 4, 3)
    f1, t1 = warp.evaluate(exp, g)
    f2, t2 = warp.evaluate(exp, g)
    assert np.array_equal(f1, f2) and np.array_equal(t1.pos, t2.pos)
    # a fresh backend, its graph captured anew
    f3, _ = WarpBackend(creature, device=DEVICE).evaluate(exp, g)
    assert np.array_equal(f1, f3)


def test_an_individual_on_warp_does_not_depend_on_its_batch(cfg, warp):
    """What lets a study pool its seeds into one batch (backends.pool)."""
    exp = experiments.make(cfg, "takeoff")
    g = _genomes(exp, cfg, 6, 5)
    f_all, t_all = warp.evaluate(exp, g)
    f_part, t_part = warp.evaluate(exp, g[[4, 1]])
    assert np.array_equal(f_all[[4, 1]], f_part) and np.array_equal(t_all.pos[[4, 1]], t_part.pos)
    f_twice, _ = warp.evaluate(exp, np.concatenate([g, g[::-1]]))
    assert np.array_equal(f_twice, np.concatenate([f_all, f_all[::-1]]))


def test_randomised_worlds_on_warp_are_c_mujocos():
    """Per-world friction, payload, strength, start posture and slope
    (creature.world_fields) and the constants derived from them reach every world, not
    only the first: the shipped take-off, a real jump, in five worlds, on the device loop."""
    pcfg, genomes, _ = evaluate.load_pretrained()
    cr = build(pcfg.physics)
    exp = experiments.make(pcfg, "takeoff")
    n = 5
    policy = exp.policy(np.repeat(genomes["takeoff"][None], n, axis=0))
    worlds = Worlds(
        friction=np.array([1.0, 0.6, 1.0, 1.0, 1.0]),
        payload=np.array([0.0, 0.0, 0.3, 0.0, 0.0]),
        strength=np.array([1.0, 1.0, 1.0, 0.8, 1.0]),
        start_posture=np.array([0.0, 0.0, 0.0, 0.0, 0.01]),
        start_pitch=np.zeros(n),
        slope=np.deg2rad([0.0, 0.0, 0.0, 0.0, 5.0]),
        start_femur=np.zeros(n),
    )
    tb = BatchBackend(cr, nthread=1).rollout(policy, n, exp.steps, None, worlds)
    tw = WarpBackend(cr, device=DEVICE).rollout(policy, n, exp.steps, None, worlds)
    err = np.abs(tw.pos - tb.pos).max(axis=(1, 2))
    assert err.max() < POS_TOL_M
    # each changed world lands far from the nominal world 0, on both engines alike
    apart = np.abs(tw.pos - tw.pos[:1]).max(axis=(1, 2))[1:]
    assert np.all(apart > 10 * err.max())


def test_a_raised_femur_on_warp_runs_on_the_host_loop_as_c_mujoco():
    """A world whose femur starts raised (its servo targets there too, which the device
    loop does not start from) runs on the host loop, and jumps as in C MuJoCo."""
    pcfg, genomes, _ = evaluate.load_pretrained()
    cr = build(pcfg.physics)
    exp = experiments.make(pcfg, "takeoff")
    policy = exp.policy(np.repeat(genomes["takeoff"][None], 2, axis=0))
    w = Worlds(**{**_nominal(2), "start_femur": np.deg2rad([0.0, -15.0])})
    tb = BatchBackend(cr, nthread=1).rollout(policy, 2, exp.steps, None, w)
    tw = WarpBackend(cr, device=DEVICE).rollout(policy, 2, exp.steps, None, w)
    assert np.abs(tw.pos - tb.pos).max() < POS_TOL_M
    assert np.abs(tw.pos[1] - tw.pos[0]).max() > 10 * np.abs(tw.pos - tb.pos).max()
    raised = dataclasses.replace(pcfg, randomize=dataclasses.replace(pcfg.randomize, draws=2, start_femur_deg=10.0))
    on_warp = dataclasses.replace(raised, eval=dataclasses.replace(raised.eval, backend="warp", control="device"))
    assert config.engine_of(on_warp)[-1] == "host"
    plain = dataclasses.replace(on_warp, randomize=dataclasses.replace(on_warp.randomize, start_femur_deg=0.0))
    assert config.engine_of(plain)[-1] == "device"


def test_an_unstable_world_on_warp_is_failed_and_the_others_untouched(cfg, creature):
    """A world driven unstable (a huge servo gain) is marked failed and reset after
    every step; every other world runs exactly as in a clean batch."""
    exp = experiments.make(cfg, "takeoff")
    g = _genomes(exp, cfg, 4, 1)
    policy = exp.policy(g)
    fields = world_fields(creature, Worlds(**{f: v for f, v in _nominal(4).items()}))

    clean = WarpPhysics(creature, 4, DEVICE)
    clean.set_worlds(fields)
    clean.reset()
    ref = run_loop(clean, creature, policy, 4, exp.steps)

    drive_unstable(fields["actuator_gainprm"], fields["actuator_biasprm"], fields["actuator_forcerange"])
    bad = WarpPhysics(creature, 4, DEVICE)
    bad.set_worlds(fields)
    bad.reset()
    traj = run_loop(bad, creature, policy, 4, exp.steps)

    assert_only_it_failed(exp, traj, ref)
    for state in (bad.d.qpos, bad.d.qvel, bad.d.ctrl, bad.d.qacc_warmstart):  # reset, not left to spread NaN
        assert np.all(np.isfinite(state.numpy()))

    # and the batch backend, in C MuJoCo, fails the same world
    c = BatchPhysics(creature, 4, 1)
    c.set_worlds(fields)
    c.reset()
    assert run_loop(c, creature, policy, 4, exp.steps).failed.tolist() == [False, False, True, False]


def _nominal(n):
    return {
        "friction": np.ones(n),
        "payload": np.zeros(n),
        "strength": np.ones(n),
        "start_posture": np.zeros(n),
        "start_pitch": np.zeros(n),
        "slope": np.zeros(n),
        "start_femur": np.zeros(n),
    }


def test_the_warp_backend_is_chosen_by_the_config(cfg, creature):
    c = config.load("tiny", overrides=["eval.backend=warp", f"eval.device={DEVICE}"])
    assert isinstance(make(c.eval, creature), WarpBackend)
    bad = config.load("tiny", overrides=["eval.backend=warp", "eval.device=tpu:7"])
    with pytest.raises(BackendError, match="eval.device: no Warp device 'tpu:7'"):
        make(bad.eval, creature)


def test_the_engine_axis_replays_the_shipped_takeoff_in_warp_as_in_c_mujoco():
    res = cli("fidelity", "--pretrained", "--stage", "takeoff", "--engine", "warp", "--factors", "1", "2", "--json")
    assert res.returncode == 0, res.stderr
    (shipped,) = [r for r in json.loads(res.stdout) if r["name"] == "pretrained"]  # stdout is the JSON alone
    c, w = shipped["engines"]["mujoco"], shipped["engines"]["warp"]
    assert shipped["engine_failures"] == []
    assert c == shipped["rows"]["1"]  # C MuJoCo's row is the gate's own dt/1 replay
    assert abs(w["first_jump_bl"] - c["first_jump_bl"]) < 1e-3 and w["min_up"] >= 0.5


def test_the_warp_benchmark_times_the_closed_loop_against_warps_open_loop():
    res = cli(
        "bench", "--backend", "warp", "--device", DEVICE, "--worlds", 2, 5, "--steps", 3, "--repeats", 1, "--json"
    )
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["device"].startswith(DEVICE.split(":")[0]) and [r["worlds"] for r in out["rows"]] == [2, 5]
    for r in out["rows"]:
        assert min(r[f"{k}_loop_steps_per_s"] for k in ("host", "device", "open")) > 0
        # a closed loop does all the open loop does, and more: never much faster. 3 steps
        # timed once beside other tests are noisy (1.55 seen under pytest-xdist), so the
        # bound catches a loop that skips the physics, not a slow one
        assert 0 < r["host_ratio_to_open_loop"] < 3.0 and 0 < r["device_ratio_to_open_loop"] < 3.0
        assert r["device_over_host"] > 0
    res = cli("bench", "--worlds", 4)
    assert res.returncode == 2 and res.stderr.strip().endswith("benchmark; pass --backend warp")
    res = cli("bench", "--backend", "warp", "--device", "cpu")  # a GPU's sizes would take hours here
    assert res.returncode == 2 and "on Warp's CPU pass a few, e.g. --worlds 4 16" in res.stderr


def test_a_study_on_warp_trains_its_seeds_in_one_batch_as_each_alone(tmp_path):
    """Seeds 1 and 2 of a tiny study, in randomised worlds, pooled into one Warp batch
    per generation: seed 2's stages are byte-identical to its study alone."""
    base = ["study", "--preset", "tiny", "--backend", "warp", "--set", f"eval.device={DEVICE}", "--no-robustness"]
    base += ["--set", "randomize.draws=2", "--set", "ga.generations=1"]
    res = cli(*base, "--seeds", "1-2", "--out", tmp_path / "pooled")
    assert res.returncode == 0, res.stderr
    assert "seeds 1, 2: trained together, in one batch" in res.stderr
    # the second seed, alone (the first's evaluations ran in the same rollouts)
    assert cli(*base, "--seeds", 2, "--quiet", "--out", tmp_path / "alone").returncode == 0
    for stage in ("takeoff", "landing", "compose"):
        for f in ("best_genome.npy", "metrics.csv"):
            pooled = (tmp_path / "pooled" / "tiny-s2" / stage / f).read_bytes()
            assert pooled == (tmp_path / "alone" / "tiny-s2" / stage / f).read_bytes(), (stage, f)
    one, two = (runs.read_metrics(tmp_path / "pooled" / f"tiny-s{s}" / "takeoff" / "metrics.csv") for s in (1, 2))
    assert [r["best"] for r in one] != [r["best"] for r in two]  # two seeds, two searches


def test_a_study_refuses_to_mix_c_mujoco_and_warp(tmp_path):
    base = ["study", "--preset", "tiny", "--seeds", "1", "--no-robustness", "--quiet", "--out", tmp_path]
    assert cli(*base, "--set", "ga.generations=1").returncode == 0
    res = cli(*base, "--set", "ga.generations=1", "--backend", "warp", "--set", "eval.device=cpu")
    assert res.returncode == 2 and "was trained with mujoco, not warp on cpu, control on the device" in res.stderr
    on_device = config.load("tiny", overrides=["eval.backend=warp", "eval.device=cpu"])
    (tmp_path / "w").mkdir()
    runs.write_run(tmp_path / "w", on_device, {})
    on_host = config.load("tiny", overrides=["eval.backend=warp", "eval.device=cpu", "eval.control=host"])
    refused = "with warp on cpu, control on the device, not warp on cpu, control on the host"
    with pytest.raises(runs.RunError, match=refused):
        study.check_same_config(on_host, tmp_path / "w")  # the device loop's float32 controller is its own too
    assert config.engine_of(config.load("tiny")) == ("mujoco",)
    split = ['controller.steering="split"', "eval.backend=warp", "eval.device=cpu"]
    # the steerable locust's controller runs on the host, whatever eval.control says
    assert config.engine_of(config.load("tiny", overrides=split)) == ("warp", "cpu", "host")
    assert config.engine_of(config.load("tiny", overrides=[*split, "eval.control=host"])) == ("warp", "cpu", "host")
    # a Warp run written before eval.control existed ran its controller on the host
    old = config.dumps_toml(on_device).replace('control = "device"\n', "")
    assert config.loads_toml(old).eval.control == "host"
    c = config.load("tiny", overrides=["eval.backend=warp", "eval.device=cpu"])
    assert not study.reusable_stages(config.load("tiny"), c)  # nothing of a C MuJoCo run is Warp's


def _shipped(stage, n, steps=None):
    pcfg, genomes, _ = evaluate.load_pretrained()
    exp = experiments.make(pcfg, stage, genomes)
    return build(pcfg.physics), exp.policy(np.repeat(genomes[stage][None], n, axis=0)), steps or exp.steps


@pytest.mark.parametrize(("stage", "steps"), [("takeoff", None), ("landing", None), ("compose", 240)])
def test_the_controller_on_the_device_drives_as_on_the_host(stage, steps):
    """Each policy the device loop runs (Single, Sequence, Composed): the shipped skill in
    two worlds, one started off its crouch, against rollout.run_loop on the host."""
    cr, policy, steps = _shipped(stage, 2, steps)
    assert warp_loop.supports(policy, cr)
    start = np.array([0.0, 0.005])
    host = WarpBackend(cr, device=DEVICE, control="host").rollout(policy, 2, steps, start)
    device = WarpBackend(cr, device=DEVICE, control="device")
    traj = device.rollout(policy, 2, steps, start)
    assert not traj.failed.any()
    assert np.abs(traj.pos[0] - traj.pos[1]).max() > 1e-3  # its start counted
    if DEVICE == "cpu":
        for field in ("pos", "vel", "com_vel", "up", "yaw", "angles", "contacts", "choice"):
            assert np.array_equal(getattr(traj, field), getattr(host, field)), field
    else:
        assert np.abs(traj.pos - host.pos).max() < LOOP_POS_TOL_M
        assert np.array_equal(traj.choice, host.choice) and np.mean(traj.contacts == host.contacts) > 0.99
    again = device.rollout(policy, 2, steps, start)  # its graph replayed with fresh buffers
    assert np.array_equal(again.pos, traj.pos) and np.array_equal(again.choice, traj.choice)


def test_the_steerable_locust_runs_its_controller_on_the_host(cfg, creature):
    """What the device loop does not run falls back to rollout.run_loop, unchanged."""
    split = config.load("tiny", overrides=['controller.steering="split"'])
    exp = experiments.make(split, "takeoff")
    policy = exp.policy(_genomes(exp, split, 2, 4))
    assert not warp_loop.supports(policy, creature)
    on_device = WarpBackend(creature, device=DEVICE).rollout(policy, 2, 20)
    on_host = WarpBackend(creature, device=DEVICE, control="host").rollout(policy, 2, 20)
    assert np.array_equal(on_device.pos, on_host.pos)


def test_an_unstable_world_in_the_device_loop_is_failed_and_the_others_untouched(cfg, creature):
    exp = experiments.make(cfg, "takeoff")
    policy = exp.policy(_genomes(exp, cfg, 4, 1))
    fields = world_fields(creature, Worlds(**_nominal(4)))
    clean = WarpPhysics(creature, 4, DEVICE)
    clean.set_worlds(fields)
    clean.reset()
    ref = warp_loop.run_device_loop(clean, creature, policy, 4, exp.steps)

    drive_unstable(fields["actuator_gainprm"], fields["actuator_biasprm"], fields["actuator_forcerange"])
    bad = WarpPhysics(creature, 4, DEVICE)
    bad.set_worlds(fields)
    bad.reset()
    traj = warp_loop.run_device_loop(bad, creature, policy, 4, exp.steps)
    assert_only_it_failed(exp, traj, ref)
    if DEVICE == "cpu":  # the failed world too, recorded and chosen for as on the host
        host = WarpPhysics(creature, 4, DEVICE)
        host.set_worlds(fields)
        host.reset()
        on_host = run_loop(host, creature, policy, 4, exp.steps)
        assert np.array_equal(traj.pos, on_host.pos, equal_nan=True)
        assert np.array_equal(traj.choice, on_host.choice)
    k = int(np.argmax(~np.isfinite(traj.pos[2]).all(axis=1) | (np.abs(traj.pos[2]) > 1e3).any(axis=1)))
    assert np.array_equal(traj.pos[2, k:], np.repeat(traj.pos[2, k : k + 1], exp.steps + 1 - k, axis=0))  # then held
    for state in (bad.d.qpos, bad.d.qvel, bad.d.ctrl, bad.d.qacc_warmstart):
        assert np.all(np.isfinite(state.numpy()))


def test_a_stop_ends_the_device_loop_at_its_next_wait(cfg, creature):
    import threading

    exp = experiments.make(cfg, "takeoff")
    policy = exp.policy(_genomes(exp, cfg, 2, 2))
    phys = WarpPhysics(creature, 2, DEVICE)
    phys.reset()
    stop = threading.Event()
    stop.set()
    traj = warp_loop.run_device_loop(phys, creature, policy, 2, exp.steps, stop)
    assert np.all(traj.pos[:, 0, 2] > 0) and not traj.pos[:, 1:].any()  # the first sample only
