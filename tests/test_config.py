"""The run configuration: presets, TOML round trips, overrides and the errors that name their key."""

import copy
import dataclasses
import json

import pytest

from locustjump import config
from locustjump.config import PRESETS, ConfigError


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_loads_and_validates(name):
    cfg = config.load(name)
    assert isinstance(cfg, config.Config)
    config.validate(cfg)
    for stage in config.STAGES:
        assert cfg.generations(stage) >= 1
    assert cfg.ga.population >= 4


def test_presets_include_the_documented_ones():
    assert {"paper", "robust", "quick", "tiny"} <= set(PRESETS)


def test_paper_preset_is_the_spec():
    cfg = config.load("paper")
    assert cfg == config.Config()  # the defaults are the paper's protocol
    g = cfg.ga
    assert g.population == 50
    for stage in ("takeoff", "landing", "compose"):
        assert cfg.generations(stage) == 1000
        assert getattr(cfg, stage).fitness == "paper"
    assert g.elite_frac == 0.1
    assert g.crossover_frac == 0.3
    assert g.blx_frac == 0.3
    assert g.mutation_rate == 0.001
    assert cfg.takeoff.steps == 100
    assert cfg.compose.steps == 3000
    assert cfg.compose.switch_every == 10
    assert cfg.controller.hidden == 15
    assert cfg.controller.max_delta_deg == (2.0, 2.0, 2.0, 10.0, 10.0)
    assert cfg.physics.timestep == 1.0 / 960.0 and cfg.physics.integrator == "RK4"  # converged (docs/model.md)


def test_robust_and_quick_presets():
    r = config.load("robust")
    assert (r.takeoff.fitness, r.landing.fitness, r.compose.fitness) == ("robust",) * 3
    assert r.ga == config.GAConfig()
    q = config.load("quick")
    assert q.ga.population == 32
    assert [q.generations(s) for s in config.STAGES] == [40, 25, 8]


def test_randomized_preset_draws_fresh_worlds_with_restarts():
    r = config.load("randomized")
    assert (r.takeoff.fitness, r.landing.fitness, r.compose.fitness) == ("robust", "robust", "jumps")
    assert r.worlds.count == 1 and r.randomize.draws == 4 and r.randomize.aggregate == "mean"
    # the compose alone sums its worlds up as (mean + worst) / 2 of stratified draws
    takeoff, compose = r.stage_randomize("takeoff"), r.stage_randomize("compose")
    assert (takeoff.aggregate, takeoff.sampling) == ("mean", "uniform")
    assert (compose.aggregate, compose.sampling) == ("mean_worst", "stratified")
    assert (r.optimizer.kind, r.optimizer.restarts, r.ga.restart_stagnation) == ("cmaes", "ipop", 20)
    assert [r.generations(s) for s in config.STAGES] == [150, 30, 15]
    assert [r.optimizer_kind(s) for s in config.STAGES] == ["cmaes", "cmaes", "cmaes"]
    assert r.optimizer.rescore_best
    assert (r.compose.select_worlds, r.compose.select_candidates) == (24, 8)  # the compose's final choice
    assert (r.takeoff.select_worlds, r.takeoff.select_candidates) == (24, 8)  # and the take-off's
    # the ranges cover the robustness bar's worlds (friction x0.8 and x1.25, payload +10%)
    assert r.randomize.friction == (0.8, 1.25) and r.randomize.payload == (0.0, 0.1)


def test_randomized_strides_preset_is_randomized_with_a_compose_floor():
    r, s = config.load("randomized"), config.load("randomized-strides")
    assert r.compose.jump_floor_m == 0.0 and s.compose.jump_floor_m == 0.038
    # take-off and landing are the same config, so a study's take-offs match randomized's
    assert dataclasses.replace(s, compose=r.compose) == r


