"""The steerable locust (controller.steering = "split"), heading, and target sensors."""

import dataclasses

import mujoco
import numpy as np
import pytest

from locustjump import config as config_mod
from locustjump import controllers as ctl
from locustjump import creature as creature_mod
from locustjump import evaluate, experiments, kernels, tasks
from locustjump.backends.batch import BatchBackend
from locustjump.config import ConfigError, PhysicsConfig
from locustjump.creature import HIND_JOINTS, JOINTS
from locustjump.metrics import STATE, Trajectory, jump_metrics


@pytest.fixture(scope="module")
def creature():
    return creature_mod.build(PhysicsConfig())


@pytest.fixture(scope="module")
def shipped():
    cfg, genomes, _ = evaluate.load_pretrained()
    return cfg, genomes


def split_cfg(cfg):
    return dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, steering="split"))


# ----- the drive and its rate limits -------------------------------------------------------


def test_the_split_drive_drives_each_hind_joint_per_side(creature):
    sym, split = creature.drive(), creature.drive("split")
    assert np.array_equal(sym.ctrl, creature.ctrl_joint) and len(sym) == ctl.N_JOINTS
    assert split.names == ("theta1", "theta2", "theta3", "phi1_left", "phi1_right", "phi2_left", "phi2_right")
    m = creature.model
    for c, name in enumerate(split.names):
        actuators = {m.actuator(int(a)).name for a in split.ctrl[c]}
        assert actuators == ({f"{name}_left", f"{name}_right"} if name in JOINTS else {name})
    # the same joint limits, and the paper's rate limit on each side
    limits = ctl.channel_limits((2.0, 2.0, 2.0, 10.0, 10.0), "split")
    np.testing.assert_array_equal(np.rad2deg(limits).round(12), [2, 2, 2, 10, 10, 10, 10])
    np.testing.assert_array_equal(split.low, sym.low[split.joint])
    assert ctl.lower_layout(15, "split") == ctl.Layout(15, 15, 7)
    assert ctl.upper_layout(15, "split") == ctl.Layout(15, 15, 2)


def test_every_commanded_angle_keeps_its_rate_limit_and_range(creature):
    """Random outputs, and outputs held at the extremes: per control step, each side's
    command moves at most its joint's limit, exactly the limit at +-1, and stays in
    the joint's range; the two sides of a hind joint are commanded apart."""
    drive = creature.drive("split")
    max_delta = ctl.channel_limits((2.0, 2.0, 2.0, 10.0, 10.0), "split")
    rng = np.random.default_rng(0)
    n = 8
    cmd = np.zeros((n, len(drive)))
    ctrl = np.zeros((n, creature.model.nu))
    prev = cmd.copy()
    for k in range(60):
        t = rng.uniform(-1, 1, (n, len(drive))) if k % 3 else np.sign(rng.uniform(-1, 1, (n, len(drive))))
        kernels.act(t, max_delta, drive.low, drive.high, cmd, ctrl, drive.ctrl)
        step = np.abs(cmd - prev)
        assert np.all(step <= max_delta + 1e-15)
        inside = (cmd > drive.low) & (cmd < drive.high) & (prev > drive.low) & (prev < drive.high)
        if k % 3 == 0:  # outputs of +-1: a full step wherever no limit was touched
            np.testing.assert_allclose(step[inside], np.broadcast_to(max_delta, step.shape)[inside], rtol=1e-12)
        assert np.all(cmd >= drive.low) and np.all(cmd <= drive.high)
        for c in range(len(drive)):
            np.testing.assert_array_equal(ctrl[:, drive.ctrl[c, 0]], cmd[:, c])
            np.testing.assert_array_equal(ctrl[:, drive.ctrl[c, 1]], cmd[:, c])
        prev = cmd.copy()
    m = creature.model
    left, right = (ctrl[:, m.actuator(f"phi2_{s}").id] for s in ("left", "right"))
    assert np.any(left != right)


def test_a_policy_for_another_locust_is_refused(creature, shipped):
    cfg, genomes = shipped
    exp = experiments.make(cfg, "takeoff")
    policy = exp.policy(genomes["takeoff"][None])
    policy.max_delta = ctl.channel_limits(cfg.controller.max_delta_deg, "split")
    with pytest.raises(ValueError, match="does not drive the 7-channel locust"):
        BatchBackend(creature, nthread=1).rollout(policy, 1, 5)
    policy.max_delta = np.ones(6)
    with pytest.raises(ValueError, match="expected one value per drive channel"):
        BatchBackend(creature, nthread=1).rollout(policy, 1, 5)


def test_steering_is_validated_and_the_environments_refuse_it():
    with pytest.raises(ConfigError, match="controller.steering must be one of none, split"):
        config_mod.load("tiny", overrides=['controller.steering="left"'])
    cfg = config_mod.load("tiny", overrides=['controller.steering="split"'])
    assert experiments.genome_size(cfg, "takeoff") == 15 * 15 + 15 * 7 + 7 + 1
    pytest.importorskip("gymnasium")
    from locustjump.envs.locust import resolve_config

    with pytest.raises(ValueError, match="the paper's locust"):
        resolve_config(cfg)


