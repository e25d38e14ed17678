"""controller.restore_steps: a composed gait's scripted stand-up between a landing and
the next take-off, in MuJoCo."""

import dataclasses

import numpy as np
import pytest

from locustjump import config, evaluate, experiments, runs, train
from locustjump import controllers as C
from locustjump import creature as creature_mod
from locustjump.backends import warp_loop
from locustjump.backends.batch import BatchBackend
from locustjump.backends.reference import ReferenceBackend
from locustjump.config import ConfigError
from locustjump.creature import JOINTS

PHI1 = JOINTS.index("phi1")


@pytest.fixture(scope="module")
def shipped():
    cfg, genomes, _ = evaluate.load_pretrained()
    return cfg, genomes


def with_restore(cfg, steps):
    return dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, restore_steps=steps))


def first_standup(choice):
    """(its first step, the take-off's first step after it)."""
    k = int(np.flatnonzero((choice[:-1] == C.LANDING) & (choice[1:] == C.RESTORE))[0]) + 1
    return k, k + int(np.argmax(choice[k:] != C.RESTORE))


def test_the_shipped_compose_stands_up_before_each_take_off(shipped):
    """The shipped landing leaves phi1 at its -20-degree limit (docs/model.md); 40 steps
    of stand-up bring it back to within a degree of the crouch before the take-off ANN
    runs again, at no more than phi1's 10 degrees a step."""
    cfg, genomes = shipped
    out, traj = evaluate.replay(with_restore(cfg, 40), "compose", genomes, steps=1500)
    choice = traj.choice[0]
    assert set(np.unique(choice)) == {C.TAKEOFF, C.LANDING, C.RESTORE}
    start, end = first_standup(choice)
    assert end - start == 40  # the upper ANN chose the take-off throughout, so all 40 ran
    phi1 = np.degrees(traj.angles[0, :, PHI1])
    assert phi1[start] == pytest.approx(-20.0, abs=1.0)
    assert abs(phi1[end]) < 1.0
    assert np.abs(np.diff(phi1[start : end + 1])).max() <= 10.0 + 1e-6
    assert out["switches_to_takeoff"] >= 2  # landing -> stand-up counts as a hand-over
    _, plain = evaluate.replay(cfg, "compose", genomes, steps=1500)
    assert set(np.unique(plain.choice)) == {C.TAKEOFF, C.LANDING}  # 0: the paper's, no stand-up
    assert not np.array_equal(plain.pos, traj.pos)


def test_the_stand_up_is_bit_for_bit_on_every_cpu_backend(shipped):
    cfg, genomes = shipped
    cfg = with_restore(cfg, 25)
    exp = experiments.make(cfg, "compose", genomes)
    exp = dataclasses.replace(exp, steps=600)
    creature = creature_mod.build(cfg.physics)
    g = np.stack([genomes["compose"], genomes["compose"]])
    fb, tb = BatchBackend(creature, nthread=2).evaluate(exp, g)
    fr, tr = ReferenceBackend(creature).evaluate(exp, g)
    assert np.array_equal(fb, fr)
    for field in ("pos", "angles", "choice"):
        assert np.array_equal(getattr(tb, field), getattr(tr, field)), field
    assert (tb.choice == C.RESTORE).any()


def test_restore_steps_is_validated_and_runs_on_the_host_loop(cfg, shipped):
    with pytest.raises(ConfigError, match=r"controller.restore_steps must lie in \[0, "):
        config.load("tiny", overrides=["controller.restore_steps=-1"])
    warp = config.load("tiny", overrides=["controller.restore_steps=10", 'eval.backend="warp"'])
    assert config.engine_of(warp)[-1] == "host"
    exp = experiments.make(warp, "compose", {s: shipped[1][s] for s in ("takeoff", "landing")})
    policy = exp.policy(shipped[1]["compose"][None])
    assert policy.restore_steps == 10
    assert not warp_loop.supports(policy, None)


def test_skills_trained_without_a_stand_up_compose_with_one(tmp_path):
    """restore_steps is the composed gait's: a skill run's config without it is
    compatible; any other [controller] difference is still refused."""
    skills = config.load("tiny")
    composed = config.load("tiny", overrides=["controller.restore_steps=40"])
    train.check_compatible(skills, composed, tmp_path)
    other = config.load("tiny", overrides=["controller.restore_steps=40", "controller.hidden=14"])
    with pytest.raises(runs.RunError, match=r"its \[controller\] differs"):
        train.check_compatible(skills, other, tmp_path)


# ----- landings of several cycles (landing.cycles) ---------------------------------------


