"""`locustjump study`: seeds parsed, every seed an ordinary run folder, run or resumed,
the table and its files, and the bar judged as defined once in locustjump.study."""

from __future__ import annotations

import json

import pytest
from cli_helpers import cli

from locustjump import config, robustness, runs, study


@pytest.mark.parametrize("text, seeds", [("1-5", [1, 2, 3, 4, 5]), ("2", [2]), ("1,3,2-4", [1, 3, 2, 4])])
def test_seeds_parse(text, seeds):
    assert study.parse_seeds(text) == seeds


@pytest.mark.parametrize("text", ["", "a", "5-1", "1-", "1;2"])
def test_bad_seeds_are_named(text):
    with pytest.raises(ValueError, match="--seeds"):
        study.parse_seeds(text)


def row(first=0.9, min_up=0.8, jumps=25, overturned=False, fade=0.9):
    take = {"first_jump_bl": first, "min_up": min_up}
    comp = {"n_jumps": jumps, "overturned": overturned, "last3_over_first3": fade}
    return take, comp


def test_the_bar_passes_a_good_seed_and_names_each_shortfall():
    assert study.bar_failures(*row(), []) == []
    failures = study.bar_failures(
        *row(first=0.7, min_up=0.4, jumps=12, overturned=True, fade=None),
        ["friction x0.8: 2"],
        ["upright differs"],
        ["overturned differs"],
    )
    assert failures == [
        "take-off gate: upright differs",
        "compose gate: overturned differs",
        "take-off: first jump 0.700 BL < 0.8",
        "take-off: min S_y 0.400 < 0.5",
        "compose: 12 jumps < 20",
        "compose: overturned",
        "compose: last three / first three fewer than 6 jumps < 0.5",
        "robustness: friction x0.8: 2",
    ]
    assert study.bar_failures(*row(), None) == ["robustness: not replayed (--no-robustness)"]


def test_the_robustness_summary_counts_the_grid_points_a_gait_keeps_jumping_upright_at():
    def point(jumps, overturned=False, failed=False):
        return {"n_jumps": jumps, "overturned": overturned, "failed": failed}

    rows = [point(10), point(30), point(9), point(25, overturned=True), point(40, failed=True)]
    assert robustness.kept_points(rows) == 2


def seed(n, passes=True, kept=20, jumps=30, mean_bl=0.5, sampled_kept=0.9):
    return {
        "seed": n,
        "passes": passes,
        "robustness_kept": kept,
        "compose_sampled_kept": sampled_kept,
        "compose": {"n_jumps": jumps, "mean_jump_bl": mean_bl},
    }


def test_the_best_seed_passes_then_keeps_jumping_in_most_sampled_worlds_then_grid_points_then_goes_furthest():
    rows = [
        seed(1, kept=20, jumps=20, mean_bl=1.0),  # 20 BL
        seed(2, kept=20, jumps=75, mean_bl=0.4),  # 30 BL: the longest of the most robust
        seed(3, kept=19, jumps=50, mean_bl=1.3),  # further, but kept fewer points
        seed(4, passes=False, kept=26, jumps=90, mean_bl=1.5, sampled_kept=1.0),  # fails the bar
    ]
    assert study.best_seed(rows)["seed"] == 2
    assert study.best_seed(rows[2:])["seed"] == 3
    assert study.best_seed(rows[3:]) is None
    rows[2]["compose_sampled_kept"] = 0.95  # the most sampled worlds kept comes first
    assert study.best_seed(rows)["seed"] == 3
    old = [dict(r, compose_sampled_kept=None) for r in rows]  # a table from before the sampled worlds
    assert study.best_seed(old)["seed"] == 2


def test_a_seeds_final_choices_are_read_from_its_run_folder(tmp_path):
    run = tmp_path / "run"
    for stage, table in (
        ("takeoff", "91,24,0.0066,0\n93,24,0.0069,1\n99,16,0.0035,0\n"),
        ("compose", "5,22,0.5,0\n7,23,0.6,1\n"),
    ):
        (run / stage).mkdir(parents=True)
        (run / stage / "result.json").write_text(
            json.dumps({"generations": 9, "wall_s": 1.0, "selected": {"worlds": 24}})
        )
        (run / stage / "selection.csv").write_text("generation,survives,score,chosen\n" + table)
    (run / "landing").mkdir()  # no choice: not listed
    (run / "landing" / "result.json").write_text(json.dumps({"generations": 9, "wall_s": 1.0}))
    got = study.choices(run)
    assert got == {
        "takeoff": {
            "generation": 93,
            "survives": 24,
            "last_best_generation": 99,
            "last_best_survives": 16,
            "worlds": 24,
        },
        "compose": {"generation": 7, "survives": 23, "last_best_generation": 7, "last_best_survives": 23, "worlds": 24},
    }
    assert study.choice_lines({"seed": 4, "choices": got})[0] == (
        "seed 4: takeoff chose generation 93's best: it survives 24 of 24 held-out worlds, "
        "the last best so far (generation 99) 16"
    )
    (run / "compose" / "selection.csv").write_text("generation,survives,score,chosen\n5,22,0.5,0\n")
    with pytest.raises(runs.RunError, match="no candidate is marked chosen"):
        study.choices(run)
    assert study.choices(tmp_path / "nothing") == {}


