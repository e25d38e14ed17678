"""`locustjump bench`: evaluation speed against the physics limit, measured side by side.

(a) physics limit: MuJoCo's own C rollout (Batch.rollout) replaying, open loop, the
    controls the closed loop produced, same substeps, every core;
(b) closed loop: the project's batch backend (ANN + physics);
(c) naive: one MjData, one ANN call per individual per step (the reference backend).
(d) profile: MuJoCo's own timers (MjData.timer) over one shipped compose trial, in
    the default physics and in the old one (implicitfast at 1/480 s), per physics
    step and per control step.
`locustjump bench --backend warp` (warp_profile) instead: the warp backend's closed
loops, with the controller on the host and on the device, against MuJoCo Warp's own
open-loop stepping of the same controls, against the number of worlds.
Each is repeated and the median reported. (a) and (b) alternate, back to back, and
ratio_to_limit is the median of the per-pair ratios: a shared machine's slow spells
then hit both sides of a ratio alike.
"""

from __future__ import annotations

import collections
import dataclasses
import os
import statistics
import time

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from locustjump import backends, creature, evaluate, experiments, optim, train
from locustjump import config as config_mod
from locustjump.backends.batch import BatchBackend, BatchPhysics
from locustjump.backends.reference import ReferenceBackend, SinglePhysics
from locustjump.config import STAGES
from locustjump.optim import rcga
from locustjump.optim.rcga import GAParams
from locustjump.rollout import run_loop


class RecordingBatch(BatchPhysics):
    """Batch physics that logs the controls applied at every control step."""

    def reset(self):
        super().reset()
        self.ctrl_log = []

    def step(self, ids):
        self.ctrl_log.append(self.ctrl.copy())
        return super().step(ids)


WARP_WORLDS = (1024, 4096, 16384, 65536)  # bench --backend warp: sizes that fill a GPU


def warp_profile(worlds=WARP_WORLDS, steps: int = 50, repeats: int = 3, device: str = "") -> dict:
    """Control steps per second of the warp backend's two closed loops over n worlds of
    random take-off controllers, for each n in worlds: the controller on the host
    (rollout.run_loop over copies of the state) and on the device (warp_loop), against
    MuJoCo Warp's open-loop replay of the controls the host loop applied (the same
    captured substeps, no observation, no ANN, no copies back); timed in alternation,
    medians of the per-round ratios."""
    from locustjump.backends import warp_loop
    from locustjump.backends.warp_backend import WarpPhysics, device_label

    class Recording(WarpPhysics):  # logs the controls the loop applied, to replay them open loop
        log = None

        def step(self, ids):
            if self.log is not None:
                self.log.append(self.ctrl.astype(np.float32))
            return super().step(ids)

    cfg = config_mod.load()
    cr = creature.build(cfg.physics)
    exp = experiments.make(cfg, "takeoff")
    rows = []
    for n in worlds:
        phys = Recording(cr, n, device)  # one size's device memory at a time
        policy = exp.policy(_genomes(exp, cfg, np.random.default_rng(n), n))

        def host(phys=phys, n=n, policy=policy):  # WarpBackend.rollout, eval.control = "host"
            phys.reset()
            run_loop(phys, cr, policy, n, steps)

        def on_device(phys=phys, n=n, policy=policy):  # eval.control = "device"
            phys.reset()
            warp_loop.run_device_loop(phys, cr, policy, n, steps)

        phys.log = []
        host()  # warm-up (the graph captured), and the controls to replay
        controls, phys.log = phys.log, None
        on_device()  # warm-up: its graph captured

        def open_loop(phys=phys, controls=controls):
            phys.reset()
            phys.open_loop(controls)

        loops = (open_loop, host, on_device)
        times = {fn: [] for fn in loops}
        for r in range(repeats):
            for fn in loops[r % 3 :] + loops[: r % 3]:  # each first in turn
                times[fn].append(_timed(fn))
        t_open, t_host, t_device = (times[fn] for fn in loops)

        def ratio(a, b):
            return statistics.median([x / y for x, y in zip(a, b, strict=True)])

        rows.append(
            {
                "worlds": n,
                "host_loop_steps_per_s": n * steps / statistics.median(t_host),
                "device_loop_steps_per_s": n * steps / statistics.median(t_device),
                "open_loop_steps_per_s": n * steps / statistics.median(t_open),
                "host_ratio_to_open_loop": ratio(t_open, t_host),
                "device_ratio_to_open_loop": ratio(t_open, t_device),
                "device_over_host": ratio(t_host, t_device),
            }
        )
    return {"device": device_label(device), "steps": steps, "repeats": repeats, "rows": rows}


