"""PPO (Stable-Baselines3) on LocustJump/Takeoff-v0, beside the evolved take-offs.

    pip install -e '.[rl]'          # gymnasium and stable-baselines3 (PyTorch); CI does not
    python examples/ppo_takeoff.py --steps 1000000 --out ppo-takeoff
    python examples/ppo_takeoff.py --check ppo-takeoff   # the fidelity gate of the saved policy

Every --eval-every simulated control steps it replays the deterministic policy
in the nominal world and logs the stage's fitness and first jump to
OUT/progress.csv, so the curve can be set beside the RCGA's and CMA-ES's best
fitness against control steps (docs/results.md). The environment is the robust
preset's take-off: the same physics, trial and fitness the optimisers score.
Observations and rewards are normalised (VecNormalize): a take-off fitness is of
order 0.01, far below PPO's default scales.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path

try:
    import torch
    import torch._dynamo  # noqa: F401  (loads Triton's LLVM before OSMesa's: loaded after it, it crashes)
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize
except ImportError:
    sys.exit("this example needs stable-baselines3: pip install -e '.[rl]'")

import gymnasium as gym

import locustjump.envs  # noqa: F401  (registers the environments)
from locustjump import config, fidelity
from locustjump.metrics import jump_metrics

ENV_ID = "LocustJump/Takeoff-v0"


def evaluate_policy(model, vec_norm, env, full: bool = False) -> dict:
    """One deterministic episode in the nominal world: fitness and first jump (and
    the whole jump metrics if full)."""
    obs, info = env.reset(options={"start_offset": 0.0})
    done = False
    while not done:
        action, _ = model.predict(vec_norm.normalize_obs(obs[None]), deterministic=True)
        obs, _, term, trunc, info = env.step(action[0])
        done = term or trunc
    traj = env.unwrapped.trajectory
    m = jump_metrics(traj, env.unwrapped.creature.body_length, gravity=env.unwrapped.creature.model.opt.gravity)
    if full:
        return {"fitness": info["fitness"], **m}
    first = m["jumps"][0] if m["jumps"] else {"distance_bl": 0.0, "takeoff_speed_mps": 0.0}
    return {
        "fitness": info["fitness"],
        "first_jump_bl": first["distance_bl"],
        "takeoff_speed": first["takeoff_speed_mps"],
        "min_up": m["min_up"],
    }


class Progress(BaseCallback):
    def __init__(self, every: int, path: Path, vec_norm, env):
        super().__init__()
        self.every, self.path, self.vec_norm, self.env = every, path, vec_norm, env
        self.next = every
        self.start = time.perf_counter()
        with open(path, "w", newline="") as f:
            csv.writer(f).writerow(["control_steps", "fitness", "first_jump_bl", "takeoff_speed", "min_up", "wall_s"])

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next += self.every
            r = evaluate_policy(self.model, self.vec_norm, self.env)
            wall = time.perf_counter() - self.start
            with open(self.path, "a", newline="") as f:
                csv.writer(f).writerow([self.num_timesteps, *r.values(), round(wall, 1)])
            print(
                f"{self.num_timesteps:>9,} steps: fitness {r['fitness']:.5f}, first jump {r['first_jump_bl']:.2f} BL, "
                f"min S_y {r['min_up']:.2f} ({wall:.0f} s)",
                flush=True,
            )
        return True


def gate(model, vec_norm) -> None:
    """Replay the policy at the training timestep, half and a quarter of it, and
    judge it as `locustjump fidelity` judges an evolved take-off."""
    dt = config.load("robust").physics.timestep
    rows = {}
    for f in fidelity.FACTORS:
        env = gym.make(ENV_ID, overrides=[f"physics.timestep={dt / f!r}"])
        m = evaluate_policy(model, vec_norm, env, full=True)
        rows[f] = fidelity.summary(m)
        r = rows[f]
        print(
            f"dt/{f}: fitness {m['fitness']:.5f}, take-off {r['takeoff_speed_mps']:.3f} m/s, "
            f"first jump {r['first_jump_bl']:.3f} BL, min S_y {r['min_up']:.3f}"
        )
    fails = fidelity.failures("takeoff", rows)
    print("gate: pass" if not fails else "gate: FAIL: " + "; ".join(fails))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=1_000_000, help="simulated control steps to train for")
    ap.add_argument("--envs", type=int, default=8, help="parallel episodes per PPO rollout")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--start-noise", type=float, default=1e-3, help="rad: the start posture's spread in training")
    ap.add_argument("--eval-every", type=int, default=50_000)
    ap.add_argument("--out", type=Path, default=Path("ppo-takeoff"))
    ap.add_argument("--check", type=Path, metavar="OUT", help="gate the policy saved in OUT, and train nothing")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.check:
        vec = VecNormalize.load(str(args.check / "vecnormalize.pkl"), make_vec_env(ENV_ID, n_envs=1))
        gate(PPO.load(args.check / "model.zip", device="cpu"), vec)
        return
    args.out.mkdir(parents=True, exist_ok=False)  # never over a run that exists
    vec = make_vec_env(ENV_ID, n_envs=args.envs, seed=args.seed, env_kwargs={"start_noise": args.start_noise})
    vec = VecNormalize(vec, gamma=0.99)
    model = PPO("MlpPolicy", vec, seed=args.seed, n_steps=512, batch_size=256, verbose=0, device="cpu")
    progress = Progress(args.eval_every, args.out / "progress.csv", vec, gym.make(ENV_ID))
    model.learn(total_timesteps=args.steps, callback=progress)
    model.save(args.out / "model.zip")
    vec.save(str(args.out / "vecnormalize.pkl"))
    final = evaluate_policy(model, vec, gym.make(ENV_ID))
    print("final:", {k: round(v, 5) for k, v in final.items()})
    gate(model, vec)


if __name__ == "__main__":
    main()
