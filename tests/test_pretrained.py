"""The shipped controllers (src/locustjump/data/pretrained.npz) against issue 13's
bar: the fidelity gate, and the shipped bar of fidelity.py, at the training
timestep, half and a quarter of it. Where the shipped controllers fall short of the
bar, the test says so as a strict xfail, with the measured figure in docs/results.md:
if a later controller clears it, the xfail turns into a failure that asks for the
marker to go."""

import dataclasses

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
    reason="the shipped take-off jumps 0.94 BL at dt and 0.91 at dt/4, short of 1 BL: no evolved ANN "
    "has reached 1 BL in converged physics yet (docs/results.md)",
)
def test_the_shipped_takeoff_jumps_one_body_length(replays):
    assert fidelity.shipped_shortfalls("takeoff", replays["takeoff"]) == []


def test_the_shipped_takeoffs_only_shortfall_is_its_distance(replays):
    lines = fidelity.shipped_shortfalls("takeoff", replays["takeoff"])
    assert lines and all("first jump" in line for line in lines), lines
    assert min(r["first_jump_bl"] for r in replays["takeoff"].values()) >= 0.9


def test_the_shipped_takeoff_is_no_knife_edge(shipped):
    """Started with its hind joints 0 to 2e-2 rad from the crouch, at the training step
    and at a quarter of it, the shipped take-off always lands upright (measured: min
    S_y 0.56-0.91); the knife-edge fixtures overturn at some of these offsets."""
    import dataclasses

    import numpy as np

    from locustjump import creature, experiments
    from locustjump.backends.batch import BatchBackend

    cfg, genomes, _ = shipped
    offsets = np.array([0.0, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 2e-2])
    for factor in (1, 4):
        c = fidelity.at_factor(cfg, factor)
        exp = experiments.make(dataclasses.replace(c, worlds=config.WorldsConfig()), "takeoff")
        policy = exp.policy(np.repeat(genomes["takeoff"][None], len(offsets), axis=0))
        traj = BatchBackend(creature.build(c.physics), nthread=1).rollout(policy, len(offsets), exp.steps, offsets)
        assert (traj.up.min(axis=1) >= 0.5).all(), (factor, traj.up.min(axis=1))


def test_the_jumps_fitness_of_the_shipped_compose_pays_each_jump_at_most_the_cap(shipped):
    """fitness.compose_jumps on a MuJoCo trial: its flights are the jumps that
    jump_metrics counts, each worth its forward distance up to the cap, so the score
    lies between the capped sum of the jumps that went forward and that of all."""
    cfg, genomes, _ = shipped
    cap = cfg.compose.jump_cap_m
    jumps_cfg = dataclasses.replace(cfg, compose=dataclasses.replace(cfg.compose, fitness="jumps", segments=1))
    out, traj = evaluate.replay(jumps_cfg, "compose", genomes)
    capped = [min(j["distance_m"], cap) for j in out["jumps"]]  # horizontal distance >= forward
    assert out["n_jumps"] >= 15 and not out["overturned"]
    assert 0.9 * sum(capped) <= out["fitness"] <= sum(capped) + 1e-12
    assert out["fitness"] <= cap * out["n_jumps"] < out["fitness"] + 3 * cap  # the long ones earn the cap