# ----- the steerable locust in the physics -------------------------------------------------


def rollout(cfg, creature, genome, command=None, steps=None):
    exp = experiments.make(cfg, "takeoff")
    policy = exp.policy(np.asarray(genome)[None])
    policy.command = command
    return BatchBackend(creature, nthread=1).rollout(policy, 1, steps or exp.steps)


def test_a_mirrored_split_genome_is_the_paper_locust_bit_for_bit(creature, shipped):
    cfg, genomes = shipped
    paper = rollout(cfg, creature, genomes["takeoff"])
    split = rollout(split_cfg(cfg), creature, ctl.mirrored_split(genomes["takeoff"], cfg.controller.hidden))
    for a in (*STATE, "failed"):
        np.testing.assert_array_equal(getattr(split, a), getattr(paper, a), err_msg=a)
    assert jump_metrics(paper, creature.body_length)["n_jumps"] >= 1
    # a straight jump does not turn
    assert np.max(np.abs(paper.yaw)) < 1e-6


def test_the_hind_legs_driven_apart_turn_the_jump(creature, shipped):
    """The shipped take-off with one hip (phi1) driven faster than the other veers
    away from the stronger leg, by about 27 degrees, and the mirror image the other
    way; driven together it goes straight (previous test)."""
    cfg, genomes = shipped
    scfg = split_cfg(cfg)
    base = ctl.mirrored_split(genomes["takeoff"], cfg.controller.hidden)
    lay = ctl.lower_layout(cfg.controller.hidden, "split")
    b2 = lay.n_in * lay.n_hidden + lay.n_hidden * lay.n_out  # the output biases
    names = creature.drive("split").names
    veer = {}
    for stronger, sign in (("left", 1.0), ("right", -1.0)):
        g = base.copy()
        g[b2 + names.index("phi1_left")] += sign
        g[b2 + names.index("phi1_right")] -= sign
        m = jump_metrics(rollout(scfg, creature, g), creature.body_length)
        assert m["n_jumps"] >= 1
        veer[stronger] = m["jumps"][0]["direction_deg"]
    assert veer["left"] < -10.0 < 10.0 < veer["right"]  # away from the stronger leg
    assert abs(veer["left"] + veer["right"]) < 0.05 * abs(veer["left"])  # mirror images


def test_the_asymmetry_inputs_read_the_hind_joints_and_the_command(creature):
    m = creature.model
    d = mujoco.MjData(m)
    hind = creature.qpos_joint[[JOINTS.index(j) for j in HIND_JOINTS]]
    d.qpos[hind[0, 0]], d.qpos[hind[0, 1]] = 0.3, 0.1  # phi1 left, right
    d.qpos[hind[1, 0]], d.qpos[hind[1, 1]] = 0.2, 0.5  # phi2
    obs = np.full((1, ctl.n_inputs("split")), np.nan)
    kernels.observe_steering(d.qpos[None], hind, np.array([-0.75]), obs)
    np.testing.assert_allclose(obs[0, 11:14], [0.1, -0.15, -0.75], rtol=1e-12)
    assert np.isnan(obs[0, :11]).all() and np.isnan(obs[0, 14])  # the other kernel's columns


def test_the_turn_command_reaches_the_ann_only_through_its_weights(creature, shipped):
    cfg, genomes = shipped
    scfg = split_cfg(cfg)
    g = ctl.mirrored_split(genomes["takeoff"], cfg.controller.hidden)
    straight = rollout(scfg, creature, g)
    np.testing.assert_array_equal(rollout(scfg, creature, g, command=np.array([1.0])).pos, straight.pos)
    lay = ctl.lower_layout(cfg.controller.hidden, "split")
    g2 = g.copy()
    g2[13 * lay.n_hidden : 14 * lay.n_hidden] = 1.0  # the command input's row of W1
    assert not np.array_equal(rollout(scfg, creature, g2, command=np.array([1.0])).pos, straight.pos)
    with pytest.raises(ValueError, match="command: expected 1 values"):
        rollout(scfg, creature, g, command=np.zeros(2))


# ----- heading -------------------------------------------------------------------------------


@pytest.mark.parametrize("yaw_deg", [0.0, 30.0, 135.0, -90.0, 179.0])
def test_the_recorded_yaw_is_the_torso_heading(creature, yaw_deg):
    m = creature.model
    d = mujoco.MjData(m)
    q = np.zeros(4)
    # a heading, and some pitch on top, which does not change it
    mujoco.mju_euler2Quat(q, np.deg2rad([0.0, 10.0, yaw_deg]), "XYZ")  # pitch, then the heading about the world z
    d.qpos[3:7] = q
    tr = Trajectory.empty(1, 0, 1 / 120)
    kernels.record(
        0,
        d.qpos[None],
        d.qvel[None],
        d.sensordata[None],
        creature.qpos_joint,
        creature.ground_adr,
        creature.com_adr,
        np.empty((1, 3)),
        tr.pos,
        tr.vel,
        tr.com_vel,
        tr.up,
        tr.yaw,
        tr.angles,
        tr.contacts,
    )
    mujoco.mj_kinematics(m, d)
    x_axis = d.xmat[m.body("torso").id].reshape(3, 3)[:, 0]
    assert tr.yaw[0, 0] == pytest.approx(np.arctan2(x_axis[1], x_axis[0]), abs=1e-12)
    assert tr.yaw[0, 0] == pytest.approx(tasks.wrap_angle(np.deg2rad(yaw_deg)), abs=1e-12)


