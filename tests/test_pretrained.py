"""The shipped controllers (src/locustjump/data/pretrained.npz) against issue 13's
bar (the fidelity gate, and the shipped bar of fidelity.py, at the training
timestep, half and a quarter of it) and issue 14's (study.judge, as a study's
seed). Where the shipped controllers fall short of the bar, the test says so as a
strict xfail, with the measured figure in docs/results.md: if a later controller
clears it, the xfail turns into a failure that asks for the marker to go. The longest
take-off's pipeline (config.LONGEST_FILE), shipped beside it, is held to the same bars."""

import dataclasses

import pytest

from locustjump import config, evaluate, fidelity, robustness, study


@pytest.fixture(scope="module")
def shipped():
    cfg, genomes, provenance = evaluate.load_pretrained()
    return cfg, genomes, provenance


@pytest.fixture(scope="module")
def replays(shipped):
    cfg, genomes, _ = shipped
    return {stage: fidelity.replays(cfg, stage, genomes) for stage in ("takeoff", "landing", "compose")}


def test_the_shipped_controllers_are_a_seed_of_the_recommended_preset_in_the_default_physics(shipped):
    """They are the best seed of the randomized-gated preset's study (issue 14; study-r9's
    seed 5, whose training is study-r7's), so their config is that preset's, but for the
    seed, how it was evaluated, and the goal-directed sections, which they have no stage
    of (study.check_same_config)."""
    cfg, _, provenance = shipped
    assert cfg.physics == config.PhysicsConfig(), provenance
    preset = config.load("randomized-gated", overrides=[f"seed={cfg.seed}"])
    tasks = {s: getattr(preset, s) for s in config.TASK_STAGES}
    assert dataclasses.replace(cfg, eval=preset.eval, **tasks) == preset, provenance
    assert provenance["command"][:2] == ["locustjump", "study"], provenance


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
    reason="the shipped take-off jumps 0.86 BL at dt and at dt/4, short of 1 BL; the longest converged one "
    "(the take-off study's CMA-ES seed 4, shipped beside it with its own pipeline as longest-takeoff, -landing "
    "and -compose) jumps 1.023 at dt and 1.029 at dt/4 (docs/results.md)",
)
def test_the_shipped_takeoff_jumps_one_body_length(replays):
    assert fidelity.shipped_shortfalls("takeoff", replays["takeoff"]) == []


def test_the_shipped_takeoffs_only_shortfall_is_its_distance(replays):
    lines = fidelity.shipped_shortfalls("takeoff", replays["takeoff"])
    assert lines and all("first jump" in line for line in lines), lines
    assert min(r["first_jump_bl"] for r in replays["takeoff"].values()) >= robustness.SEED_TAKEOFF_MIN_BL


def takeoff_start_offsets(shipped, factor):
    """The shipped take-off's lowest S_y from hind joints started 0 to 2e-2 rad off the
    crouch (the randomized preset trains up to 1e-2), at timestep dt / factor."""
    import numpy as np

    from locustjump import creature, experiments
    from locustjump.backends.batch import BatchBackend

    cfg, genomes, _ = shipped
    offsets = np.array([0.0, 1e-4, 3e-4, 1e-3, 3e-3, 5e-3, 1e-2, 1.5e-2, 2e-2])
    c = fidelity.at_factor(cfg, factor)
    exp = experiments.make(dataclasses.replace(c, worlds=config.WorldsConfig()), "takeoff")
    policy = exp.policy(np.repeat(genomes["takeoff"][None], len(offsets), axis=0))
    traj = BatchBackend(creature.build(c.physics), nthread=1).rollout(policy, len(offsets), exp.steps, offsets)
    return offsets, traj.up.min(axis=1)


TRAINED_START_POSTURE = 1e-2  # rad: the randomized preset's randomize.start_posture


@pytest.mark.parametrize("factor", [1, 2, 4])
def test_the_shipped_takeoff_lands_upright_from_every_start_posture_it_was_trained_on(shipped, factor):
    """At the training step, half and a quarter of it, it lands upright from every
    offset up to the trained 1e-2 rad (measured: min S_y 0.75-0.98); the knife-edge
    fixtures overturn from some of them. (study-r4's seed 1, shipped before, did not at
    the training step: from 5e-3 rad its min S_y was 0.09.)"""
    offsets, up = takeoff_start_offsets(shipped, factor)
    assert (up[offsets <= TRAINED_START_POSTURE] >= 0.5).all(), up


@pytest.mark.xfail(
    strict=True,
    reason="from 2e-2 rad, twice the trained range, the shipped take-off (study-r7 seed 5) dips to min S_y 0.27 "
    "at the training step, though 0.98 and 0.86 at dt/2 and dt/4 (docs/results.md); study-r5's seed 3, shipped "
    "before it, stayed above 0.5 there",
)
def test_the_shipped_takeoff_lands_upright_from_twice_the_trained_start_posture(shipped):
    offsets, up = takeoff_start_offsets(shipped, 1)
    assert (up[offsets > TRAINED_START_POSTURE] >= 0.5).all(), up


