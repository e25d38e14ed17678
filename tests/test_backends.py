"""Backends: batch and reference agree bit for bit; blow-ups are contained."""

import numpy as np
import pytest
from backend_helpers import assert_only_it_failed, drive_unstable

from locustjump import experiments
from locustjump.backends.batch import BatchBackend, BatchPhysics
from locustjump.backends.reference import ReferenceBackend
from locustjump.bench import RecordingBatch
from locustjump.optim import rcga
from locustjump.rollout import run_loop


def _genomes(exp, cfg, n, seed):
    lo, hi = exp.init_bounds(cfg)
    return rcga.make_rng(seed).uniform(lo, hi, size=(n, exp.layout.size))


@pytest.fixture(scope="module")
def frozen(cfg):
    lower = experiments.layout(cfg, "takeoff")
    lo, hi = lower.init_bounds(cfg.controller.init_bound, cfg.controller.temperature_bounds)
    g = rcga.make_rng(7).uniform(lo, hi, size=(2, lower.size))
    return {"takeoff": g[0], "landing": g[1]}


@pytest.mark.parametrize("stage", ["takeoff", "landing", "compose"])
def test_batch_equals_reference_bit_for_bit(cfg, creature, frozen, stage):
    exp = experiments.make(cfg, stage, frozen)
    g = _genomes(exp, cfg, 5, 11)
    fb, tb = BatchBackend(creature, nthread=2).evaluate(exp, g)
    fr, tr = ReferenceBackend(creature).evaluate(exp, g)
    assert np.array_equal(fb, fr)
    for field in ("pos", "vel", "up", "angles", "contacts", "choice"):
        assert np.array_equal(getattr(tb, field), getattr(tr, field)), field
    assert np.all(np.isfinite(fb))


def test_batch_thread_count_does_not_change_results(cfg, creature, frozen):
    exp = experiments.make(cfg, "compose", frozen)
    g = _genomes(exp, cfg, 6, 3)
    f1, t1 = BatchBackend(creature, nthread=1).evaluate(exp, g)
    f2, t2 = BatchBackend(creature, nthread=2).evaluate(exp, g)
    assert np.array_equal(f1, f2) and np.array_equal(t1.pos, t2.pos)


def test_an_individual_does_not_depend_on_its_batch(cfg, creature):
    exp = experiments.make(cfg, "takeoff")
    g = _genomes(exp, cfg, 6, 5)
    b = BatchBackend(creature)
    f_all, _ = b.evaluate(exp, g)
    f_part, _ = b.evaluate(exp, g[[4, 1]])
    assert np.array_equal(f_all[[4, 1]], f_part)


def test_compose_switches_only_every_10_steps(cfg, creature, frozen):
    exp = experiments.make(cfg, "compose", frozen)
    _, traj = BatchBackend(creature).evaluate(exp, _genomes(exp, cfg, 8, 2))
    changes = np.flatnonzero((np.diff(traj.choice, axis=1) != 0).any(axis=0)) + 1
    assert np.all(changes % cfg.compose.switch_every == 0)


def test_landing_hands_over_at_takeoff_steps(cfg, creature, frozen):
    exp = experiments.make(cfg, "landing", frozen)
    _, traj = BatchBackend(creature).evaluate(exp, _genomes(exp, cfg, 2, 2))
    k = cfg.takeoff.steps
    assert np.all(traj.choice[:, :k] == 0) and np.all(traj.choice[:, k:] == 1)