@pytest.mark.parametrize("name", list(PRESETS))
def test_toml_round_trip(name):
    cfg = config.load(name)
    text = config.dumps_toml(cfg)
    back = config.loads_toml(text)
    assert back == cfg
    assert config.dumps_toml(back) == text
    assert type(back.controller.max_delta_deg) is tuple
    assert type(back.physics.timestep) is float


def test_toml_round_trip_of_overridden_values(tmp_path):
    cfg = config.load(
        "tiny",
        overrides=["physics.timestep=0.001388888888888889", 'eval.ray_address="a \\"quoted\\" \\\\ path"', "seed=7"],
    )
    assert cfg.eval.ray_address == 'a "quoted" \\ path'
    back = config.loads_toml(config.dumps_toml(cfg))
    assert back == cfg
    path = tmp_path / "run.toml"
    path.write_text(config.dumps_toml(cfg))
    assert config.load("paper", path=str(path)) == cfg


# ----- overrides ---------------------------------------------------------------------------


def test_overrides():
    cfg = config.load(overrides=["ga.generations=20", "takeoff.fitness=robust"])
    assert cfg.ga.generations == 20
    assert cfg.takeoff.fitness == "robust"
    assert cfg.landing.fitness == "paper"
    assert [cfg.generations(s) for s in config.STAGES] == [20, 20, 20]
    cfg = config.load(overrides=['compose.fitness="robust"', "controller.max_delta_deg=[1, 1, 1, 5, 5.5]"])
    assert cfg.compose.fitness == "robust"
    assert cfg.controller.max_delta_deg == (1.0, 1.0, 1.0, 5.0, 5.5)
    assert all(type(v) is float for v in cfg.controller.max_delta_deg)


def test_overrides_apply_in_order_and_after_the_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[ga]\npopulation = 12\ngenerations = 3\n")
    cfg = config.load("quick", path=str(path), overrides=["ga.generations=5", "ga.generations=6"])
    assert cfg.ga.population == 12  # the file beats the preset
    assert cfg.ga.generations == 6  # the last override wins
    assert cfg.takeoff.generations == 40  # what neither touched stays the preset's


def test_parse_override():
    assert config.parse_override("ga.generations=20") == {"ga": {"generations": 20}}
    assert config.parse_override("takeoff.fitness=robust") == {"takeoff": {"fitness": "robust"}}
    assert config.parse_override(" seed = 3 ") == {"seed": 3}
    assert config.parse_override("ga.elite_frac=0.2") == {"ga": {"elite_frac": 0.2}}
    with pytest.raises(ConfigError, match="KEY=VALUE"):
        config.parse_override("ga.generations")
    with pytest.raises(ConfigError, match="bad key"):
        config.parse_override("ga..generations=3")


def test_loading_does_not_change_the_presets():
    before = copy.deepcopy(PRESETS)
    config.load("quick", overrides=["ga.population=40", "takeoff.generations=3", "landing.fitness=paper"])
    config.load("tiny", overrides=["landing.steps=200"])
    assert PRESETS == before


def test_merge_is_deep_and_copies():
    base = {"ga": {"population": 8, "generations": 2}, "seed": 1}
    out = config.merge(base, {"ga": {"generations": 5}})
    assert out == {"ga": {"population": 8, "generations": 5}, "seed": 1}
    assert base == {"ga": {"population": 8, "generations": 2}, "seed": 1}


def test_generations_uses_the_stage_override():
    cfg = config.load(overrides=["ga.generations=20", "landing.generations=7"])
    assert cfg.generations("takeoff") == 20
    assert cfg.generations("landing") == 7
    assert cfg.generations("compose") == 20
    tiny = config.load("tiny")
    assert [tiny.generations(s) for s in config.STAGES] == [2, 2, 2]


# ----- errors ------------------------------------------------------------------------------


def err(data):
    with pytest.raises(ConfigError) as e:
        config.from_dict(data)
    return str(e.value)


def test_unknown_top_level_key():
    assert "'bogus'" in err({"bogus": 1})
    with pytest.raises(ConfigError, match="popsize"):
        config.load(overrides=["popsize=3"])


