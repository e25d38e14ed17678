"""scripts/cocked_femur_probe.py: a take-off replayed from the crouch with phi1 moved."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from locustjump import config, evaluate, fidelity

SCRIPT = Path(__file__).parents[1] / "scripts" / "cocked_femur_probe.py"
_spec = importlib.util.spec_from_file_location("cocked_femur_probe", SCRIPT)
probe = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(probe)


@pytest.fixture(scope="module")
def shipped():
    cfg, genomes, *_ = evaluate.load_named("takeoff")
    return cfg, genomes


def test_unmoved_it_is_the_take_off_that_evaluate_replays(shipped):
    cfg, genomes = shipped
    m, traj = evaluate.replay(cfg, "takeoff", genomes)
    r = probe.cocked_takeoff(cfg, genomes["takeoff"], 0.0)
    assert r["first_jump_bl"] == m["jumps"][0]["distance_bl"]
    assert r["takeoff_speed_mps"] == m["jumps"][0]["takeoff_speed_mps"]
    assert r["min_up"] == float(traj.up[0].min())


def test_moved_it_starts_at_that_angle_and_jumps_otherwise(shipped):
    cfg, genomes = shipped
    moved = probe.cocked_takeoff(fidelity.at_factor(cfg, 2), genomes["takeoff"], -10.0)
    unmoved = probe.cocked_takeoff(fidelity.at_factor(cfg, 2), genomes["takeoff"], 0.0)
    assert moved["start_phi1_deg"] == pytest.approx(-10.0, abs=1e-9)
    assert unmoved["start_phi1_deg"] == pytest.approx(0.0, abs=1e-9)
    assert moved["first_jump_bl"] != unmoved["first_jump_bl"]
    assert np.isfinite(moved["min_up"])


def test_an_angle_outside_the_joint_is_a_one_line_error():
    out = subprocess.run([sys.executable, str(SCRIPT), "takeoff", "--phi1", "-45"], capture_output=True, text=True)
    assert out.returncode != 0
    assert out.stderr.strip().splitlines() == ["cocked_femur_probe.py: --phi1 must lie in the joint's range [-20, 80]"]


@pytest.mark.xfail(
    strict=True,
    reason="known: the contacts keep MuJoCo's default 0.02 s time constant, and the shipped "
    "take-off's touchdown sinks the abdomen 6.5 mm into the floor (docs/model.md, 'How deep the contacts go')",
)
def test_no_contact_of_the_shipped_take_off_sinks_deeper_than_a_foots_radius(shipped):
    cfg, genomes = shipped
    foot_radius_mm = 1000.0 * probe.creature_mod.build(cfg.physics).model.geom("hind_foot_left").size[0]
    assert probe.cocked_takeoff(cfg, genomes["takeoff"], 0.0)["deepest_mm"] < foot_radius_mm


def test_on_a_stiffer_floor_the_cocked_femur_no_longer_doubles_the_jump(shipped):
    # the doubling of docs/model.md lives in the soft contact: the feet strike and sink
    # 6-7 mm; with a 0.01 s time constant the same start jumps no further than the crouch
    cfg, genomes = shipped
    stiff = config.with_overrides(cfg, ["physics.contact_timeconst=0.01"])
    snap = dict(targets_from_crouch=True)  # the servo snaps phi1 back: the doubling's start
    soft_crouch, soft_cocked = (probe.cocked_takeoff(cfg, genomes["takeoff"], a, **snap) for a in (0.0, -20.0))
    stiff_crouch, stiff_cocked = (probe.cocked_takeoff(stiff, genomes["takeoff"], a, **snap) for a in (0.0, -20.0))
    assert soft_cocked["first_jump_bl"] > 1.5 * soft_crouch["first_jump_bl"]
    assert stiff_cocked["first_jump_bl"] < 1.2 * stiff_crouch["first_jump_bl"]
    assert stiff_cocked["deepest_mm"] < soft_cocked["deepest_mm"]


def test_a_bad_override_is_a_one_line_error():
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "takeoff", "--set", "physics.contact_timeconst=0.001"],
        capture_output=True,
        text=True,
    )
    assert out.returncode != 0
    assert out.stderr.strip().splitlines() == [
        "cocked_femur_probe.py: physics.contact_timeconst must be 0 (the model file's) or at least twice "
        "physics.timestep (0.00208333 s), got 0.001"
    ]


def test_the_doubling_is_the_servo_snapping_the_femur_back(shipped):
    # targets at the crouch's 0: the servo pulls phi1 from -20 degrees to 0 at once, past
    # the ANN's rate limit; targets at the posture, as after a landing, jump far less
    cfg, genomes = shipped
    snapped = probe.cocked_takeoff(cfg, genomes["takeoff"], -20.0, targets_from_crouch=True)
    carried = probe.cocked_takeoff(cfg, genomes["takeoff"], -20.0)
    crouch = probe.cocked_takeoff(cfg, genomes["takeoff"], 0.0)
    assert snapped["first_jump_bl"] > 1.5 * crouch["first_jump_bl"]
    assert carried["first_jump_bl"] < crouch["first_jump_bl"] < snapped["first_jump_bl"]
