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
