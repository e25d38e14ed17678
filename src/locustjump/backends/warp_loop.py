"""The control loop on the device: observe, choose, act, step and record as Warp kernels.

rollout.run_loop runs the controller on the host, which costs a copy of the state from
the device and of the controls to it every control step, and a host round trip that
stalls a GPU. Here one control step (the observation, the upper ANN's choice, the lower
ANN, the rate limit, the physics substeps, the failure check, the record of the state
and the reset of failed worlds) is one captured graph, replayed once a step: nothing
crosses to the host until the trial ends, when the trajectory is copied back once.

The same definitions as run_loop's (rollout.py and kernels.py), in the same float64
operations in the same order, no fused multiply-adds: the observation, the ANN's sums
input by input, the sigmoid as 0.5 * (1 + tanh(a / 2)), the rate limit and the
command's range, a failed world driven by nothing, kept at its last state and observed
in it. Only tanh (Warp's against numpy's) and atan2 may round differently, so a
trajectory agrees with the host loop's closely, not bit for bit (tests/test_warp.py). It covers the paper's locust's
policies (Single, Sequence, Composed); the steerable and goal-seeking ones run on the
host (supports).
"""

from __future__ import annotations

import numpy as np
import warp as wp

from locustjump import controllers as ctl
from locustjump.config import CONTROL_DT
from locustjump.creature import N_OBS, Creature
from locustjump.metrics import Trajectory
from locustjump.rollout import INTERRUPT

# No fused multiply-adds (CUDA's default): the sums round as the host loop's do
wp.set_module_options({"fuse_fp": False})

# choose's modes: what picks each world's lower ANN at step k
SINGLE, SEQUENCE, COMPOSED = 0, 1, 2
# How often the host waits for the device (control steps): a GPU queues graph launches
# ahead, and a Ctrl-C or a stop event is seen only between waits.
SYNC_EVERY = 64


def supports(policy, creature: Creature) -> bool:
    """Whether the device loop runs policy: the paper's locust (5 channels, 12 inputs),
    no turn command, no target to sense, no stand-up (controller.restore_steps), one
    landing cycle (landing.cycles)."""
    net = policy.nets[0]
    return (
        type(policy) in (ctl.Single, ctl.Sequence, ctl.Composed)
        and net.w1.shape[1] == N_OBS
        and np.asarray(policy.max_delta).size == ctl.N_JOINTS
        and policy.targets is None
        and policy.mirror == "none"
        and not getattr(policy, "restore_steps", 0)
        and getattr(policy, "cycle_steps", None) is None
    )


# The controller's arithmetic is float64, as the host loop's: float32 would saturate tanh
# at a tenth of the pre-activation (so that a compose's two outputs tie), and accumulate
# the command with float32's drift. It costs nothing beside the physics.
f64 = wp.float64
ZERO = wp.constant(f64(0.0))
HALF = wp.constant(f64(0.5))
ONE = wp.constant(f64(1.0))
TWO = wp.constant(f64(2.0))


@wp.func
def sigmoid_of_tanh(t: f64) -> f64:
    return HALF * (ONE + t)


@wp.kernel
def observe(
    qpos: wp.array2d(dtype=float),
    sens: wp.array2d(dtype=float),
    qpos_joint: wp.array2d(dtype=int),
    touch_adr: wp.array2d(dtype=int),
    body_len: f64,
    alive: wp.array(dtype=bool),
    obs: wp.array2d(dtype=f64),
):
    """obs (N, 12) <- joint angles, 1/(H/body_len + 1), tilt, foot contacts, bias
    (kernels.observe), of each world stepped (alive): one no longer stepped keeps the
    observation of the state it failed in, as the host loop's, whose copy it holds."""
    s = wp.tid()
    if not alive[s]:
        return
    n_joints = qpos_joint.shape[0]
    for j in range(n_joints):
        obs[s, j] = (f64(qpos[s, qpos_joint[j, 0]]) + f64(qpos[s, qpos_joint[j, 1]])) * HALF
    h = f64(qpos[s, 2])
    if h < ZERO:
        h = ZERO
    obs[s, n_joints] = ONE / (h / body_len + ONE)
    w, x, y, z = f64(qpos[s, 3]), f64(qpos[s, 4]), f64(qpos[s, 5]), f64(qpos[s, 6])
    obs[s, n_joints + 1] = TWO * (x * z - w * y)
    obs[s, n_joints + 2] = TWO * (y * z + w * x)
    obs[s, n_joints + 3] = ONE - TWO * (x * x + y * y)
    for f in range(touch_adr.shape[0]):
        force = f64(sens[s, touch_adr[f, 0]]) + f64(sens[s, touch_adr[f, 1]])
        contact = ZERO
        if force > ZERO:
            contact = ONE
        obs[s, n_joints + 4 + f] = contact
    obs[s, obs.shape[1] - 1] = ONE


