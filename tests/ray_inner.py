"""Run by test_ray.py inside `unshare --net` (only loopback). Not collected on its own."""

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from locustjump import config, creature, experiments
from locustjump.backends.batch import BatchBackend
from locustjump.backends.reference import ReferenceBackend
from locustjump.optim import rcga

TMP = Path(os.environ.get("LOCUSTJUMP_RAY_TMP", "/tmp/locustjump-ray"))


def _only_loopback():
    names = [n for _, n in socket.if_nameindex()]
    return names == ["lo"]


@pytest.fixture(scope="session")
def head():
    assert _only_loopback(), "must run inside a private network namespace"
    TMP.mkdir(parents=True, exist_ok=True)
    # ray writes a generated token to ~/.ray/auth_token: point HOME at the test folder
    token = TMP / ".ray" / "auth_token"
    os.environ.update(RAY_AUTH_MODE="token", RAY_USAGE_STATS_ENABLED="0")
    os.environ.pop("RAY_AUTH_TOKEN_PATH", None)
    res = subprocess.run(
        ["ray", "get-auth-token", "--generate"], capture_output=True, text=True, env=dict(os.environ, HOME=str(TMP))
    )
    assert res.returncode == 0 and token.read_text().strip(), res.stderr
    os.environ["RAY_AUTH_TOKEN_PATH"] = str(token)
    port = 6390
    start = subprocess.run(
        [
            "ray",
            "start",
            "--head",
            "--node-ip-address=127.0.0.1",
            f"--port={port}",
            "--num-cpus=4",
            "--include-dashboard=false",
            "--disable-usage-stats",
            f"--temp-dir=/tmp/ljray-{os.getpid()}",
        ],  # short: socket paths
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert start.returncode == 0, start.stderr[-2000:]
    address = f"127.0.0.1:{port}"
    import ray

    ray.init(address=address, log_to_driver=False)
    yield address
    ray.shutdown()
    subprocess.run(["ray", "stop", "--force"], capture_output=True, timeout=120)


@pytest.fixture(scope="session")
def setup():
    cfg = config.load("tiny")
    cr = creature.build(cfg.physics)
    lower = experiments.layout(cfg, "takeoff")
    lo, hi = lower.init_bounds(cfg.controller.init_bound, cfg.controller.temperature_bounds)
    g = rcga.make_rng(7).uniform(lo, hi, size=(2, lower.size))
    return cfg, cr, {"takeoff": g[0], "landing": g[1]}


class _Pool:
    """The shared RayBackend, made on first use and again after free_cpus closed it,
    so that the tests pass in any order."""

    backend = None

    def close(self):
        if self.backend is not None:
            self.backend.close()
            self.backend = None


@pytest.fixture(scope="session")
def pool(head):
    p = _Pool()
    yield p
    p.close()


@pytest.fixture()
def ray_backend(head, setup, pool):
    from locustjump.backends.ray_backend import RayBackend

    if pool.backend is None:
        pool.backend = RayBackend(setup[1], address=head)
    return pool.backend


@pytest.fixture()
def free_cpus(pool):
    """Every CPU of the head free, for a test that starts workers of its own."""
    pool.close()


@pytest.mark.parametrize("stage", ["takeoff", "landing", "compose"])
def test_reference_equals_batch_equals_ray(setup, ray_backend, stage):
    cfg, cr, frozen = setup
    exp = experiments.make(cfg, stage, frozen)
    lo, hi = exp.init_bounds(cfg)
    g = rcga.make_rng(3).uniform(lo, hi, size=(7, exp.layout.size))
    f_ref, _ = ReferenceBackend(cr).evaluate(exp, g)
    f_batch, _ = BatchBackend(cr).evaluate(exp, g)
    f_ray, t_ray = ray_backend.evaluate(exp, g)
    assert np.array_equal(f_ref, f_batch) and np.array_equal(f_batch, f_ray)
    assert t_ray.pos.shape[0] == 7


def test_a_worker_killed_mid_generation_is_rerun(setup, ray_backend):
    import dataclasses

    import ray

    cfg, cr, frozen = setup
    exp = dataclasses.replace(experiments.make(cfg, "compose", frozen), steps=1500)  # seconds of work per actor
    lo, hi = exp.init_bounds(cfg)
    g = rcga.make_rng(4).uniform(lo, hi, size=(8, exp.layout.size))
    expected, _ = BatchBackend(cr).evaluate(exp, g)
    before = ray_backend.restarts
    victim = ray_backend.workers[0]
    out = {}
    t = threading.Thread(target=lambda: out.update(result=ray_backend.evaluate(exp, g)))
    t.start()
    time.sleep(0.5)  # the generation is under way
    ray.kill(victim)
    t.join(timeout=600)
    assert np.array_equal(out["result"][0], expected)
    assert ray_backend.restarts == before + 1


def test_workers_need_no_model_file(head, setup, free_cpus, tmp_path):
    """The actors get the compiled model itself: a custom model file may exist on the
    driver alone, and may even be gone once the creature is built."""
    import shutil

    from locustjump.backends.ray_backend import RayBackend

    cfg, _, frozen = setup
    model = tmp_path / "driver_only_locust.xml"
    shutil.copy(creature.model_path(), model)
    cr = creature.build(config.PhysicsConfig(timestep=cfg.physics.timestep, model_file=str(model)))
    model.unlink()
    exp = experiments.make(cfg, "landing", frozen)
    lo, hi = exp.init_bounds(cfg)
    g = rcga.make_rng(5).uniform(lo, hi, size=(5, exp.layout.size))
    backend = RayBackend(cr, address=head)
    try:
        f_ray, _ = backend.evaluate(exp, g)
    finally:
        backend.close()
    assert np.array_equal(f_ray, BatchBackend(cr).evaluate(exp, g)[0])


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "locustjump.cli", *map(str, args)], capture_output=True, text=True, timeout=600
    )


def test_training_through_ray_equals_batch(head, free_cpus, tmp_path):
    common = ["train", "takeoff", "--preset", "tiny", "--set", "ga.generations=3", "--quiet"]
    a = _cli(*common, "--backend", "batch", "--out", tmp_path / "batch")
    b = _cli(*common, "--backend", "ray", "--set", f'eval.ray_address="{head}"', "--out", tmp_path / "ray")
    assert a.returncode == 0, a.stderr
    assert b.returncode == 0, b.stderr
    for f in ("metrics.csv", "best_genome.npy"):
        assert (tmp_path / "batch" / "takeoff" / f).read_bytes() == (tmp_path / "ray" / "takeoff" / f).read_bytes()


def test_a_client_without_the_token_is_refused(head):
    env = dict(os.environ, RAY_AUTH_TOKEN="not-the-token")
    env.pop("RAY_AUTH_TOKEN_PATH", None)
    code = f"import ray; ray.init(address='{head}', log_to_driver=False); print('CONNECTED', ray.cluster_resources())"
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=180)
    assert res.returncode != 0 and "CONNECTED" not in res.stdout
