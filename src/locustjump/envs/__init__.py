"""Gymnasium environments, registered on import:

    import gymnasium as gym
    import locustjump.envs

    env = gym.make("LocustJump/Takeoff-v0")
    envs = gym.make_vec("LocustJump/Takeoff-v0", num_envs=50, vectorization_mode="vector_entry_point")

Takeoff-v0, Landing-v0 (a frozen take-off, the pretrained one unless
takeoff_genome= is given, runs inside reset) and Continuous-v0 (3000 steps,
the compose stage's fitness, the agent driving the joints). Keyword arguments
as locustjump.envs.locust.LocustEnv: config (a preset name or a Config; the
robust preset by default), overrides, start_noise, render_mode.
EvolvedAgent drives an environment with evolved controllers, as `evaluate` does.
"""

from __future__ import annotations

try:
    import gymnasium as gym
except ImportError:  # an optional extra
    raise ImportError("locustjump.envs needs Gymnasium: pip install 'locustjump[gym]'") from None

from locustjump.envs.agents import EvolvedAgent
from locustjump.envs.locust import LocustEnv, LocustVectorEnv

STAGE_OF_ENV = {"Takeoff-v0": "takeoff", "Landing-v0": "landing", "Continuous-v0": "compose"}

for _name, _stage in STAGE_OF_ENV.items():
    _id = f"LocustJump/{_name}"
    if _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point="locustjump.envs.locust:LocustEnv",
            vector_entry_point="locustjump.envs.locust:LocustVectorEnv",
            kwargs={"stage": _stage},
        )

__all__ = ["EvolvedAgent", "LocustEnv", "LocustVectorEnv", "STAGE_OF_ENV"]