@wp.kernel
def hidden_layer(
    step: wp.array(dtype=int),
    every: int,
    x: wp.array2d(dtype=f64),
    choice: wp.array(dtype=int),
    w1_a: wp.array3d(dtype=f64),
    inv_t_a: wp.array(dtype=f64),
    w1_b: wp.array3d(dtype=f64),
    inv_t_b: wp.array(dtype=f64),
    out: wp.array2d(dtype=f64),
):
    """out (N, H) <- tanh(0.5 * ((sum_i x_i w1_ih) * inv_t)), of net a, or b where
    choice is 1; only at steps k with k % every == 0 (every 1: each step)."""
    s, h = wp.tid()
    if step[0] % every != 0:
        return
    b = choice[s] == 1
    w1 = wp.where(b, w1_b, w1_a)
    acc = ZERO
    for i in range(x.shape[1]):
        acc += x[s, i] * w1[s, i, h]
    out[s, h] = wp.tanh(HALF * (acc * wp.where(b, inv_t_b[s], inv_t_a[s])))


@wp.kernel
def output_layer(
    step: wp.array(dtype=int),
    every: int,
    t_hidden: wp.array2d(dtype=f64),
    choice: wp.array(dtype=int),
    w2_a: wp.array3d(dtype=f64),
    b2_a: wp.array2d(dtype=f64),
    inv_t_a: wp.array(dtype=f64),
    w2_b: wp.array3d(dtype=f64),
    b2_b: wp.array2d(dtype=f64),
    inv_t_b: wp.array(dtype=f64),
    out: wp.array2d(dtype=f64),
):
    """out (N, O) <- tanh(0.5 * ((sum_h y_h w2_ho + b2_o) * inv_t)), y the hidden sigmoid."""
    s, o = wp.tid()
    if step[0] % every != 0:
        return
    b = choice[s] == 1
    w2 = wp.where(b, w2_b, w2_a)
    acc = ZERO
    for h in range(t_hidden.shape[1]):
        acc += sigmoid_of_tanh(t_hidden[s, h]) * w2[s, h, o]
    out[s, o] = wp.tanh(HALF * ((acc + wp.where(b, b2_b[s, o], b2_a[s, o])) * wp.where(b, inv_t_b[s], inv_t_a[s])))


@wp.kernel
def choose(
    step: wp.array(dtype=int),
    mode: int,
    handover_step: int,
    switch_every: int,
    t_upper: wp.array2d(dtype=f64),
    choice: wp.array(dtype=int),
    choice_rec: wp.array2d(dtype=wp.int8),
):
    """choice <- each world's lower ANN at step k (controllers' choose), recorded."""
    s = wp.tid()
    k = step[0]
    if mode == SEQUENCE:
        c = int(0)  # noqa: UP018 (Warp: a variable, changed below, not a constant)
        if k >= handover_step:
            c = 1
        choice[s] = c
    elif mode == COMPOSED:
        if k % switch_every == 0:
            c = int(0)  # noqa: UP018 (as above); a tie, or NaN, picks take-off
            if sigmoid_of_tanh(t_upper[s, 1]) > sigmoid_of_tanh(t_upper[s, 0]):
                c = 1
            choice[s] = c
    choice_rec[s, k] = wp.int8(choice[s])


@wp.kernel
def act(
    t_out: wp.array2d(dtype=f64),
    max_delta: wp.array(dtype=f64),
    low: wp.array(dtype=f64),
    high: wp.array(dtype=f64),
    ctrl_joint: wp.array2d(dtype=int),
    alive: wp.array(dtype=bool),
    cmd: wp.array2d(dtype=f64),
    ctrl: wp.array2d(dtype=float),
):
    """The rate-limited command, held in range, to the channel's actuators (kernels.act);
    a failed world's controls are zero."""
    s = wp.tid()
    for j in range(cmd.shape[1]):
        c = cmd[s, j] + (sigmoid_of_tanh(t_out[s, j]) * TWO - ONE) * max_delta[j]
        if c < low[j]:  # kernels.act's comparisons: a NaN passes both
            c = low[j]
        if c > high[j]:
            c = high[j]
        cmd[s, j] = c
        if not alive[s]:
            c = ZERO
        for side in range(ctrl_joint.shape[1]):
            ctrl[s, ctrl_joint[j, side]] = float(c)