def test_a_study_runs_each_seed_as_an_ordinary_run_and_resumes(tmp_path, monkeypatch):
    root = tmp_path / "st"
    res = cli("study", "--preset", "tiny", "--seeds", "1-2", "--out", root, "--quiet")
    assert res.returncode == 0, res.stderr
    for seed in (1, 2):
        run = root / f"tiny-s{seed}"
        assert study.finished(run) and runs.read_config(run).seed == seed
    data = json.loads((root / "study.json").read_text())
    assert [r["seed"] for r in data["rows"]] == [1, 2] and data["summary"]["seeds"] == [1, 2]
    assert all(r["robustness_checked"] and r["below_robustness_bar"] for r in data["rows"])  # tiny gaits are not robust
    for r in data["rows"]:  # the compose gate's verdict, replayed here, is in the row and its failures
        assert isinstance(r["compose_gate_failures"], list)
        assert [f"compose gate: {line}" for line in r["compose_gate_failures"]] == [
            f for f in r["failures"] if f.startswith("compose gate:")
        ]
    assert (root / "study.png").stat().st_size > 0
    assert res.stdout.startswith("| seed |") and "passed: 0 of 2 seeds" in res.stdout
    assert "best seed: none passes" in res.stdout and data["summary"]["best_seed"] is None
    for r in data["rows"]:  # the robustness summary: the grid points kept, of all replayed
        assert 0 <= r["robustness_kept"] < r["robustness_points"] == sum(map(len, robustness.GRID.values()))
        cell = f"{100 * r['takeoff_sampled_upright']:.0f}% / {100 * r['compose_sampled_kept']:.0f}%"
        assert f"| below, {r['robustness_kept']}/{r['robustness_points']} | {cell} |" in res.stdout
        assert r["sampled_worlds"] == robustness.SAMPLED_WORLDS and 0 <= r["compose_sampled_kept"] <= 1
    assert data["requested"] == [1, 2] and "partial" not in (root / "study.md").read_text()
    assert all(r["choices"] == {} for r in data["rows"])  # the tiny preset makes no final choice
    assert "seed 1: fails: " in res.stderr and "seed 2: fails: " in res.stderr  # each seed's verdict as it ends
    # the table written while seeds remain says which
    partial = root / "partial"
    study.write(data["rows"][:1], partial, [1, 2, 3])
    assert json.loads((partial / "study.json").read_text())["requested"] == [1, 2, 3]
    assert (partial / "study.md").read_text().rstrip().endswith("partial: 1 of 3 seeds so far; still to run: [2, 3]")
    # run again: nothing is trained again, and the table is the same
    before = (root / "tiny-s1" / "compose" / "metrics.csv").read_bytes()
    again = cli("study", "--preset", "tiny", "--seeds", "1-2", "--out", root, "--quiet")
    assert again.returncode == 0 and again.stdout == res.stdout
    assert (root / "tiny-s1" / "compose" / "metrics.csv").read_bytes() == before
    # each seed's judgement is kept in its run folder, and read back, not replayed, while
    # nothing it was judged from has changed
    run = root / "tiny-s1"
    kept = json.loads((run / study.JUDGED).read_text())
    assert {k: data["rows"][0][k] for k in kept["judgement"]} == kept["judgement"]
    judged = []
    real_judge = study.judge
    monkeypatch.setattr(study, "judge", lambda *a, **k: judged.append(k) or real_judge(*a, **k))
    assert study.seed_row(run, 1) == data["rows"][0] and judged == []
    # judged from anything else, it is judged again: another controller, config, or way of judging
    cfg, genomes = study.evaluate.load_run(run)
    key = study.judgement_key(cfg, genomes, True, robustness.SAMPLED_WORLDS)
    assert kept["key"] == key
    changed = {**genomes, "takeoff": genomes["takeoff"] + 1e-12}
    others = [
        study.judgement_key(cfg, changed, True, robustness.SAMPLED_WORLDS),
        study.judgement_key(study.dataclasses.replace(cfg, seed=9), genomes, True, robustness.SAMPLED_WORLDS),
        study.judgement_key(cfg, genomes, False, robustness.SAMPLED_WORLDS),
        study.judgement_key(cfg, genomes, True, 7),
    ]
    assert len({key, *others}) == 5
    # how it is evaluated ([eval]: backend and threads) gives the same judgement
    threads = study.dataclasses.replace(cfg, eval=study.dataclasses.replace(cfg.eval, nthread=cfg.eval.nthread + 1))
    assert study.judgement_key(threads, genomes, True, robustness.SAMPLED_WORLDS) == key
    assert study.cached_judgement(run / study.JUDGED, others[0]) is None
    (run / study.JUDGED).write_text('{"key": ')  # cut short: judged again, and written whole
    assert study.seed_row(run, 1, robust=False)["robustness_checked"] is False and len(judged) == 1
    assert study.cached_judgement(run / study.JUDGED, others[2])["robustness_checked"] is False


