"""Goal-directed stages (issue 16): targets, their fitness, the seeking policy, and evaluation."""

import dataclasses
import json

import numpy as np
import pytest

from locustjump import config as config_mod
from locustjump import controllers as ctl
from locustjump import creature as creature_mod
from locustjump import experiments, fitness, tasks
from locustjump.backends.batch import BatchBackend
from locustjump.config import ConfigError
from locustjump.metrics import Trajectory, target_metrics, target_summary

BL = 0.15


# ----- targets --------------------------------------------------------------------------------


def test_targets_are_placed_by_distance_and_bearing_from_the_start():
    t = tasks.place([1.0, 0.5, 2.0], np.deg2rad([0.0, 90.0, -120.0]))
    np.testing.assert_allclose(
        t.start, [[1.0, 0.0], [0.0, 0.5], [2 * np.cos(np.deg2rad(-120)), -np.sqrt(3)]], atol=1e-12
    )
    np.testing.assert_array_equal(t.at(0.0), t.start)
    np.testing.assert_array_equal(t.at(7.5), t.start)  # still targets stay


@pytest.mark.parametrize("turn", [1.0, -1.0])
def test_a_moving_light_runs_on_its_circle_away_from_the_locust(turn):
    t = tasks.place([0.3], [np.deg2rad(40.0)], radius=0.5, speed=0.05, turn=[turn])
    ahead = np.array([np.cos(np.deg2rad(40.0)), np.sin(np.deg2rad(40.0))])
    p0, p1, p25 = t.at(0.0)[0], t.at(0.2)[0], t.at(25.0)[0]
    np.testing.assert_allclose(p0, 0.3 * ahead, atol=1e-12)
    step = p1 - p0
    assert step @ ahead > 0.99 * np.linalg.norm(step)  # sets off straight away from the locust
    assert np.linalg.norm(step) == pytest.approx(0.05 * 0.2, rel=1e-3)  # at its speed
    for p in (p1, p25):
        assert np.linalg.norm(p - t.centre[0]) == pytest.approx(0.5, rel=1e-12)
    # 25 s at 5 cm/s is 1.25 m of arc: 2.5 rad round the centre, turning the given way
    a0, a1 = (np.arctan2(*(p - t.centre[0])[::-1]) for p in (p0, p25))
    assert tasks.wrap_angle(a1 - a0) == pytest.approx(tasks.wrap_angle(turn * 2.5), abs=1e-9)


def test_training_targets_follow_from_seed_stage_and_generation_and_never_are_the_evaluation_set():
    section = config_mod.load("tiny").goal
    a = tasks.training_targets(section, 3, 3, 7)
    b = tasks.training_targets(section, 3, 3, 7)
    np.testing.assert_array_equal(a.start, b.start)
    assert not np.array_equal(a.start, tasks.training_targets(section, 3, 3, 8).start)
    assert not np.array_equal(a.start, tasks.training_targets(section, 4, 3, 7).start)
    d = np.linalg.norm(a.start, axis=1)
    assert np.all((d >= 0.5) & (d <= 2.0))
    e = tasks.eval_targets(section, 3)
    np.testing.assert_array_equal(e.start, tasks.eval_targets(section, 3).start)
    assert len(e) == section.eval_targets
    starts = np.concatenate([tasks.training_targets(section, s, 3, g).start for s in range(3) for g in range(50)])
    assert np.min(np.linalg.norm(starts[:, None] - e.start[None], axis=2)) > 1e-6


# ----- fitness on hand-made trajectories ----------------------------------------------------


def walk(xs, target=(1.0, 0.0), up=None):
    """A torso at x = xs[t] on the x axis, a still target at `target`."""
    xs = np.asarray(xs, dtype=float)
    tr = Trajectory.empty(1, len(xs) - 1, 1 / 120)
    tr.pos[0, :, 0] = xs
    tr.target[0] = target
    tr.contacts[:] = 4
    tr.up[0] = 1.0 if up is None else up
    return tr


