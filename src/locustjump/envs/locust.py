"""Gymnasium environments of the three stages: one locust (LocustEnv) or N in one
mujoco.batch (LocustVectorEnv). The trial logic is locustjump.envs.trials."""

from __future__ import annotations

import contextlib

import gymnasium as gym
import numpy as np

from locustjump import config as config_mod
from locustjump import creature as creature_mod
from locustjump import experiments
from locustjump.backends.batch import BatchPhysics
from locustjump.backends.reference import SinglePhysics
from locustjump.config import CONTROL_DT, MAX_WORLD_OFFSET, Config
from locustjump.envs.trials import N_SENSORS, Trials

DEFAULT_PRESET = "robust"


def resolve_config(config, overrides=()) -> Config:
    """config: a Config, a preset name, or None (the robust preset); then overrides,
    one "KEY=VALUE" or a list of them."""
    if isinstance(overrides, str):
        overrides = [overrides]
    if isinstance(config, Config):
        if overrides:
            raise ValueError("overrides apply to a preset name, not to a Config")
        cfg = config
    else:
        cfg = config_mod.load(config or DEFAULT_PRESET, overrides=list(overrides))
    if cfg.controller.steering != "none":  # its action and observation spaces are the paper's locust's
        raise ValueError(
            f"the environments drive the paper's locust (controller.steering = 'none'), got '{cfg.controller.steering}'"
        )
    if cfg.takeoff.cycles != 1:  # an episode is one take-off's
        raise ValueError(f"the environments run one take-off (takeoff.cycles = 1), got {cfg.takeoff.cycles}")
    if cfg.landing.cycles != 1:  # a landing episode is the agent's from the hand-over to the end
        raise ValueError(f"the environments run the paper's one landing (landing.cycles = 1), got {cfg.landing.cycles}")
    return cfg


def check_stage(stage: str) -> str:
    if stage not in experiments.REGISTRY:
        raise ValueError(f"unknown stage '{stage}' (known: {', '.join(experiments.REGISTRY)})")
    return stage


def check_offset(x, what: str) -> float:
    """A start perturbation of the hind joints, rad: finite, and small, as [worlds] bounds it."""
    try:
        x = float(x)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number of radians, got {x!r}") from None
    if not np.isfinite(x) or abs(x) > MAX_WORLD_OFFSET:
        raise ValueError(f"{what} must be finite and at most {MAX_WORLD_OFFSET} rad in size, got {x}")
    return x