def _compose_experiment(cfg, steps: int, seed: int = 0):
    lower = experiments.layout(cfg, "takeoff")
    lo, hi = lower.init_bounds(cfg.controller.init_bound, cfg.controller.temperature_bounds)
    rng = rcga.make_rng(seed)
    frozen = rng.uniform(lo, hi, size=(2, lower.size))
    exp = experiments.make(cfg, "compose", {"takeoff": frozen[0], "landing": frozen[1]})
    return dataclasses.replace(exp, steps=steps), rng


def _genomes(exp, cfg, rng, n):
    lo, hi = exp.init_bounds(cfg)
    return rng.uniform(lo, hi, size=(n, exp.layout.size))


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def physics_limit(cr, controls: np.ndarray, nthread: int):
    """A function that runs the open-loop C rollout of controls (n, steps, nu)."""
    n, steps, nu = controls.shape
    per_substep = np.repeat(controls, cr.substeps, axis=1)
    b = mjbatch.Batch(cr.model, nsim=n, nthread=nthread)
    out = {"qpos": np.empty((n, steps * cr.substeps, cr.model.nq))}

    def go():
        b.reset()
        b.rollout(steps * cr.substeps, control=per_substep, record=("qpos",), out=out)

    return go


def _timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def paired_times(cr, backend, policy, n: int, steps: int, repeats: int) -> tuple[list, list]:
    """Seconds of (a) the physics limit and (b) the closed loop, timed in alternation,
    back to back, so that a slow spell of a shared machine hits both alike."""
    rec = RecordingBatch(cr, n, 1)
    rec.reset()
    run_loop(rec, cr, policy, n, steps)
    limit = physics_limit(cr, np.stack(rec.ctrl_log, axis=1), os.cpu_count() or 1)

    def closed():
        backend.rollout(policy, n, steps)

    closed(), limit()  # warm-up: batches built, kernels compiled
    t_limit, t_closed = [], []
    for r in range(repeats):  # a-b, b-a, a-b, ...: neither side always runs first
        if r % 2:
            t_closed.append(_timed(closed))
            t_limit.append(_timed(limit))
        else:
            t_limit.append(_timed(limit))
            t_closed.append(_timed(closed))
    return t_limit, t_closed