def test_unknown_nested_key():
    assert "'ga.popsize'" in err({"ga": {"popsize": 3}})
    with pytest.raises(ConfigError, match="takeoff.step"):
        config.load(overrides=["takeoff.step=3"])


@pytest.mark.parametrize(
    "data, key",
    [
        ({"ga": {"population": "50"}}, "ga.population"),  # a string for an int
        ({"ga": {"population": True}}, "ga.population"),  # a bool for an int
        ({"ga": {"population": 50.0}}, "ga.population"),  # a float for an int
        ({"seed": 1.5}, "seed"),
        ({"ga": {"elite_frac": "0.1"}}, "ga.elite_frac"),
        ({"ga": {"elite_frac": False}}, "ga.elite_frac"),
        ({"ga": {"elite_frac": float("nan")}}, "ga.elite_frac"),
        ({"takeoff": {"fitness": 1}}, "takeoff.fitness"),
        ({"controller": {"max_delta_deg": 2.0}}, "controller.max_delta_deg"),
        ({"controller": {"max_delta_deg": [2.0, "x", 2.0, 10.0, 10.0]}}, "controller.max_delta_deg[1]"),
        ({"controller": {"temperature_bounds": [0.2, 1.0, 5.0]}}, "controller.temperature_bounds"),
        ({"ga": 5}, "ga"),
    ],
)
def test_wrong_types_name_the_key(data, key):
    msg = err(data)
    assert msg.startswith(key + ":"), msg


def test_wrong_type_through_an_override():
    with pytest.raises(ConfigError, match="ga.population"):
        config.load(overrides=["ga.population=50.0"])
    with pytest.raises(ConfigError, match="ga.population"):
        config.load(overrides=["ga.population=true"])
    with pytest.raises(ConfigError, match="ga.population"):
        config.load(overrides=["ga.population=fifty"])  # a bare word is a string


@pytest.mark.parametrize(
    "data, key",
    [
        ({"ga": {"population": -5}}, "ga.population"),
        ({"ga": {"population": 0}}, "ga.population"),
        ({"ga": {"generations": 0}}, "ga.generations"),
        ({"ga": {"mutation_rate": 1.5}}, "ga.mutation_rate"),
        ({"ga": {"elite_frac": -0.1}}, "ga.elite_frac"),
        ({"ga": {"elite_frac": 0.01}}, "ga.elite_frac"),  # keeps no elite at 50
        ({"ga": {"tournament_size": 51}}, "ga.tournament_size"),
        ({"ga": {"mutation_sigma": 0.0}}, "ga.mutation_sigma"),
        ({"ga": {"blx_alpha": -0.5}}, "ga.blx_alpha"),
        ({"controller": {"hidden": 0}}, "controller.hidden"),
        ({"controller": {"max_delta_deg": [2.0, 2.0, 2.0, 10.0]}}, "controller.max_delta_deg"),
        ({"controller": {"max_delta_deg": [2.0, 2.0, 0.0, 10.0, 10.0]}}, "controller.max_delta_deg"),
        ({"controller": {"temperature_bounds": [5.0, 0.2]}}, "controller.temperature_bounds"),
        ({"controller": {"init_bound": 6.0}}, "controller.init_bound"),
        ({"landing": {"steps": 100}}, "landing.steps"),
        ({"landing": {"rest_window": 0}}, "landing.rest_window"),
        ({"compose": {"switch_every": 0}}, "compose.switch_every"),
        ({"compose": {"segments": 0}}, "compose.segments"),
        ({"compose": {"jump_cap_m": 0.0}}, "compose.jump_cap_m"),
        ({"compose": {"jump_cap_m": float("nan")}}, "compose.jump_cap_m"),
        ({"compose": {"jump_floor_m": -0.01}}, "compose.jump_floor_m"),
        ({"compose": {"jump_floor_m": 0.2}}, "compose.jump_floor_m"),
        ({"takeoff": {"fitness": "jumps"}}, "takeoff.fitness"),  # the compose's only
        ({"takeoff": {"generations": 0}}, "takeoff.generations"),
        ({"eval": {"backend": "gpu"}}, "eval.backend"),
        ({"eval": {"nthread": -1}}, "eval.nthread"),
        ({"eval": {"control": "gpu"}}, "eval.control must be one of device, host"),
        ({"seed": -1}, "seed"),
    ],
)
def test_bad_values_name_the_key(data, key):
    assert key in err(data)