def test_progress_is_the_share_of_the_way_come_and_an_overturn_costs_the_most():
    p = fitness.target_progress(walk([0.0, 0.5, 1.0, 1.5, 3.5]))
    np.testing.assert_allclose(p[0], [0.0, 0.5, 1.0, 0.5, -1.0])  # past the target counts as distance, floored at -1
    up = np.array([1.0, 1.0, -0.2, 1.0, 1.0])
    p = fitness.target_progress(walk([0.0, 0.5, 1.0, 1.0, 1.0], up=up))
    np.testing.assert_allclose(p[0], [0.0, 0.5, -1.0, -1.0, -1.0])  # on its back at the target, and after


def test_the_goal_pays_for_stopping_on_it_and_the_light_for_getting_there_soon():
    stop = walk([0.0, 0.5, 1.0, 1.0, 1.0, 1.0])
    pass_by = walk([0.0, 0.5, 1.0, 1.5, 2.0, 2.0])
    slow = walk([0.0, 0.1, 0.2, 0.4, 0.8, 1.0])
    assert fitness.light_robust(stop)[0] == pytest.approx(np.mean([0, 0.5, 1, 1, 1, 1]))
    assert fitness.light_robust(stop)[0] > fitness.light_robust(slow)[0] > 0
    g = [fitness.goal_robust(t, rest_window=2)[0] for t in (stop, pass_by)]
    assert g[0] == pytest.approx((np.mean([0, 0.5, 1, 1, 1, 1]) + 1.0) / 2)
    assert g[1] == pytest.approx((np.mean([0, 0.5, 1, 0.5, 0, 0]) + 0.0) / 2)
    failed = walk([0.0, 1.0])
    failed.failed[0] = True
    assert np.isnan(fitness.goal_robust(failed, rest_window=1)[0])


def test_the_approach_forms_pay_nothing_for_going_past_or_away_and_never_for_a_somersault():
    """Where the robust forms charge a hop past the goal or away from it more than
    standing still (the search then settles on standing), the approach forms floor
    every upright sample at standing still's 0; an overturn still costs -1 from then
    on, even when the locust lands upright again."""
    stand = walk([0.0] * 6)
    away = walk([0.0, -0.5, -1.0, -1.5, -2.0, -2.0])
    stop = walk([0.0, 0.5, 1.0, 1.0, 1.0, 1.0])
    pass_by = walk([0.0, 0.5, 1.0, 1.5, 2.5, 3.0])
    somersault = walk([0.0, 0.5, 1.0, 1.0, 1.0, 1.0], up=np.array([1.0, 1.0, -0.3, 0.9, 1.0, 1.0]))
    trials = {"stand": stand, "away": away, "stop": stop, "pass_by": pass_by, "somersault": somersault}
    goal = {k: fitness.goal_approach(t, rest_window=2)[0] for k, t in trials.items()}
    light = {k: fitness.light_approach(t)[0] for k, t in trials.items()}
    assert goal["stand"] == goal["away"] == light["stand"] == light["away"] == 0.0
    assert fitness.goal_robust(away, rest_window=2)[0] < 0.0 and fitness.light_robust(away)[0] < 0.0
    assert fitness.goal_robust(pass_by, rest_window=2)[0] < 0.0  # the robust form: worse than standing
    assert goal["stop"] == pytest.approx((np.mean([0, 0.5, 1, 1, 1, 1]) + 1.0) / 2)
    assert goal["pass_by"] == pytest.approx((np.mean([0, 0.5, 1, 1, 1, 1]) + 0.0) / 2)  # it came close, then left
    assert light["pass_by"] == pytest.approx(np.mean([0, 0.5, 1, 0.5, 0, 0]))
    assert goal["stop"] > goal["pass_by"] > goal["stand"] > goal["somersault"]
    assert goal["somersault"] == pytest.approx((np.mean([0, 0.5, -1, -1, -1, -1]) - 1.0) / 2)
    assert light["somersault"] == pytest.approx(np.mean([0, 0.5, -1, -1, -1, -1]))
    failed = walk([0.0, 1.0])
    failed.failed[0] = True
    assert np.isnan(fitness.goal_approach(failed, rest_window=1)[0]) and np.isnan(fitness.light_approach(failed)[0])
    moving = walk([0.0, 0.0, 0.0])  # a light running away from a standing locust: no gain, no loss
    moving.target[0] = [[1.0, 0.0], [1.5, 0.0], [2.0, 0.0]]
    assert fitness.light_approach(moving)[0] == 0.0 and fitness.light_robust(moving)[0] < 0.0


