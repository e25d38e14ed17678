"""scripts/ship_longest_takeoff.py: the longest converged take-off, chosen and shipped."""

import importlib.util
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import cli

from locustjump import evaluate, runs

SCRIPT = Path(__file__).parents[1] / "scripts" / "ship_longest_takeoff.py"
_spec = importlib.util.spec_from_file_location("ship_longest_takeoff", SCRIPT)
ship = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(ship)


def rows(jumps, speeds=(1.1, 1.1, 1.1), min_up=(0.9, 0.9, 0.9)):
    """Replays at dt, dt/2, dt/4 with these first jumps, launch speeds and lowest S_y."""
    return {
        f: {
            "takeoff_speed_mps": v,
            "first_jump_bl": j,
            "apex_bl": 0.5,
            "n_jumps": 1,
            "mean_jump_bl": j,
            "turn_deg": 0.0,
            "min_up": u,
            "overturned": u < 0.0,
            "last3_over_first3": None,
            "interval_cv": None,
            "bounces": 0,
        }
        for f, j, v, u in zip((1, 2, 4), jumps, speeds, min_up, strict=True)
    }


def test_only_a_converged_upright_take_off_is_a_candidate():
    assert ship.shortfall(rows((0.95, 0.96, 0.94))) is None
    assert "first_jump_bl at dt/1" in ship.shortfall(rows((1.30, 1.0, 1.0)))  # 30% off dt/4: the gate
    assert "takeoff_speed_mps at dt/1" in ship.shortfall(rows((1.0, 1.0, 1.0), speeds=(1.4, 1.1, 1.1)))
    assert "upright" in ship.shortfall(rows((1.0, 1.0, 1.0), min_up=(0.9, 0.45, 0.9)))  # the gate's verdicts differ
    # below the bar at every timestep: the gate's verdicts agree, the shipped bar does not
    assert ship.shortfall(rows((1.0, 1.0, 1.0), min_up=(0.45, 0.45, 0.45))).startswith("dt/1: min S_y 0.45")


def test_the_longest_is_the_longest_shortest_jump_and_the_first_named_wins_a_tie():
    candidates = [
        ("unconverged", rows((1.40, 1.2, 1.0))),
        ("tips over at dt/2", rows((1.2, 1.2, 1.2), min_up=(0.9, 0.3, 0.9))),
        ("steady", rows((0.95, 0.96, 0.94))),
        ("long at dt only", rows((0.99, 1.0, 0.93))),
        ("steady again", rows((0.95, 0.96, 0.94))),
    ]
    name, got = ship.longest(candidates)
    assert name == "steady" and ship.reach(got) == 0.94


def test_no_candidate_is_a_one_line_error():
    with pytest.raises(runs.RunError, match="no take-off given passes the gate"):
        ship.longest([("unconverged", rows((1.40, 1.2, 1.0)))])


@pytest.fixture(scope="module")
def tiny_takeoffs(tmp_path_factory):
    """Two real take-off runs of the tiny preset (default physics), two seeds."""
    out = tmp_path_factory.mktemp("takeoffs")
    for seed in (1, 2):
        res = cli("train", "takeoff", "--preset", "tiny", "--seed", seed, "--out", out / f"s{seed}", "--quiet")
        assert res.returncode == 0, res.stderr
    return out


def run_script(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *map(str, args)], capture_output=True, text=True)


def test_it_ships_the_longest_of_real_runs_and_it_replays_by_name(tiny_takeoffs, tmp_path, monkeypatch):
    out = tmp_path / "longest.npz"
    res = run_script(tiny_takeoffs / "s1", tiny_takeoffs / "s2", "--out", out)
    assert res.returncode == 0, res.stderr
    chosen = res.stdout.split("longest: ")[1].split(" ")[0]
    _, genomes, provenance = evaluate.load_controllers(out)
    assert list(genomes) == ["takeoff"] and provenance["chosen_from"] == 2
    assert provenance["run"] == Path(chosen).name
    _, run_genomes = evaluate.load_run(Path(chosen))
    assert (genomes["takeoff"] == run_genomes["takeoff"]).all()
    reach = min(provenance["first_jump_bl"].values())
    for other in {tiny_takeoffs / "s1", tiny_takeoffs / "s2"} - {Path(chosen)}:
        assert f"{other}: first jump" in res.stdout
    assert f"{reach:.3f} BL" in res.stdout
    real = evaluate.pretrained_path
    monkeypatch.setattr(evaluate, "pretrained_path", lambda file=None: out if file == ship.LONGEST_FILE else real(file))
    cfg, named, _, stage = evaluate.load_named("longest-takeoff")
    assert stage == "takeoff" and (named["takeoff"] == genomes["takeoff"]).all()


def test_a_dry_run_writes_nothing(tiny_takeoffs, tmp_path):
    out = tmp_path / "longest.npz"
    res = run_script(tiny_takeoffs / "s1", "--out", out, "--dry-run")
    assert res.returncode == 0 and "longest: " in res.stdout, res.stderr
    assert not out.exists()