def test_rates_summing_above_one():
    msg = err({"ga": {"elite_frac": 0.5, "crossover_frac": 0.4, "blx_frac": 0.3}})
    assert "ga.elite_frac" in msg and "ga.crossover_frac" in msg and "ga.blx_frac" in msg
    assert "1.2" in msg
    config.from_dict({"ga": {"elite_frac": 0.2, "crossover_frac": 0.4, "blx_frac": 0.4}})  # exactly 1 is fine


@pytest.mark.parametrize("dt", [0.003, 0.01, 1.0 / 500.0, 0.0, -1.0 / 480.0])
def test_physics_timestep_must_divide_the_control_step(dt):
    assert "physics.timestep" in err({"physics": {"timestep": dt}})


@pytest.mark.parametrize("dt", [1.0 / 120.0, 1.0 / 240.0, 1.0 / 480.0, 1.0 / 1200.0])
def test_physics_timesteps_that_divide(dt):
    assert config.from_dict({"physics": {"timestep": dt}}).physics.timestep == dt


@pytest.mark.parametrize("stage", ["takeoff", "landing", "compose"])
def test_unknown_fitness_kind(stage):
    msg = err({stage: {"fitness": "best"}})
    assert f"{stage}.fitness" in msg and "best" in msg
    with pytest.raises(ConfigError, match=f"{stage}.fitness"):
        config.load(overrides=[f"{stage}.fitness=awesome"])


def test_unknown_preset():
    with pytest.raises(ConfigError, match="'nope'") as e:
        config.load("nope")
    assert "paper" in str(e.value)  # lists the known ones


def test_missing_config_file(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ConfigError) as e:
        config.load(path=str(path))
    assert str(path) in str(e.value) and "not found" in str(e.value)