def test_target_metrics_on_a_hand_made_trajectory():
    xs = np.array([0.0, 0.3, 0.6, 0.9, 0.95, 0.95, 0.95])
    up = np.array([1.0, -0.1, 1.0, 1.0, 1.0, -0.5, 1.0])  # two spells upside down
    m = target_metrics(walk(xs, up=up), body_length=BL)
    assert m["overturns"] == 2
    assert not m["reached"]  # it overturned before it got there
    ok = target_metrics(walk(xs), body_length=BL)
    assert ok["reached"] and ok["time_to_reach_s"] == pytest.approx(3 / 120)  # 0.1 m from it: within 1 BL
    assert ok["path_over_straight"] == pytest.approx(0.9, rel=1e-12)
    assert ok["start_distance_bl"] == pytest.approx(1.0 / BL)
    assert ok["final_distance_bl"] == pytest.approx(0.05 / BL)
    assert ok["worst_distance_bl"] == pytest.approx(1.0 / BL)
    s = target_summary([ok, m])
    assert (
        s["success_rate"] == 0.5 and s["overturns"] == 2 and s["median_path_over_straight"] == ok["path_over_straight"]
    )


# ----- the seeking policy in the physics ----------------------------------------------------


@pytest.fixture(scope="module")
def split_pipeline():
    """A tiny steerable config, the shipped skills made steerable, and a random upper ANN."""
    cfg = config_mod.load("tiny", overrides=['controller.steering="split"'])
    from locustjump import evaluate

    _, shipped, _ = evaluate.load_pretrained()
    frozen = {s: ctl.mirrored_split(shipped[s], cfg.controller.hidden) for s in ("takeoff", "landing")}
    rng = np.random.default_rng(5)
    lay = experiments.layout(cfg, "goal")
    upper = rng.uniform(-1, 1, (3, lay.size))
    upper[:, -1] = 1.0
    return cfg, frozen, upper, creature_mod.build(cfg.physics)


