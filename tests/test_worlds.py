"""Randomised worlds ([randomize]): draws as a pure function of seed, stage and
generation; the model fields they set, with physical effects in the right direction;
the batch backend equal to the reference one; fitness aggregated over draws."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from locustjump import config, creature, evaluate, experiments, worlds
from locustjump.backends.batch import BatchBackend
from locustjump.backends.reference import ReferenceBackend

RANGES = [
    "randomize.draws=3",
    "randomize.friction=[0.7, 1.3]",
    "randomize.payload=[0.0, 0.2]",
    "randomize.strength=[0.8, 1.1]",
    "randomize.start_posture=0.01",
    "randomize.start_pitch_deg=2.0",
    "randomize.slope_deg=5.0",
]


@pytest.fixture(scope="module")
def pretrained():
    cfg, genomes, _ = evaluate.load_pretrained()
    return dataclasses.replace(cfg, worlds=dataclasses.replace(cfg.worlds, count=1)), genomes


def test_draws_are_a_pure_function_of_seed_stage_and_generation():
    r = config.load("tiny", overrides=RANGES).randomize
    a, b = worlds.draw(r, 1, "takeoff", 4), worlds.draw(r, 1, "takeoff", 4)
    for f in worlds.FIELDS:
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    for other in (worlds.draw(r, 2, "takeoff", 4), worlds.draw(r, 1, "landing", 4), worlds.draw(r, 1, "takeoff", 5)):
        assert not np.array_equal(a.friction, other.friction)
    assert len(a) == 3 and np.all((a.friction >= 0.7) & (a.friction <= 1.3))
    assert np.all((a.payload >= 0) & (a.payload <= 0.2)) and np.all((a.start_posture >= 0) & (a.start_posture <= 0.01))
    assert np.all(np.abs(a.slope) <= np.deg2rad(5.0)) and not a.is_nominal() and worlds.nominal(2).is_nominal()


def test_stratified_draws_put_one_world_in_each_stratum_of_every_range():
    r = config.load("tiny", overrides=RANGES + ["randomize.draws=4", "randomize.sampling=stratified"]).randomize
    ranges = {"friction": r.friction, "payload": r.payload, "strength": r.strength}
    for generation in range(5):
        got = worlds.draw(r, 1, "compose", generation)
        for name, (lo, hi) in ranges.items():
            strata = np.floor((getattr(got, name) - lo) / (hi - lo) * 4).astype(int)
            assert sorted(strata) == [0, 1, 2, 3], (name, generation)
        slope_strata = np.floor((got.slope + np.deg2rad(5.0)) / np.deg2rad(10.0) * 4).astype(int)
        assert sorted(slope_strata) == [0, 1, 2, 3]
    uniform = config.load("tiny", overrides=RANGES + ["randomize.draws=4"]).randomize
    lows = [np.min(worlds.draw(uniform, 1, "compose", g).friction) for g in range(40)]
    assert max(lows) > 0.7 + 0.6 / 4  # uniform draws: some generation has no world in the lowest quarter


def test_without_draws_a_generation_is_the_stage_experiment():
    cfg = config.load("tiny")
    exp = experiments.make(cfg, "takeoff")
    assert experiments.for_generation(exp, cfg, 3) is exp
    cfg = config.load("tiny", overrides=RANGES)
    got = experiments.for_generation(experiments.make(cfg, "takeoff"), cfg, 3)
    assert len(got.draws) == 3 and got.aggregate == "mean"


def test_a_stage_may_aggregate_its_draws_its_own_way():
    cfg = config.load("tiny", overrides=RANGES + ["compose.aggregate=min"])
    frozen = {s: np.zeros(experiments.genome_size(cfg, s)) for s in ("takeoff", "landing")}
    compose = experiments.for_generation(experiments.make(cfg, "compose", frozen), cfg, 3)
    takeoff = experiments.for_generation(experiments.make(cfg, "takeoff"), cfg, 3)
    assert compose.aggregate == "min" and takeoff.aggregate == "mean"
    assert cfg.stage_randomize("landing").aggregate == "mean"

    own = config.load("tiny", overrides=RANGES + ["compose.sampling=stratified"])
    everywhere = config.load("tiny", overrides=RANGES + ["randomize.sampling=stratified"])
    for stage, same_as in (("compose", everywhere), ("takeoff", cfg)):
        a, b = (
            worlds.draw(own.stage_randomize(stage), 1, stage, 2),
            worlds.draw(same_as.stage_randomize(stage), 1, stage, 2),
        )
        for f in worlds.FIELDS:
            np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert not np.array_equal(
        worlds.draw(everywhere.stage_randomize("takeoff"), 1, "takeoff", 2).friction,
        worlds.draw(own.stage_randomize("takeoff"), 1, "takeoff", 2).friction,
    )


def test_nominal_worlds_set_the_models_own_fields():
    cr = creature.build(config.PhysicsConfig())
    fields = creature.world_fields(cr, worlds.nominal(2))
    for name, values in fields.items():
        own = cr.model.opt.gravity if name == "opt.gravity" else getattr(cr.model, name)
        np.testing.assert_array_equal(values[1], own, err_msg=name)


def test_aggregates_over_worlds_by_hand():
    f = np.array([[1.0, 0.2, 3.0], [3.0, 0.0, np.nan]])  # 2 worlds x 3 genomes
    np.testing.assert_array_equal(worlds.aggregate(f, "mean")[:2], [2.0, 0.1])
    np.testing.assert_array_equal(worlds.aggregate(f, "min")[:2], [1.0, 0.0])
    np.testing.assert_allclose(worlds.aggregate(f, "mean_worst")[:2], [1.5, 0.05])
    assert all(np.isnan(worlds.aggregate(f, how)[2]) for how in config.RANDOMIZE_AGGREGATES)


def test_a_slope_tilts_gravity_downhill_along_x():
    cr = creature.build(config.PhysicsConfig())
    w = dataclasses.replace(worlds.nominal(1), slope=np.array([np.deg2rad(10.0)]))
    g = creature.world_fields(cr, w)["opt.gravity"][0]
    assert g[0] == pytest.approx(9.81 * np.sin(np.deg2rad(10.0))) and g[2] < 0
    assert np.linalg.norm(g) == pytest.approx(9.81)


def test_the_batch_backend_equals_the_reference_in_randomised_worlds(pretrained):
    cfg, genomes = pretrained
    cfg = dataclasses.replace(cfg, takeoff=dataclasses.replace(cfg.takeoff, steps=40))
    draws = worlds.draw(config.load("tiny", overrides=RANGES).randomize, 3, "takeoff", 0)
    exp = dataclasses.replace(experiments.make(cfg, "takeoff"), draws=draws)
    rng = np.random.default_rng(0)
    g = np.stack([genomes["takeoff"], genomes["takeoff"] + rng.normal(0, 0.05, genomes["takeoff"].shape)])
    cr = creature.build(cfg.physics)
    fb, tb = BatchBackend(cr, nthread=2).evaluate(exp, g)
    fr, tr = ReferenceBackend(cr).evaluate(exp, g)
    np.testing.assert_array_equal(fb, fr)
    np.testing.assert_array_equal(tb.pos, tr.pos)
    # the fitness is the mean of each world run on its own
    alone = [
        BatchBackend(cr, nthread=1).evaluate(dataclasses.replace(exp, draws=draws.take([k])), g)[0] for k in range(3)
    ]
    np.testing.assert_allclose(fb, np.mean(alone, axis=0), rtol=1e-12)
    np.testing.assert_array_equal(
        BatchBackend(cr, nthread=1).evaluate(dataclasses.replace(exp, aggregate="min"), g)[0], np.min(alone, axis=0)
    )


def _first_jump(cfg, genome, w):
    exp = dataclasses.replace(experiments.make(cfg, "takeoff"), draws=w)
    cr = creature.build(cfg.physics)
    from locustjump.metrics import jump_metrics

    _, traj = BatchBackend(cr, nthread=1).evaluate(exp, genome[None])
    m = jump_metrics(traj, cr.body_length, gravity=cr.model.opt.gravity)
    return m["jumps"][0], traj


def test_weaker_servos_slow_the_shipped_take_off_and_a_payload_changes_it(pretrained):
    """A payload is not asserted to slow it. With position servos it need not: +30% on
    the torso raised the launch speed of the scripted take-offs of tests/test_creature.py
    by 3-23% and the shipped take-off's by 0.7% (measured, 2026-12-17), and the take-off
    shipped before lost more than 3%. Why is not yet known (docs/results.md)."""
    cfg, genomes = pretrained
    base, _ = _first_jump(cfg, genomes["takeoff"], worlds.nominal(1))
    heavy, _ = _first_jump(cfg, genomes["takeoff"], dataclasses.replace(worlds.nominal(1), payload=np.array([0.3])))
    weak, _ = _first_jump(cfg, genomes["takeoff"], dataclasses.replace(worlds.nominal(1), strength=np.array([0.7])))
    assert heavy["takeoff_speed_mps"] != base["takeoff_speed_mps"]
    assert weak["takeoff_speed_mps"] < 0.97 * base["takeoff_speed_mps"]


@pytest.mark.parametrize("deg", [-3.0, 3.0])
def test_a_pitched_start_tilts_the_torso_and_buries_nothing(pretrained, deg):
    cfg, genomes = pretrained
    w = dataclasses.replace(worlds.nominal(1), start_pitch=np.array([np.deg2rad(deg)]))
    _, traj = _first_jump(cfg, genomes["takeoff"], w)
    _, flat = _first_jump(cfg, genomes["takeoff"], worlds.nominal(1))
    assert traj.up[0, 0] == pytest.approx(np.cos(np.deg2rad(deg)) * flat.up[0, 0], abs=1e-6)
    # the start state's deepest contact is no deeper than the crouch's own
    cr = creature.build(cfg.physics)
    import mujoco

    from locustjump.rollout import move_start

    def deepest(pitch):
        d = mujoco.MjData(cr.model)
        q = d.qpos[None].copy()
        move_start(q, cr, None, np.array([pitch]))
        d.qpos[:] = q[0]
        mujoco.mj_forward(cr.model, d)
        return min([c.dist for c in d.contact[: d.ncon]], default=0.0)

    assert deepest(np.deg2rad(deg)) >= deepest(0.0) - 1e-5


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["randomize.draws=-1"], "randomize.draws must be >= 0"),
        (["randomize.draws=2", "worlds.count=2"], "replaces the fixed worlds"),
        (["randomize.aggregate=median"], "randomize.aggregate must be one of mean, min"),
        (["randomize.sampling=sobol"], "randomize.sampling must be one of uniform, stratified"),
        (["landing.sampling=sobol"], r"landing.sampling must be one of uniform, stratified \(or empty\)"),
        (["compose.aggregate=max"], r"compose.aggregate must be one of mean, min, mean_worst \(or empty\)"),
        (["randomize.friction=[1.2, 0.8]"], r"randomize.friction must be \[low, high\]"),
        (["randomize.payload=[-1.0, 0.1]"], r"randomize.payload must be \[low, high\] with -1.0 < low"),
        (["randomize.start_pitch_deg=45"], r"randomize.start_pitch_deg must lie in \[0, 5.0\]"),
        (["randomize.slope_deg=-2"], r"randomize.slope_deg must lie in \[0, 20.0\]"),
        (["randomize.draws=2", "randomize.start_femur_deg=25"], r"randomize.start_femur_deg must lie in \[0, 20.0\]"),
        (["randomize.start_femur_deg=10"], r"randomize.start_femur_deg draws a start per world: set randomize.draws"),
    ],
)
def test_bad_randomize_settings_are_named(overrides, message):
    with pytest.raises(config.ConfigError, match=message):
        config.load("tiny", overrides=overrides)


# ----- a raised femur's start (randomize.start_femur_deg): the posture a landing leaves ----


def test_the_femurs_bound_is_phi1s_lower_limit_in_the_model():
    cr = creature.build(config.PhysicsConfig())
    phi1 = creature.JOINTS.index("phi1")
    assert np.rad2deg(-cr.joint_low[phi1]) == pytest.approx(config.MAX_START_FEMUR_DEG, abs=1e-9)


def test_femur_draws_lie_in_range_and_leave_every_other_draw_as_it_was():
    for sampling in ("uniform", "stratified"):
        _femur_draws_alone(RANGES + [f"randomize.sampling={sampling}"])


def _femur_draws_alone(ranges):
    plain = config.load("tiny", overrides=ranges).randomize
    raised = config.load("tiny", overrides=ranges + ["randomize.start_femur_deg=20"]).randomize
    for generation in range(3):
        a, b = worlds.draw(plain, 3, "takeoff", generation), worlds.draw(raised, 3, "takeoff", generation)
        for f in worlds.FIELDS:
            if f != "start_femur":
                np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
        assert not np.any(a.start_femur)
        assert np.all((b.start_femur <= 0) & (b.start_femur >= -np.deg2rad(20.0))) and np.any(b.start_femur)


def test_a_raised_femur_is_not_the_nominal_world():
    assert not dataclasses.replace(worlds.nominal(1), start_femur=np.array([-0.1])).is_nominal()


def _raised(deg: float, n: int = 1) -> worlds.Worlds:
    return dataclasses.replace(worlds.nominal(n), start_femur=np.full(n, np.deg2rad(deg)))


def test_a_raised_femur_starts_there_and_its_servo_holds_it(pretrained):
    """The servo targets start at the raised femur, so its first control step moves it
    no further than the ANN's rate limit lets a target move; nothing snaps back."""
    cfg, genomes = pretrained
    exp = experiments.make(cfg, "takeoff")
    phi1 = creature.JOINTS.index("phi1")
    _, traj = _first_jump(cfg, genomes["takeoff"], _raised(-20.0))
    assert np.rad2deg(traj.angles[0, 0, phi1]) == pytest.approx(-20.0, abs=1e-9)
    rate = exp.policy(genomes["takeoff"][None]).max_delta[phi1]
    assert abs(traj.angles[0, 1, phi1] - traj.angles[0, 0, phi1]) <= rate + np.deg2rad(1.0)
    _, crouch = _first_jump(cfg, genomes["takeoff"], worlds.nominal(1))
    assert not np.array_equal(traj.pos, crouch.pos)


