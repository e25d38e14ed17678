import numpy as np
import pytest

from locustjump import config
from locustjump.config import CONTROL_DT
from locustjump.creature import Creature, load_model


@pytest.fixture(scope="session")
def cfg():
    return config.load("tiny")


@pytest.fixture(scope="session")
def creature(cfg):
    return Creature.from_model(load_model(cfg.physics.timestep))


@pytest.fixture()
def rng():
    return np.random.default_rng(12345)


def scripted_extension(sub, phi1_deg, phi2_deg, steps=100, start=10, rate_deg=10.0, model=None):
    """Open-loop take-off: from `start`, the hind femur and tibia move toward the given
    angles at the rate limit; returns the trajectory of a single MjData run."""
    from reference import up_row

    from locustjump.backends.reference import SinglePhysics
    from locustjump.metrics import Trajectory
    from locustjump.rollout import record

    m = model if model is not None else load_model(CONTROL_DT / sub)
    cr = Creature.from_model(m)
    phys = SinglePhysics(cr)
    phys.reset()
    traj = Trajectory.empty(1, steps, CONTROL_DT)
    record(traj, 0, cr, phys.qpos, phys.qvel, phys.sensordata, up_row(phys.qpos[:, 3:7]))
    cmd = np.zeros(5)
    target = np.deg2rad([0, 0, 0, phi1_deg, phi2_deg])
    rate = np.deg2rad(rate_deg)
    for k in range(steps):
        if k >= start:
            cmd = cmd + np.clip(target - cmd, -rate, rate)
        phys.ctrl[0, cr.ctrl_joint[:, 0]] = cmd
        phys.ctrl[0, cr.ctrl_joint[:, 1]] = cmd
        phys.step(None)
        record(traj, k + 1, cr, phys.qpos, phys.qvel, phys.sensordata, up_row(phys.qpos[:, 3:7]))
    return traj, cr