def test_a_study_never_mixes_two_configs_in_one_folder(tmp_path):
    root = tmp_path / "st"
    assert cli("study", "--preset", "tiny", "--seeds", "1", "--out", root, "--quiet", "--no-robustness").returncode == 0
    # another thread count evaluates the same: the folder is the same study's
    same = cli("study", "--preset", "tiny", "--seeds", "1", "--set", "eval.nthread=1", "--out", root, "--no-robustness")
    assert same.returncode == 0, same.stderr
    # and so does another goal-directed section: a study trains none (a study folder of
    # before the approach fitness, goal.fitness = "robust", goes on)
    same = cli("study", "--preset", "tiny", "--seeds", "1", "--set", "goal.fitness=robust", "--out", root, "--quiet")
    assert same.returncode == 0, same.stderr
    res = cli("study", "--preset", "tiny", "--seeds", "1", "--set", "ga.population=10", "--out", root, "--quiet")
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert (
        res.stderr.strip().splitlines()[-1].endswith("holds a run of another config; move it, or choose another --out")
    )
    # every seed's folder is checked before any seed trains: seed 2 is not begun
    late = cli("study", "--preset", "tiny", "--seeds", "2,1", "--set", "ga.population=10", "--out", root, "--quiet")
    assert late.returncode == 2 and "tiny-s1: holds a run of another config" in late.stderr
    assert not (root / "tiny-s2").exists()


def test_bad_study_input_is_a_one_line_error(tmp_path):
    res = cli("study", "--preset", "tiny", "--seeds", "3-1", "--out", tmp_path / "x")
    assert res.returncode == 2 and res.stderr.strip() == "locustjump: error: --seeds: 3-1 runs backwards"
    assert not (tmp_path / "x").exists()


def test_the_stages_a_config_trains_as_another_did_are_its_leading_equal_ones():
    r = config.load("randomized")
    assert study.reusable_stages(r, config.load("randomized-strides")) == ["takeoff", "landing"]
    assert study.reusable_stages(r, config.load("randomized", overrides=["eval.nthread=1"])) == list(config.STAGES)
    assert study.reusable_stages(r, config.load("randomized", overrides=["landing.generations=3"])) == ["takeoff"]
    assert study.reusable_stages(r, config.load("randomized", overrides=["ga.population=10"])) == []
    assert study.reusable_stages(r, config.load("randomized", overrides=["seed=2"])) == []
    # a goal-directed stage's section is never the pipeline's concern
    assert study.reusable_stages(r, config.load("randomized", overrides=["goal.steps=600"])) == list(config.STAGES)
    # a compose that differs in its final choice alone: its training is reused, its choice made again
    gated = config.load("randomized-gated")
    assert study.reusable_stages(r, gated) == list(config.STAGES) and study.chooses_again(r, gated, "compose")
    assert not study.chooses_again(r, r, "compose") and not study.chooses_again(r, gated, "takeoff")
    assert study.reusable_stages(r, config.load("randomized", overrides=["takeoff.select_gate=true"])) == ["takeoff"]
    # a donor that made no choice kept no bests so far to choose among
    plain = config.load("randomized", overrides=["compose.select_worlds=0"])
    assert study.reusable_stages(plain, gated) == ["takeoff", "landing"]
    assert study.reusable_stages(r, config.load("randomized-gated", overrides=["compose.generations=3"])) == [
        "takeoff",
        "landing",
    ]