def test_jump_heading_and_direction_on_a_hand_made_trajectory():
    """Facing 90 deg (+y), a jump to the north-west: 45 deg left of the heading, while
    the body turns by 30 deg, and by 60 deg over the whole trial through +-180."""
    tr = Trajectory.empty(1, 30, 1 / 120)
    tr.contacts[:] = 4
    tr.up[:] = 1.0
    tr.yaw[0, :] = np.pi / 2
    tr.contacts[0, 10:20] = 0
    tr.pos[0, 20:, :2] = [-0.1, 0.1]
    tr.yaw[0, 20:] = np.pi / 2 + np.pi / 6
    tr.yaw[0, 25:] = tasks.wrap_angle(np.pi / 2 + np.pi / 3 + np.pi)  # a half turn on top, wrapped
    tr.yaw[0, 23:25] = tasks.wrap_angle(np.pi / 2 + np.pi / 3 + np.pi / 2)
    (j,) = jump_metrics(tr, body_length=0.1)["jumps"]
    assert j["direction_deg"] == pytest.approx(45.0, abs=1e-9)
    assert j["heading_change_deg"] == pytest.approx(30.0, abs=1e-9)
    assert jump_metrics(tr, body_length=0.1)["heading_change_deg"] == pytest.approx(240.0, abs=1e-9)


# ----- target sensors ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "where, target, bearing_deg, sin_cos",
    [
        ("ahead", (1.0, 0.0), 0.0, (0.0, 1.0)),
        ("behind", (-1.0, 0.0), -180.0, (0.0, -1.0)),
        ("left", (0.0, 1.0), 90.0, (1.0, 0.0)),
        ("right", (0.0, -1.0), -90.0, (-1.0, 0.0)),
    ],
)
@pytest.mark.parametrize("heading_deg", [0.0, 90.0, -135.0])
def test_a_light_ahead_behind_left_and_right(where, target, bearing_deg, sin_cos, heading_deg):
    """A torso at (0.2, -0.3) facing heading_deg; the light 0.3 m away in the body
    frame's direction `where` (left: counter-clockwise from the heading)."""
    h = np.deg2rad(heading_deg)
    rot = np.array([[np.cos(h), -np.sin(h)], [np.sin(h), np.cos(h)]])
    pos = np.array([[0.2, -0.3]])
    light = pos + 0.3 * (rot @ np.asarray(target))[None]
    b, dist = tasks.bearing_distance(pos, np.array([h]), light)
    assert dist[0] == pytest.approx(0.3, abs=1e-12)
    assert tasks.wrap_angle(b[0] - np.deg2rad(bearing_deg)) == pytest.approx(0.0, abs=1e-9)  # behind: either side
    x = tasks.target_inputs(b, dist, body_length=0.15)
    np.testing.assert_allclose(x[0, :2], sin_cos, atol=1e-9)
    assert x[0, 2] == pytest.approx(1.0 / (0.3 / 0.15 + 1.0), rel=1e-12)  # 1/3: two body lengths away


def test_target_proximity_is_one_at_the_target_and_falls_with_distance():
    x = tasks.target_inputs(np.zeros(3), np.array([0.0, 0.15, 1.5]), body_length=0.15)
    np.testing.assert_allclose(x[:, 2], [1.0, 0.5, 1.0 / 11.0], rtol=1e-12)


# ----- the steering take-off -----------------------------------------------------------------


def aimed_jump(direction_deg, command, dist=0.2, n_rows=1):
    """Grounded to sample 9, airborne 10..19 (apex 0.1 m above the start), touching down
    `dist` away at direction_deg from the start heading (+x); command throughout."""
    tr = Trajectory.empty(n_rows, 30, 1 / 120)
    tr.contacts[:] = 4
    tr.up[:] = 1.0
    tr.pos[:, :, 2] = 0.02
    tr.contacts[:, 10:20] = 0
    tr.pos[:, 10:20, 2] = 0.12
    a = np.deg2rad(direction_deg)
    tr.pos[:, 20:, :2] = dist * np.array([np.cos(a), np.sin(a)])
    tr.command[:] = command
    return tr


@pytest.mark.parametrize(
    "direction, command, credit",
    [
        (30.0, 1.0, 1.0),  # dead on the aim
        (0.0, 1.0, 0.5 * np.cos(np.deg2rad(30.0))),  # straight, aimed 30 left: half credit, and projected
        (-30.0, 1.0, 0.0),  # the wrong way: 60 degrees off
        (-30.0, -1.0, 1.0),
        (0.0, 0.0, 1.0),
        (15.0, 0.5, 1.0),
    ],
)
def test_the_turning_take_off_pays_for_the_jump_along_its_aim(direction, command, credit):
    from locustjump import fitness

    e = fitness.takeoff_turn(aimed_jump(direction, command), turn_deg=30.0, tolerance_deg=60.0)
    assert e[0] == pytest.approx(0.2 * 0.1 * credit, rel=1e-9, abs=1e-15)