def test_the_seeking_policy_senses_its_target_and_sets_the_turn_command(split_pipeline):
    cfg, frozen, upper, cr = split_pipeline
    exp = experiments.make(cfg, "goal", frozen)
    assert exp.layout == ctl.Layout(18, 15, 3) and exp.switch_every == cfg.goal.switch_every
    policy = exp.policy(upper)
    policy.targets = exp.targets.take([0, 1, 2])
    traj = BatchBackend(cr, nthread=1).rollout(policy, 3, 60)
    np.testing.assert_array_equal(traj.target[:, 0], exp.targets.start[:3])
    # the first choice, by hand: the upper ANN on the start's observation and the target's inputs
    import mujoco

    from locustjump import kernels
    from locustjump.creature import HIND_JOINTS, JOINTS

    d = mujoco.MjData(cr.model)
    mujoco.mj_forward(cr.model, d)
    q, sens = np.repeat(d.qpos[None], 3, axis=0), np.repeat(d.sensordata[None], 3, axis=0)
    obs = np.empty((3, 15))
    tilt = np.repeat([[0.0, 0.0, 1.0]], 3, axis=0)
    kernels.observe(traj.angles[:, 0], q, sens, cr.touch_adr, tilt, cr.body_length, obs)
    kernels.observe_steering(q, cr.qpos_joint[[JOINTS.index(j) for j in HIND_JOINTS]], np.zeros(3), obs)
    b, dist = tasks.bearing_distance(traj.pos[:, 0, :2], traj.yaw[:, 0], traj.target[:, 0])
    np.testing.assert_allclose(b, np.arctan2(exp.targets.start[:3, 1], exp.targets.start[:3, 0]), atol=1e-6)
    y = ctl.MLP.from_genomes(upper, exp.layout)(np.concatenate([obs, tasks.target_inputs(b, dist, cr.body_length)], 1))
    np.testing.assert_allclose(traj.command[:, 0], 2 * y[:, 2] - 1, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(traj.choice[:, 0], (y[:, 1] > y[:, 0]).astype(np.int8))
    for k in (0, 10, 20):  # held until the next choice, every switch_every steps
        assert np.all(traj.command[:, k] == traj.command[:, k + 9])
    assert np.all(np.abs(traj.command) < 1) and len(np.unique(traj.command[:, 0])) == 3


def test_every_genome_seeks_each_target_and_scores_the_mean(split_pipeline):
    cfg, frozen, upper, cr = split_pipeline
    exp = experiments.make(cfg, "goal", frozen)
    backend = BatchBackend(cr, nthread=1)
    fit_all, traj = backend.evaluate(exp, upper)
    alone = [backend.evaluate(dataclasses.replace(exp, targets=exp.targets.take([j])), upper) for j in range(3)]
    np.testing.assert_allclose(fit_all, np.mean([f for f, _ in alone], axis=0), rtol=1e-15)
    np.testing.assert_array_equal(traj.pos, alone[0][1].pos)
    # a generation of training seeks that generation's own targets
    g5 = experiments.for_generation(exp, cfg, 5)
    assert not np.array_equal(g5.targets.start, exp.targets.start) and len(g5.targets) == cfg.goal.targets


def test_task_stages_need_the_steerable_locust_and_valid_sections():
    cfg = config_mod.load("tiny")
    with pytest.raises(ValueError, match='controller.steering = "split"'):
        experiments.make(cfg, "goal", {"takeoff": np.zeros(261), "landing": np.zeros(261)})
    for override, msg in [
        ("goal.distance=[0.0, 1.0]", "goal.distance must satisfy"),
        ("follow.speed=0.0", "both 0"),
        ('light.fitness="paper"', "light.fitness must be one of approach, robust"),
        ("goal.rest_window=999", "goal.rest_window must lie in"),
        ("light.bearing_deg=[-200.0, 0.0]", "light.bearing_deg"),
    ]:
        with pytest.raises(ConfigError, match=msg):
            config_mod.load("tiny", overrides=[override])


def test_a_goal_stage_trains_and_evaluates_on_its_unseen_targets_from_the_cli(tmp_path):
    from cli_helpers import assert_clean_error, cli

    common = ["--preset", "tiny", "--set", 'controller.steering="split"', "--quiet"]
    t, land, goal = tmp_path / "t", tmp_path / "l", tmp_path / "g"
    assert cli("train", "takeoff", *common, "--out", t).returncode == 0
    assert cli("train", "landing", "--takeoff", t, *common, "--out", land).returncode == 0
    res = cli("train", "goal", "--takeoff", t, "--landing", land, *common, "--out", goal)
    assert res.returncode == 0, res.stderr
    res = cli("evaluate", goal, "--json")
    assert res.returncode == 0, res.stderr
    report = json.loads(res.stdout)
    assert report["stage"] == "goal" and len(report["targets"]) == 3 and not report["moving"]
    for key in ("success_rate", "median_time_to_reach_s", "median_path_over_straight", "overturns"):
        assert key in report["summary"]
    assert "evaluation targets" in cli("evaluate", goal).stdout
    assert_clean_error(cli("evaluate", land, "--stage", "goal"), "no goal genome")
    assert_clean_error(cli("evaluate", goal, "--command", "0.5"), "the goal stage sets its own")
    # the same config and seed train the same upper ANN, bit for bit
    again = tmp_path / "g2"
    assert cli("train", "goal", "--takeoff", t, "--landing", land, *common, "--out", again).returncode == 0
    assert (goal / "goal" / "best_genome.npy").read_bytes() == (again / "goal" / "best_genome.npy").read_bytes()
    res = cli("train", "goal", "--takeoff", t, "--landing", land, "--preset", "tiny", "--out", tmp_path / "x")
    assert_clean_error(res, "steerable")
    assert not (tmp_path / "x").exists()
    # a warm start from the shipped compose upper ANN
    warm = tmp_path / "warm"
    res = cli("train", "goal", "--takeoff", t, "--landing", land, *common, "--init-from", "pretrained", "--out", warm)
    assert res.returncode == 0, res.stderr
    from locustjump import evaluate

    shipped = evaluate.load_pretrained()[1]["compose"]
    np.testing.assert_array_equal(np.load(warm / "inputs" / "init_goal.npy"), ctl.seeking_from_upper(shipped))
    assert_clean_error(
        cli("train", "goal", "--takeoff", t, "--landing", land, *common, "--init-from", t), "no goal genome"
    )
    # and from a steerable compose run's upper ANN, as scripts/steering_pipeline.sh starts its seeking stages
    comp, warm2 = tmp_path / "c", tmp_path / "warm2"
    assert cli("train", "compose", "--takeoff", t, "--landing", land, *common, "--out", comp).returncode == 0
    res = cli("train", "goal", "--takeoff", t, "--landing", land, *common, "--init-from", comp, "--out", warm2)
    assert res.returncode == 0, res.stderr
    upper = np.load(comp / "compose" / "best_genome.npy")
    expected = ctl.seeking_from_upper(upper, 15, "split")
    np.testing.assert_array_equal(np.load(warm2 / "inputs" / "init_goal.npy"), expected)
    # and a light from a goal run's upper ANN: the same layout, a seeker already
    light = tmp_path / "light"
    res = cli("train", "light", "--takeoff", t, "--landing", land, *common, "--init-from", goal, "--out", light)
    assert res.returncode == 0, res.stderr
    goal_best = np.load(goal / "goal" / "best_genome.npy")
    np.testing.assert_array_equal(np.load(light / "inputs" / "init_light.npy"), goal_best)


def test_the_report_draws_the_paths_and_a_video_with_the_light(tmp_path):
    """A tiny goal run's report: the top-down plot draws each evaluation trial's path,
    and the video shows the light (its colour is in the frames)."""
    from cli_helpers import cli

    from locustjump import evaluate
    from locustjump.report import build, plots, render

    common = ["--preset", "tiny", "--set", 'controller.steering="split"', "--quiet"]
    t, land, goal = tmp_path / "t", tmp_path / "l", tmp_path / "g"
    assert cli("train", "takeoff", *common, "--out", t).returncode == 0
    assert cli("train", "landing", "--takeoff", t, *common, "--out", land).returncode == 0
    assert cli("train", "goal", "--takeoff", t, "--landing", land, *common, "--out", goal).returncode == 0
    html = build.write_report(goal).read_text()
    headline = json.loads((goal / "report.json").read_text())
    assert headline["tasks"]["goal"]["targets"] == 3
    assert headline["wall_s"] == json.loads((goal / "goal" / "result.json").read_text())["wall_s"]
    for part in ("task-goal", "paths-goal", "video-goal", "targets-goal"):
        assert f"id='{part}'" in html, part
    cfg, genomes = evaluate.load_run(goal)
    report, traj = evaluate.task_report(cfg, "goal", genomes)
    drawn = plots.target_paths(tmp_path / "p.png", traj, report, "t")
    assert set(drawn) == {0, 1, 2}
    np.testing.assert_array_equal(drawn[1], traj.pos[1, :, :2])
    model = creature_mod.build(cfg.physics).model
    qpos = model.qpos0[None]
    [(_, lit)] = list(render.frames(model, qpos, [0], marker=np.array([[0.3, 0.0]])))
    [(_, plain)] = list(render.frames(model, qpos, [0]))

    def light_pixels(img):
        return int(((img[..., 0] > 200) & (img[..., 1] > 150) & (img[..., 2] < 90)).sum())

    assert light_pixels(lit) > 20 and light_pixels(plain) == 0


def test_the_fidelity_gate_of_a_goal_directed_stage():
    from locustjump import fidelity

    def row(success, mean, overturns=0):
        return {
            "success_rate": success,
            "mean_distance_bl": mean,
            "median_path_over_straight": 1.2,
            "overturns": overturns,
            "overturned": overturns > 0,
        }

    assert fidelity.failures("goal", {1: row(0.85, 2.0), 2: row(0.8, 2.1), 4: row(0.8, 2.2)}) == []
    out = fidelity.failures("goal", {1: row(0.95, 2.0), 4: row(0.8, 2.0)})
    assert len(out) == 1 and out[0].startswith("success_rate at dt/1: 0.95 vs 0.80")
    out = fidelity.failures("follow", {1: row(0.5, 1.0), 2: row(0.5, 1.3, overturns=1), 4: row(0.5, 1.3)})
    assert [line.split(" ")[0] for line in out] == ["mean_distance_bl", "overturned"]
    assert "success_rate" in fidelity.table([{"name": "x", "stage": "goal", "rows": {1: row(1, 1)}, "failures": []}])


def test_a_replay_seeks_the_first_evaluation_target_and_scores_them_all(split_pipeline):
    from locustjump import evaluate

    cfg, frozen, upper, cr = split_pipeline
    genomes = {**frozen, "goal": upper[0]}
    m, traj, qpos = evaluate.replay(cfg, "goal", genomes, with_qpos=True)
    m2, traj2 = evaluate.replay(cfg, "goal", genomes)
    exp = experiments.make(cfg, "goal", frozen)
    np.testing.assert_array_equal(traj.pos[0], traj2.pos[0])
    np.testing.assert_array_equal(traj.target[0, 0], exp.targets.start[0])
    assert m["fitness"] == m2["fitness"] == BatchBackend(cr, nthread=1).evaluate(exp, upper[:1])[0][0]
    assert qpos.shape == (exp.steps + 1, cr.model.nq)


def test_a_seeking_ann_from_the_compose_upper_ann_is_the_composed_gait_bit_for_bit():
    """Warm start for goal-directed stages: the shipped compose upper ANN, mapped into
    the seeking layout, on the shipped skills made steerable, drives the locust exactly
    as the shipped compose does, whatever the target, with the turn command at 0."""
    from locustjump import evaluate

    cfg, shipped, _ = evaluate.load_pretrained()
    cr = creature_mod.build(cfg.physics)
    steps = 400
    paper = BatchBackend(cr, nthread=1).rollout(
        experiments.make(cfg, "compose", shipped).policy(shipped["compose"][None]), 1, steps
    )
    scfg = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, steering="split"))
    frozen = {s: ctl.mirrored_split(shipped[s], cfg.controller.hidden) for s in ("takeoff", "landing")}
    seeking = ctl.seeking_from_upper(shipped["compose"], cfg.controller.hidden)
    assert_seeks_as_composed(cr, experiments.make(scfg, "goal", frozen), seeking, 3, paper)