def test_invalid_toml(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[ga\npopulation = = 3\n")
    with pytest.raises(ConfigError) as e:
        config.load(path=str(path))
    assert str(path) in str(e.value) and "TOML" in str(e.value)
    with pytest.raises(ConfigError, match="'ga.popsize'"):
        bad = tmp_path / "unknown.toml"
        bad.write_text("[ga]\npopsize = 3\n")
        config.load(path=str(bad))


def test_config_error_is_a_value_error():
    assert issubclass(ConfigError, ValueError)


def test_config_is_frozen():
    cfg = config.load("tiny")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.ga.population = 3


@pytest.mark.parametrize("text", ["a\x1fb", 'quote " and \\ back', "tab\tnew\nline\r\x00\x7f", "ünïcode ∂"])
def test_strings_with_control_characters_survive_the_toml_round_trip(text):
    cfg = config.load(overrides=[f"physics.model_file={json.dumps(text)}"])
    assert cfg.physics.model_file == text
    assert config.loads_toml(config.dumps_toml(cfg)) == cfg


def test_a_stored_config_from_before_the_integrator_key_keeps_its_physics():
    """Runs and controllers files written before physics.integrator existed were
    trained in implicitfast; they must replay in it, not in today's default."""
    text = config.dumps_toml(config.load("tiny"))
    old = "\n".join(line for line in text.splitlines() if not line.startswith("integrator"))
    assert "integrator" not in old
    assert config.loads_toml(old).physics.integrator == "implicitfast"
    assert config.loads_toml(text).physics.integrator == config.PhysicsConfig().integrator


def test_a_stored_config_from_before_the_upright_margin_keeps_its_step_bar():
    """Take-offs evolved before takeoff.upright_margin existed were scored with a step
    at S_y = 0.5; resumed, they must go on being scored so."""
    text = config.dumps_toml(config.load("tiny"))
    old = "\n".join(line for line in text.splitlines() if not line.startswith("upright_margin"))
    assert "upright_margin" not in old
    assert config.loads_toml(old).takeoff.upright_margin == 0.0
    assert config.loads_toml(text).takeoff.upright_margin == config.TakeoffConfig().upright_margin > 0


@pytest.mark.parametrize("exponent", [-0.1, 1.5])
def test_a_height_exponent_out_of_range_is_named(exponent):
    with pytest.raises(config.ConfigError, match=f"takeoff.height_exponent must lie in .0, 1., got {exponent}"):
        config.load("tiny", overrides=["takeoff.fitness='robust'", f"takeoff.height_exponent={exponent}"])


def test_a_height_exponent_needs_the_robust_take_off():
    with pytest.raises(config.ConfigError, match="takeoff.height_exponent weighs the robust take-off"):
        config.load("tiny", overrides=["takeoff.fitness='paper'", "takeoff.height_exponent=0.5"])
    cfg = config.load("tiny", overrides=["takeoff.fitness='robust'", "takeoff.height_exponent=0.5"])
    assert cfg.takeoff.height_exponent == 0.5


@pytest.mark.parametrize("margin", ["-0.1", "0.6"])
def test_an_upright_margin_out_of_range_is_named(margin):
    with pytest.raises(config.ConfigError, match=f"takeoff.upright_margin must lie in .0, 0.5., got {margin}"):
        config.load("tiny", overrides=[f"takeoff.upright_margin={margin}"])


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["ga.restart_stagnation=-1"], "ga.restart_stagnation must be >= 0"),
        (["ga.restart_diversity=1.5"], r"ga.restart_diversity must lie in \[0, 1\)"),
        (["optimizer.restarts=bipop"], "optimizer.restarts must be one of none, restart, ipop, got 'bipop'"),
        (["optimizer.restarts=ipop"], "optimizer.restarts is CMA-ES's"),
        (["optimizer.kind=cmaes", "ga.restart_stagnation=5"], "needs optimizer.restarts = restart or ipop"),
        (["optimizer.kind=cmaes", "optimizer.restarts=ipop", "ga.restart_diversity=0.01"], "is the RCGA's"),
        (["compose.optimizer=cmaes", "ga.restart_stagnation=5"], "needs optimizer.restarts = restart or ipop"),
        (['landing.optimizer="pso"'], "landing.optimizer must be one of rcga, cmaes .or empty., got 'pso'"),
    ],
)
def test_restart_settings_out_of_place_are_named(overrides, message):
    with pytest.raises(config.ConfigError, match=message):
        config.load("tiny", overrides=overrides)


def test_a_stage_may_name_its_own_optimiser():
    cfg = config.load("tiny", overrides=["optimizer.kind=cmaes", "compose.optimizer=rcga"])
    assert [cfg.optimizer_kind(s) for s in config.STAGES] == ["cmaes", "cmaes", "rcga"]
    assert config.load("tiny").optimizer_kind("goal") == "rcga"  # empty: optimizer.kind
    # restarts of either kind are in place once some stage uses that optimiser
    config.load("tiny", overrides=["compose.optimizer=cmaes", "optimizer.restarts=ipop", "ga.restart_diversity=0.01"])


def test_an_unknown_integrator_is_named():
    with pytest.raises(config.ConfigError, match="physics.integrator must be one of .*got 'leapfrog'"):
        config.load("tiny", overrides=['physics.integrator="leapfrog"'])


