"""Adversarial controllers kept as fixtures (tests/fixtures), replayed through the
fidelity gate on every run of the suite, so that no later change to the model or
the solver brings an integrator exploit back unnoticed.

  adversary-*.npz    the best genomes of CMA-ES and RCGA runs evolved in the
                     default physics (scripts/make_fixtures.py; provenance inside):
                     every one must pass the gate. adversary-m25-*: take-offs of the
                     robust fitness with its upright margin (takeoff.upright_margin
                     0.25); the CMA-ES one passes nearest the gate's bars (speed 9%
                     over dt/4's, min S_y 0.53 at dt/4).
  knife-edge-*.npz   take-offs evolved in the default physics that the gate fails
                     on uprightness (one world per genome, and two): kept so the
                     gate keeps catching them.
  turn-drift-*.npz   steering take-offs evolved in the default physics whose jump
                     holds at finer timesteps and whose turn does not: the gate
                     fails them on the turn alone, and with torsional friction at
                     the feet (physics.foot_condim = 4) the same genome's turn
                     converges (docs/model.md, "Torsional friction at the feet").
  stiff-floor-*.npz  take-offs evolved with every contact's time constant at 0.004 s
                     (scripts/stiff_floor_study.sh; CMA-ES and RCGA): they pass the
                     gate in their own physics and sink less than a foot's radius.
  grazing-stiff-floor-*.npz  the one of them that the gate fails: its launch holds,
                     but a foot grazes the floor in flight at dt/2 and dt/4 and ends
                     the flight early; kept so the gate keeps catching it.
  old-exploit-*.npz  CMA-ES take-offs evolved in the old physics (implicitfast at
                     1/480 s) that jump far only through integration error: the gate
                     must catch them there, and today's physics must not reward them.
"""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from locustjump import config, evaluate, fidelity

FIXTURES = Path(__file__).parent / "fixtures"
GATED = ("takeoff", "compose")  # landing's first jump is the frozen take-off's


def _files(prefix: str) -> list[Path]:
    return sorted(FIXTURES.glob(f"{prefix}*.npz"))


def test_there_are_fixtures_from_both_optimisers():
    names = [p.name for p in _files("adversary-")]
    assert any("cmaes" in n for n in names) and any("rcga" in n for n in names), names
    assert len(_files("old-exploit-")) >= 1
    assert len(_files("stiff-floor-")) >= 2 and len(_files("grazing-stiff-floor-")) >= 1


@pytest.mark.parametrize("path", _files("adversary-"), ids=lambda p: p.stem)
def test_adversaries_of_the_default_physics_pass_the_gate(path):
    cfg, genomes, provenance = evaluate.load_controllers(path)
    assert cfg.physics == config.PhysicsConfig(), "evolved in another physics: regenerate the fixture"
    stages = [s for s in GATED if s in genomes]
    assert stages, provenance
    for stage in stages:
        rows = fidelity.replays(cfg, stage, genomes)
        assert fidelity.failures(stage, rows) == [], (stage, rows)
        assert rows[1]["n_jumps"] >= 1  # a real gait, not a trivially consistent zero


@pytest.mark.parametrize("path", _files("turn-drift-"), ids=lambda p: p.stem)
def test_a_steering_turn_that_drifts_with_the_timestep_converges_with_torsional_friction(path):
    cfg, genomes, provenance = evaluate.load_controllers(path)
    assert cfg.physics == config.PhysicsConfig() and cfg.controller.steering == "split", provenance
    command = max(cfg.stage_commands("takeoff"))
    plain = fidelity.replays(cfg, "takeoff", genomes, command=command)
    failures = fidelity.failures("takeoff", plain)
    assert failures and all(f.startswith("turn_deg") for f in failures), failures
    assert plain[1]["turn_deg"] > 10.0  # a real turn, not a drifting zero
    physics = dataclasses.replace(cfg.physics, foot_condim=4)
    torsional = fidelity.replays(dataclasses.replace(cfg, physics=physics), "takeoff", genomes, command=command)
    assert fidelity.failures("takeoff", torsional) == [], torsional
    assert torsional[1]["turn_deg"] > 10.0 and torsional[1]["first_jump_bl"] > 1.0


@pytest.mark.parametrize("path", _files("old-exploit-"), ids=lambda p: p.stem)
def test_old_exploits_are_caught_and_not_rewarded_today(path):
    cfg, genomes, _ = evaluate.load_controllers(path)
    assert cfg.physics.integrator == "implicitfast" and cfg.physics.timestep == 1.0 / 480.0
    own = fidelity.replays(cfg, "takeoff", genomes)
    assert own[1]["first_jump_bl"] > 1.4 * own[4]["first_jump_bl"]  # the exploit: far only at dt
    assert fidelity.failures("takeoff", own)
    today = fidelity.replays(dataclasses.replace(cfg, physics=config.PhysicsConfig()), "takeoff", genomes)
    # at today's training step it jumps no further than converged physics says
    assert today[1]["first_jump_bl"] <= (1 + fidelity.TAKEOFF_TOL) * today[4]["first_jump_bl"], today


def test_the_fidelity_command_fails_an_exploit_and_names_why():
    from test_cli import assert_clean_error, cli

    exploit = _files("old-exploit-")[0]
    res = cli("fidelity", "--controllers", exploit, "--json")
    assert res.returncode == 1, res.stderr
    (out,) = json.loads(res.stdout)
    assert out["stage"] == "takeoff" and sorted(out["rows"]) == ["1", "2", "4"]
    assert any(line.startswith("first_jump_bl at dt/1") for line in out["failures"])
    text = cli("fidelity", "--controllers", exploit)
    assert text.returncode == 1 and "| FAIL |" in text.stdout and "first_jump_bl at dt/1" in text.stdout
    assert_clean_error(cli("fidelity", "--controllers", exploit, "--factors", "2", "4"), "--factors")
    assert_clean_error(cli("fidelity"), "needs a RUN")


