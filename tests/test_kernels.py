"""The compiled kernels equal the numpy definitions bit for bit."""

import numpy as np
import pytest
from reference import advance_command, observe, to_delta, up_row

from locustjump import controllers as C
from locustjump import kernels
from locustjump.backends import UNSTABLE_WARNINGS
from locustjump.metrics import Trajectory
from locustjump.rollout import record


def random_state(creature, n, rng):
    nq = creature.model.nq
    qpos = rng.normal(size=(n, nq))
    qpos[:, 3:7] /= np.linalg.norm(qpos[:, 3:7], axis=1, keepdims=True)
    qpos[: n // 3, 2] = -np.abs(qpos[: n // 3, 2])  # below the floor: H is held at 0
    sens = np.abs(rng.normal(size=(n, creature.model.nsensordata))) * 3.0
    sens[rng.uniform(size=sens.shape) < 0.4] = 0.0  # feet in the air
    return qpos, rng.normal(size=(n, creature.model.nv)), sens


@pytest.mark.parametrize("n", [1, 25])
def test_record_and_observe_match_numpy(creature, n):
    rng = np.random.default_rng(n)
    qpos, qvel, sens = random_state(creature, n, rng)
    traj = Trajectory.empty(n, 3, 1 / 120)
    tilt = np.empty((n, 3))
    record(traj, 2, creature, qpos, qvel, sens, tilt)
    assert np.array_equal(tilt, up_row(qpos[:, 3:7]))
    assert np.array_equal(traj.pos[:, 2], qpos[:, 0:3]) and np.array_equal(traj.vel[:, 2], qvel[:, 0:3])
    assert np.array_equal(traj.com_vel[:, 2], sens[:, creature.com_adr : creature.com_adr + 3])
    assert np.array_equal(traj.up[:, 2], tilt[:, 2])
    want_angles = (qpos[:, creature.qpos_joint[:, 0]] + qpos[:, creature.qpos_joint[:, 1]]) * 0.5
    assert np.array_equal(traj.angles[:, 2], want_angles)
    assert np.array_equal(traj.contacts[:, 2], sens[:, creature.ground_adr].astype(np.int32))
    assert not traj.pos[:, [0, 1, 3]].any()  # only sample 2 was written

    obs = np.empty((n, 12))
    kernels.observe(traj.angles[:, 2], qpos, sens, creature.touch_adr, tilt, creature.body_length, obs)
    touch = sens[:, creature.touch_adr].sum(axis=2)
    want = observe(traj.angles[:, 2], qpos[:, 2], qpos[:, 3:7], touch, creature.body_length)
    assert np.array_equal(obs, want)
    assert set(np.unique(obs[:, 9:11])) <= {0.0, 1.0}


@pytest.mark.parametrize("n", [1, 25, 50])
def test_lower_net_step_matches_numpy(creature, n):
    """MLP.output_tanh then the act kernel == MLP, to_delta, advance_command."""
    rng = np.random.default_rng(100 + n)
    lay = C.lower_layout()
    lo, hi = lay.bounds(5.0, (0.2, 5.0))
    g = rng.uniform(lo, hi, size=(n, lay.size))
    net = C.MLP.from_genomes(g, lay)
    max_delta = np.deg2rad([2.0, 2.0, 2.0, 10.0, 10.0])
    cmd_np = rng.uniform(creature.joint_low, creature.joint_high, size=(n, 5))
    cmd_k = cmd_np.copy()
    ctrl = np.zeros((n, creature.model.nu))
    for step in range(40):  # long enough to reach the joint limits
        x = rng.normal(size=(n, 12)) * 2.0
        advance_command(cmd_np, to_delta(net(x), max_delta), creature.joint_low, creature.joint_high)
        out = net.output_tanh(x, np.empty((n, lay.n_hidden)), np.empty((n, 5)))
        kernels.act(out, max_delta, creature.joint_low, creature.joint_high, cmd_k, ctrl, creature.ctrl_joint)
        assert np.array_equal(cmd_k, cmd_np), step
        assert np.array_equal(ctrl[:, creature.ctrl_joint[:, 0]], cmd_np)
        assert np.array_equal(ctrl[:, creature.ctrl_joint[:, 1]], cmd_np)
    assert np.any(cmd_np == creature.joint_low) or np.any(cmd_np == creature.joint_high)


def test_unstable_flags_watched_warnings_and_non_finite_state():
    n, nq = 5, 17
    warning = np.zeros((n, 7, 2), dtype=np.int32)
    qpos = np.zeros((n, nq))
    warning[1, UNSTABLE_WARNINGS[0], 1] = 1
    warning[2, 0, 1] = 3  # mjWARN_INERTIA: not watched
    qpos[3, 9] = np.nan
    qpos[4, 0] = np.inf
    out = kernels.unstable(warning, UNSTABLE_WARNINGS, qpos, np.zeros(n, dtype=bool))
    assert out.tolist() == [False, True, False, True, True]