@wp.kernel
def record(
    step: wp.array(dtype=int),
    ahead: int,
    qpos: wp.array2d(dtype=float),
    qvel: wp.array2d(dtype=float),
    sens: wp.array2d(dtype=float),
    qpos_joint: wp.array2d(dtype=int),
    ground_adr: int,
    com_adr: int,
    alive: wp.array(dtype=bool),
    pos: wp.array3d(dtype=float),
    vel: wp.array3d(dtype=float),
    com_vel: wp.array3d(dtype=float),
    up: wp.array2d(dtype=f64),
    yaw: wp.array2d(dtype=f64),
    angles: wp.array3d(dtype=f64),
    contacts: wp.array2d(dtype=int),
):
    """Sample k + ahead <- the state (kernels.record): its own values in float32, what is
    derived from them in float64, as the host loop's; a world no longer stepped repeats
    its last sample."""
    s = wp.tid()
    k = step[0] + ahead
    if not alive[s]:
        for d in range(3):
            pos[s, k, d] = pos[s, k - 1, d]
            vel[s, k, d] = vel[s, k - 1, d]
            com_vel[s, k, d] = com_vel[s, k - 1, d]
        up[s, k] = up[s, k - 1]
        yaw[s, k] = yaw[s, k - 1]
        for j in range(angles.shape[2]):
            angles[s, k, j] = angles[s, k - 1, j]
        contacts[s, k] = contacts[s, k - 1]
        return
    w, x, y, z = f64(qpos[s, 3]), f64(qpos[s, 4]), f64(qpos[s, 5]), f64(qpos[s, 6])
    up[s, k] = ONE - TWO * (x * x + y * y)
    yaw[s, k] = wp.atan2(TWO * (x * y + w * z), ONE - TWO * (y * y + z * z))
    for d in range(3):
        pos[s, k, d] = qpos[s, d]
        vel[s, k, d] = qvel[s, d]
        com_vel[s, k, d] = sens[s, com_adr + d]
    for j in range(qpos_joint.shape[0]):
        angles[s, k, j] = (f64(qpos[s, qpos_joint[j, 0]]) + f64(qpos[s, qpos_joint[j, 1]])) * HALF
    contacts[s, k] = int(sens[s, ground_adr])


@wp.kernel
def check(
    qpos: wp.array2d(dtype=float),
    qvel: wp.array2d(dtype=float),
    overflow: wp.array(dtype=int),
    overflow_bits: int,
    max_state: float,
    alive: wp.array(dtype=bool),
    failed: wp.array(dtype=bool),
    park: wp.array(dtype=bool),
):
    """A stepped world whose state is not finite or past max_state, or whose contacts or
    constraints overflowed, fails; park <- every world no longer stepped (WarpPhysics.step)."""
    s = wp.tid()
    if alive[s]:
        bad = (overflow[s] & overflow_bits) != 0
        for i in range(qpos.shape[1]):
            if not (wp.abs(qpos[s, i]) < max_state):  # NaN too
                bad = True
        for i in range(qvel.shape[1]):
            if not (wp.abs(qvel[s, i]) < max_state):
                bad = True
        if bad:
            alive[s] = False
            failed[s] = True
    park[s] = not alive[s]


@wp.kernel
def advance(step: wp.array(dtype=int)):
    step[0] = step[0] + 1


def run_device_loop(phys, cr: Creature, policy, n: int, steps: int, stop=None) -> Trajectory:
    """rollout.run_loop's trial on the device: phys (a WarpPhysics, reset and moved to
    its worlds' start) driven by policy (supports) for `steps` control steps."""
    if n != phys.n or not supports(policy, cr):
        raise ValueError(f"the device loop runs the paper's locust's policies over all {phys.n} worlds of its physics")
    with wp.ScopedDevice(phys.device):
        loop = _loop_for(phys, cr, policy, steps)
        loop.load(policy, cr.drive_of(np.asarray(policy.max_delta).size))
        loop.launch_record(0)
        loop.launch_observe()
        for k in range(steps):
            if k % SYNC_EVERY == 0:
                wp.synchronize_device()
                if INTERRUPT.is_set() or (stop is not None and stop.is_set()):
                    break
            wp.capture_launch(loop.graph)
        return loop.trajectory(steps)


