"""The stage registry: one entry per configured stage, the genome sizes defined once."""

import numpy as np
import pytest

from locustjump import config, experiments
from locustjump.config import ALL_STAGES, FITNESS_KINDS, STAGES, TASK_STAGES


def test_the_registry_covers_exactly_the_configured_stages_and_fitness_kinds():
    assert tuple(experiments.REGISTRY) == ALL_STAGES
    for name, stage in experiments.REGISTRY.items():
        assert tuple(stage.fitness) == config.stage_fitness_kinds(name), name
        assert all(n in ALL_STAGES and ALL_STAGES.index(n) < ALL_STAGES.index(name) for n in stage.needs), name
    assert config.stage_fitness_kinds("takeoff") == config.stage_fitness_kinds("landing") == FITNESS_KINDS
    assert config.stage_fitness_kinds("compose") == (*FITNESS_KINDS, "jumps")
    assert all(config.stage_fitness_kinds(s) == ("approach", "robust") for s in TASK_STAGES)  # no paper formula
    assert ALL_STAGES[: len(STAGES)] == STAGES  # a stage's index seeds it: the paper's keep theirs


def test_genome_sizes():
    cfg = config.load()
    assert [experiments.genome_size(cfg, s) for s in STAGES] == [261, 261, 213]  # docs/method.md
    split = config.load(overrides=["controller.steering=split"])
    assert [experiments.genome_size(split, s) for s in ALL_STAGES] == [338, 338, 258, 319, 319, 319]
    small = config.load(overrides=["controller.hidden=4"])
    assert experiments.genome_size(small, "takeoff") == 12 * 4 + 4 * 5 + 5 + 1


@pytest.mark.parametrize("stage", STAGES)
def test_make_reads_the_stage_from_its_config_section(stage):
    cfg = config.load("quick", overrides=[f"{stage}.steps={500 if stage != 'takeoff' else 90}"])
    frozen = {s: np.zeros(experiments.genome_size(cfg, s)) for s in experiments.needs(stage)}
    frozen = {s: np.r_[g[:-1], 1.0] for s, g in frozen.items()}  # T = 1
    exp = experiments.make(cfg, stage, frozen)
    assert exp.steps == getattr(cfg, stage).steps and exp.layout.size == experiments.genome_size(cfg, stage)
    assert set(exp.frozen) == set(experiments.needs(stage))
    assert np.array_equal(np.rad2deg(exp.max_delta), cfg.controller.max_delta_deg)
    assert (exp.handover_step, exp.switch_every) == (cfg.takeoff.steps, cfg.compose.switch_every)


def test_make_refuses_a_missing_frozen_genome_and_an_unknown_stage():
    cfg = config.load()
    with pytest.raises(ValueError, match="needs the takeoff and landing"):
        experiments.make(cfg, "compose")
    with pytest.raises(ValueError, match="unknown stage 'hover'"):
        experiments.make(cfg, "hover")
