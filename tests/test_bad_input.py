"""Bad input, and damaged or busy run folders: one line that names what is wrong, exit
status 2, and nothing the user made overwritten or half-written (the cases an audit
of every command found to break that rule)."""

import json
import shutil
import socket
import time
from pathlib import Path

import pytest
from cli_helpers import assert_clean_error, cli

from locustjump import backends, config, runs, study
from locustjump.backends import BackendError
from locustjump.config import ConfigError, EvalConfig


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "tiny"
    res = cli("reproduce", "--preset", "tiny", "--seed", "2", "--out", out, "--quiet", "--no-report")
    assert res.returncode == 0, res.stderr
    return out


@pytest.fixture()
def copy(tmp_path, tiny_run):
    """A fresh copy of the tiny run to damage."""
    dst = tmp_path / "copy"
    shutil.copytree(tiny_run, dst)
    return dst


def test_force_never_moves_a_run_a_process_is_training(tmp_path, tiny_run):
    run = tmp_path / "busy"
    shutil.copytree(tiny_run, run)
    with runs.RunLock(run):  # held as a training process holds it
        res = cli("train", "takeoff", "--preset", "tiny", "--force", "--out", run, "--quiet")
        assert_clean_error(res, str(run), "in use by another locustjump process")
    with runs.RunLock(run):  # released: it can be taken again
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == ["busy"]  # not moved aside
    study_dir = tmp_path / "study"  # nor a study whose seed folder is in use
    study_dir.mkdir()
    shutil.move(run, study_dir / "tiny-s2")
    with runs.RunLock(study_dir / "tiny-s2"):
        with pytest.raises(runs.RunError, match="tiny-s2: in use"):
            runs.prepare_run_dir(study_dir, force=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study"]
    runs.prepare_run_dir(study_dir, force=True)  # free: moved aside, intact
    aside = [p for p in tmp_path.iterdir() if p.name.startswith("study.replaced-")]
    assert len(aside) == 1 and (aside[0] / "tiny-s2" / "config.toml").exists()


def test_force_never_moves_onto_an_earlier_aside(tmp_path, monkeypatch):
    monkeypatch.setattr(time, "strftime", lambda fmt, *a: "20261217-000000")  # both in one second
    for text in ("first", "second", "third"):
        out = tmp_path / "r"
        out.mkdir()
        (out / "mine.txt").write_text(text)
        runs.prepare_run_dir(out, force=True)
        out.rmdir()
    kept = sorted((p / "mine.txt").read_text() for p in tmp_path.iterdir())
    assert kept == ["first", "second", "third"]


def test_an_unwritable_out_is_one_line(tmp_path):
    (tmp_path / "file").write_text("mine")
    assert_clean_error(
        cli("train", "takeoff", "--preset", "tiny", "--out", tmp_path / "file" / "sub"), "cannot create the run folder"
    )
    assert_clean_error(cli("train", "takeoff", "--preset", "tiny", "--out", tmp_path / "file"), "not a folder")
    assert (tmp_path / "file").read_text() == "mine"


def test_render_never_replaces_files_without_force(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "takeoff.mp4").write_text("my own video")
    res = cli("render", "--pretrained", "takeoff", "--out", out)
    assert_clean_error(res, "takeoff.mp4", "--force")
    assert [p.name for p in out.iterdir()] == ["takeoff.mp4"] and (out / "takeoff.mp4").read_text() == "my own video"


def test_study_never_takes_over_a_folder_not_its_own(tmp_path, tiny_run):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "study.md").write_text("my notes")
    assert_clean_error(cli("study", "--preset", "tiny", "--seeds", "1", "--out", mine), "not a tiny study's")
    assert [p.name for p in mine.iterdir()] == ["study.md"]
    assert_clean_error(cli("study", "--preset", "tiny", "--seeds", "1", "--out", tiny_run), "is a run folder")
    with pytest.raises(runs.RunError, match="another preset's study"):
        other = tmp_path / "other"
        other.mkdir()
        (other / "study.json").write_text(json.dumps({"rows": [{"run": str(other / "quick-s1")}]}))
        study.check_root(other, "tiny")
    study.check_root(tmp_path / "new", "tiny")  # a new folder, an empty one, a study's own: fine
    study.check_root(tmp_path / "other", "quick")
    (tmp_path / "empty").mkdir()
    study.check_root(tmp_path / "empty", "tiny")
    cut = tmp_path / "cut"  # a first seed cut short: before its run.json, or before anything
    (cut / "tiny-s1").mkdir(parents=True)
    study.check_root(cut, "tiny")
    shutil.copy(tiny_run / "config.toml", cut / "tiny-s1")
    study.check_root(cut, "tiny")
    (cut / "notes.txt").write_text("mine too")  # beside a study's seed folders: still the study's
    study.check_root(cut, "tiny")
    with pytest.raises(runs.RunError, match="not a quick study's"):
        study.check_root(cut, "quick")