def check_actions(actions, n: int | None) -> np.ndarray:
    shape = (5,) if n is None else (n, 5)
    a = np.asarray(actions, dtype=float)
    if a.shape != shape:
        raise ValueError(f"action: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("action: contains non-finite values")
    return a


def takeoff_genome_for(stage: str, takeoff_genome):
    """The frozen take-off of a landing trial: the given genome, or the pretrained one."""
    if stage != "landing" or takeoff_genome is not None:
        return takeoff_genome
    from locustjump import evaluate  # the pretrained file, read only when needed

    return evaluate.load_pretrained()[1]["takeoff"]


def observation_space(n: int | None = None) -> gym.spaces.Box:
    """Joint angles (rad, 5; the joints' ranges keep them well inside +-pi),
    1/(height/body length + 1), the torso's up axis (tilt, 3) and the front and
    hind foot contacts (0 or 1): the ANN's inputs."""
    low = np.array([-np.pi] * 5 + [0.0] + [-1.0] * 3 + [0.0, 0.0])
    high = np.array([np.pi] * 5 + [1.0] * 6)
    assert low.shape == (N_SENSORS,)
    if n is not None:
        low, high = np.tile(low, (n, 1)), np.tile(high, (n, 1))
    return gym.spaces.Box(low, high, dtype=np.float64)


def action_space(n: int | None = None) -> gym.spaces.Box:
    """Each joint's angle change, as a share of its rate limit (controller.max_delta_deg)."""
    shape = (5,) if n is None else (n, 5)
    return gym.spaces.Box(-1.0, 1.0, shape, dtype=np.float64)


def _offset(rng: np.random.Generator, start_noise: float, options) -> float:
    if options and "start_offset" in options:
        return check_offset(options["start_offset"], 'options["start_offset"]')
    return float(rng.uniform(-start_noise, start_noise)) if start_noise > 0 else 0.0


class LocustEnv(gym.Env):
    """One trial of a stage per episode.

    Observation: the 11 sensors the ANN reads. Action: the 5 angle changes in
    [-1, 1], times the rate limits. Reward: the change in what the trial has earned
    (locustjump.envs.trials); info["fitness"] is the stage's fitness of the trial so
    far, and at the end of an episode it is the fitness `evaluate` gives the nominal
    world (with worlds.count = 1; with more, evaluate reports the worst world).
    An episode is truncated at the trial's length, and terminated early where the
    robust fitness can no longer change (take-off: S_y fell below 0.5; continuous:
    overturned; short of a later physics failure, which evaluate would score NaN)
    or the physics failed (info["failed"], reward 0, fitness NaN).
    start_noise (rad): each reset moves the hind joints by a uniform draw from
    [-start_noise, start_noise], from the generator reset(seed=) seeds;
    options={"start_offset": x} sets it exactly.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": round(1.0 / CONTROL_DT)}

    def __init__(
        self,
        stage: str = "takeoff",
        config=None,
        overrides=(),
        takeoff_genome=None,
        start_noise: float = 0.0,
        render_mode: str | None = None,
        camera: str = "track",
    ):
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        start_noise = abs(check_offset(start_noise, "start_noise")) if start_noise else 0.0
        self.cfg = resolve_config(config, overrides)
        self.creature = creature_mod.build(self.cfg.physics)
        self._phys = SinglePhysics(self.creature)
        self.trials = Trials(
            self.cfg, check_stage(stage), self.creature, self._phys, takeoff_genome_for(stage, takeoff_genome)
        )
        self.observation_space = observation_space()
        self.action_space = action_space()
        self._started = False
        self.start_noise = start_noise
        self.render_mode = render_mode
        self.camera = camera
        self._render = contextlib.ExitStack()
        self._renderer = None
        self._rows = np.zeros(1, dtype=np.intp)

    @property
    def trajectory(self):
        """The trial so far (samples up to the current one are filled), live: the next
        reset clears it. Its choice field is the lower ANN in charge only in a landing
        trial (0 take-off, then 1); elsewhere the agent drives the joints and it is 0."""
        return self.trials.traj

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        offset = _offset(self.np_random, self.start_noise, options)
        obs = self.trials.reset(self._rows, np.array([offset]))
        self._started = True
        return obs[0], self._info()

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        if self.trials.k[0] >= self.trials.steps:
            raise RuntimeError("the trial is over: call reset()")
        obs, reward, term, trunc, _ = self.trials.step(self._rows, check_actions(action, None)[None])
        if term or trunc:
            self._started = False
        return obs[0], float(reward[0]), bool(term[0]), bool(trunc[0]), self._info()

    def _info(self) -> dict:
        t = self.trials
        return {"fitness": float(t.earned[0]), "step": int(t.k[0]), "failed": bool(t.traj.failed[0])}

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from locustjump.report import render

            self._renderer = self._render.enter_context(render.renderer(self.creature.model))
        self._renderer.update_scene(self._phys.data, camera=self.camera)
        return self._renderer.render().copy()

    def close(self):
        self._render.close()
        self._renderer = None


class LocustVectorEnv(gym.vector.VectorEnv):
    """num_envs trials of a stage in one mujoco.batch, stepped together; each resets
    on the step after its episode ends (Gymnasium's next-step autoreset).
    Everything else as LocustEnv; nthread: physics threads (0: every core)."""

    metadata = {"autoreset_mode": gym.vector.AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int,
        stage: str = "takeoff",
        config=None,
        overrides=(),
        takeoff_genome=None,
        start_noise: float = 0.0,
        nthread: int = 0,
        render_mode: str | None = None,
    ):
        import os

        if not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be an integer of at least 1, got {num_envs!r}")
        if render_mode is not None:
            raise ValueError(f"the vector environment does not render (render_mode None), got {render_mode!r}")
        start_noise = abs(check_offset(start_noise, "start_noise")) if start_noise else 0.0
        self.cfg = resolve_config(config, overrides)
        self.creature = creature_mod.build(self.cfg.physics)
        nthread = min(nthread or os.cpu_count() or 1, num_envs)
        phys = BatchPhysics(self.creature, num_envs, nthread)
        self.trials = Trials(
            self.cfg, check_stage(stage), self.creature, phys, takeoff_genome_for(stage, takeoff_genome)
        )
        self.num_envs = num_envs
        self.single_observation_space = observation_space()
        self.single_action_space = action_space()
        self.observation_space = observation_space(num_envs)
        self.action_space = action_space(num_envs)
        self.start_noise = start_noise
        self.render_mode = None
        self._all = np.arange(num_envs)
        self._needs_reset = np.zeros(num_envs, dtype=bool)
        self._obs = np.zeros((num_envs, N_SENSORS))
        self._rngs = None

    def _offsets(self, rows: np.ndarray, options) -> np.ndarray:
        return np.array([_offset(self._rngs[i], self.start_noise, options) for i in rows])

    def reset(self, *, seed=None, options=None):
        # one generator per locust, seeded as SyncVectorEnv seeds its environments
        # (seed + i, or a list of seeds), so that the two give the same episodes
        if isinstance(seed, int | np.integer) or seed is None:
            super().reset(seed=None if seed is None else int(seed))
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: expected one seed per environment ({self.num_envs}), got {len(seeds)}")
            super().reset(seed=seeds[0])
        if seed is not None or self._rngs is None:
            self._rngs = [gym.utils.seeding.np_random(s)[0] for s in seeds]
        self._obs[:] = self.trials.reset(self._all, self._offsets(self._all, options))
        self._needs_reset[:] = False
        return self._obs.copy(), self._info()

    def step(self, actions):
        if self._rngs is None:
            raise RuntimeError("call reset() before step()")
        actions = check_actions(actions, self.num_envs)
        reward = np.zeros(self.num_envs)
        term = np.zeros(self.num_envs, dtype=bool)
        trunc = np.zeros(self.num_envs, dtype=bool)
        again = np.flatnonzero(self._needs_reset)
        if len(again):
            self._obs[again] = self.trials.reset(again, self._offsets(again, None))
        go = np.flatnonzero(~self._needs_reset)
        if len(go):
            self._obs[go], reward[go], term[go], trunc[go], _ = self.trials.step(go, actions[go])
        self._needs_reset = term | trunc
        return self._obs.copy(), reward, term, trunc, self._info()

    def _info(self) -> dict:
        """Every locust's values, each with Gymnasium's mask of those that have one (all)."""
        t = self.trials
        info = {"fitness": t.earned.copy(), "step": t.k.copy(), "failed": t.traj.failed.copy()}
        return info | {f"_{k}": np.ones(self.num_envs, dtype=bool) for k in list(info)}
