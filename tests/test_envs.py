"""The Gymnasium environments: Gymnasium's own checker, bit-for-bit replay of the
shipped controllers against `evaluate`, seeding, the vector environment against
SyncVectorEnv, and early termination where the robust fitness is settled."""

from __future__ import annotations

import dataclasses
import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import locustjump.envs as lenvs
from locustjump import config, evaluate, experiments
from locustjump.envs.trials import N_SENSORS

ENV_IDS = [f"LocustJump/{name}" for name in lenvs.STAGE_OF_ENV]
FIELDS = ("pos", "vel", "com_vel", "up", "angles", "contacts", "failed")


@pytest.fixture(scope="module")
def pretrained():
    cfg, genomes, _ = evaluate.load_pretrained()
    # one world: an environment runs the nominal world, as evaluate's trajectory is
    return dataclasses.replace(cfg, worlds=dataclasses.replace(cfg.worlds, count=1)), genomes


def run_episode(env, agent, seed=0):
    obs, info = env.reset(seed=seed)
    agent.reset()
    rewards = []
    while True:
        obs, r, term, trunc, info = env.step(agent(obs))
        rewards.append(r)
        if term or trunc:
            return np.array(rewards), term, info


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_env_checker_passes(env_id):
    env = gym.make(env_id, start_noise=1e-3).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the checker warns, not raises, on many faults
        check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (N_SENSORS,) == (11,)
    assert env.action_space.shape == (5,)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_shipped_controllers_replay_through_the_environment_bit_for_bit(env_id, pretrained):
    cfg, genomes = pretrained
    stage = lenvs.STAGE_OF_ENV[env_id.split("/")[1]]
    want, traj = evaluate.replay(cfg, stage, genomes)
    env = gym.make(env_id, config=cfg, takeoff_genome=genomes["takeoff"])
    rewards, terminated, info = run_episode(env, lenvs.EvolvedAgent(cfg, stage, genomes))
    got = env.unwrapped.trajectory
    for a in FIELDS:
        np.testing.assert_array_equal(getattr(got, a), getattr(traj, a), err_msg=a)
    assert not terminated and len(rewards) == cfg_steps(cfg, stage)
    assert info["fitness"] == want["fitness"]  # bit for bit
    if stage != "landing":  # the rewards add up to the fitness
        assert rewards.sum() == pytest.approx(want["fitness"], rel=1e-9, abs=1e-12)


def cfg_steps(cfg, stage):
    return getattr(cfg, stage).steps - (cfg.takeoff.steps if stage == "landing" else 0)


def test_landing_rewards_add_up_to_the_fitness_less_what_the_take_off_earned(pretrained):
    cfg, genomes = pretrained
    env = gym.make("LocustJump/Landing-v0", config=cfg, takeoff_genome=genomes["takeoff"])
    _, first = env.reset(seed=0)
    rewards, _, info = run_episode(env, lenvs.EvolvedAgent(cfg, "landing", genomes))
    assert first["step"] == cfg.takeoff.steps
    assert rewards.sum() == pytest.approx(info["fitness"] - first["fitness"], rel=1e-9)


def test_reset_seeds_the_start_posture_and_nothing_else_draws():
    env = gym.make("LocustJump/Takeoff-v0", start_noise=0.01)
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert abs(a[4] - c[4]) > 0  # phi2, a hind joint, moved
    state = np.random.get_state()[1].copy()
    env.reset(seed=9)
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # numpy's global generator untouched
    exact, _ = env.reset(options={"start_offset": 0.0})
    nominal, _ = gym.make("LocustJump/Takeoff-v0").reset(seed=1)
    np.testing.assert_array_equal(exact, nominal)


VECTOR_CASES = {
    "LocustJump/Takeoff-v0": ["takeoff.steps=20"],
    "LocustJump/Landing-v0": [
        "takeoff.steps=6",
        "landing.steps=20",
        "landing.rest_window=5",
    ],  # the take-off runs in each row's reset
}


