"""`locustjump robustness`: the grid's worlds in one batch equal one-world replays bit
for bit, the nominal point is evaluate.replay's, changed worlds move the shipped
take-off the right way, the bar's lines, and the command (table, files, refusals).

The shipped take-off (100 steps) keeps it fast; the compose stage runs once, shortened."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from cli_helpers import assert_clean_error, cli

from locustjump import config, creature, evaluate, experiments, fidelity, robustness, worlds
from locustjump.backends.batch import BatchBackend
from locustjump.metrics import jump_metrics

REPLAY_ONLY = ("stage", "fitness", "fitness_kind", "switches_to_takeoff")  # keys replay adds to jump_metrics


@pytest.fixture(scope="module")
def pretrained():
    cfg, genomes, _ = evaluate.load_pretrained()
    return cfg, genomes


@pytest.fixture(scope="module")
def takeoff_grid(pretrained):
    cfg, genomes = pretrained
    return {(p, v): m for p, v, m in robustness.measure(cfg, "takeoff", genomes)}


def one_world(cfg):
    return dataclasses.replace(cfg, worlds=dataclasses.replace(cfg.worlds, count=1))


def without_replay_keys(m: dict) -> dict:
    return {k: v for k, v in m.items() if k not in REPLAY_ONLY}


def test_the_grid_has_every_point_once_and_the_nominal_world_on_every_axis(takeoff_grid):
    assert list(takeoff_grid) == [(p, v) for p, vs in robustness.GRID.items() for v in vs]
    for p, v in robustness.BAR_POINTS:
        assert v in robustness.GRID[p]
    for p, nominal in robustness.NOMINAL.items():
        assert nominal in robustness.GRID[p], p


def test_the_nominal_point_is_the_replay_bit_for_bit(pretrained, takeoff_grid):
    cfg, genomes = pretrained
    m, _ = evaluate.replay(cfg, "takeoff", genomes)  # the shipped config's two fixed worlds: same first trajectory
    single, _ = evaluate.replay(one_world(cfg), "takeoff", genomes)
    for p, nominal in robustness.NOMINAL.items():
        got = takeoff_grid[(p, nominal)]
        assert without_replay_keys(got) == without_replay_keys(m), p
        assert got["fitness"] == single["fitness"], p


def test_the_compose_nominal_point_is_the_replay(pretrained):
    cfg, genomes = pretrained
    got = robustness.measure(cfg, "compose", genomes, {"friction": (1.0, 0.8)}, steps=600)
    m, _ = evaluate.replay(one_world(cfg), "compose", genomes, steps=600)
    assert without_replay_keys(got[0][2]) == without_replay_keys(m) and got[0][2]["fitness"] == m["fitness"]
    assert got[1][2]["steps"] == 600 and got[1][2] != got[0][2]


@pytest.mark.parametrize("param, value", [("friction", 0.8), ("slope_deg", 2.5)])
def test_a_world_of_the_batch_equals_a_one_world_evaluation(pretrained, takeoff_grid, param, value):
    cfg, genomes = pretrained
    cfg = one_world(cfg)
    w = worlds.nominal(1)
    w = dataclasses.replace(
        w, **({"slope": np.deg2rad([value])} if param == "slope_deg" else {param: np.array([value])})
    )
    cr = creature.build(cfg.physics)
    exp = dataclasses.replace(experiments.make(cfg, "takeoff"), draws=w)
    fitness, traj = BatchBackend(cr, nthread=1).evaluate(exp, genomes["takeoff"][None])
    gravity = creature.world_fields(cr, w)["opt.gravity"][0]
    alone = jump_metrics(traj, cr.body_length, gravity=gravity) | {"fitness": float(fitness[0])}
    assert takeoff_grid[(param, value)] == alone
    assert alone != takeoff_grid[(param, robustness.NOMINAL[param])]  # the world did change something


def test_a_finer_timestep_is_the_fidelity_replay(pretrained, takeoff_grid):
    cfg, genomes = pretrained
    m, _ = evaluate.replay(fidelity.at_factor(one_world(cfg), 2), "takeoff", genomes)
    got = takeoff_grid[("timestep_divisor", 2)]
    assert without_replay_keys(got) == without_replay_keys(m) and got["fitness"] == m["fitness"]


def test_weaker_servos_shorten_the_first_jump(takeoff_grid):
    """Not asserted for a payload: with position servos a heavier torso need not jump
    shorter (tests/test_worlds.py has the measured figures)."""
    first = {k: fidelity.summary(m)["first_jump_bl"] for k, m in takeoff_grid.items()}
    assert first[("strength", 0.7)] < 0.95 * first[("strength", 1.0)]


def _row(param, value, n_jumps=40, overturned_at=None, failed=False):
    return {
        "param": param,
        "value": value,
        "n_jumps": n_jumps,
        "overturned": overturned_at is not None,
        "overturned_at_s": overturned_at,
        "failed": failed,
    }


def test_the_bar_on_hand_made_rows():
    good = [_row(p, v) for p, v in robustness.BAR_POINTS] + [_row("friction", 0.6, n_jumps=0, overturned_at=1.0)]
    assert robustness.bar_shortfalls(good) == []  # a point off the bar does not count
    bad = [r for r in good if r["param"] != "timestep_divisor"]
    bad[0] = _row("friction", 0.8, n_jumps=7)
    bad[3] = _row("strength", 0.9, overturned_at=12.345)
    assert robustness.bar_shortfalls(bad) == [
        "friction x0.8: 7 jumps < 10",
        "strength x0.9: overturned at 12.35 s",
        "timestep dt/2: not replayed",
    ]
    assert robustness.bar_lines({"below_bar": ["friction x0.8: 7 jumps < 10"]}) == [
        "below the robustness bar: friction x0.8: 7 jumps < 10"
    ]
    assert robustness.bar_lines({"below_bar": []})[0].startswith("meets the robustness bar: at least 10 jumps")


def test_the_result_is_json_and_a_table_and_a_plot(pretrained, tmp_path):
    cfg, genomes = pretrained
    grid = {"payload": (0.0, 0.3), "timestep_divisor": (1, 2)}
    result = robustness.run(cfg, "takeoff", genomes, source="pretrained", grid=grid)
    assert [(r["param"], r["value"]) for r in result["rows"]] == [
        ("payload", 0.0),
        ("payload", 0.3),
        ("timestep_divisor", 1),
        ("timestep_divisor", 2),
    ]
    assert result["below_bar"] is None and result["steps"] == 100
    json.dumps(result, allow_nan=False)
    lines = robustness.table(result).splitlines()
    assert len(lines) == 2 + 4 and lines[3].startswith("| payload | +30% | 1 |")
    files = robustness.write(result, tmp_path)
    assert json.loads(files[0].read_text()) == result and files[1].stat().st_size > 10_000
    with pytest.raises(evaluate.runs.RunError, match="exist; pass --force"):
        robustness.write(result, tmp_path)
    with pytest.raises(evaluate.runs.RunError, match="no compose genome"):
        robustness.run(cfg, "compose", {"takeoff": genomes["takeoff"]}, source="x")


def test_the_command_prints_the_table_writes_the_files_and_refuses_to_overwrite(tmp_path):
    res = cli("robustness", "--pretrained", "takeoff", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith("| param | value | jumps |")
    assert "| payload | +30% | 1 |" in res.stdout and "robustness bar judges the compose stage only" in res.stdout
    out = tmp_path / "robustness-pretrained-takeoff"
    rows = json.loads((out / "robustness.json").read_text())["rows"]
    assert len(rows) == sum(len(v) for v in robustness.GRID.values())
    assert (out / "robustness.png").stat().st_size > 10_000
    before = (out / "robustness.json").read_bytes()
    assert_clean_error(cli("robustness", "--pretrained", "takeoff", cwd=tmp_path), "robustness.json", "--force")
    assert (out / "robustness.json").read_bytes() == before
    res = cli("robustness", "--pretrained", "takeoff", "--force", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["rows"] == rows


def test_bad_input_is_one_line(tmp_path, pretrained):
    cfg, genomes = pretrained
    run = tmp_path / "run"  # a run folder with a take-off genome only
    (run / "inputs").mkdir(parents=True)
    (run / "config.toml").write_text(config.dumps_toml(cfg))
    np.save(run / "inputs" / "takeoff.npy", genomes["takeoff"])
    assert_clean_error(cli("robustness", run), "no compose genome", "have: takeoff")
    assert_clean_error(cli("robustness", tmp_path / "nope"), "run folder not found")
    assert_clean_error(cli("robustness", run, "--stage", "jump"), "--stage", "unknown stage 'jump'")
    res = cli("robustness", "--pretrained", "jump")
    assert_clean_error(res, "--pretrained", "unknown name 'jump'", "longest-takeoff")
    assert_clean_error(cli("robustness", "--pretrained", "goal"), "unknown name 'goal'")  # not a stage it replays
    assert_clean_error(cli("robustness"), "either a RUN folder or --pretrained")
    assert not (run / "robustness").exists()
    res = cli("robustness", run, "--stage", "takeoff")
    assert res.returncode == 0, res.stderr
    assert (run / "robustness" / "robustness.json").exists()


def test_the_sampled_worlds_lie_in_the_training_ranges_and_are_drawn_by_no_one_else(pretrained):
    cfg, _ = pretrained
    r, whose = robustness.sampled_ranges(cfg)
    assert r == cfg.randomize and whose == "the run's [randomize]"
    drawn = dataclasses.replace(r, draws=100, sampling="stratified")
    w = worlds.draw(drawn, cfg.seed, "takeoff", 0, stream=worlds.SAMPLED_STREAM)
    assert r.friction[0] <= w.friction.min() and w.friction.max() <= r.friction[1]
    assert r.payload[0] <= w.payload.min() and w.payload.max() <= r.payload[1]
    assert (
        np.abs(np.rad2deg(w.slope)).max() <= r.slope_deg
        and np.abs(np.rad2deg(w.start_pitch)).max() <= r.start_pitch_deg
    )
    # stratified: each tenth of a range holds a tenth of the worlds
    assert (np.histogram(w.friction, bins=10, range=r.friction)[0] == 10).all()
    # not the worlds training drew (generation 0) nor those of the final choice
    for stream in (worlds.TRAINING_STREAM, worlds.SELECTION_STREAM):
        other = worlds.draw(drawn, cfg.seed, "takeoff", 0, stream=stream)
        assert not np.isin(w.friction, other.friction).any()
    # a run trained without [randomize] is sampled over the randomized preset's ranges
    plain = dataclasses.replace(cfg, randomize=config.RandomizeConfig())
    r2, whose2 = robustness.sampled_ranges(plain)
    assert whose2 == "the randomized preset's [randomize]"
    assert list(r2.friction) == config.PRESETS["randomized"]["randomize"]["friction"] and r2.slope_deg > 0


def _trial(min_up, n_jumps=1, overturned=False, failed=False, first=0.8):
    jumps = [{"takeoff_speed_mps": 1.0, "distance_bl": first, "apex_bl": 0.3}] if n_jumps else []
    return {
        "jumps": jumps,
        "n_jumps": n_jumps,
        "mean_jump_bl": first,
        "min_up": min_up,
        "overturned": overturned,
        "heading_change_deg": 0.0,
        "failed": failed,
        "last3_over_first3": None,
        "interval_cv": None,
        "bounces": 0,
    }


def test_the_sampled_summary_on_hand_made_trials():
    w = worlds.nominal(5)
    trials = [
        _trial(0.9, n_jumps=30),
        _trial(0.4, n_jumps=12),  # tipped under the bar, still jumping
        _trial(-0.9, n_jumps=25, overturned=True),
        _trial(0.8, n_jumps=8),  # upright, too few jumps
        _trial(0.95, n_jumps=40, failed=True),  # went unstable: counts as lost
    ]
    s = robustness.sampled_summary(trials, w, "compose")
    assert s["upright"] == pytest.approx(2 / 5) and s["overturned"] == pytest.approx(2 / 5)
    assert s["kept_jumping"] == pytest.approx(2 / 5)
    assert [x["min_up"] for x in s["worst"]] == [-0.9, 0.4, 0.8, 0.9, 0.95]
    assert s["worst"][0]["n_jumps"] == 25 and s["worst"][0]["world"].startswith("friction x1.00, payload +0%")
    assert s["n_jumps"]["median"] == 25
    assert robustness.sampled_summary(trials, w, "takeoff")["kept_jumping"] is None  # one jump a trial: not asked


def test_the_sampled_part_of_the_shipped_takeoff_is_its_worlds_replayed_one_by_one(pretrained):
    cfg, genomes = pretrained
    s = robustness.sample(cfg, "takeoff", genomes, n=6)
    r = dataclasses.replace(cfg.randomize, draws=6, sampling="stratified")
    w = worlds.draw(r, cfg.seed, "takeoff", 0, stream=worlds.SAMPLED_STREAM)
    one = [robustness.measure_worlds(cfg, "takeoff", genomes, w.take([i]))[0] for i in range(6)]
    assert s == robustness.sample(cfg, "takeoff", genomes, n=6)  # deterministic
    assert s["min_up"]["median"] == pytest.approx(float(np.median([m["min_up"] for m in one])), abs=0)
    assert s["upright"] == np.mean([m["min_up"] >= 0.5 for m in one])
    with pytest.raises(ValueError, match="at least 1"):
        robustness.sample(cfg, "takeoff", genomes, n=0)


def test_the_command_prints_the_sampled_worlds_and_skips_them_on_request(tmp_path):
    res = cli("robustness", "--pretrained", "takeoff", "--sample", "4", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    drawn = json.loads(res.stdout)["sampled"]
    assert drawn["worlds"] == 4 and 0 <= drawn["upright"] <= 1 and len(drawn["worst"]) == 4
    res = cli("robustness", "--pretrained", "takeoff", "--sample", "3", "--force", cwd=tmp_path)
    assert res.returncode == 0 and "in 3 worlds drawn over the run's [randomize] ranges" in res.stdout
    assert "3 sampled worlds replayed" in res.stderr
    res = cli("robustness", "--pretrained", "takeoff", "--sample", "0", "--force", "--json", cwd=tmp_path)
    assert res.returncode == 0 and json.loads(res.stdout)["sampled"] is None
    before = (tmp_path / "robustness-pretrained-takeoff" / "robustness.json").read_bytes()
    assert_clean_error(
        cli("robustness", "--pretrained", "takeoff", "--sample", "-2", "--force", cwd=tmp_path), "--sample"
    )
    assert (tmp_path / "robustness-pretrained-takeoff" / "robustness.json").read_bytes() == before


def test_the_longest_shipped_takeoff_replays_by_its_name(tmp_path):
    """robustness --pretrained reads every shipped name of a paper stage: the longest
    take-off's grid is its own, not the pipeline's take-off's."""
    runs_of = {}
    for name in ("takeoff", "longest-takeoff"):
        res = cli("robustness", "--pretrained", name, "--sample", "0", "--json", cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        runs_of[name] = json.loads(res.stdout)
        assert (tmp_path / f"robustness-pretrained-{name}" / "robustness.json").exists()
    assert runs_of["longest-takeoff"]["stage"] == "takeoff"
    nominal = {n: next(r for r in runs_of[n]["rows"] if r["nominal"]) for n in runs_of}
    assert nominal["longest-takeoff"]["first_jump_bl"] > nominal["takeoff"]["first_jump_bl"]
    assert_clean_error(cli("robustness", "--pretrained", "longest-takeoff", "--stage", "compose"), "different stages")
    assert_clean_error(cli("robustness", "--pretrained", "longest-compose", "--stage", "takeoff"), "different stages")