def _shape_of(policy, steps: int) -> tuple:
    """What a captured control step is specific to, besides its physics."""
    upper = getattr(policy, "upper", None)
    mode = COMPOSED if upper is not None else SEQUENCE if isinstance(policy, ctl.Sequence) else SINGLE
    return (
        steps,
        mode,
        policy.nets[0].w1.shape[2],
        0 if upper is None else upper.w1.shape[2],
        getattr(policy, "handover_step", 0),
        getattr(policy, "switch_every", 1),
    )


def _loop_for(phys, cr: Creature, policy, steps: int) -> _Loop:
    """The physics' loop for this kind of trial: the last one is kept (a capture costs
    about as much as a hundred control steps of a few worlds on the CPU, and a stage's
    trials are all of one kind), and captured again when the physics' own arrays were
    replaced (WarpPhysics.set_worlds)."""
    key = _shape_of(policy, steps)
    loop = phys.loops.get(key)
    if loop is None or loop.physics_graph is not phys.graph:
        phys.loops.clear()  # one trial's buffers on the device at a time: a long trial's are large
        loop = phys.loops[key] = _Loop(phys, cr, key)
    return loop


class _Loop:
    """One kind of trial's device buffers and its captured control step."""

    def __init__(self, phys, cr: Creature, shape: tuple):
        steps, self.mode, hidden, upper_hidden, self.handover, self.switch_every = shape
        n = phys.n
        self.phys, self.cr, self.n, self.d = phys, cr, n, phys.d
        self.physics_graph = phys.graph
        n_in, n_out = N_OBS, ctl.N_JOINTS

        def net(n_hidden, n_outputs):
            return {
                "w1": wp.zeros((n, n_in, n_hidden), dtype=f64),
                "w2": wp.zeros((n, n_hidden, n_outputs), dtype=f64),
                "b2": wp.zeros((n, n_outputs), dtype=f64),
                "inv_t": wp.zeros(n, dtype=f64),
            }

        self.lower = (net(hidden, n_out), net(hidden, n_out))
        self.upper = net(upper_hidden, ctl.N_SELECT) if self.mode == COMPOSED else None
        i32 = np.int32
        self.qpos_joint = wp.array(cr.qpos_joint.astype(i32))
        self.touch_adr = wp.array(cr.touch_adr.astype(i32))
        self.ctrl_joint = wp.zeros((n_out, 2), dtype=int)
        self.max_delta = wp.zeros(n_out, dtype=f64)
        self.low = wp.zeros(n_out, dtype=f64)
        self.high = wp.zeros(n_out, dtype=f64)
        self.step = wp.zeros(1, dtype=int)
        self.obs = wp.zeros((n, n_in), dtype=f64)
        self.hidden = wp.zeros((n, hidden), dtype=f64)
        self.out = wp.zeros((n, n_out), dtype=f64)
        self.upper_hidden = wp.zeros((n, max(upper_hidden, 1)), dtype=f64)
        self.upper_out = wp.zeros((n, ctl.N_SELECT), dtype=f64)
        self.choice = wp.zeros(n, dtype=int)
        self.upper_choice = wp.zeros(n, dtype=int)  # the upper ANN is net "a" of its layers, always
        self.cmd = wp.zeros((n, n_out), dtype=f64)
        self.alive = wp.ones(n, dtype=bool)
        self.failed = wp.zeros(n, dtype=bool)
        self.park = wp.zeros(n, dtype=bool)
        self.traj = {
            "pos": wp.zeros((n, steps + 1, 3), dtype=float),
            "vel": wp.zeros((n, steps + 1, 3), dtype=float),
            "com_vel": wp.zeros((n, steps + 1, 3), dtype=float),
            "up": wp.zeros((n, steps + 1), dtype=f64),
            "yaw": wp.zeros((n, steps + 1), dtype=f64),
            "angles": wp.zeros((n, steps + 1, len(cr.qpos_joint)), dtype=f64),
            "contacts": wp.zeros((n, steps + 1), dtype=int),
            "choice": wp.zeros((n, max(steps, 1)), dtype=wp.int8),
        }
        wp.load_module(__name__, device=phys.device)
        phys.mjw.reset_data(phys.m, self.d, reset=self.park)  # no world: loads its masked kernels before the capture
        with wp.ScopedCapture() as cap:
            self.control_step()
        self.graph = cap.graph

    def load(self, policy, drive) -> None:
        """A trial's start: the policy's networks and output scaling, the buffers clean."""
        f = np.float64
        nets = list(policy.nets) * (3 - len(policy.nets))  # a Single's one net stands for both
        for dest, net in zip((*self.lower, self.upper), (*nets[:2], getattr(policy, "upper", None)), strict=True):
            if dest is None:
                continue
            dest["w1"].assign(net.w1.astype(f))
            dest["w2"].assign(net.w2.astype(f))
            dest["b2"].assign(net.b2.astype(f))
            dest["inv_t"].assign(net.inv_t[:, 0].astype(f))
        self.ctrl_joint.assign(drive.ctrl.astype(np.int32))
        self.max_delta.assign(np.asarray(policy.max_delta, dtype=f))
        self.low.assign(drive.low.astype(f))
        self.high.assign(drive.high.astype(f))
        for arr in (self.step, self.choice, self.upper_choice, self.cmd, self.failed, self.park, *self.traj.values()):
            arr.zero_()  # zero is the crouch, for the command
        self.alive.fill_(True)

    def launch_record(self, ahead: int) -> None:
        t = self.traj
        d = self.d
        wp.launch(
            record,
            dim=self.n,
            inputs=[self.step, ahead, d.qpos, d.qvel, d.sensordata, self.qpos_joint]
            + [int(self.cr.ground_adr), int(self.cr.com_adr), self.alive],
            outputs=[t["pos"], t["vel"], t["com_vel"], t["up"], t["yaw"], t["angles"], t["contacts"]],
        )

    def _net(self, every: int, x, choice, nets, hidden, out) -> None:
        (w1a, w2a, b2a, ita), (w1b, w2b, b2b, itb) = (tuple(n[k] for k in ("w1", "w2", "b2", "inv_t")) for n in nets)
        wp.launch(hidden_layer, dim=hidden.shape, inputs=[self.step, every, x, choice, w1a, ita, w1b, itb, hidden])
        wp.launch(
            output_layer, dim=out.shape, inputs=[self.step, every, hidden, choice, w2a, b2a, ita, w2b, b2b, itb, out]
        )

    def launch_observe(self) -> None:
        d = self.d
        wp.launch(
            observe,
            dim=self.n,
            inputs=[d.qpos, d.sensordata, self.qpos_joint, self.touch_adr, float(self.cr.body_length), self.alive],
            outputs=[self.obs],
        )

    def control_step(self) -> None:
        """One step of the loop, from the observation of the state it starts in."""
        phys, d = self.phys, self.d
        if self.upper is not None:
            self._net(
                self.switch_every,
                self.obs,
                self.upper_choice,
                (self.upper, self.upper),
                self.upper_hidden,
                self.upper_out,
            )
        wp.launch(
            choose,
            dim=self.n,
            inputs=[self.step, self.mode, self.handover, self.switch_every, self.upper_out, self.choice],
            outputs=[self.traj["choice"]],
        )
        self._net(1, self.obs, self.choice, self.lower, self.hidden, self.out)
        wp.launch(
            act,
            dim=self.n,
            inputs=[self.out, self.max_delta, self.low, self.high, self.ctrl_joint, self.alive, self.cmd, d.ctrl],
        )
        for _ in range(phys.substeps):
            phys.mjw.step(phys.m, d)
        self.launch_record(1)
        self.launch_observe()  # of the state reached, before a failed world is reset
        wp.launch(
            check,
            dim=self.n,
            inputs=[d.qpos, d.qvel, d.overflow, phys.overflow_bits, float(phys.max_state), self.alive],
            outputs=[self.failed, self.park],
        )
        phys.mjw.reset_data(phys.m, d, reset=self.park)
        wp.launch(advance, dim=1, inputs=[self.step])

    def trajectory(self, steps: int) -> Trajectory:
        wp.synchronize_device()
        traj = Trajectory.empty(self.n, steps, CONTROL_DT, sensor_lag=self.cr.model.opt.timestep)
        done = int(self.step.numpy()[0])  # fewer than steps if stopped early
        for name, arr in self.traj.items():
            values = arr.numpy()
            dest = getattr(traj, name)
            if name == "choice":
                dest[:, :done] = values[:, :done]
            else:
                dest[:, : done + 1] = values[:, : done + 1]
        traj.failed[:] = self.failed.numpy()
        return traj
