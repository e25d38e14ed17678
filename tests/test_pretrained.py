"""The shipped controllers (src/locustjump/data/pretrained.npz) against issue 13's
bar: the fidelity gate, and the shipped bar of fidelity.py, at the training
timestep, half and a quarter of it. Where the shipped controllers fall short of the
bar, the test says so as a strict xfail, with the measured figure in docs/results.md:
if a later controller clears it, the xfail turns into a failure that asks for the
marker to go."""

import pytest

from locustjump import config, evaluate, fidelity


@pytest.fixture(scope="module")
def shipped():
    cfg, genomes, provenance = evaluate.load_pretrained()
    return cfg, genomes, provenance


@pytest.fixture(scope="module")
def replays(shipped):
    cfg, genomes, _ = shipped
    return {stage: fidelity.replays(cfg, stage, genomes) for stage in ("takeoff", "landing", "compose")}


def test_the_shipped_controllers_were_evolved_in_the_default_physics(shipped):
    cfg, _, provenance = shipped
    assert cfg.physics == config.PhysicsConfig(), provenance
    assert cfg.worlds.count == 2 and all(getattr(cfg, s).fitness == "robust" for s in ("takeoff", "landing", "compose"))


@pytest.mark.parametrize("stage", ["takeoff", "landing", "compose"])
def test_the_shipped_controllers_pass_the_gate(replays, stage):
    assert fidelity.failures(stage, replays[stage]) == [], replays[stage]


def test_the_shipped_takeoff_jumps_and_stays_upright_at_every_timestep(replays):
    for f, row in replays["takeoff"].items():
        assert row["n_jumps"] >= 1 and row["min_up"] >= 0.5 and not row["overturned"], (f, row)


def test_the_shipped_compose_never_overturns_at_any_timestep(replays):
    assert not any(row["overturned"] for row in replays["compose"].values()), replays["compose"]


def test_the_shipped_compose_clears_the_shipped_bar(replays):
    """At least 15 jumps in 3000 steps, never overturned, last three jumps at least
    half as long as the first three: at dt, dt/2 and dt/4."""
    assert fidelity.shipped_shortfalls("compose", replays["compose"]) == []


@pytest.mark.xfail(
    strict=True,
    reason="the shipped take-off jumps 0.94 BL at dt and 0.91 at dt/4, short of 1 BL: no converged "
    "take-off of 1 BL has been found yet (docs/results.md)",
)
def test_the_shipped_takeoff_jumps_one_body_length(replays):
    assert fidelity.shipped_shortfalls("takeoff", replays["takeoff"]) == []


def test_the_shipped_takeoffs_only_shortfall_is_its_distance(replays):
    lines = fidelity.shipped_shortfalls("takeoff", replays["takeoff"])
    assert lines and all("first jump" in line for line in lines), lines
    assert min(r["first_jump_bl"] for r in replays["takeoff"].values()) >= 0.9