def assert_seeks_as_composed(cr, exp, seeking, target: int, composed) -> None:
    """The seeking ANN, sent to evaluation target `target`, drives the locust exactly
    as the composed trial did, with the turn command at 0, and jumps."""
    policy = exp.policy(seeking[None])
    policy.targets = exp.targets.take([target])
    seek = BatchBackend(cr, nthread=1).rollout(policy, 1, composed.steps)
    np.testing.assert_array_equal(seek.pos, composed.pos)
    np.testing.assert_array_equal(seek.choice, composed.choice)
    assert np.all(seek.command == 0.0)
    assert jump_count(seek) >= 3


def test_a_seeking_ann_from_a_steerable_compose_is_that_composed_gait_bit_for_bit():
    """The pipeline's warm start (scripts/steering_pipeline.sh): a steerable locust's
    compose upper ANN, mapped into the seeking layout, drives the locust exactly as
    that compose does, whatever the target. The compose here is the shipped one with
    zero weights from the steerable locust's extra inputs, on the shipped skills made
    steerable: a gait known to jump."""
    from locustjump import evaluate

    cfg, shipped, _ = evaluate.load_pretrained()
    hidden = cfg.controller.hidden
    scfg = dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, steering="split"))
    paper, split = ctl.upper_layout(hidden), ctl.upper_layout(hidden, "split")
    net = ctl.MLP.from_genomes(shipped["compose"], paper)
    w1 = np.zeros((split.n_in, hidden))
    w1[: paper.n_in - 1] = net.w1[0, :-1]
    w1[-1] = net.w1[0, -1]  # the bias input stays last
    upper = np.concatenate([w1.ravel(), net.w2[0].ravel(), net.b2[0], [shipped["compose"][-1]]])
    frozen = {s: ctl.mirrored_split(shipped[s], hidden) for s in ("takeoff", "landing")}
    cr = creature_mod.build(cfg.physics)
    steps = 400
    composed = BatchBackend(cr, nthread=1).rollout(
        experiments.make(scfg, "compose", frozen).policy(upper[None]), 1, steps
    )
    seeking = ctl.seeking_from_upper(upper, hidden, "split")
    assert_seeks_as_composed(cr, experiments.make(scfg, "goal", frozen), seeking, 5, composed)
    with pytest.raises(ValueError, match="expected shape"):  # a paper compose read as a steerable one
        ctl.seeking_from_upper(shipped["compose"], hidden, "split")