@pytest.mark.parametrize("env_id", list(VECTOR_CASES))
def test_the_vector_environment_equals_sync_vector_env_step_for_step(env_id):
    """N locusts in one mujoco.batch give SyncVectorEnv's episodes, autoresets included,
    and a locust whose physics fails ends its episode alone, as it does there."""
    n = 4
    kw = {"num_envs": n, "start_noise": 1e-3, "overrides": VECTOR_CASES[env_id]}
    batch = gym.make_vec(env_id, vectorization_mode="vector_entry_point", nthread=2, **kw)
    sync = gym.make_vec(env_id, vectorization_mode="sync", **kw)
    assert isinstance(batch, lenvs.LocustVectorEnv)
    np.testing.assert_array_equal(batch.reset(seed=3)[0], sync.reset(seed=3)[0])
    actions = np.random.default_rng(0).uniform(-1, 1, (45, n, 5))
    ends = 0
    for t, a in enumerate(actions):
        if t == 4:  # locust 1 blows up: its physics fails at the next step, in both
            batch.trials.phys.qvel[1] = 1e30
            sync.envs[1].unwrapped._phys.data.qvel[:] = 1e30
        got, want = batch.step(a), sync.step(a)
        for x, y in zip(got[:4], want[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        for key in ("fitness", "step", "failed"):
            np.testing.assert_array_equal(got[4][key], want[4][key])
        if t == 4:
            assert got[2].tolist() == [False, True, False, False] and got[1][1] == 0.0
            assert got[4]["failed"][1] and np.isnan(got[4]["fitness"][1])
        ends += int((got[2] | got[3]).sum())
    assert ends >= 2 * n  # every locust went through at least two episodes


def test_vector_seeds_may_be_one_per_locust():
    kw = {"num_envs": 2, "start_noise": 0.01}
    batch = gym.make_vec("LocustJump/Takeoff-v0", vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec("LocustJump/Takeoff-v0", vectorization_mode="sync", **kw)
    np.testing.assert_array_equal(batch.reset(seed=[5, 9])[0], sync.reset(seed=[5, 9])[0])
    with pytest.raises(ValueError, match="one seed per environment"):
        batch.reset(seed=[1, 2, 3])


def _turn_over(env):
    """Put the locust on its back, at rest, in the physics the environment steps."""
    data = env.unwrapped._phys.data
    data.qpos[3:7] = [0.0, 1.0, 0.0, 0.0]  # half a turn about x
    data.qpos[2] += 0.02
    mujoco.mj_forward(env.unwrapped.creature.model, data)


@pytest.mark.parametrize(
    "env_id, fitness, ends",
    [
        ("LocustJump/Continuous-v0", "robust", True),
        ("LocustJump/Continuous-v0", "paper", False),
        ("LocustJump/Takeoff-v0", "robust", True),
        ("LocustJump/Takeoff-v0", "paper", False),
    ],
)
def test_an_overturn_ends_a_robust_episode_at_once_and_not_a_paper_one(env_id, fitness, ends):
    stage = lenvs.STAGE_OF_ENV[env_id.split("/")[1]]
    env = gym.make(env_id, overrides=[f'{stage}.fitness="{fitness}"'])
    env.reset(seed=0)
    _turn_over(env)
    _, _, terminated, truncated, info = env.step(np.zeros(5))
    assert terminated == ends and not truncated and not info["failed"]


def test_an_early_end_of_robust_continuous_jumping_scores_the_whole_trial(pretrained):
    """Settled means the rest of the trial cannot change the fitness: jump for a while
    (earning), overturn, and the episode ends with what a twin that runs on to the end
    is scored."""
    cfg, genomes = pretrained
    agent = lenvs.EvolvedAgent(cfg, "compose", genomes)
    runs = {}
    for kind in ("robust", "paper"):
        c = dataclasses.replace(cfg, compose=dataclasses.replace(cfg.compose, fitness=kind))
        env = gym.make("LocustJump/Continuous-v0", config=c)
        obs, _ = env.reset(seed=0)
        agent.reset()
        for _ in range(150):
            obs, *_ = env.step(agent(obs))
        _turn_over(env)
        runs[kind] = (env, env.step(np.zeros(5)))
    env, (_, _, terminated, _, info) = runs["robust"]
    assert terminated and info["step"] == 151 and info["fitness"] > 1e-4  # it had earned something
    twin, (*_, twin_terminated, _, _) = runs["paper"]
    assert not twin_terminated
    truncated = False
    while not truncated:
        *_, truncated, _ = twin.step(np.ones(5))
    robust = experiments.fitness_fn(runs["robust"][0].unwrapped.cfg, "compose")
    assert robust(twin.unwrapped.trajectory)[0] == info["fitness"]


def test_a_finished_episode_must_be_reset():
    env = gym.make("LocustJump/Takeoff-v0", overrides=["takeoff.steps=2"]).unwrapped
    env.reset(seed=0)
    env.step(np.zeros(5))
    *_, truncated, _ = env.step(np.zeros(5))
    assert truncated
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(5))


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"render_mode": "human"}, "render_mode must be None or 'rgb_array'"),
        ({"start_noise": -1.0}, "start_noise must be finite and at most 0.1 rad"),
        ({"start_noise": float("nan")}, "start_noise must be finite"),
        ({"stage": "hop"}, "unknown stage 'hop'"),
        ({"overrides": "takeoff.steps=0"}, r"takeoff.steps must lie in \[1, "),
        ({"overrides": ["landing.fitness=robust", "landing.cycles=2"]}, r"one landing \(landing.cycles = 1\), got 2"),
        ({"overrides": ["takeoff.fitness=robust", "takeoff.cycles=2"]}, r"one take-off \(takeoff.cycles = 1\), got 2"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    kwargs = {"stage": "takeoff"} | kwargs
    with pytest.raises((ValueError, config.ConfigError), match=message):
        lenvs.LocustEnv(**kwargs)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"num_envs": 0}, "num_envs must be an integer of at least 1"),
        ({"num_envs": 2.5}, "num_envs must be an integer"),
        ({"num_envs": 2, "render_mode": "rgb_array"}, "does not render"),
    ],
)
def test_bad_vector_arguments_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        lenvs.LocustVectorEnv(**kwargs)


def test_bad_steps_and_resets_are_named():
    env = lenvs.LocustEnv("takeoff")
    with pytest.raises(RuntimeError, match=r"call reset\(\) before step"):
        env.step(np.zeros(5))
    with pytest.raises(ValueError, match=r'options\["start_offset"\] must be finite and at most 0.1'):
        env.reset(options={"start_offset": 0.5})
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action: expected shape \(5,\), got \(3,\)"):
        env.step(np.zeros(3))
    vec = lenvs.LocustVectorEnv(2)
    with pytest.raises(RuntimeError, match="call reset"):
        vec.step(np.zeros((2, 5)))
    vec.reset(seed=0)
    with pytest.raises(ValueError, match="action: contains non-finite"):
        vec.step(np.full((2, 5), np.nan))


def test_rgb_array_renders_the_locust():
    env = gym.make("LocustJump/Takeoff-v0", render_mode="rgb_array")
    env.reset(seed=0)
    first = env.render()
    for _ in range(20):
        *_, terminated, truncated, _ = env.step(np.full(5, 0.5))
        assert not (terminated or truncated)
    later = env.render()
    env.close()
    assert first.dtype == np.uint8 and first.ndim == 3 and first.shape[2] == 3
    assert first.std() > 5 and not np.array_equal(first, later)  # a scene, and it moved