def test_a_sequence_of_cycles_stands_up_then_jumps_and_lands_again():
    """sequence_choice: take-off to the hand-over, landing to cycle_steps, then per cycle
    restore_steps of stand-up and the first cycle's schedule again; without cycles, the
    paper's."""
    got = [int(C.sequence_choice(k, 2, 4, 1)) for k in range(14)]
    T, L, R = C.TAKEOFF, C.LANDING, C.RESTORE
    assert got == [T, T, L, L] + [R, T, T, L, L] + [R, T, T, L, L][:5]
    assert [int(C.sequence_choice(k, 2, 4)) for k in range(9)] == [T, T, L, L, T, T, L, L, T]
    assert [int(C.sequence_choice(k, 2)) for k in range(6)] == [T, T, L, L, L, L]
    # cycle_steps at the hand-over: take-offs alone, each after its stand-up (takeoff.cycles)
    assert [int(C.sequence_choice(k, 2, 2, 1)) for k in range(8)] == [T, T, R, T, T, R, T, T]
    with pytest.raises(ValueError, match="must be at least handover_step"):
        C.Sequence(None, None, 5, np.ones(C.N_JOINTS), cycle_steps=4)
    with pytest.raises(ValueError, match="needs cycle_steps"):
        C.Sequence(None, None, 5, np.ones(C.N_JOINTS), restore_steps=3)


def cycles_and_plain(cfg, exp, plain, g, n):
    """(fitness, trajectory) of genome g in the trial of cycles `exp`, and its fitness in
    the `plain` one, whose n steps the first cycle repeats bit for bit."""
    creature = creature_mod.build(cfg.physics)
    (f,), traj = BatchBackend(creature, nthread=1).evaluate(exp, g)
    (f_plain,), traj_plain = BatchBackend(creature, nthread=1).evaluate(plain, g)
    assert np.array_equal(traj.pos[:, : n + 1], traj_plain.pos)
    return f, traj, f_plain


def test_a_landing_of_three_cycles_is_the_plain_landing_then_two_more_jumps(shipped):
    """The shipped skills, landing.cycles = 3 after 40-step stand-ups: the trial runs
    landing.steps + 2 x (40 + landing.steps) steps, bit for bit the plain landing up to
    its last step, then stand-up, take-off and landing twice more, in which the locust
    leaves the ground again; its fitness is the mean of the three landings' rests. It
    runs on the host loop, and pools and splits as one policy."""
    from locustjump import fitness

    cfg, genomes = shipped
    cycles = dataclasses.replace(cfg.landing, fitness="robust", cycles=3)
    cfg = dataclasses.replace(with_restore(cfg, 40), landing=cycles)
    plain_cfg = dataclasses.replace(cfg, landing=dataclasses.replace(cfg.landing, cycles=1))
    exp, plain = (experiments.make(c, "landing", genomes) for c in (cfg, plain_cfg))
    n = cfg.landing.steps
    assert exp.steps == n + 2 * (40 + n) and experiments.landing_ends(cfg) == (n, 2 * n + 40, 3 * n + 80)
    assert plain.steps == n and plain.cycle_steps is None and exp.cycle_steps == n
    g = genomes["landing"][None]
    f, traj, f_plain = cycles_and_plain(cfg, exp, plain, g, n)
    choice = traj.choice[0]
    second = n + 40  # the second take-off's first step
    assert (choice[n:second] == C.RESTORE).all() and (choice[second : second + cfg.takeoff.steps] == C.TAKEOFF).all()
    assert (choice[second + cfg.takeoff.steps : 2 * n + 40] == C.LANDING).all()
    assert (traj.contacts[0, second:] == 0).any()  # it jumps again
    rests = [fitness.landing_robust(traj, cfg.landing.rest_window, end=e)[0] for e in experiments.landing_ends(cfg)]
    assert f == pytest.approx(np.mean(rests), rel=1e-12) and rests[0] == pytest.approx(f_plain, rel=1e-12)
    policy = exp.policy(np.stack([g[0], g[0]]))
    assert not warp_loop.supports(policy, None)
    pooled = C.concat([policy.take([0]), policy.take([1])])
    assert (pooled.cycle_steps, pooled.restore_steps, len(pooled.nets)) == (n, 40, 3)
    warp = config.with_overrides(cfg, ['eval.backend="warp"', "controller.restore_steps=0"])
    assert config.engine_of(warp)[-1] == "host"