@pytest.mark.parametrize("path", _files("knife-edge-"), ids=lambda p: p.stem)
def test_knife_edge_takeoffs_fail_the_gate_on_uprightness(path):
    """Take-offs evolved in the default physics whose jump holds at every timestep but
    whose uprightness does not: upright (S_y >= 0.5 all trial) at the training step,
    on their back at dt/4. CMA-ES found one with one world per genome (seed 1) and
    one with two (seed 2, min S_y 0.50 at dt: right on the fitness's bar)."""
    cfg, genomes, _ = evaluate.load_controllers(path)
    assert cfg.physics == config.PhysicsConfig()
    rows = fidelity.replays(cfg, "takeoff", genomes)
    lines = fidelity.failures("takeoff", rows)
    assert any(line.startswith("upright") for line in lines) and any(line.startswith("overturned") for line in lines)
    assert rows[1]["min_up"] >= 0.5 and rows[4]["overturned"]
    # and at the training step itself, a start a fraction of a milliradian away tips it over
    from locustjump import creature, experiments
    from locustjump.backends.batch import BatchBackend

    offsets = np.array([0.0, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 2e-2])
    exp = experiments.make(cfg, "takeoff")
    policy = exp.policy(np.repeat(genomes["takeoff"][None], len(offsets), axis=0))
    traj = BatchBackend(creature.build(cfg.physics), nthread=1).rollout(policy, len(offsets), exp.steps, offsets)
    assert (traj.up.min(axis=1) < 0).any(), traj.up.min(axis=1)


@pytest.mark.parametrize("path", _files("knife-edge-one-world-"), ids=lambda p: p.stem)
def test_two_worlds_give_a_one_world_knife_edge_nothing(path):
    """Moving the hind joints' start by 1e-3 rad tips the one-world knife edge over as
    dt/4 does, so the robust preset's worst of two worlds scores it 0."""
    from locustjump import creature, experiments
    from locustjump.backends.batch import BatchBackend

    cfg, genomes, _ = evaluate.load_controllers(path)
    assert cfg.worlds.count == 1
    backend = BatchBackend(creature.build(cfg.physics), nthread=1)
    g = genomes["takeoff"][None]
    one = backend.evaluate(experiments.make(cfg, "takeoff"), g)[0]
    two = backend.evaluate(
        experiments.make(dataclasses.replace(cfg, worlds=config.load("robust").worlds), "takeoff"), g
    )[0]
    assert one[0] > 0.005 and two[0] == 0.0


def test_the_fidelity_command_replays_in_a_changed_config():
    from test_cli import assert_clean_error, cli

    cfg, genomes, *_ = evaluate.load_named("takeoff")
    args = ("fidelity", "--pretrained", "--stage", "takeoff", "--factors", "1", "2", "--json")
    stiff = cli(*args, "--set", "physics.contact_timeconst=0.01")
    assert stiff.returncode in (0, 1), stiff.stderr
    (row,) = [r for r in json.loads(stiff.stdout) if r["name"] == "pretrained"]
    # the rows are the replays of the changed config, not of the shipped one
    want = fidelity.replays(config.with_overrides(cfg, ["physics.contact_timeconst=0.01"]), "takeoff", genomes, (1, 2))
    shipped = fidelity.replays(cfg, "takeoff", genomes, (1, 2))
    assert row["rows"]["1"]["first_jump_bl"] == want[1]["first_jump_bl"] != shipped[1]["first_jump_bl"]
    assert_clean_error(cli(*args, "--set", "physics.contact_timeconst=0.001"), "physics.contact_timeconst")
    assert_clean_error(cli(*args, "--set", "physics.nope=1"), "unknown config key 'physics.nope'")


def _deepest_and_foot_radius_mm(cfg, genomes) -> tuple[float, float]:
    import importlib.util

    script = Path(__file__).parents[1] / "scripts" / "cocked_femur_probe.py"
    spec = importlib.util.spec_from_file_location("cocked_femur_probe", script)
    probe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe)
    radius = probe.creature_mod.build(cfg.physics).model.geom("hind_foot_left").size[0]
    return probe.cocked_takeoff(cfg, genomes["takeoff"], 0.0)["deepest_mm"], 1000.0 * radius


@pytest.mark.parametrize("path", _files("stiff-floor-"), ids=lambda p: p.stem)
def test_take_offs_of_a_stiff_floor_pass_the_gate_and_stay_shallow(path):
    cfg, genomes, provenance = evaluate.load_controllers(path)
    assert cfg.physics.contact_timeconst == 0.004, provenance
    rows = fidelity.replays(cfg, "takeoff", genomes)
    assert fidelity.failures("takeoff", rows) == [], rows
    assert rows[1]["first_jump_bl"] > 0.5 and rows[1]["min_up"] > 0.5
    deepest, foot_radius = _deepest_and_foot_radius_mm(cfg, genomes)
    assert deepest < foot_radius


@pytest.mark.parametrize("path", _files("grazing-stiff-floor-"), ids=lambda p: p.stem)
def test_a_flight_cut_short_by_a_grazing_foot_is_caught(path):
    cfg, genomes, provenance = evaluate.load_controllers(path)
    assert cfg.physics.contact_timeconst == 0.004, provenance
    rows = fidelity.replays(cfg, "takeoff", genomes)
    failures = fidelity.failures("takeoff", rows)
    assert failures and all(f.startswith("first_jump_bl") for f in failures), failures
    speed = [rows[f]["takeoff_speed_mps"] for f in (1, 2, 4)]
    assert max(speed) < 1.02 * min(speed)  # the launch holds: only the flight's end moves
