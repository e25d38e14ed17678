"""The real CLI in a subprocess, on tiny budgets."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import assert_clean_error, cli

from locustjump import evaluate

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "tiny"
    # no report: tests/test_report.py makes and checks one, and it is most of the time
    res = cli("reproduce", "--preset", "tiny", "--seed", "3", "--out", out, "--quiet", "--no-report")
    assert res.returncode == 0, res.stderr
    return out


def _commands():
    from locustjump.cli import COMMANDS

    return [[]] + [[name] for name in COMMANDS]


@pytest.mark.parametrize("cmd", _commands(), ids=lambda c: c[0] if c else "locustjump")
def test_every_command_has_help(cmd):
    res = cli(*cmd, "--help")
    assert res.returncode == 0 and "usage:" in res.stdout
    if cmd:
        assert res.stdout.startswith(f"usage: locustjump {cmd[0]}")


def test_reproduce_writes_a_complete_run_folder(tiny_run):
    assert (tiny_run / "config.toml").exists() and (tiny_run / "run.json").exists()
    for stage in ("takeoff", "landing", "compose"):
        d = tiny_run / stage
        for f in ("metrics.csv", "timing.csv", "best_genome.npy", "checkpoint.ckpt", "result.json"):
            assert (d / f).exists(), d / f
        rows = (d / "metrics.csv").read_text().splitlines()
        assert rows[0].startswith("generation,best,mean,worst") and len(rows) == 1 + 2
    info = json.loads((tiny_run / "run.json").read_text())
    assert info["command"][:2] == ["locustjump", "reproduce"]


def test_evaluate_json_has_the_jump_metrics(tiny_run):
    res = cli("evaluate", tiny_run, "--json")
    assert res.returncode == 0, res.stderr
    m = json.loads(res.stdout)
    for key in ("n_jumps", "jumps", "distance_m", "body_length_m", "min_up", "overturned"):
        assert key in m
    assert m["stage"] == "compose" and m["steps"] == 240
    res = cli("evaluate", tiny_run, "--stage", "takeoff")
    assert res.returncode == 0 and "stage takeoff" in res.stdout


def test_evaluate_replays_the_training_fitness(tiny_run):
    best = json.loads((tiny_run / "takeoff" / "result.json").read_text())["best_fitness"]
    m = json.loads(cli("evaluate", tiny_run, "--stage", "takeoff", "--json").stdout)
    assert m["fitness"] == best


def test_run_folder_is_never_overwritten(tiny_run):
    before = (tiny_run / "compose" / "metrics.csv").read_bytes()
    res = cli("reproduce", "--preset", "tiny", "--out", tiny_run, "--quiet")
    assert_clean_error(res, str(tiny_run), "--force")
    assert (tiny_run / "compose" / "metrics.csv").read_bytes() == before


def test_force_moves_the_old_run_aside(tmp_path):
    out = tmp_path / "r"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    res = cli("train", "takeoff", "--preset", "tiny", "--out", out, "--force", "--quiet")
    assert res.returncode == 0, res.stderr
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("r.replaced-")]
    assert len(aside) == 1 and (aside[0] / "mine.txt").read_text() == "keep me"


@pytest.mark.parametrize(
    "args,words",
    [
        (["--set", "ga.population=-5"], ["ga.population"]),
        (["--set", "ga.crossover_frac=0.7"], ["ga.elite_frac + ga.crossover_frac + ga.blx_frac"]),
        (["--set", "physics.timestep=0.003"], ["physics.timestep"]),
        (["--set", "ga.bogus=1"], ["ga.bogus"]),
        (["--set", 'ga.population="fifty"'], ["ga.population", "integer"]),
        (["--preset", "nope"], []),
        (["--config", "missing.toml"], ["missing.toml"]),
    ],
)
def test_bad_config_is_one_line_and_creates_nothing(tmp_path, args, words):
    out = tmp_path / "never"
    res = cli("reproduce", "--out", out, *args)
    if args[0] == "--preset":  # argparse rejects it: still exit 2, no traceback
        assert res.returncode == 2 and "Traceback" not in res.stderr
    else:
        assert_clean_error(res, *words)
    assert not out.exists()


def test_stages_chain_across_runs(tmp_path, tiny_run):
    a = tmp_path / "landing"
    res = cli("train", "landing", "--preset", "tiny", "--takeoff", tiny_run, "--out", a, "--quiet")
    assert res.returncode == 0, res.stderr
    assert np.array_equal(np.load(a / "inputs" / "takeoff.npy"), np.load(tiny_run / "takeoff" / "best_genome.npy"))
    b = tmp_path / "compose"
    res = cli("train", "compose", "--preset", "tiny", "--takeoff", tiny_run, "--landing", a, "--out", b, "--quiet")
    assert res.returncode == 0, res.stderr
    assert json.loads(cli("evaluate", b, "--json").stdout)["stage"] == "compose"
    # a landing run evolved after another take-off does not pair with this one
    other = tmp_path / "other_takeoff"
    assert cli("train", "takeoff", "--preset", "tiny", "--seed", "9", "--out", other, "--quiet").returncode == 0
    mixed = tmp_path / "mixed"
    res = cli("train", "compose", "--preset", "tiny", "--takeoff", other, "--landing", a, "--out", mixed)
    assert_clean_error(res, str(a), "different takeoff genome", str(other))
    assert not mixed.exists()


def test_missing_or_mismatched_earlier_stage(tmp_path, tiny_run):
    out = tmp_path / "x"
    assert_clean_error(cli("train", "landing", "--preset", "tiny", "--out", out), "--takeoff")
    assert_clean_error(
        cli("train", "landing", "--preset", "tiny", "--takeoff", tmp_path / "nowhere", "--out", out), "nowhere"
    )
    res = cli(
        "train", "landing", "--preset", "tiny", "--set", "controller.hidden=8", "--takeoff", tiny_run, "--out", out
    )
    assert_clean_error(res, "[controller]")
    assert not out.exists()


def test_config_command_prints_the_resolved_toml():
    res = cli("config", "--preset", "paper")
    assert res.returncode == 0
    assert "population = 50" in res.stdout and "generations = 1000" in res.stdout


def test_model_table_in_docs_is_current():
    res = cli("model-table")
    assert res.returncode == 0
    assert res.stdout.strip() in (REPO / "docs" / "model.md").read_text()


def test_evaluate_pretrained_replays_the_shipped_pipeline():
    """The CLI's replay is evaluate.replay's; the bar itself is in test_pretrained.py."""
    res = cli("evaluate", "--pretrained", "compose", "--json")
    assert res.returncode == 0, res.stderr
    m = json.loads(res.stdout)
    assert m["steps"] == 3000 and m["stage"] == "compose"
    cfg, genomes, _ = evaluate.load_pretrained()
    want = evaluate.replay(cfg, "compose", genomes)[0]
    assert m["n_jumps"] == want["n_jumps"] and m["fitness"] == want["fitness"]
    assert [j["distance_m"] for j in m["jumps"]] == [j["distance_m"] for j in want["jumps"]]
    # the smoothness keys (issue 14), from the same jumps
    assert m["mean_jump_bl"] == pytest.approx(np.mean([j["distance_bl"] for j in m["jumps"]]), rel=1e-12)
    assert m["bounces"] == sum(j["distance_bl"] < 0.25 for j in m["jumps"])
    assert 0.0 <= m["interval_cv"] < 1.0


def test_model_file_that_does_not_compile_names_the_file(tmp_path):
    bad = tmp_path / "broken_locust.xml"
    bad.write_text("<mujoco><worldbody><geom type='nonsense'/></worldbody></mujoco>")
    out = tmp_path / "never"
    res = cli("reproduce", "--preset", "tiny", "--set", f'physics.model_file="{bad}"', "--out", out)
    assert_clean_error(res, str(bad), "nonsense")
    assert not out.exists()


def test_missing_model_file_is_a_clean_error_and_writes_nothing(tmp_path):
    out = tmp_path / "never"
    res = cli(
        "train",
        "takeoff",
        "--preset",
        "tiny",
        "--set",
        f'physics.model_file="{tmp_path / "nowhere.xml"}"',
        "--out",
        out,
    )
    assert_clean_error(res, "physics.model_file", "nowhere.xml", "file not found")
    assert not out.exists()


def test_a_run_whose_model_file_has_moved_still_reads_and_says_why_it_cannot_replay(tmp_path, tiny_run):
    import shutil

    from locustjump import creature

    model = tmp_path / "my_locust.xml"
    shutil.copy(creature.model_path(), model)
    run = tmp_path / "custom"
    res = cli("train", "takeoff", "--preset", "tiny", "--set", f'physics.model_file="{model}"', "--out", run, "--quiet")
    assert res.returncode == 0, res.stderr
    assert "stage takeoff" in cli("evaluate", run).stdout
    model.unlink()
    assert "my_locust.xml" in cli("config", "--config", run / "config.toml").stdout  # the config still reads
    assert_clean_error(cli("evaluate", run), "my_locust.xml", "file not found")


def test_genome_of_the_wrong_shape_is_refused_with_both_shapes(tmp_path, tiny_run):
    import shutil

    run = tmp_path / "copy"
    shutil.copytree(tiny_run, run)
    np.save(run / "takeoff" / "best_genome.npy", np.zeros(100))
    res = cli("evaluate", run, "--stage", "takeoff")
    assert_clean_error(res, "(261,)", "(100,)")
    (run / "takeoff" / "best_genome.npy").write_bytes(b"\x93NUMPY random bytes")
    assert_clean_error(cli("evaluate", run, "--stage", "takeoff"), "best_genome.npy")


def test_a_closed_output_pipe_stops_quietly():
    # `locustjump evaluate ... | head`: the reader has gone before anything is written
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "locustjump.cli", "evaluate", "--pretrained", "takeoff"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait(timeout=600) == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err, err


def test_a_corrupt_run_config_is_a_clean_error(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.toml").write_text("seed = [unclosed\n")
    assert_clean_error(cli("evaluate", run), "config.toml", "not valid TOML")