def test_joint_commands_respect_rate_and_range(cfg, creature):
    """Angles follow the commands, which move at most max_delta per step inside the range."""
    exp = experiments.make(cfg, "takeoff")
    g = _genomes(exp, cfg, 4, 9)
    _, traj = BatchBackend(creature).evaluate(exp, g)
    lo, hi = np.rad2deg(creature.joint_low), np.rad2deg(creature.joint_high)
    ang = np.rad2deg(traj.angles)
    slack = 3.0  # servo overshoot and joint-limit softness, degrees
    assert np.all(ang >= lo - slack) and np.all(ang <= hi + slack)

    # the commands themselves, as the actuators received them at every control step,
    # from networks whose large weights saturate the outputs, so that the limit binds
    g[:, :-1] *= 5.0
    phys = RecordingBatch(creature, 4, 1)
    phys.reset()
    run_loop(phys, creature, exp.policy(g), 4, exp.steps)
    ctrl = np.stack(phys.ctrl_log, axis=1)  # (4, steps, nu)
    left, right = ctrl[..., creature.ctrl_joint[:, 0]], ctrl[..., creature.ctrl_joint[:, 1]]
    assert np.array_equal(left, right)  # one command drives both sides
    cmd = np.concatenate([np.zeros((4, 1, 5)), left], axis=1)  # every command starts at 0, the crouch
    step = np.abs(np.diff(cmd, axis=1))
    assert np.all(step <= exp.max_delta * (1 + 1e-12))
    assert np.all(step.max(axis=(0, 1)) > 0.9 * exp.max_delta)  # and it binds, on every joint
    assert np.all(cmd >= creature.joint_low) and np.all(cmd <= creature.joint_high)


def test_unstable_simulation_is_contained(cfg, creature):
    """A simulation driven unstable (a huge servo gain in one of them) is marked failed,
    never crashes the loop, and leaves the others bit-identical to a clean run."""
    exp = experiments.make(cfg, "takeoff")
    g = _genomes(exp, cfg, 4, 1)
    policy = exp.policy(g)

    clean = BatchPhysics(creature, 4, 1)
    clean.reset()
    ref = run_loop(clean, creature, policy, 4, exp.steps)

    bad = BatchPhysics(creature, 4, 1)
    drive_unstable(*(bad.batch.expand(f) for f in ("actuator_gainprm", "actuator_biasprm", "actuator_forcerange")))
    bad.reset()
    traj = run_loop(bad, creature, policy, 4, exp.steps)

    assert_only_it_failed(exp, traj, ref)
    fit = exp.fitness(traj)
    assert rcga.rank(rcga.clean_fitness(fit))[-1] == 2  # ranked worst


@pytest.mark.parametrize("stage", ["takeoff", "compose"])
def test_several_worlds_score_the_worst_and_return_the_nominal_trajectory(cfg, creature, frozen, stage):
    import dataclasses

    from locustjump import config

    worlds = dataclasses.replace(cfg, worlds=config.WorldsConfig(count=3, hind_start_offset=0.02))
    exp1, exp3 = experiments.make(cfg, stage, frozen), experiments.make(worlds, stage, frozen)
    assert exp3.start_offsets == (0.0, 0.02, 0.04)
    g = _genomes(exp1, cfg, 4, 21)
    f1, t1 = BatchBackend(creature, nthread=2).evaluate(exp1, g)
    f3, t3 = BatchBackend(creature, nthread=2).evaluate(exp3, g)
    fr, tr = ReferenceBackend(creature).evaluate(exp3, g)
    assert np.array_equal(f3, fr) and np.array_equal(t3.pos, tr.pos)  # batch and reference agree
    assert np.array_equal(t3.pos, t1.pos)  # the trajectory is the nominal world's
    # each world by itself: the hind joints start displaced, and the fitness is the worst
    per_world = []
    for off in exp3.start_offsets:
        tk = BatchBackend(creature).rollout(exp1.policy(g), 4, exp1.steps, np.full(4, off))
        hind = [experiments.ctl.N_JOINTS - 2, experiments.ctl.N_JOINTS - 1]
        assert np.allclose(tk.angles[:, 0, hind], off)
        per_world.append(exp1.fitness(tk))
    assert np.array_equal(per_world[0], f1)
    assert np.array_equal(f3, np.min(per_world, axis=0))
    assert not np.array_equal(per_world[0], per_world[2])  # the worlds differ


def test_start_offsets_must_match_the_simulations(cfg, creature):
    exp = experiments.make(cfg, "takeoff")
    g = _genomes(exp, cfg, 3, 1)
    with pytest.raises(ValueError, match=r"start: expected 3 offsets, got shape \(1,\)"):
        BatchBackend(creature, nthread=1).rollout(exp.policy(g), 3, 5, np.array([0.01]))