def test_a_take_off_of_two_cycles_is_the_plain_take_off_then_a_stand_up_and_another(shipped):
    """The shipped take-off, takeoff.cycles = 2 after a 40-step stand-up: the trial runs
    takeoff.steps + 40 + takeoff.steps steps, bit for bit the plain take-off up to its
    last step, then the stand-up and the take-off ANN again (never the landing's), in
    which the locust leaves the ground again; its fitness is the mean of the two
    take-offs', each read from where it began. It runs on the host loop."""
    from locustjump import fitness

    cfg, genomes = shipped
    robust = dataclasses.replace(cfg.takeoff, fitness="robust")
    plain_cfg = dataclasses.replace(with_restore(cfg, 40), takeoff=robust)
    cfg = dataclasses.replace(plain_cfg, takeoff=dataclasses.replace(robust, cycles=2))
    exp, plain = (experiments.make(c, "takeoff") for c in (cfg, plain_cfg))
    n = cfg.takeoff.steps
    assert exp.steps == 2 * n + 40 and experiments.takeoff_starts(cfg) == (0, n + 40)
    assert plain.steps == n and plain.cycle_steps is None and exp.cycle_steps == n
    g = genomes["takeoff"][None]
    f, traj, f_plain = cycles_and_plain(cfg, exp, plain, g, n)
    choice = traj.choice[0]
    assert (choice[:n] == C.TAKEOFF).all() and (choice[n : n + 40] == C.RESTORE).all()
    assert (choice[n + 40 :] == C.TAKEOFF).all()
    assert (traj.contacts[0, n + 40 :] == 0).any()  # it jumps again
    second = fitness.takeoff_robust(traj.window(n + 40, 2 * n + 40), upright_margin=cfg.takeoff.upright_margin)[0]
    assert f == pytest.approx((f_plain + second) / 2, rel=1e-12) and second > 0.0
    assert not warp_loop.supports(exp.policy(g), None)
    assert config.engine_of(config.with_overrides(cfg, ['eval.backend="warp"']))[-1] == "host"


def test_cycle_of_counts_each_stand_up_with_the_cycle_it_begins():
    got = [C.cycle_of(k, 2, 1) for k in range(9)]
    assert got == [0, 0, 1, 1, 1, 2, 2, 2, 3]
    assert [C.cycle_of(k, None) for k in range(3)] == [0, 0, 0]


def test_alternating_cycles_run_the_command_then_0_then_the_command_again(shipped):
    """A steerable take-off of three cycles with takeoff.cycle_commands = "alternate":
    the trial's command (+1) drives the first and third take-offs and 0 the second, as
    the trajectory records; each window's fitness is its own command's (its aim from
    where it began), and held cycles run +1 throughout. The first cycle is the held
    trial's bit for bit."""
    from locustjump import fitness

    cfg, genomes = shipped
    g = C.mirrored_split(genomes["takeoff"], cfg.controller.hidden)[None]
    g = g + 0.05 * np.random.default_rng(0).standard_normal(g.shape)  # so that the command input counts
    base = [
        'controller.steering="split"',
        'controller.mirror_turns="average"',
        'takeoff.fitness="robust"',
        "takeoff.turn_commands=[1.0]",
        'takeoff.turn_of="pivot"',
        "takeoff.cycles=3",
        "controller.restore_steps=20",
        "takeoff.select_worlds=0",
    ]
    held_cfg = config.with_overrides(cfg, base)
    alt_cfg = config.with_overrides(cfg, [*base, 'takeoff.cycle_commands="alternate"'])
    creature = creature_mod.build(cfg.physics)
    (f_alt,), alt = BatchBackend(creature, nthread=1).evaluate(experiments.make(alt_cfg, "takeoff"), g)
    (f_held,), held = BatchBackend(creature, nthread=1).evaluate(experiments.make(held_cfg, "takeoff"), g)
    n, starts = cfg.takeoff.steps, experiments.takeoff_starts(alt_cfg)
    assert starts == (0, n + 20, 2 * n + 40)
    assert [alt.command[0, s] for s in starts] == [1.0, 0.0, 1.0]
    assert (held.command[0, [s for s in starts]] == 1.0).all()
    assert np.array_equal(alt.pos[:, : n + 1], held.pos[:, : n + 1])
    assert not np.array_equal(alt.pos[:, -1], held.pos[:, -1])
    one = experiments.takeoff_robust_one(alt_cfg)
    windows = [one(alt.window(s, s + n))[0] for s in starts]
    assert f_alt == pytest.approx(np.mean(windows), rel=1e-12)
    straight = fitness.takeoff_turn(alt.window(starts[1], starts[1] + n), 30.0, 60.0, turn_of="both")[0]
    assert windows[1] == pytest.approx(straight, rel=1e-12)  # the second is scored as the straight jump
    policy = experiments.make(alt_cfg, "takeoff").policy(g, np.array([0]))
    for step, u in [(0, 1.0), (n + 20, 0.0), (2 * n + 40, 1.0), (0, 1.0)]:  # a second trial starts at +1 again
        policy.choose(step, np.zeros((1, 1)), None)
        assert policy.command[0] == u
    with pytest.raises(ConfigError, match="takeoff.cycle_commands must be one of held, alternate"):
        config.with_overrides(cfg, [*base, 'takeoff.cycle_commands="random"'])