def test_a_reused_stage_chooses_again_as_a_fresh_run_of_its_config_would(tmp_path):
    a, b, c = (tmp_path / n for n in "abc")
    select = ["randomize.draws=2", "compose.select_worlds=3", "compose.select_candidates=3", "ga.generations=3"]
    base = ["study", "--preset", "tiny", "--seeds", "1", "--quiet", "--no-robustness"]
    for o in select:
        base += ["--set", o]
    assert cli(*base, "--out", a).returncode == 0
    gated = ("--set", "compose.select_gate=true", "--set", "compose.select_bar=seed")
    res = cli(*base, *gated, "--out", b, "--reuse", a)
    assert res.returncode == 0, res.stderr
    assert "[compose] reused from" in res.stderr and "its final choice made again here" in res.stderr
    landing = [line for line in res.stderr.splitlines() if line.startswith("[landing] reused from")]
    assert landing and "made again" not in landing[0]  # copied as it was
    was, now = a / "tiny-s1" / "compose", b / "tiny-s1" / "compose"
    for f in ("metrics.csv", "timing.csv", "champions.npy"):  # its training, as it was
        assert (now / f).read_bytes() == (was / f).read_bytes()
    assert (now / "selection.csv").read_text().splitlines()[0].endswith(",gate")
    result = json.loads((now / "result.json").read_text())
    assert result["chosen_again"] and result["wall_s"] >= runs.read_metrics(now / "timing.csv")[-1]["wall_s"]
    assert sorted(json.loads((b / "tiny-s1" / study.REUSED).read_text())) == ["compose", "landing", "takeoff"]
    # the same study without --reuse trains and chooses exactly so
    assert cli(*base, *gated, "--out", c).returncode == 0
    fresh = c / "tiny-s1" / "compose"
    for f in ("best_genome.npy", "selection.csv", "champions.npy"):
        assert (now / f).read_bytes() == (fresh / f).read_bytes()


def test_a_study_reuses_the_stages_another_study_trained_as_it_would(tmp_path):
    a, b, c, d = (tmp_path / n for n in "abcd")
    base = ("study", "--preset", "tiny", "--seeds", "1", "--quiet", "--no-robustness")
    assert cli(*base, "--out", a).returncode == 0
    compose_only = ("--set", "compose.switch_every=5")
    res = cli(*base, *compose_only, "--out", b, "--reuse", a)
    assert res.returncode == 0, res.stderr
    assert "[takeoff] reused from" in res.stderr and "[landing] reused from" in res.stderr
    assert "[compose] reused" not in res.stderr
    was, now = a / "tiny-s1", b / "tiny-s1"
    for stage in ("takeoff", "landing"):
        for f in ("best_genome.npy", "metrics.csv", "result.json"):
            assert (now / stage / f).read_bytes() == (was / stage / f).read_bytes()
    assert sorted(json.loads((now / study.REUSED).read_text())) == ["landing", "takeoff"]
    # what it trained itself is what the same study without --reuse trains
    assert cli(*base, *compose_only, "--out", c).returncode == 0
    assert (now / "compose" / "best_genome.npy").read_bytes() == (
        c / "tiny-s1" / "compose" / "best_genome.npy"
    ).read_bytes()
    assert (now / "compose" / "best_genome.npy").read_bytes() != (was / "compose" / "best_genome.npy").read_bytes()
    # a changed landing: only the take-off is copied
    res = cli(*base, "--set", "landing.generations=3", "--out", d, "--reuse", a)
    assert res.returncode == 0 and "[takeoff] reused" in res.stderr and "[landing] reused" not in res.stderr
    assert sorted(json.loads((d / "tiny-s1" / study.REUSED).read_text())) == ["takeoff"]
    # resumed, a seed copies nothing again, and says so: nothing announced twice
    assert study.reuse_stages(runs.read_config(d / "tiny-s1"), d / "tiny-s1", a / "tiny-s1") == []


def test_a_bad_reuse_folder_is_a_one_line_error(tmp_path):
    res = cli("study", "--preset", "tiny", "--seeds", "1", "--out", tmp_path / "x", "--reuse", tmp_path / "nowhere")
    assert res.returncode == 2 and res.stderr.strip().endswith("nowhere: is not a folder")
    res = cli("study", "--preset", "tiny", "--seeds", "1", "--out", tmp_path / "x", "--reuse", tmp_path / "x")
    assert res.returncode == 2 and "is the study's own --out folder" in res.stderr
    assert not (tmp_path / "x").exists()
