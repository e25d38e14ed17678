"""The fidelity gate: its bars on hand-made replays, and its replays against evaluate's."""

import numpy as np
import pytest

from locustjump import config, evaluate, fidelity
from locustjump.metrics import smoothness


def row(speed=1.0, first=1.0, n=10, mean=0.5, overturned=False, apex=0.3, min_up=0.9, fade=None, turn=0.0):
    return {
        "turn_deg": turn,
        "takeoff_speed_mps": speed,
        "first_jump_bl": first,
        "apex_bl": apex,
        "n_jumps": n,
        "mean_jump_bl": mean,
        "min_up": min_up,
        "overturned": overturned,
        "last3_over_first3": fade,
    }


def test_a_converged_takeoff_passes_and_an_integrator_artefact_fails():
    steady = {1: row(1.02, 0.98), 2: row(1.0, 1.0), 4: row(1.0, 1.0)}
    assert fidelity.failures("takeoff", steady) == []
    # the take-off shipped before issue 13, old metric: 1.07 BL at 1.22 m/s at dt, 0.75 BL at 0.97 m/s at dt/4
    artefact = {1: row(1.22, 1.07), 2: row(0.93, 0.63), 4: row(0.97, 0.75)}
    lines = fidelity.failures("takeoff", artefact)
    assert any(line.startswith("takeoff_speed_mps at dt/1") for line in lines)
    assert any(line.startswith("first_jump_bl at dt/1") for line in lines)
    assert not any(line.startswith("first_jump_bl at dt/2") for line in lines)  # dt/2 is shown, not judged


def test_the_bars_sit_at_the_documented_tolerances():
    just_in = {1: row(1.0 + fidelity.TAKEOFF_TOL - 1e-9), 4: row(1.0)}
    just_out = {1: row(1.0 + fidelity.TAKEOFF_TOL + 1e-6), 4: row(1.0)}
    assert fidelity.failures("takeoff", just_in) == []
    assert len(fidelity.failures("takeoff", just_out)) == 1
    assert fidelity.failures("compose", {1: row(n=23), 4: row(n=20)}) == []  # 15%
    assert len(fidelity.failures("compose", {1: row(n=24), 4: row(n=20)})) == 1  # 20%


def test_a_steering_takeoffs_turn_must_hold_at_the_finer_steps():
    # issue 16's take-off held to its trial's end: +14.8 degrees at dt, +11.9 at dt/4
    drifting = {1: row(turn=14.8), 2: row(turn=12.7), 4: row(turn=11.9)}
    assert fidelity.failures("takeoff", drifting) == ["turn_deg at dt/1: 14.8 vs 11.9 at dt/4 (24% > 10%)"]
    assert fidelity.failures("takeoff", {1: row(turn=-13.0), 4: row(turn=-12.0)}) == []  # 8%
    # a straight jump's few degrees: within the floor, though far off in proportion
    assert fidelity.failures("takeoff", {1: row(turn=-4.7), 4: row(turn=-3.7)}) == []
    assert len(fidelity.failures("takeoff", {1: row(turn=1.5), 4: row(turn=-1.0)})) == 1  # 2.5 degrees
    # the landing's trial turns after the take-off, under its own ANN: not judged
    assert fidelity.failures("landing", drifting) == []


def test_the_engine_axis_holds_warp_to_c_mujoco_under_the_same_bars():
    assert fidelity.engine_failures("compose", {"mujoco": row(n=20), "warp": row(n=23)}) == []  # 15%
    assert fidelity.engine_failures("compose", {"mujoco": row(n=20), "warp": row(n=24, overturned=True)}) == [
        "n_jumps at warp: 24 vs 20 at mujoco (20% > 15%)",
        "overturned differs: mujoco no, warp yes",
    ]
    lines = fidelity.engine_failures("takeoff", {"mujoco": row(1.0, 1.0), "warp": row(1.2, 1.0)})
    assert lines == ["takeoff_speed_mps at warp: 1.2 vs 1 at mujoco (20% > 10%)"]


def test_compose_needs_the_same_overturned_verdict_at_every_timestep():
    rows = {1: row(), 2: row(overturned=True), 4: row()}
    assert fidelity.failures("compose", rows) == ["overturned differs: dt/1 no, dt/2 yes, dt/4 no"]
    assert fidelity.failures("takeoff", rows) == ["overturned differs: dt/1 no, dt/2 yes, dt/4 no"]


def test_a_takeoff_upright_only_at_the_training_step_fails():
    """CMA-ES's seed-1 take-off in the RK4 physics: the same jump at every timestep,
    but it stays upright (min S_y 0.68) only at dt and lands on its back at dt/4."""
    rows = {1: row(1.247, 0.921, min_up=0.68), 2: row(1.239, 0.923, min_up=0.70), 4: row(1.253, 0.943, min_up=-0.91)}
    rows[4]["overturned"] = True
    assert fidelity.failures("takeoff", rows) == [
        "upright (min S_y >= 0.5) differs: dt/1 yes, dt/2 yes, dt/4 no",
        "overturned differs: dt/1 no, dt/2 no, dt/4 yes",
    ]
    # what the robust fitness pays for is the same: a moving minimum alone is no failure
    assert fidelity.failures("takeoff", {1: row(min_up=0.84), 2: row(min_up=0.84), 4: row(min_up=0.67)}) == []
    assert fidelity.failures("takeoff", {1: row(min_up=0.51), 4: row(min_up=0.48)}) == [
        "upright (min S_y >= 0.5) differs: dt/1 yes, dt/4 no"
    ]