def measure(cfg, n: int, steps: int, repeats: int, naive: bool = True) -> dict:
    """(a), (b) and (c) on generation-0 compose controllers; ratio_to_limit is the
    median of the per-pair ratios of paired_times()."""
    cr = creature.build(cfg.physics)
    exp, rng = _compose_experiment(cfg, steps)
    g = _genomes(exp, cfg, rng, n)
    policy = exp.policy(g)
    backend = BatchBackend(cr, nthread=cfg.eval.nthread)
    t_limit, t_closed = paired_times(cr, backend, policy, n, steps, repeats)
    ratios = [a / b for a, b in zip(t_limit, t_closed, strict=True)]
    out = {
        "population": n,
        "steps": steps,
        "repeats": repeats,
        "cores": os.cpu_count() or 1,
        "physics_limit_steps_per_s": n * steps / statistics.median(t_limit),
        "closed_loop_steps_per_s": n * steps / statistics.median(t_closed),
        "ratio_to_limit": statistics.median(ratios),
        "ratio_per_repeat": ratios,
    }
    if naive:
        ref = ReferenceBackend(cr)
        t_naive = _median_time(lambda: ref.rollout(policy, n, steps), max(1, repeats // 2))
        out["naive_steps_per_s"] = n * steps / t_naive
        out["speedup_vs_naive"] = out["closed_loop_steps_per_s"] / out["naive_steps_per_s"]
    return out


def generation_time(cfg, n: int, steps: int, repeats: int) -> float:
    cr = creature.build(cfg.physics)
    exp, rng = _compose_experiment(cfg, steps)
    g = _genomes(exp, cfg, rng, n)
    backend = BatchBackend(cr, nthread=cfg.eval.nthread)
    backend.evaluate(exp, g)
    return _median_time(lambda: backend.evaluate(exp, g), repeats)


def linearity(xs, ts) -> dict:
    """How linear t(x) is: the cost per unit of x at each size, and the spread of
    those costs (max / min; 1.0 is exactly proportional), plus a least-squares line."""
    xs, ts = np.asarray(xs, float), np.asarray(ts, float)
    b, a = np.polyfit(xs, ts, 1)
    per = ts / xs
    return {
        "x": xs.tolist(),
        "seconds": ts.tolist(),
        "seconds_per_unit": per.tolist(),
        "per_unit_spread": float(per.max() / per.min()),
        "slope_s": float(b),
        "intercept_s": float(a),
    }


OLD_PHYSICS = {"timestep": 1.0 / 480.0, "integrator": "implicitfast"}  # before issue 13
PROFILED = ("STEP", "FORWARD", "POSITION", "POS_COLLISION", "VELOCITY", "ACTUATION", "CONSTRAINT", "ADVANCE")


def physics_profile(physics, steps: int = 600) -> dict:
    """MuJoCo's timers over the first `steps` control steps of the shipped compose
    trial in `physics`: microseconds per physics step of each timer (RK4 runs four
    forward passes per step), and of the whole step per control step."""
    cfg, genomes, _ = evaluate.load_pretrained()
    cfg = dataclasses.replace(cfg, physics=physics)
    cr = creature.build(physics)
    exp = experiments.make(cfg, "compose", {s: genomes[s] for s in experiments.needs("compose")})
    phys = SinglePhysics(cr)
    phys.reset()
    for t in phys.data.timer:  # reset() runs a forward pass: count only the trial
        t.duration, t.number = 0.0, 0
    run_loop(phys, cr, exp.policy(genomes["compose"][None]), 1, steps)
    n_step = phys.data.timer[mujoco.mjtTimer.mjTIMER_STEP].number
    per = {
        name: phys.data.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{name}")].duration * 1e6 / n_step for name in PROFILED
    }
    return {
        "timestep": physics.timestep,
        "integrator": physics.integrator,
        "substeps": cr.substeps,
        "us_per_physics_step": per,
        "us_per_control_step": per["STEP"] * cr.substeps,
    }


def paper_control_steps(cfg) -> int:
    """Control steps a run of cfg evaluates: every stage, every generation, the
    elites only once (the optimiser knows their fitness)."""
    params = GAParams.from_config(cfg.ga)
    return sum(params.evaluations(cfg.generations(s)) * getattr(cfg, s).steps for s in STAGES)


def run(repeats: int = 5, quick: bool = False, check_generations: int = 20, progress=None) -> dict:
    """The whole benchmark; progress(message) hears of each part as it ends."""
    cfg = config_mod.load("paper")
    say = progress or (lambda msg: None)
    steps = 300 if quick else cfg.compose.steps
    say(f"[bench] a/b/c at population 50, {steps} steps, {repeats} repeats")
    head = measure(cfg, 50, steps, repeats)
    say(f"[bench] {head}")
    pops = (50, 200) if quick else (50, 200, 1000)
    lengths = (100, 300) if quick else (100, 1000, 3000)
    pop_t = [generation_time(cfg, p, 300, max(1, repeats // 2)) for p in pops]
    say(f"[bench] generation time vs population {pops} at 300 steps: {pop_t}")
    len_t = [generation_time(cfg, 50, s, max(1, repeats // 2)) for s in lengths]
    say(f"[bench] generation time vs episode length {lengths} at population 50: {len_t}")
    total = paper_control_steps(cfg)
    estimate = total / head["closed_loop_steps_per_s"]
    out = dict(head)
    out["scaling_population"] = linearity(pops, pop_t)
    out["scaling_episode_length"] = linearity(lengths, len_t)
    out["paper_control_steps"] = total
    out["paper_estimate_s"] = estimate
    # alternated, so that slow spells of a shared machine hit both alike
    old_physics = dataclasses.replace(cfg.physics, **OLD_PHYSICS)
    runs_ = [(physics_profile(cfg.physics), physics_profile(old_physics)) for _ in range(3)]
    new = min((r[0] for r in runs_), key=lambda r: r["us_per_control_step"])  # the least disturbed run
    old = min((r[1] for r in runs_), key=lambda r: r["us_per_control_step"])
    out["profile"] = {
        "default": new,
        "old": old,
        "cost_ratio": statistics.median([a["us_per_control_step"] / b["us_per_control_step"] for a, b in runs_]),
    }
    say(
        f"[bench] profile: {new['us_per_control_step']:.0f} us per control step, "
        f"old physics {old['us_per_control_step']:.0f}"
    )
    if check_generations:
        cr = creature.build(cfg.physics)
        exp, rng = _compose_experiment(cfg, cfg.compose.steps)
        opt = train.strategy(cfg, exp)
        backend = backends.make(cfg.eval, cr)
        evaluated = 0

        def evaluate(genomes):
            nonlocal evaluated
            evaluated += len(genomes)
            return backend.evaluate(exp, genomes)[0]

        t = time.perf_counter()
        generations = optim.evolve(opt, opt.init(rcga.make_rng(1)), evaluate, check_generations)
        state, _ = collections.deque(generations, maxlen=1)[0]  # run them all; keep the last
        measured = time.perf_counter() - t
        n, steps = cfg.ga.population, cfg.compose.steps
        predicted = evaluated * steps / head["closed_loop_steps_per_s"]
        out["compose_generations_checked"] = check_generations
        out["compose_measured_s"] = measured
        out["compose_predicted_s"] = predicted
        out["compose_prediction_error"] = (measured - predicted) / predicted
        say(f"[bench] {check_generations} compose generations: measured {measured:.1f} s, predicted {predicted:.1f} s")
        # Evolved controllers move more than generation 0, and moving costs more
        # physics: is the gap physics, or the loop? (a) against (b) on them.
        t_limit, t_closed = paired_times(cr, backend, exp.policy(state.population), n, steps, 3)
        out["evolved_ratio_to_limit"] = statistics.median([a / b for a, b in zip(t_limit, t_closed, strict=True)])
        out["evolved_physics_limit_steps_per_s"] = n * steps / statistics.median(t_limit)
        out["paper_estimate_at_check_rate_s"] = total * measured / (evaluated * steps)
        say(f"[bench] evolved population: ratio_to_limit {out['evolved_ratio_to_limit']:.3f}")
    return out


def summary_lines(out: dict) -> list[str]:
    lines = [
        f"cores: {out['cores']}; population {out['population']}, {out['steps']} control steps, median of "
        f"{out['repeats']}",
        f"(a) physics limit (open-loop C rollout): {out['physics_limit_steps_per_s']:10.0f} control steps/s",
        f"(b) closed loop (batch backend):         {out['closed_loop_steps_per_s']:10.0f} control steps/s",
        f"(c) naive single-MjData loop:            {out['naive_steps_per_s']:10.0f} control steps/s",
        f"b/a = ratio_to_limit = {out['ratio_to_limit']:.3f}   b/c = speedup_vs_naive = {out['speedup_vs_naive']:.2f}",
    ]
    for key, what in (("scaling_population", "population"), ("scaling_episode_length", "episode length")):
        s = out[key]
        pairs = ", ".join(f"{int(x)}: {t:.2f} s" for x, t in zip(s["x"], s["seconds"], strict=True))
        lines.append(
            f"time per generation vs {what}: {pairs}; cost per unit varies by x{s['per_unit_spread']:.2f} (1.00 = "
            "exactly linear)"
        )
    lines.append(
        f"paper preset: {out['paper_control_steps']:,} control steps, estimated {out['paper_estimate_s'] / 3600:.2f} h"
    )
    if "profile" in out:
        pr = out["profile"]
        for key in ("default", "old"):
            p = pr[key]
            parts = ", ".join(f"{k.lower()} {v:.1f}" for k, v in p["us_per_physics_step"].items())
            lines.append(
                f"profile, {key} physics ({p['integrator']}, 1/{round(1 / p['timestep'])} s): "
                f"{p['us_per_control_step']:.0f} us per control step; per physics step, us: {parts}"
            )
        lines.append(f"physics cost per control step, default / old: x{pr['cost_ratio']:.2f} (median of 3 pairs)")
    if "compose_measured_s" in out:
        lines.append(
            f"check: {out['compose_generations_checked']} compose generations took {out['compose_measured_s']:.1f} s, "
            f"predicted {out['compose_predicted_s']:.1f} s ({100 * out['compose_prediction_error']:+.1f}%)"
        )
        lines.append(
            f"on the evolved population: physics limit {out['evolved_physics_limit_steps_per_s']:.0f} control steps/s, "
            f"ratio_to_limit {out['evolved_ratio_to_limit']:.3f}; paper preset at the check's rate: "
            f"{out['paper_estimate_at_check_rate_s'] / 3600:.2f} h"
        )
    return lines


def vector_env_profile(
    n: int = 50, steps: int = 200, repeats: int = 3, env_id: str = "LocustJump/Takeoff-v0", overrides=()
) -> dict:
    """Control steps per second of n locusts in LocustVectorEnv (one mujoco.batch, on
    one thread and on every core) against Gymnasium's SyncVectorEnv over n
    LocustEnv, on the same random actions, timed in alternation; medians."""
    import locustjump.envs  # noqa: F401, I001  (first: registers the environments, or says what to install)
    import gymnasium as gym

    if n < 1:
        raise ValueError(f"--num-envs must be at least 1, got {n}")
    threads = min(os.cpu_count() or 1, n)  # as LocustVectorEnv caps its threads
    kw = {"num_envs": n, "overrides": list(overrides)}
    envs = {
        "sync": gym.make_vec(env_id, vectorization_mode="sync", **kw),
        "batch_1_thread": gym.make_vec(env_id, vectorization_mode="vector_entry_point", nthread=1, **kw),
        f"batch_{threads}_threads": gym.make_vec(
            env_id, vectorization_mode="vector_entry_point", nthread=threads, **kw
        ),
    }
    actions = np.random.default_rng(0).uniform(-1.0, 1.0, (steps, n, 5))

    def go(env):
        env.reset(seed=0)
        for a in actions:
            env.step(a)

    times = {k: [] for k in envs}
    for env in envs.values():
        go(env)  # warm-up
    for r in range(repeats):
        order = list(envs) if r % 2 == 0 else list(reversed(envs))
        for k in order:
            times[k].append(_timed(lambda env=envs[k]: go(env)))
    for env in envs.values():
        env.close()
    rate = {k: n * steps / statistics.median(t) for k, t in times.items()}
    return {
        "env": env_id,
        "num_envs": n,
        "steps": steps,
        "repeats": repeats,
        "control_steps_per_s": rate,
        "ratio_to_sync": {k: rate[k] / rate["sync"] for k in rate if k != "sync"},
    }