@pytest.mark.parametrize("text", ["", "seed = 2\n\n[physics]\ntimestep = 0.001041\n"])
def test_an_incomplete_run_config_is_never_read_as_the_defaults(copy, text):
    compose = copy / "compose"
    (compose / "result.json").unlink()  # an unfinished stage, which resume would train on
    before = (compose / "metrics.csv").read_bytes()
    (copy / "config.toml").write_text(text)
    for command in (["resume", copy], ["evaluate", copy]):
        assert_clean_error(cli(*command), "config.toml", "incomplete", "[ga]")
    assert (compose / "metrics.csv").read_bytes() == before


def test_a_run_config_that_is_binary_or_a_folder_is_one_line(copy, tmp_path):
    (copy / "config.toml").write_bytes(b"\xff\xfe\x00junk")
    assert_clean_error(cli("evaluate", copy), "config.toml", "not a UTF-8")
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe")
    with pytest.raises(ConfigError, match="not a UTF-8 text file"):
        config.load("tiny", str(tmp_path / "bin.toml"))
    with pytest.raises(ConfigError, match="is a folder"):
        config.load("tiny", str(tmp_path))


@pytest.mark.parametrize(
    "text,words",
    [
        ("{bad", ["run.json", "not valid JSON"]),
        ("[1, 2]", ["run.json", "not a JSON object"]),
        ('{"stages": ["bogus"]}', ["run.json", "'stages'", "bogus"]),
        ('{"stages": 5}', ["run.json", "'stages'"]),
    ],
)
def test_a_damaged_run_json_is_one_line(copy, text, words):
    (copy / "run.json").write_text(text)
    assert_clean_error(cli("resume", copy, "--quiet"), *words)


def test_a_damaged_result_or_metrics_file_is_one_line_and_writes_nothing(copy):
    (copy / "takeoff" / "result.json").write_text("{oops")
    assert_clean_error(cli("resume", copy, "--quiet"), "takeoff", "result.json", "not valid JSON")
    shutil.rmtree(copy / "render", ignore_errors=True)
    assert_clean_error(cli("report", copy), "result.json", "not valid JSON")
    assert not (copy / "render").exists() and not (copy / "report.html").exists()  # read before any write
    (copy / "takeoff" / "result.json").write_text("{}")
    with pytest.raises(runs.RunError, match="not a stage's result"):
        runs.read_result(copy, "takeoff")
    metrics = copy / "landing" / "metrics.csv"
    lines = metrics.read_text().splitlines()
    metrics.write_text("\n".join([lines[0], lines[1], "foo,1,2,3,4,5,6", *lines[2:]]) + "\n")
    with pytest.raises(runs.RunError, match="metrics.csv line 3: not a row of numbers"):
        runs.read_metrics(metrics)
    metrics.write_text("\n".join([lines[0], lines[1], "1,0.5"]) + "\n")  # cut off mid-row
    with pytest.raises(runs.RunError, match="line 3"):
        runs.read_metrics(metrics)


def test_a_run_without_the_stages_a_later_one_needs_is_one_line(copy):
    shutil.rmtree(copy / "takeoff")
    assert_clean_error(cli("evaluate", copy, "--stage", "compose"), "needs the takeoff genome")


@pytest.mark.parametrize(
    "key,value",
    [
        ("ga.population", "100000000000"),
        ("controller.hidden", "100000000"),
        ("physics.timestep", "1e-300"),
        ("compose.steps", "99999999999"),
    ],
)
def test_sizes_past_any_machine_are_refused_before_anything_is_allocated(key, value):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        config.load("tiny", None, [f"{key}={value}"])


def test_commands_refuse_sizes_and_pairs_that_cannot_work(tiny_run):
    assert_clean_error(cli("evaluate", tiny_run, "--steps", "99999999999"), "--steps")
    assert_clean_error(cli("evaluate", "--pretrained", "takeoff", "--stage", "compose"), "different stages")
    assert_clean_error(cli("fidelity", tiny_run, "--factors", "1", "10000000000"), "--factors")
    assert_clean_error(cli("fidelity", tiny_run, "--stage", "goal"), "no goal stage in")
    assert_clean_error(cli("bench", "--num-envs", "5"), "--gym")
    assert_clean_error(cli("study", "--preset", "tiny", "--seeds", "0-100000000"), "more than 1000 seeds")