def jump_count(traj):
    from locustjump.metrics import jump_metrics

    return jump_metrics(traj, 0.1524)["n_jumps"]


def test_goal_directed_training_rescores_its_elites_and_files_keep_the_genome(split_pipeline, tmp_path):
    """Each generation seeks fresh targets, so an elite's old score is of other targets;
    and a controllers file holds a goal-directed genome like any other."""
    from locustjump import evaluate, train

    cfg, frozen, upper, _ = split_pipeline
    exp = experiments.make(cfg, "goal", frozen)
    assert train.strategy(cfg, exp).params.reevaluate_elites
    assert not train.strategy(cfg, experiments.make(cfg, "takeoff")).params.reevaluate_elites
    # with rescore_best the best so far seeks each generation's targets too; a take-off has none to change
    rescored = dataclasses.replace(cfg, optimizer=dataclasses.replace(cfg.optimizer, rescore_best=True))
    assert train.strategy(rescored, exp).params.rescore_best and not train.strategy(cfg, exp).params.rescore_best
    assert not train.rescores_best(rescored, "takeoff")
    path = tmp_path / "c.npz"
    evaluate.save_controllers(path, cfg, {**frozen, "goal": upper[0]}, {"run": "test"})
    _, genomes, _ = evaluate.load_controllers(path)
    np.testing.assert_array_equal(genomes["goal"], upper[0])