def test_no_jump_at_all_is_a_consistent_zero_and_a_lost_jump_is_not():
    assert fidelity.failures("takeoff", {1: row(0.0, 0.0), 4: row(0.0, 0.0)}) == []
    assert len(fidelity.failures("takeoff", {1: row(1.0, 1.0), 4: row(0.0, 0.0)})) == 2


def test_summary_of_a_replay():
    m = {
        "jumps": [
            {"takeoff_speed_mps": 1.5, "distance_bl": 1.2, "apex_bl": 0.4},
            {"takeoff_speed_mps": 0.5, "distance_bl": 0.4, "apex_bl": 0.6},
        ],
        "n_jumps": 2,
        "min_up": 0.7,
        "overturned": False,
        "heading_change_deg": -5.0,
        **smoothness([0.1, 0.6], [1.2, 0.4]),
    }
    s = fidelity.summary(m)
    expected = row(1.5, 1.2, 2, pytest.approx(0.8), False, 0.6, 0.7, turn=-5.0)
    assert s == {**expected, "interval_cv": None, "bounces": 0}
    assert fidelity.summary({**m, "last3_over_first3": 0.9})["last3_over_first3"] == 0.9
    none = {"jumps": [], "n_jumps": 0, "min_up": 1.0, "overturned": False, "heading_change_deg": 0.0}
    none |= smoothness([], [])
    assert fidelity.summary(none)["first_jump_bl"] == 0.0


def test_replays_at_factor_one_are_evaluates_own_and_finer_ones_use_finer_physics():
    cfg, genomes, _ = evaluate.load_pretrained()
    rows = fidelity.replays(cfg, "takeoff", genomes, (1, 2))
    own = fidelity.summary(evaluate.replay(cfg, "takeoff", genomes)[0])
    assert rows[1] == own
    assert fidelity.at_factor(cfg, 2).physics.timestep == cfg.physics.timestep / 2
    assert rows[2] != rows[1]  # a chaotic gait: any change of the integration shows


def test_controllers_files_round_trip_and_bad_ones_are_refused(tmp_path):
    cfg = config.load("tiny")
    g = np.linspace(-1, 1, 261)
    evaluate.save_controllers(tmp_path / "c.npz", cfg, {"takeoff": g}, {"why": "test"})
    back, genomes, prov = evaluate.load_controllers(tmp_path / "c.npz")
    assert back == cfg and list(genomes) == ["takeoff"] and np.array_equal(genomes["takeoff"], g)
    assert prov == {"why": "test"}
    with pytest.raises(evaluate.runs.RunError, match="not found"):
        evaluate.load_controllers(tmp_path / "none.npz")
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    with pytest.raises(evaluate.runs.RunError, match=r"not a controllers file \(it is not a \.npz file\)"):
        evaluate.load_controllers(tmp_path / "bad.npz")  # numpy alone calls it pickled data
    (tmp_path / "bad.npy").write_text("0.5\n")
    with pytest.raises(evaluate.runs.RunError, match=r"not a readable \.npy genome \(it is not a \.npy file\)"):
        evaluate.runs.load_genome(tmp_path / "bad.npy")
    evaluate.save_controllers(tmp_path / "short.npz", cfg, {"takeoff": g[:100]}, {})
    with pytest.raises(evaluate.runs.RunError, match=r"\(261,\)"):
        evaluate.load_controllers(tmp_path / "short.npz")


def test_the_shipped_bar():
    good_takeoff = {1: row(first=1.05, min_up=0.6), 4: row(first=1.0, min_up=0.55)}
    assert fidelity.shipped_shortfalls("takeoff", good_takeoff) == []
    short = {1: row(first=1.05), 4: row(first=0.95, min_up=0.45)}
    assert fidelity.shipped_shortfalls("takeoff", short) == [
        "dt/4: first jump 0.950 BL < 1.0",
        "dt/4: min S_y 0.450 < 0.5",
    ]
    good = {1: row(n=15, fade=0.5), 2: row(n=16, fade=0.7), 4: row(n=17, fade=0.9)}
    assert fidelity.shipped_shortfalls("compose", good) == []
    bad = {1: row(n=14, fade=0.8), 2: row(n=20, overturned=True, fade=0.8), 4: row(n=20)}
    assert fidelity.shipped_shortfalls("compose", bad) == [
        "dt/1: 14 jumps < 15",
        "dt/2: overturned",
        "dt/4: fewer than 6 jumps, so no last three / first three",
    ]