def test_a_run_without_a_take_off_or_of_another_locust_is_refused_in_one_line(tiny_takeoffs, tmp_path):
    res = run_script(tmp_path / "nowhere", "--out", tmp_path / "x.npz")
    assert res.returncode == 1 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert res.stderr.startswith("ship_longest_takeoff:") and "Traceback" not in res.stderr
    steer = tmp_path / "steer"
    made = cli(
        "train", "takeoff", "--preset", "tiny", "--set", "controller.steering='split'", "--out", steer, "--quiet"
    )
    assert made.returncode == 0, made.stderr
    res = run_script(steer, "--out", tmp_path / "x.npz")
    assert res.returncode == 1 and "not the paper's symmetric locust" in res.stderr, res.stderr
    assert not (tmp_path / "x.npz").exists()


def test_under_a_folder_it_takes_every_eligible_run_and_passes_over_the_rest(tiny_takeoffs, tmp_path):
    """--under DIR: the paper locust's finished take-offs below DIR, nested or not; a
    steerable one, one in other physics and a folder that is no run are passed over."""
    root = tmp_path / "results"
    for name, extra in (
        ("steer", ("--set", "controller.steering='split'")),
        ("stiff", ("--set", "physics.contact_timeconst=0.004")),
    ):
        made = cli("train", "takeoff", "--preset", "tiny", *extra, "--out", root / name, "--quiet")
        assert made.returncode == 0, made.stderr
    (root / "junk" / "takeoff").mkdir(parents=True)
    (root / "junk" / "takeoff" / "result.json").write_text("not json")
    nested = root / "study" / "s1"
    shutil.copytree(tiny_takeoffs / "s1", nested)
    assert ship.found_under(root) == [nested]
    res = run_script("--under", root, tiny_takeoffs / "s2", "--dry-run")
    assert res.returncode == 0, res.stderr
    assert f"{nested}: first jump" in res.stdout and f"{tiny_takeoffs / 's2'}: first jump" in res.stdout
    assert "steer" not in res.stdout and "stiff" not in res.stdout
    res = run_script("--under", tmp_path / "nowhere")
    assert res.returncode == 1 and "not a folder" in res.stderr and "Traceback" not in res.stderr, res.stderr


PIPELINE_SCRIPT = SCRIPT.parent / "ship_pretrained.py"


def test_a_pipeline_ships_beside_its_own_take_off_and_stays_only_while_that_take_off_does(tmp_path):
    """ship_pretrained.py --longest puts a run's landing and compose beside the shipped
    longest take-off, only if the run's take-off is that genome; ship_longest_takeoff.py
    keeps them while it chooses the same take-off and drops them when it chooses another.
    Real tiny runs: seeds 1 and 4 pass the take-off gate, seed 4 goes further."""
    for seed in (1, 4):
        res = cli("train", "takeoff", "--preset", "tiny", "--seed", seed, "--out", tmp_path / f"s{seed}", "--quiet")
        assert res.returncode == 0, res.stderr
    s1, s4, out = tmp_path / "s1", tmp_path / "s4", tmp_path / "longest.npz"
    land, pipe = tmp_path / "land", tmp_path / "pipe"
    assert cli("train", "landing", "--preset", "tiny", "--takeoff", s1, "--out", land, "--quiet").returncode == 0
    made = cli("train", "compose", "--preset", "tiny", "--takeoff", s1, "--landing", land, "--out", pipe, "--quiet")
    assert made.returncode == 0, made.stderr
    assert run_script(s1, "--out", out).returncode == 0

    def ship_pipeline(*args):
        return subprocess.run(
            [sys.executable, str(PIPELINE_SCRIPT), "--longest", str(pipe), "--out", str(out), *args],
            capture_output=True,
            text=True,
        )

    res = ship_pipeline()
    assert res.returncode == 0, res.stderr
    _, genomes, provenance = evaluate.load_controllers(out)
    _, run_genomes = evaluate.load_run(pipe)
    assert list(genomes) == ["takeoff", "landing", "compose"] and provenance["run"] == "s1"
    assert provenance["pipeline"]["run"] == "pipe" and provenance["chosen_from"] == 1
    assert all((genomes[s] == run_genomes[s]).all() for s in genomes)
    shipped = out.read_bytes()
    res = run_script(s1, tmp_path / "s2-missing", "--out", out)  # a bad run: refused, the file untouched
    assert res.returncode == 1 and "Traceback" not in res.stderr and out.read_bytes() == shipped
    res = run_script(s1, "--out", out)  # the same take-off again: the pipeline stays
    assert res.returncode == 0 and "kept the landing and compose" in res.stdout, res.stderr
    assert list(evaluate.load_controllers(out)[1]) == ["takeoff", "landing", "compose"]
    res = run_script(s1, s4, "--out", out)  # a longer take-off: the pipeline built on s1 goes
    assert res.returncode == 0 and "dropped the landing and compose of pipe" in res.stdout, res.stderr
    _, genomes, provenance = evaluate.load_controllers(out)
    assert list(genomes) == ["takeoff"] and provenance["run"] == "s4" and "pipeline" not in provenance
    before = out.read_bytes()
    res = ship_pipeline()  # s1's pipeline beside s4's take-off: refused in one line, nothing written
    assert res.returncode == 1 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert "its take-off is not the shipped longest take-off (s4)" in res.stderr and out.read_bytes() == before