def test_shipped_steerable_controllers_load_by_name(tmp_path, monkeypatch, split_pipeline):
    from locustjump import evaluate, runs
    from locustjump.config import PRETRAINED_FILE, STEERING_FILE

    cfg, frozen, upper, _ = split_pipeline
    real = evaluate.pretrained_path
    path = tmp_path / STEERING_FILE
    monkeypatch.setattr(
        evaluate, "pretrained_path", lambda file=PRETRAINED_FILE: path if file == STEERING_FILE else real(file)
    )
    with pytest.raises(runs.RunError, match="--pretrained goal: not installed"):
        evaluate.load_named("goal")
    evaluate.save_controllers(path, cfg, {**frozen, "goal": upper[0]}, {"run": "test"})
    c, genomes, provenance, stage = evaluate.load_named("goal")
    assert stage == "goal" and c == cfg and provenance == {"run": "test"}
    np.testing.assert_array_equal(genomes["goal"], upper[0])
    assert evaluate.load_named("turn")[3] == "takeoff"
    with pytest.raises(runs.RunError, match="has no light controller"):
        evaluate.load_named("light")
    assert evaluate.load_named("compose")[3] == "compose"  # the paper's pipeline, from its own file
    with pytest.raises(runs.RunError, match="unknown name 'hover'"):
        evaluate.load_named("hover")