def test_the_shipped_pipeline_passes_the_studys_bar(shipped):
    """The bar a study's seed must clear (study.bar_failures: take-off, compose, both
    gates, the robustness replay), judged as the study judges its seeds."""
    cfg, genomes, _ = shipped
    verdict = study.judge(cfg, genomes, "pretrained", sampled=0)  # the sampled worlds are not the bar's
    assert verdict["failures"] == [] and verdict["passes"], verdict["failures"]


def test_the_shipped_takeoff_stays_upright_in_most_worlds_of_its_training_ranges(shipped):
    """In 100 worlds drawn over its [randomize] ranges, every parameter at once
    (robustness.sample), it stays upright throughout in 99 (measured). A take-off
    that tips in a few per cent of them passes every one-at-a-time grid point: study-r5's
    seed 4 tipped in 30% of 200 such worlds and its compose overturned at friction x0.8."""
    cfg, genomes, _ = shipped
    drawn = robustness.sample(cfg, "takeoff", genomes)
    assert drawn["worlds"] == 100 and drawn["ranges"] == "the run's [randomize]"
    assert drawn["upright"] >= 0.95 and drawn["overturned"] == 0.0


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
    assert out["fitness"] <= cap * out["n_jumps"]  # no jump earns more than the cap


# ----- the longest converged take-off and its pipeline (config.LONGEST_FILE) -------------


@pytest.fixture(scope="module")
def longest():
    cfg, genomes, provenance, _ = evaluate.load_named("longest-takeoff")
    return cfg, genomes, provenance, {stage: fidelity.replays(cfg, stage, genomes) for stage in config.STAGES}


def test_the_longest_pipeline_is_a_seed_of_the_recommended_preset_on_the_longest_takeoff(longest):
    """Its take-off was chosen from many runs (scripts/ship_longest_takeoff.py); its
    landing and compose are a randomized-gated study's on that take-off, with 1000
    take-off generations (the take-off's own budget) and 30 compose generations."""
    cfg, genomes, provenance, _ = longest
    assert cfg.physics == config.PhysicsConfig() and cfg.controller.steering == "none", provenance
    assert list(genomes) == ["takeoff", "landing", "compose"] and provenance["chosen_from"] > 1
    preset = config.load(
        "randomized-gated", overrides=[f"seed={cfg.seed}", "takeoff.generations=1000", "compose.generations=30"]
    )
    tasks = {s: getattr(preset, s) for s in config.TASK_STAGES}
    assert dataclasses.replace(cfg, eval=preset.eval, **tasks) == preset, provenance
    assert provenance["pipeline"]["command"][:2] == ["locustjump", "study"], provenance


@pytest.mark.parametrize("stage", ["takeoff", "landing", "compose"])
def test_the_longest_pipeline_passes_the_gate(longest, stage):
    *_, rows = longest
    assert fidelity.failures(stage, rows[stage]) == [], rows[stage]


def test_the_longest_takeoff_stays_upright_at_every_timestep(longest):
    *_, rows = longest
    assert all(r["n_jumps"] >= 1 and r["min_up"] >= 0.5 and not r["overturned"] for r in rows["takeoff"].values())


def test_the_longest_takeoff_goes_further_than_the_pipelines_at_every_timestep(longest, replays):
    """It is shipped for its distance: at dt, dt/2 and dt/4 its first jump is longer
    than that of the pipeline's own take-off, and its figures are those it was chosen by."""
    *_, provenance, rows = longest
    for f, row in rows["takeoff"].items():
        assert row["first_jump_bl"] > replays["takeoff"][f]["first_jump_bl"], (f, row)
        assert row["first_jump_bl"] == pytest.approx(provenance["first_jump_bl"][f"dt/{f}"], rel=1e-9)


def test_the_longest_takeoff_jumps_one_body_length(longest):
    """The take-off study's CMA-ES seed 4 (1000 generations): 1.023 / 1.035 / 1.029 BL
    at dt, dt/2 and dt/4 (docs/results.md)."""
    *_, rows = longest
    assert fidelity.shipped_shortfalls("takeoff", rows["takeoff"]) == []


def test_the_longest_compose_clears_the_shipped_bar_at_every_timestep(longest):
    """At least 15 jumps in 3000 steps, never overturned, last three jumps at least half
    as long as the first three (measured: 26 jumps at dt, dt/2 and dt/4, min S_y 0.53)."""
    *_, rows = longest
    assert fidelity.shipped_shortfalls("compose", rows["compose"]) == []
    assert not any(row["overturned"] for row in rows["compose"].values()), rows["compose"]


def test_the_longest_pipeline_passes_the_studys_bar(longest):
    cfg, genomes, *_ = longest
    verdict = study.judge(cfg, genomes, "pretrained longest", sampled=0)
    assert verdict["failures"] == [] and verdict["passes"], verdict["failures"]