def test_a_raised_femurs_world_is_the_probes_start_on_every_backend(pretrained):
    """The same start three ways: the batch backend's world, the reference backend's,
    and scripts/cocked_femur_probe.py's own (phi1 set in the reset, the targets given to
    run_loop): one trajectory, bit for bit."""
    import importlib.util
    from pathlib import Path

    cfg, genomes = pretrained
    spec = importlib.util.spec_from_file_location(
        "probe", Path(__file__).parents[1] / "scripts" / "cocked_femur_probe.py"
    )
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    cr = creature.build(cfg.physics)
    exp = dataclasses.replace(experiments.make(cfg, "takeoff"), draws=_raised(-12.0, 2))
    g = np.repeat(genomes["takeoff"][None], 1, axis=0)
    fb, tb = BatchBackend(cr, nthread=2).evaluate(exp, g)
    fr, tr = ReferenceBackend(cr).evaluate(exp, g)
    np.testing.assert_array_equal(tb.pos, tr.pos)
    np.testing.assert_array_equal(fb, fr)
    from locustjump.metrics import jump_metrics

    first = jump_metrics(tb.take(0), cr.body_length, gravity=cr.model.opt.gravity)["jumps"][0]
    probed = probe.cocked_takeoff(cfg, genomes["takeoff"], -12.0)
    assert first["distance_bl"] == probed["first_jump_bl"]
    assert first["takeoff_speed_mps"] == probed["takeoff_speed_mps"]