def test_seeds_are_parsed_in_time_however_many():
    t = time.perf_counter()
    assert study.parse_seeds("1-1000") == list(range(1, 1001))
    assert study.parse_seeds("3,1-3,2") == [3, 1, 2]
    with pytest.raises(ValueError, match="more than"):
        study.parse_seeds("1-600,601-1200")
    assert time.perf_counter() - t < 5.0  # not quadratic: the old parser took minutes on large ranges


def test_an_unreachable_ray_address_fails_fast_before_anything_is_written(tmp_path):
    with socket.socket() as s:  # a loopback port that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t = time.perf_counter()
    with pytest.raises(BackendError, match=f"cannot reach Ray at 127.0.0.1:{port}"):
        backends.check_reachable(EvalConfig(backend="ray", ray_address=f"127.0.0.1:{port}"))
    assert time.perf_counter() - t < backends.RAY_CONNECT_TIMEOUT_S + 1
    with pytest.raises(BackendError, match="host:port"):
        backends.check_reachable(EvalConfig(backend="ray", ray_address="garbage"))
    with socket.socket() as s:  # one that listens passes
        s.bind(("127.0.0.1", 0))
        s.listen()
        backends.check_reachable(EvalConfig(backend="ray", ray_address=f"127.0.0.1:{s.getsockname()[1]}"))
    backends.check_reachable(EvalConfig(backend="batch", ray_address="garbage"))  # not Ray's: not checked
    out = tmp_path / "never"
    address = f'eval.ray_address="127.0.0.1:{port}"'
    res = cli("train", "takeoff", "--preset", "tiny", "--backend", "ray", "--set", address, "--out", out)
    assert_clean_error(res, "cannot reach Ray")
    assert not out.exists()


def test_a_file_where_a_run_folder_goes_is_named_as_a_file(tmp_path):
    (tmp_path / "genome.npy").write_bytes(b"not a run")
    res = cli("train", "takeoff", "--preset", "tiny", "--init-from", tmp_path / "genome.npy", "--out", tmp_path / "r")
    assert_clean_error(res, "genome.npy", "a file, not a run folder")
    assert_clean_error(cli("evaluate", tmp_path / "genome.npy"), "a file, not a run folder")
    assert not (tmp_path / "r").exists()


def test_fidelity_checks_a_stage_that_only_some_sources_have(copy, tiny_run):
    shutil.rmtree(copy / "landing")  # a take-off-only run beside the whole pipeline
    shutil.rmtree(copy / "compose")
    res = cli("fidelity", copy, tiny_run, "--stage", "landing", "--factors", "1", "2", "--json")
    assert res.returncode in (0, 1), res.stderr  # 1: a gait the gate fails; the tiny run is no gait
    assert [r["name"] for r in json.loads(res.stdout)] == [str(tiny_run)]


def test_a_model_file_not_named_xml_is_one_line_and_leaves_no_mujoco_log(tmp_path):
    notes = tmp_path / "notes"  # no extension: the case MuJoCo warns about
    notes.write_text("not a model\n")
    out = tmp_path / "never"
    res = cli(
        "train", "takeoff", "--preset", "tiny", "--set", f'physics.model_file="{notes}"', "--out", out, cwd=tmp_path
    )
    assert_clean_error(res, "physics.model_file", str(notes), "not an MJCF file")
    assert "WARNING" not in res.stderr
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists() and not out.exists()


def test_a_femur_start_past_the_models_phi1_limit_is_one_line_and_writes_no_run(tmp_path):
    """randomize.start_femur_deg is bounded by the config at 20 degrees, the shipped
    model's phi1 limit; a model of a narrower phi1 is checked before a run is written."""
    from locustjump import creature

    xml = Path(creature.model_path()).read_text()
    narrow = xml.replace('range="-20 80"', 'range="-10 80"')
    assert narrow.count('range="-10 80"') == 2  # phi1, both sides
    model = tmp_path / "narrow.xml"
    model.write_text(narrow)
    out = tmp_path / "never"
    femur = ["--set", "randomize.draws=1", "--set", "randomize.start_femur_deg=15"]
    res = cli("train", "takeoff", "--preset", "tiny", "--set", f'physics.model_file="{model}"', *femur, "--out", out)
    assert_clean_error(res, "randomize.start_femur_deg = 15", "phi1's lower limit in the model (10 degrees)")
    assert not out.exists()
