"""scripts/turn_reach_bound.py: the kinematic bound of a steering take-off's reach."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

_spec = importlib.util.spec_from_file_location(
    "turn_reach_bound", Path(__file__).parents[1] / "scripts" / "turn_reach_bound.py"
)
bound = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bound)

REACH = 0.15
GAIN = np.deg2rad(30.0)


def hops(turn_deg, direction_deg=25.0, step=0.25, straight=0.15):
    return bound.Hops(
        commands=np.array([-1.0, 0.0, 1.0]),
        direction=np.deg2rad([-direction_deg, 0.0, direction_deg]),
        distance=np.array([step, straight, step]),
        turn=np.deg2rad([-turn_deg, 0.0, turn_deg]),
    )


def test_segment_distance():
    a, b = np.zeros(2), np.array([1.0, 0.0])
    assert bound.segment_distance(a, b, np.array([0.5, 0.3])) == pytest.approx(0.3)
    assert bound.segment_distance(a, b, np.array([2.0, 0.0])) == pytest.approx(1.0)  # past the end
    assert bound.segment_distance(a, b, np.array([-0.3, 0.4])) == pytest.approx(0.5)  # behind the start
    assert bound.segment_distance(a, a, np.array([0.3, 0.4])) == pytest.approx(0.5)


def test_hops_interpolate_between_the_trained_commands():
    direction, distance, turn = hops(20.0).at(0.5)
    assert np.rad2deg(direction) == pytest.approx(12.5)
    assert distance == pytest.approx(0.2)
    assert np.rad2deg(turn) == pytest.approx(10.0)


def test_a_target_dead_ahead_is_reached_by_straight_hops_on_the_hop_that_passes_it():
    # 1 m ahead, 0.15 m a hop, reach 0.15 m: the hop that ends at 0.9 m passes within it
    assert bound.hop_to(np.array([1.0, 0.0]), hops(0.0), 18, GAIN, REACH) == 6
    assert bound.hop_to(np.array([1.0, 0.0]), hops(0.0), 5, GAIN, REACH) is None
    assert bound.hop_to(np.array([0.1, 0.0]), hops(0.0), 18, GAIN, REACH) == 0


def test_a_target_behind_needs_the_body_to_turn():
    behind = np.array([-0.8, 0.3])
    assert bound.hop_to(behind, hops(0.0), 40, GAIN, REACH) is None  # veering jumps alone circle nowhere
    assert bound.hop_to(behind, hops(45.0), 40, GAIN, REACH) is not None


def test_the_share_reached_grows_with_the_turn():
    rng = np.random.default_rng(0)
    d, b = rng.uniform(0.5, 2.0, 60), np.deg2rad(rng.uniform(-120, 120, 60))
    targets = np.stack([d * np.cos(b), d * np.sin(b)], axis=1)
    shares = [bound.reached_share(targets, hops(t), 18, GAIN, REACH) for t in (0.0, 10.0, 45.0)]
    assert shares[0] < shares[1] < shares[2]
    assert shares[2] > 0.9


def test_planning_takes_the_faster_veering_hops_to_a_target_ahead():
    # the rule hops straight (0.15 m a hop: 6 hops); zigzagging +-1 hops make 0.23 m ahead each
    ahead = np.array([1.0, 0.0])
    assert bound.hop_to(ahead, hops(0.0), 18, GAIN, REACH) == 6
    assert bound.planned_hop_to(ahead, hops(0.0), 18, REACH) == 4


def test_planning_reaches_a_target_inside_the_rules_turning_circle_by_turning_away_first():
    inside = np.array([0.0, 0.5])  # 0.5 m to the left; +1 hops circle 0.48 m about (0, 0.48)
    assert bound.hop_to(inside, hops(30.0), 18, GAIN, REACH) is None
    assert bound.planned_hop_to(inside, hops(30.0), 18, REACH) == 10
    assert bound.planned_hop_to(inside, hops(30.0), 9, REACH) is None
    behind = np.array([-0.8, 0.3])
    assert bound.planned_hop_to(behind, hops(0.0), 40, REACH) is None  # no turn: nothing planning can do


def test_planning_reaches_at_least_what_the_rule_does():
    rng = np.random.default_rng(1)
    d, b = rng.uniform(0.3, 1.0, 16), np.deg2rad(rng.uniform(-120, 120, 16))
    targets = np.stack([d * np.cos(b), d * np.sin(b)], axis=1)
    rule = [bound.hop_to(t, hops(30.0), 10, GAIN, REACH) is not None for t in targets]
    planned = [bound.planned_hop_to(t, hops(30.0), 10, REACH) is not None for t in targets]
    assert all(p for p, r in zip(planned, rule, strict=True) if r)
    assert sum(planned) > sum(rule)


def test_bad_input_is_one_line(tmp_path):
    import subprocess
    import sys

    script = Path(__file__).parents[1] / "scripts" / "turn_reach_bound.py"
    for args, msg in [
        ([str(tmp_path / "nowhere")], "run folder not found"),
        ([str(tmp_path), "--dt-divisors", "0"], "--dt-divisors must be >= 1"),
        ([str(tmp_path), "--what-if", "ten"], "numbers separated by commas"),
    ]:
        out = subprocess.run([sys.executable, str(script), *args], capture_output=True, text=True)
        assert out.returncode == 1
        assert msg in out.stderr and "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1