def test_the_steerable_locusts_two_femur_channels_both_start_raised():
    """The split drive has a phi1 channel per side: after one control step each servo
    target is within one rate-limited move of the raised femur, not of the crouch."""
    from locustjump.backends.reference import SinglePhysics
    from locustjump.rollout import run_loop

    cfg = config.load("tiny", overrides=["controller.steering=split"])
    cr = creature.build(cfg.physics)
    exp = experiments.make(cfg, "takeoff")
    genome = np.random.default_rng(5).uniform(-1.0, 1.0, (1, experiments.genome_size(cfg, "takeoff")))
    policy = exp.policy(genome)
    drive = cr.drive_of(len(policy.max_delta))
    phys = SinglePhysics(cr)
    phys.reset()
    femur = np.deg2rad(-18.0)
    run_loop(phys, cr, policy, 1, 1, femur=np.array([femur]))
    phi1 = np.flatnonzero(drive.joint == creature.JOINTS.index("phi1"))
    assert len(phi1) == 2
    for c in phi1:
        target = phys.ctrl[0, drive.ctrl[c]]
        assert np.all(np.abs(target - femur) <= policy.max_delta[c] + 1e-12), (c, target)


def test_a_femur_past_the_models_limit_is_named(tmp_path):
    cr = creature.build(config.PhysicsConfig())
    creature.check_fits(
        cr, config.load("tiny", overrides=["randomize.draws=1", "randomize.start_femur_deg=20"]).randomize
    )
    narrow = dataclasses.replace(cr, joint_low=cr.joint_low * 0.5)  # a model whose phi1 reaches -10 degrees
    with pytest.raises(creature.ModelError, match=r"start_femur_deg = 20 is past phi1's lower limit in the model \(10"):
        creature.check_fits(
            narrow, config.load("tiny", overrides=["randomize.draws=1", "randomize.start_femur_deg=20"]).randomize
        )