def test_a_contact_timeconst_under_twice_the_timestep_is_named():
    assert config.load("tiny").physics.contact_timeconst == config.MODEL_TIMECONST  # the model file's own
    assert config.load("tiny", overrides=["physics.contact_timeconst=0.004"]).physics.contact_timeconst == 0.004
    with pytest.raises(
        config.ConfigError, match=r"physics.contact_timeconst must be 0 \(the model file's\) or at least"
    ):
        config.load("tiny", overrides=["physics.contact_timeconst=0.001"])


def test_an_unknown_foot_condim_is_named():
    assert config.load("tiny").physics.foot_condim == config.MODEL_CONDIM  # the model file's own
    assert config.load("tiny", overrides=["physics.foot_condim=4"]).physics.foot_condim == 4
    with pytest.raises(config.ConfigError, match="physics.foot_condim must be one of 0, 1, 3, 4, 6, got 5"):
        config.load("tiny", overrides=["physics.foot_condim=5"])


def test_worlds_are_validated_and_the_robust_preset_scores_two():
    assert config.load("paper").worlds.count == 1
    assert config.load("robust").worlds.count == 2
    with pytest.raises(config.ConfigError, match="worlds.count must be at least 1, got 0"):
        config.load("tiny", overrides=["worlds.count=0"])
    with pytest.raises(config.ConfigError, match=r"worlds.hind_start_offset must be > 0 \(rad\), got -0.1"):
        config.load("tiny", overrides=["worlds.hind_start_offset=-0.1"])


def test_a_stored_config_with_a_model_file_keeps_the_files_integrator():
    text = config.dumps_toml(config.load("tiny", overrides=['physics.model_file="/some/locust.xml"']))
    old = "\n".join(line for line in text.splitlines() if not line.startswith("integrator"))
    assert config.loads_toml(old).physics.integrator == config.MODEL_INTEGRATOR


def test_worlds_must_stay_near_the_crouch():
    with pytest.raises(config.ConfigError, match=r"worlds: the last world starts 0.2 rad from the crouch"):
        config.load("tiny", overrides=["worlds.count=3", "worlds.hind_start_offset=0.1"])


@pytest.mark.parametrize(
    "overrides, message",
    [
        (["compose.select_worlds=8"], "compose.select_worlds scores in randomised worlds: set randomize.draws"),
        (["randomize.draws=2", "compose.select_worlds=-1"], "compose.select_worlds must be >= 0"),
        (["randomize.draws=2", "compose.select_worlds=8", "compose.select_candidates=0"], "select_candidates >= 1"),
        (["takeoff.select_worlds=8"], "takeoff.select_worlds scores in randomised worlds: set randomize.draws"),
        (["randomize.draws=2", "takeoff.select_worlds=-2"], "takeoff.select_worlds must be >= 0"),
        (
            [
                "randomize.draws=2",
                "takeoff.select_worlds=8",
                "controller.steering=split",
                "takeoff.fitness=robust",
                "takeoff.turn_commands=[-1.0, 1.0]",
            ],
            "takeoff.select_worlds replays one jump a world: it does not take takeoff.turn_commands",
        ),
    ],
)
def test_a_final_selection_out_of_place_is_named(overrides, message):
    with pytest.raises(config.ConfigError, match=message):
        config.load("tiny", overrides=overrides)
    assert config.load("tiny", overrides=["randomize.draws=2", "compose.select_worlds=8"]).compose.select_worlds == 8
    assert config.load("tiny", overrides=["randomize.draws=2", "takeoff.select_worlds=8"]).takeoff.select_worlds == 8


def test_overrides_change_a_loaded_config_and_are_validated():
    cfg = config.load("randomized")
    stiff = config.with_overrides(cfg, ["physics.contact_timeconst=0.004", "ga.generations=7"])
    assert stiff.physics.contact_timeconst == 0.004 and stiff.ga.generations == 7
    assert config.with_overrides(cfg, []) == cfg
    assert cfg.physics.contact_timeconst == 0.0  # the source is untouched
    with pytest.raises(config.ConfigError, match="contact_timeconst"):
        config.with_overrides(cfg, ["physics.contact_timeconst=0.001"])