def test_the_turning_take_off_of_a_straight_command_is_the_robust_take_off():
    from locustjump import fitness

    for direction in (0.0, 10.0, -20.0):
        tr = aimed_jump(direction, 0.0)
        straight = fitness.takeoff_robust(tr, upright_margin=0.25)[0]
        turn = fitness.takeoff_turn(tr, turn_deg=30.0, tolerance_deg=180.0, upright_margin=0.25)[0]
        # along the aim is forward; the credit of a wide tolerance is nearly 1
        assert turn == pytest.approx(straight * (1.0 - abs(direction) / 180.0), rel=1e-9)


def test_a_turning_somersault_earns_nothing():
    from locustjump import fitness

    tr = aimed_jump(30.0, 1.0)
    tr.up[0, 12:16] = -0.5  # over and back to upright, still landing on the aim
    assert fitness.takeoff_turn(tr, turn_deg=30.0, tolerance_deg=60.0)[0] == 0.0


@pytest.mark.parametrize(
    "direction, landed_heading, turn_of, credit",
    [
        (30.0, 30.0, "body", 1.0),  # faces its aim when it lands
        (30.0, 0.0, "body", 0.5),  # veers on the aim, lands facing where it set off: half
        (30.0, 0.0, "flight", 1.0),  # which the flight alone does not see
        (0.0, 30.0, "body", np.cos(np.deg2rad(30.0))),  # turns on the spot: projected distance only
        (0.0, 30.0, "both", 0.5 * np.cos(np.deg2rad(30.0))),
        (15.0, 45.0, "both", 0.75 * 0.75 * np.cos(np.deg2rad(15.0))),
        (30.0, -30.0, "body", 0.0),  # the body the wrong way
        (30.0, 390.0, "body", 1.0),  # the heading read as an angle, a full turn more or less
    ],
)
def test_a_turn_held_against_the_body_pays_for_the_heading_it_lands_with(direction, landed_heading, turn_of, credit):
    from locustjump import fitness

    tr = aimed_jump(direction, 1.0)
    tr.yaw[0, 20:] = np.deg2rad(landed_heading)  # from the first sample back on the ground
    tr.yaw[0, 25:] = np.deg2rad(landed_heading + 50.0)  # a spin after landing is not the take-off's
    e = fitness.takeoff_turn(tr, turn_deg=30.0, tolerance_deg=60.0, turn_of=turn_of)
    assert e[0] == pytest.approx(0.2 * 0.1 * credit, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize(
    "landed_heading, end_heading, turn_of, credit",
    [
        (30.0, 30.0, "body", 1.0),  # lands on its aim and stays there
        (30.0, 0.0, "body", 0.5),  # lands on its aim, then spins back on the ground: half
        (0.0, 30.0, "body", 1.0),  # lands straight, then turns on the spot: the turn is made
        (30.0, -30.0, "both", 0.0),  # a spin the wrong way after landing undoes the turn
        (30.0, 15.0, "both", 0.75),
    ],
)
def test_a_turn_read_at_the_trials_end_counts_the_spin_after_landing(landed_heading, end_heading, turn_of, credit):
    from locustjump import fitness

    tr = aimed_jump(30.0, 1.0)
    tr.yaw[0, 20:] = np.deg2rad(landed_heading)
    tr.yaw[0, 25:] = np.deg2rad(end_heading)
    e = fitness.takeoff_turn(tr, turn_deg=30.0, tolerance_deg=60.0, turn_of=turn_of, body_at="end")
    assert e[0] == pytest.approx(0.2 * 0.1 * credit, rel=1e-9, abs=1e-15)
    # read at touchdown, the same trajectory is credited by its landed heading alone
    at_touchdown = fitness.takeoff_turn(tr, turn_deg=30.0, tolerance_deg=60.0, turn_of=turn_of)
    assert at_touchdown[0] == pytest.approx(0.2 * 0.1 * (1.0 - abs(landed_heading - 30.0) / 60.0), rel=1e-9)
    with pytest.raises(ValueError, match="body_at"):
        fitness.takeoff_turn(tr, 30.0, 60.0, turn_of=turn_of, body_at="apex")


@pytest.mark.parametrize(
    "end_heading, command, credit",
    [
        (45.0, 1.0, 1.0),  # faces its aim at the end: the full worth
        (0.0, 1.0, 0.0),  # no turn at all earns a turning command nothing
        (22.5, 1.0, 0.5),
        (-45.0, -1.0, 1.0),
        (45.0, -1.0, 0.0),  # 90 degrees the wrong way
        (22.5, 0.5, 1.0),  # half the command, half the aim
    ],
)
def test_a_pivot_pays_for_the_heading_at_the_end_however_far_it_moved(end_heading, command, credit):
    from locustjump import fitness

    for direction in (0.0, 90.0):  # where it went does not count
        tr = aimed_jump(direction, command)
        tr.yaw[0, 25:] = np.deg2rad(end_heading)
        e = fitness.takeoff_turn(tr, turn_deg=45.0, tolerance_deg=45.0, turn_of="pivot", pivot_worth=0.004)
        assert e[0] == pytest.approx(0.004 * credit, rel=1e-9, abs=1e-15)
    tr = aimed_jump(0.0, command)  # on the spot, never airborne: the same
    tr.contacts[:] = 4
    tr.pos[:, :, :] = tr.pos[:, :1, :]
    tr.yaw[0, 25:] = np.deg2rad(end_heading)
    e = fitness.takeoff_turn(tr, turn_deg=45.0, tolerance_deg=45.0, turn_of="pivot", pivot_worth=0.004)
    assert e[0] == pytest.approx(0.004 * credit, rel=1e-9, abs=1e-15)


def test_a_pivot_held_to_its_reach_pays_less_the_further_it_moves():
    from locustjump import fitness

    for dist, share in [(0.0, 1.0), (0.1, 0.5), (0.2, 0.0), (0.3, 0.0)]:
        tr = aimed_jump(0.0, 1.0, dist=dist)
        tr.yaw[0, 25:] = np.deg2rad(45.0)
        e = fitness.takeoff_turn(tr, 45.0, 45.0, turn_of="pivot", pivot_worth=0.004, pivot_reach_m=0.2)
        assert e[0] == pytest.approx(0.004 * share, rel=1e-9, abs=1e-15)
    # command 0 is not held to it: the straight jump still pays for its distance
    straight = aimed_jump(0.0, 0.0, dist=0.3)
    far = fitness.takeoff_turn(straight, 45.0, 45.0, turn_of="pivot", pivot_reach_m=0.2)[0]
    assert far == pytest.approx(0.3 * 0.1, rel=1e-9)


def test_a_pivot_that_tips_earns_nothing_and_command_0_still_jumps():
    from locustjump import fitness

    tr = aimed_jump(0.0, 1.0)
    tr.yaw[0, 25:] = np.deg2rad(45.0)
    tr.up[0, 12:16] = -0.5  # over and back, facing the aim at the end
    assert fitness.takeoff_turn(tr, 45.0, 45.0, turn_of="pivot")[0] == 0.0
    tr.up[0, 12:16] = 0.4  # below the take-off's upright floor, never over
    assert fitness.takeoff_turn(tr, 45.0, 45.0, turn_of="pivot")[0] == 0.0
    # at command 0 the straight jump is scored as with "both", whatever pivot_worth is
    straight = aimed_jump(0.0, 0.0)
    both = fitness.takeoff_turn(straight, 45.0, 45.0, turn_of="both")[0]
    assert both == pytest.approx(0.2 * 0.1, rel=1e-9)
    assert fitness.takeoff_turn(straight, 45.0, 45.0, turn_of="pivot", pivot_worth=0.5)[0] == both


def test_a_turn_held_against_the_body_without_a_flight_reads_the_last_heading():
    from locustjump import fitness

    tr = aimed_jump(30.0, 1.0)
    tr.contacts[:] = 4  # never airborne: a tenth of the shuffle, its last heading credited
    tr.yaw[0, -1] = np.deg2rad(30.0)
    shuffle = 0.2 * (tr.pos[0, :, 2].max() - tr.pos[0, 0, 2]) * 0.1
    assert fitness.takeoff_turn(tr, 30.0, 60.0, turn_of="body")[0] == pytest.approx(shuffle, rel=1e-9)
    tr.yaw[0, -1] = 0.0
    assert fitness.takeoff_turn(tr, 30.0, 60.0, turn_of="body")[0] == pytest.approx(shuffle / 2, rel=1e-9)
    with pytest.raises(ValueError, match="turn_of"):
        fitness.takeoff_turn(tr, 30.0, 60.0, turn_of="yaw")


def test_turn_commands_are_validated():
    base = ['controller.steering="split"', 'takeoff.fitness="robust"']
    for overrides, msg in [
        (["takeoff.turn_commands=[1.0]"], "needs the steerable locust"),
        ([base[0], "takeoff.turn_commands=[1.0]"], "scores with the robust take-off"),
        ([*base, "takeoff.turn_commands=[1.5]"], "distinct values in \\[-1, 1\\]"),
        ([*base, "takeoff.turn_commands=[1.0, 1.0]"], "distinct values"),
        ([*base, "takeoff.turn_commands=[1.0]", "takeoff.turn_deg=0.0"], "takeoff.turn_deg must lie in"),
        (["compose.turn_commands=[-1.0, 1.0]"], "compose.turn_commands needs the steerable locust"),
        ([base[0], "landing.turn_commands=[0.0, 2.0]"], "landing.turn_commands must be distinct values in"),
        ([base[0], 'takeoff.turn_of="yaw"'], "takeoff.turn_of must be one of flight, body, both, pivot"),
        ([base[0], "takeoff.pivot_worth=0"], "takeoff.pivot_worth must be > 0, got 0"),
        ([base[0], "takeoff.pivot_reach_m=-0.1"], "takeoff.pivot_reach_m must be a number of metres >= 0"),
        ([base[0], 'takeoff.body_heading_at="apex"'], "takeoff.body_heading_at must be one of touchdown, end"),
    ]:
        with pytest.raises(ConfigError, match=msg):
            config_mod.load("tiny", overrides=overrides)


def test_every_genome_jumps_once_per_command_and_scores_the_mean_and_the_worst(creature, shipped):
    """The grid of commands x fixed worlds in one batch gives, per genome, (the mean +
    the worst) / 2 of what each command alone gives, and the trajectory of the first."""
    cfg, genomes = shipped
    scfg = dataclasses.replace(
        split_cfg(cfg),
        takeoff=dataclasses.replace(cfg.takeoff, turn_commands=(-1.0, 0.0, 1.0), steps=60),
        worlds=dataclasses.replace(cfg.worlds, count=2),
    )
    g = ctl.mirrored_split(genomes["takeoff"], cfg.controller.hidden)
    lay = ctl.lower_layout(cfg.controller.hidden, "split")
    g2 = g.copy()
    g2[13 * lay.n_hidden : 14 * lay.n_hidden] += 0.5  # reads the command
    G = np.stack([g, g2])
    exp = experiments.make(scfg, "takeoff")
    assert exp.commands == (-1.0, 0.0, 1.0) and exp.worlds == 2
    backend = BatchBackend(creature, nthread=1)
    fitness, traj = backend.evaluate(exp, G)
    alone = [backend.evaluate(dataclasses.replace(exp, commands=(u,)), G) for u in exp.commands]
    each = np.array([f for f, _ in alone])
    np.testing.assert_allclose(fitness, (each.mean(axis=0) + each.min(axis=0)) / 2, rtol=1e-15)
    np.testing.assert_array_equal(traj.pos, alone[0][1].pos)
    np.testing.assert_array_equal(traj.command[:, 0], [-1.0, -1.0])
    assert len(set(np.round([f[1] for f, _ in alone], 12))) == 3  # the second genome's commands differ
    # and the replay of one command is that command's trial
    m, tr = evaluate.replay(scfg, "takeoff", {"takeoff": g2}, command=1.0)
    np.testing.assert_array_equal(tr.pos[0], alone[2][1].pos[1])
    assert m["fitness"] == alone[2][0][1]


@pytest.mark.parametrize("stage", ["landing", "compose"])
def test_a_landing_and_a_compose_train_on_the_take_offs_turns(stage, creature, shipped):
    """stage.turn_commands: every trial once per command, which the frozen take-off
    reads, scored (the mean + the worst) / 2; a replay at one command is that trial."""
    cfg, genomes = shipped
    hidden = cfg.controller.hidden
    skills = {s: ctl.mirrored_split(genomes[s], hidden) for s in ("takeoff", "landing")}
    lay = ctl.lower_layout(hidden, "split")
    skills["takeoff"][13 * lay.n_hidden : 14 * lay.n_hidden] += 2.0  # the take-off reads the command
    scfg = split_cfg(cfg)
    scfg = dataclasses.replace(
        scfg, compose=dataclasses.replace(scfg.compose, steps=120), landing=dataclasses.replace(scfg.landing, steps=120)
    )
    scfg = dataclasses.replace(scfg, **{stage: dataclasses.replace(getattr(scfg, stage), turn_commands=(-1.0, 1.0))})
    if stage == "landing":
        G = skills["landing"][None]
        frozen = {"takeoff": skills["takeoff"]}
    else:
        low, high = experiments.make(scfg, stage, skills).init_bounds(scfg)
        G = np.random.default_rng(3).uniform(low, high)[None]
        frozen = skills
    exp = experiments.make(scfg, stage, frozen)
    assert exp.commands == (-1.0, 1.0)
    backend = BatchBackend(creature, nthread=1)
    fitness, traj = backend.evaluate(exp, G)
    alone = [backend.evaluate(dataclasses.replace(exp, commands=(u,)), G) for u in exp.commands]
    each = np.array([f[0] for f, _ in alone])
    assert fitness[0] == pytest.approx((each.mean() + each.min()) / 2, rel=1e-15)
    left, right = (tr for _, tr in alone)
    assert np.all(left.command == -1.0) and np.all(right.command == 1.0)
    assert not np.array_equal(left.pos, right.pos)  # the take-off turned on them
    np.testing.assert_array_equal(traj.pos, left.pos)
    m, tr = evaluate.replay(scfg, stage, {**frozen, stage: G[0]}, command=1.0)
    np.testing.assert_array_equal(tr.pos, right.pos)
    assert m["fitness"] == each[1] and m["command"] == 1.0
    with pytest.raises(evaluate.runs.RunError, match="the goal stage sets its own"):
        evaluate.replay(scfg, "goal", {**skills, "goal": np.zeros(experiments.genome_size(scfg, "goal"))}, command=1.0)


def test_a_steering_skill_trains_and_replays_per_command_from_the_cli(tmp_path):
    import json

    from cli_helpers import assert_clean_error, cli

    run = tmp_path / "steer"
    turns = ["--set", "controller.steering=split", "--set", "takeoff.fitness=robust"]
    turns += ["--set", "takeoff.turn_commands=[-1.0, 0.0, 1.0]"]
    res = cli("train", "takeoff", "--preset", "tiny", *turns, "--out", run, "--quiet")
    assert res.returncode == 0, res.stderr
    best = json.loads((run / "takeoff" / "result.json").read_text())["best_fitness"]
    res = cli("evaluate", run, "--json")
    assert res.returncode == 0, res.stderr
    turns = json.loads(res.stdout)["turns"]
    assert [t["command"] for t in turns] == [-1.0, 0.0, 1.0]
    each = [t["fitness"] for t in turns]
    assert (np.mean(each) + min(each)) / 2 == pytest.approx(best, rel=1e-12)  # as training scored it
    one = json.loads(cli("evaluate", run, "--command", "1", "--json").stdout)
    assert one["command"] == 1.0 and one["fitness"] == turns[2]["fitness"]
    assert "turn command +1" in cli("evaluate", run).stdout
    assert_clean_error(cli("evaluate", run, "--command", "2"), "--command", "[-1, 1]")
    assert_clean_error(cli("evaluate", "--pretrained", "takeoff", "--command", "1"), "steerable locust")


def test_a_landing_on_the_turns_trains_and_replays_per_command_from_the_cli(tmp_path):
    import json

    from cli_helpers import cli

    steer = ["--preset", "tiny", "--set", "controller.steering=split", "--quiet"]
    takeoff, landing = tmp_path / "t", tmp_path / "l"
    turns = ["--set", "takeoff.fitness=robust", "--set", "takeoff.turn_commands=[-1.0, 1.0]"]
    res = cli("train", "takeoff", *steer, *turns, "--set", "takeoff.turn_of=both", "--out", takeoff)
    assert res.returncode == 0, res.stderr
    on_turns = ["--set", "landing.turn_commands=[-1.0, 1.0]"]
    res = cli("train", "landing", *steer, *turns, *on_turns, "--takeoff", takeoff, "--out", landing)
    assert res.returncode == 0, res.stderr
    best = json.loads((landing / "landing" / "result.json").read_text())["best_fitness"]
    res = cli("evaluate", landing, "--json")
    assert res.returncode == 0, res.stderr
    each = json.loads(res.stdout)["turns"]
    assert [t["command"] for t in each] == [-1.0, 1.0]
    fit = [t["fitness"] for t in each]
    assert (np.mean(fit) + min(fit)) / 2 == pytest.approx(best, rel=1e-12)  # as training scored it
    res = cli("fidelity", landing, "--stage", "landing", "--json")
    assert res.returncode in (0, 1), res.stderr  # 1: a gate failure, named; the tiny budget's gait may fail
    names = [r["name"] for r in json.loads(res.stdout)]
    assert names == [f"{landing} (turn -1)", f"{landing} (turn +1)"]


# ----- warm starts ---------------------------------------------------------------------------


def test_a_warm_start_seeds_generation_zero_with_the_genome():
    from locustjump.optim.cmaes import CMAES
    from locustjump.optim.rcga import RCGA, GAParams

    low, high = np.full(6, -5.0), np.full(6, 5.0)
    start = np.array([4.0, -3.0, 0.5, 9.0, 0.0, 1.0])  # one gene out of bounds: held inside
    held = np.clip(start, low, high)
    params = dataclasses.replace(GAParams.from_config(config_mod.load("tiny").ga), population=8)
    ga = RCGA(params, low, high, low / 5, high / 5)
    a, b = ga.init(np.random.default_rng(1), start), ga.init(np.random.default_rng(1), start)
    np.testing.assert_array_equal(a.population, b.population)
    np.testing.assert_array_equal(a.population[0], held)
    assert np.all(a.population >= low) and np.all(a.population <= high)
    spread = np.abs(a.population[1:] - held).mean()
    assert 0.05 < spread < 0.5  # near the start, not the uniform draw's scatter
    es = CMAES(16, 0.1, low, high, low / 5, high / 5)
    pop = es.init(np.random.default_rng(1), start).population
    np.testing.assert_allclose(pop.mean(axis=0), held, atol=0.25)
    cold = es.init(np.random.default_rng(1)).population
    assert np.abs(cold.mean(axis=0) - held).max() > 1.0


def test_train_init_from_the_shipped_take_off_starts_the_steerable_search_there(tmp_path, creature, shipped):
    from cli_helpers import assert_clean_error, cli

    cfg, genomes = shipped
    run = tmp_path / "warm"
    args = ["train", "takeoff", "--preset", "tiny", "--set", "controller.steering=split", "--quiet"]
    res = cli(*args, "--set", "takeoff.fitness=robust", "--init-from", "pretrained", "--out", run)
    assert res.returncode == 0, res.stderr
    start = np.load(run / "inputs" / "init_takeoff.npy")
    np.testing.assert_array_equal(start, ctl.mirrored_split(genomes["takeoff"], cfg.controller.hidden))
    # the RCGA's generation 0 holds the start itself, so its best is at least the start's fitness
    tiny = config_mod.load("tiny", overrides=["controller.steering=split", "takeoff.fitness=robust"])
    own = BatchBackend(creature, nthread=1).evaluate(experiments.make(tiny, "takeoff"), start[None])[0][0]
    gen0 = (run / "takeoff" / "metrics.csv").read_text().splitlines()[1].split(",")
    assert float(gen0[1]) >= own > 0.001
    # a steerable genome cannot start the paper's locust
    res = cli("train", "takeoff", "--preset", "tiny", "--init-from", run, "--out", tmp_path / "no")
    assert_clean_error(res, "15-15-7 ANN", "12-15-5")
    assert not (tmp_path / "no").exists()
    other_physics = ["--set", "physics.foot_condim=4", "--init-from", run]
    res = cli(*args, *other_physics, "--out", tmp_path / "no")
    assert_clean_error(res, "[physics] differs", "--init-any-physics")
    assert not (tmp_path / "no").exists()
    # asked for, the same genome starts a search in the other physics
    res = cli(*args, *other_physics, "--init-any-physics", "--set", "ga.generations=1", "--out", tmp_path / "c4")
    assert res.returncode == 0, res.stderr
    np.testing.assert_array_equal(
        np.load(tmp_path / "c4" / "inputs" / "init_takeoff.npy"), np.load(run / "takeoff" / "best_genome.npy")
    )
    assert config_mod.loads_toml((tmp_path / "c4" / "config.toml").read_text()).physics.foot_condim == 4
    res = cli("train", "takeoff", "--preset", "tiny", "--init-any-physics", "--out", tmp_path / "no")
    assert_clean_error(res, "--init-any-physics needs --init-from")
    assert not (tmp_path / "no").exists()


def test_mirrored_turns_make_a_negative_command_the_mirror_image_of_the_positive_one(creature, shipped):
    """controller.mirror_turns: the trial at command -u is the trial at +u reflected
    left to right (y and the heading change sign), to the model's own left-right
    symmetry; without it the ANN answers -u with whatever it has learnt."""
    cfg, genomes = shipped
    lay = ctl.lower_layout(cfg.controller.hidden, "split")
    g = ctl.mirrored_split(genomes["takeoff"], cfg.controller.hidden)
    b2 = lay.n_in * lay.n_hidden + lay.n_hidden * lay.n_out
    names = creature.drive("split").names
    g[b2 + names.index("phi1_left")] += 1.0  # veers right, whatever the command
    g[b2 + names.index("phi1_right")] -= 1.0
    g[13 * lay.n_hidden : 14 * lay.n_hidden] += 0.3  # and reads the command
    trials = {}
    for mirror in ("none", "flip", "average"):
        scfg = dataclasses.replace(
            cfg, controller=dataclasses.replace(cfg.controller, steering="split", mirror_turns=mirror)
        )
        exp = experiments.make(scfg, "takeoff")
        policy = exp.policy(np.stack([g, g, g]))
        assert policy.mirror == mirror and policy.take([0]).mirror == mirror
        policy.command = np.array([0.7, -0.7, 0.0])
        trials[mirror] = BatchBackend(creature, nthread=2).rollout(policy, 3, exp.steps)
    for mode in ("flip", "average"):
        t = trials[mode]
        assert np.max(np.abs(t.pos[0, :, 1])) > 1e-3, mode  # it does veer
        np.testing.assert_allclose(t.pos[1, :, 0], t.pos[0, :, 0], atol=1e-6)
        np.testing.assert_allclose(t.pos[1, :, 1], -t.pos[0, :, 1], atol=1e-6)
        np.testing.assert_allclose(t.yaw[1], -t.yaw[0], atol=1e-5)
        np.testing.assert_array_equal(t.command[:, 0], [0.7, -0.7, 0.0])  # the command as given
    plain, flip, average = trials["none"], trials["flip"], trials["average"]
    np.testing.assert_array_equal(plain.pos[0], flip.pos[0])  # flip: a positive command is untouched
    assert np.max(np.abs(plain.pos[1, :, 1] + plain.pos[0, :, 1])) > 0.01  # no mirror without the option
    # flip leaves command 0 to the ANN, which veers; average jumps straight from the symmetric crouch
    assert np.max(np.abs(flip.pos[2, :, 1])) > 1e-3
    assert np.max(np.abs(average.pos[2, :, 1])) < 1e-6 and np.max(np.abs(average.yaw[2])) < 1e-5


def test_the_take_offs_fitness_reads_the_body_heading_where_the_config_says():
    from locustjump import experiments, fitness

    base = ['controller.steering="split"', 'takeoff.fitness="robust"', "takeoff.turn_commands=[-1.0, 0.0, 1.0]"]
    tr = aimed_jump(30.0, 1.0)
    tr.yaw[0, 20:] = np.deg2rad(30.0)
    tr.yaw[0, 25:] = 0.0  # lands on the aim, then spins back
    scored = {}
    for at in ("touchdown", "end"):
        cfg = config_mod.load("tiny", overrides=[*base, 'takeoff.turn_of="body"', f'takeoff.body_heading_at="{at}"'])
        scored[at] = experiments.fitness_fn(cfg, "takeoff")(tr)[0]
        direct = fitness.takeoff_turn(tr, 30.0, 60.0, cfg.takeoff.upright_margin, turn_of="body", body_at=at)
        assert scored[at] == direct[0]
    assert scored["end"] == pytest.approx(scored["touchdown"] / 2, rel=1e-9)