def test_a_pool_runs_its_members_jobs_as_one_rollout_and_each_gets_its_own(cfg, creature, frozen):
    import threading

    from locustjump.backends.pool import Pool

    class Counting(BatchBackend):
        def rollout(self, policy, n, steps, start=None, worlds=None):
            sizes.append(n)
            return super().rollout(policy, n, steps, start, worlds)

    sizes = []
    takeoff, compose = experiments.make(cfg, "takeoff"), experiments.make(cfg, "compose", frozen)
    g = _genomes(takeoff, cfg, 5, 4)
    gc = _genomes(compose, cfg, 2, 4)
    alone = BatchBackend(creature, nthread=1)
    pool = Pool(Counting(creature, nthread=1))
    members = [pool.member() for _ in range(3)]
    jobs = [(takeoff, g[:2]), (takeoff, g[2:]), (compose, gc)]
    out = [None] * 3

    def work(i):
        out[i] = members[i].evaluate(*jobs[i])

    threads = [threading.Thread(target=work, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sorted(sizes) == sorted([5, 2])  # the take-offs in one rollout, the compose in its own
    for (exp, genomes), (fitness, traj) in zip(jobs, out, strict=True):
        f, t = alone.evaluate(exp, genomes)
        assert np.array_equal(fitness, f) and np.array_equal(traj.pos, t.pos)
    # a member that has left is not waited for
    members[1].close()
    members[2].close()
    sizes.clear()
    assert np.array_equal(members[0].evaluate(takeoff, g[:2])[0], out[0][0])
    assert sizes == [2]


def test_an_error_in_a_pooled_rollout_reaches_every_member_in_it(cfg, creature):
    import threading

    from locustjump.backends.pool import Pool

    exp = experiments.make(cfg, "takeoff")
    pool = Pool(BatchBackend(creature, nthread=1))
    members = [pool.member(), pool.member()]
    good, bad = _genomes(exp, cfg, 2, 1), np.zeros((2, 3))  # a genome of the wrong size
    errors = [None, None]

    def work(i, genomes):
        try:
            members[i].evaluate(exp, genomes)
        except ValueError as err:
            errors[i] = str(err)
        finally:
            members[i].close()

    threads = [threading.Thread(target=work, args=a) for a in ((0, good), (1, bad))]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60)
    assert not any(t.is_alive() for t in threads)  # nobody left waiting
    assert errors[0] == errors[1] and "takeoff genomes" in errors[0]


def test_servo_targets_can_start_off_the_crouch(cfg, creature):
    """start_targets: zeros are the default start; others change the first step's
    servo targets (the rate limit counts from them); a wrong shape is refused."""
    exp = experiments.make(cfg, "takeoff")
    policy = exp.policy(_genomes(exp, cfg, 2, 3))

    def loop(steps=5, **kw):
        phys = BatchPhysics(creature, 2, 1)
        phys.reset()
        return phys, run_loop(phys, creature, policy, 2, steps, **kw)

    zero = np.zeros(5)
    assert np.array_equal(loop()[1].angles, loop(start_targets=zero)[1].angles)
    start = np.array([0.0, 0.0, 0.0, -0.3, 0.0])  # phi1 only, more than one step (0.17 rad) from 0
    phys, moved = loop(start_targets=start, steps=1)
    assert not np.array_equal(loop()[1].angles[:, 1:], loop(start_targets=start)[1].angles[:, 1:])
    # after one step each actuator's target is its own joint's start plus at most one rate-limited step
    drive = creature.drive_of(len(policy.max_delta))
    for c, joint in enumerate(drive.joint):
        for actuator in drive.ctrl[c]:
            assert np.all(np.abs(phys.ctrl[:, actuator] - start[joint]) <= policy.max_delta[c] + 1e-12), joint
    with pytest.raises(ValueError, match="start_targets: expected one angle per joint"):
        loop(start_targets=np.zeros(3))
