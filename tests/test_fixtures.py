"""Adversarial controllers kept as fixtures (tests/fixtures), replayed through the
fidelity gate on every run of the suite, so that no later change to the model or
the solver brings an integrator exploit back unnoticed.

  adversary-*.npz    the best genomes of CMA-ES and RCGA runs evolved in the
                     default physics (scripts/make_fixtures.py; provenance inside):
                     every one must pass the gate.
  old-exploit-*.npz  CMA-ES take-offs evolved in the old physics (implicitfast at
                     1/480 s) that jump far only through integration error: the gate
                     must catch them there, and today's physics must not reward them.
"""

import dataclasses
import json
from pathlib import Path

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
def test_a_knife_edge_takeoff_fails_the_gate_and_scores_nothing_in_two_worlds(path):
    """CMA-ES's seed-1 take-off evolved in the default physics with one world: the
    same jump at every timestep, but upright only at the training step. Moving its
    hind joints' start by 1e-3 rad tips it over as dt/4 does, so the robust preset's
    worst of two worlds gives it nothing."""
    from locustjump import creature, experiments
    from locustjump.backends.batch import BatchBackend

    cfg, genomes, _ = evaluate.load_controllers(path)
    assert cfg.worlds.count == 1 and cfg.physics == config.PhysicsConfig()
    rows = fidelity.replays(cfg, "takeoff", genomes)
    assert any("overturned" in line or "min_up" in line for line in fidelity.failures("takeoff", rows))
    backend = BatchBackend(creature.build(cfg.physics), nthread=1)
    g = genomes["takeoff"][None]
    one = backend.evaluate(experiments.make(cfg, "takeoff"), g)[0]
    two = backend.evaluate(
        experiments.make(dataclasses.replace(cfg, worlds=config.load("robust").worlds), "takeoff"), g
    )[0]
    assert one[0] > 0.005 and two[0] == 0.0
