"""The Warp backend: every simulation of a rollout as one world of a MuJoCo Warp batch.

MuJoCo Warp steps all the worlds of a batch in the same kernels, on a GPU or on Warp's
CPU device (slow, for tests). Where the controller runs is eval.control's choice:
"device" (the default) runs the observation, the ANN and the rate limit as Warp kernels
beside the physics, the whole control step one captured graph (backends/warp_loop.py),
for the paper's locust's policies; "host", and every policy the device loop does not
run (the steerable locust's), is rollout.run_loop unchanged, over this module's physics
adapter: the same compiled kernels as the batch backend's, over arrays copied from the
device once per control step, the physics substeps one captured graph. Either way the
Python side launches one graph a step whatever the number of worlds.

Warp computes in float32, and its solver differs from C MuJoCo's in detail, so a
trajectory agrees with the batch backend's closely over the first steps, not bit for
bit; tests/test_warp.py states how closely. On one device the same worlds give the same
result every time (MuJoCo Warp's deterministic mode is on, for GPUs). MuJoCo Warp has
no per-world step mask and no warnings: a world whose state is no longer sane, or whose
contacts or constraints overflowed, is failed here, and a failed world is reset after
every step, so that it cannot disturb the others through the contact pool they share.

Optional: pip install 'locustjump[warp]'.
"""

from __future__ import annotations

import mujoco
import numpy as np

from locustjump.backends.base import Backend, BackendError
from locustjump.creature import Creature, world_fields
from locustjump.metrics import Trajectory
from locustjump.rollout import check_start, move_start, run_loop, start_state

# Per-world buffer sizes. Only the creature's geoms against the floor collide: 5 foot
# spheres and 12 capsules make at most 29 contacts, and at 3 rows each (elliptic cones)
# plus the joint limits, about 100 constraint rows. An overflow fails the world.
NCONMAX = 32
NJMAX = 128

# C MuJoCo's bound on a sane state (mjMAXVAL: its BADQPOS and BADQVEL warnings); past
# it, or not finite, a world fails, as it would in C MuJoCo
MAX_STATE = 1e10

# Model fields that set_const derives from the masses and inertias: each must have a
# row per world before set_const runs, or every world would get world 0's values.
DERIVED_FIELDS = ("body_subtreemass", "body_invweight0", "dof_invweight0", "actuator_acc0")


def _warp():
    try:
        import warp as wp

        wp.config.log_level = wp.LOG_WARNING  # no banner or compile log on stdout, which --json owns
        import mujoco_warp as mjw
    except ImportError:
        raise BackendError("the warp backend needs MuJoCo Warp: pip install 'locustjump[warp]'") from None
    return wp, mjw


def device_of(name: str):
    """Warp's device for eval.device ("": its preferred one, a GPU where there is one)."""
    wp, _ = _warp()
    try:
        return wp.get_preferred_device() if not name else wp.get_device(name)
    except (RuntimeError, ValueError) as err:
        raise BackendError(f"eval.device: no Warp device '{name}' ({err})") from None


def device_label(name: str) -> str:
    """The device eval.device names, as Warp calls it and as its maker does: "cuda:0 (NVIDIA H100 ...)"."""
    d = device_of(name)
    return f"{d.alias} ({d.name})"


class WarpPhysics:
    """run_loop's physics adapter over n worlds of one MuJoCo Warp batch."""

    def __init__(self, creature: Creature, n: int, device: str = ""):
        wp, mjw = _warp()
        self.wp, self.mjw = wp, mjw
        self.device = device_of(device)
        self.n = n
        self.substeps = creature.substeps
        model = creature.model
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(model)
            # contacts and constraint rows in a fixed order (on a GPU, atomics would order
            # them by thread timing, and float32 sums with them): the same worlds, the same result
            self.m.opt.deterministic = int(
                mjw.DeterminismType.CONTACTS | mjw.DeterminismType.CONSTRAINT | mjw.DeterminismType.ATOMICS
            )
            self.m.opt.warn_overflow = 0  # no printing from the kernels: an overflow fails the world (d.overflow)
            self.d = mjw.put_data(model, mujoco.MjData(model), nworld=n, nconmax=NCONMAX, njmax=NJMAX)
        # host mirrors, what run_loop reads and writes
        self.qpos = np.zeros((n, model.nq))
        self.qvel = np.zeros((n, model.nv))
        self.ctrl = np.zeros((n, model.nu))
        self.sensordata = np.zeros((n, model.nsensordata))
        self._failed = np.zeros(n, dtype=bool)
        self._unstable = np.zeros(n, dtype=bool)
        self.overflow_bits = int(mjw.OverflowType.NEFC | mjw.OverflowType.NARROWPHASE | mjw.OverflowType.BROADPHASE)
        self.max_state = MAX_STATE
        self.graph = None  # one control step's substeps, captured at the first reset
        self.loops = {}  # warp_loop's captured control step, of the last kind of trial
        with wp.ScopedDevice(self.device):
            self._park_mask = wp.zeros(n, dtype=bool)

    def set_worlds(self, fields: dict) -> None:
        """Per-world model fields ({name: (n, ...)}, creature.world_fields), and the
        constants derived from them. The first call gives each field a row per world;
        later ones copy into those rows, so that the captured graph stays valid."""
        wp = self.wp
        with wp.ScopedDevice(self.device):
            for name in DERIVED_FIELDS + tuple(fields):
                holder, attr = (self.m.opt, "gravity") if name == "opt.gravity" else (self.m, name)
                arr = getattr(holder, attr)
                if arr.shape[0] != self.n:  # one row for every world, from the nominal one
                    rows = np.repeat(arr.numpy()[:1], self.n, axis=0)
                    setattr(holder, attr, wp.array(rows, dtype=arr.dtype))
                    self.graph = None  # it holds the old arrays
                    arr = getattr(holder, attr)
                if name in fields:
                    arr.assign(np.asarray(fields[name], dtype=np.float32).reshape(arr.numpy().shape))
            self.mjw.set_const(self.m, self.d)

    def _pull(self, rows=None) -> None:
        """Copy the device state into the host mirrors (rows: only those)."""
        for host, dev in ((self.qpos, self.d.qpos), (self.qvel, self.d.qvel), (self.sensordata, self.d.sensordata)):
            values = dev.numpy()
            if rows is None:
                host[:] = values
            else:
                host[rows] = values[rows]

    def _push_state(self) -> None:
        self.d.qpos.assign(self.qpos.astype(np.float32))
        self.d.qvel.assign(self.qvel.astype(np.float32))

    def reset(self, ids=None) -> None:
        with self.wp.ScopedDevice(self.device):
            if self.graph is None:
                self._capture()  # before the reset below, which undoes what compiling it stepped
            mask = None
            if ids is not None:
                flags = np.zeros(self.n, dtype=bool)
                flags[ids] = True
                mask = self.wp.array(flags, dtype=bool)
            self.mjw.reset_data(self.m, self.d, reset=mask)  # the crouch, at rest
            self.mjw.forward(self.m, self.d)  # its contacts and sensors, as Batch.reset gives them
        self._pull()
        self.ctrl[:] = 0.0
        self._failed[:] = False

    def forward(self, ids=None) -> None:
        with self.wp.ScopedDevice(self.device):
            self._push_state()
            self.mjw.forward(self.m, self.d)
        self._pull(ids)

    def _capture(self) -> None:
        """One control step's substeps as a graph. A step first compiles every kernel
        that it launches (a capture only records); it moves the worlds, so a reset follows."""
        self.mjw.step(self.m, self.d)
        with self.wp.ScopedCapture() as cap:
            for _ in range(self.substeps):
                self.mjw.step(self.m, self.d)
        self.graph = cap.graph

    def step(self, ids) -> np.ndarray:
        self._failed[:] = False
        self._unstable[:] = False
        if ids is not None and len(ids) == 0:
            return self._failed
        wp = self.wp
        with wp.ScopedDevice(self.device):
            if self.graph is None:
                raise RuntimeError("WarpPhysics.step before reset: its graph is captured there")
            stepped = np.arange(self.n) if ids is None else np.asarray(ids)
            idle = np.ones(self.n, dtype=bool)
            idle[stepped] = False
            ctrl = self.ctrl.astype(np.float32)
            ctrl[idle] = 0.0  # a world no longer stepped is driven by nothing (its controls may be NaN)
            self.d.ctrl.assign(ctrl)
            wp.capture_launch(self.graph)
            self._pull(stepped)  # a world no longer stepped keeps its last state, as in Batch
            overflow = (self.d.overflow.numpy() & self.overflow_bits) != 0
        sane = (np.abs(self.qpos) < MAX_STATE).all(axis=1) & (np.abs(self.qvel) < MAX_STATE).all(axis=1)  # NaN too
        self._unstable[stepped] = (~sane | overflow)[stepped]
        self._park(idle | self._unstable)  # no longer stepped, or not from now on
        return self._failed

    def open_loop(self, controls) -> None:
        """Step every world through controls (steps, n, nu), one control step each, and
        read nothing back: MuJoCo Warp's own speed, what bench holds the loop against."""
        with self.wp.ScopedDevice(self.device):
            for c in controls:
                self.d.ctrl.assign(np.asarray(c, dtype=np.float32))
                self.wp.capture_launch(self.graph)
            self.wp.synchronize()

    def _park(self, worlds: np.ndarray) -> None:
        """Reset the worlds (an (n,) mask) that are no longer stepped to the crouch, at
        rest, after every step (they are stepped all the same, and what made them fail
        may make them fail again): qpos, qvel, controls, warm start and overflow flags
        all clean, whatever state they failed in. The host keeps their last state."""
        if not worlds.any():
            return
        with self.wp.ScopedDevice(self.device):
            self._park_mask.assign(worlds)  # one device mask, reused: no allocation per step
            self.mjw.reset_data(self.m, self.d, reset=self._park_mask)

    def unstable(self) -> np.ndarray:
        return self._unstable


class WarpBackend(Backend):
    """The whole rollout in one Warp batch of n worlds (kept across generations)."""

    def __init__(self, creature: Creature, device: str = "", control: str = "device"):
        super().__init__(creature)
        device_of(device)  # a missing package or device is said now, not mid-run
        self.device = device
        self.control = control
        self._physics: dict[tuple[int, bool], WarpPhysics] = {}

    def physics(self, n: int, randomised: bool = False) -> WarpPhysics:
        key = (n, randomised)
        if key not in self._physics:
            self._physics[key] = WarpPhysics(self.creature, n, self.device)
        return self._physics[key]

    def close(self) -> None:
        self._physics.clear()  # their device memory

    def rollout(self, policy, n: int, steps: int, start=None, worlds=None) -> Trajectory:
        start = check_start(start, n)
        phys = self.physics(n, worlds is not None)
        if worlds is not None:
            phys.set_worlds(world_fields(self.creature, worlds))
        phys.reset()
        offsets, pitch, femur = start_state(start, worlds, np.arange(n))
        # the device loop starts every servo target at the crouch: a raised femur's
        # start (targets there too) runs on the host
        raised = femur is not None and femur.any()
        if self.control == "device" and not raised:
            from locustjump.backends import warp_loop

            if warp_loop.supports(policy, self.creature):
                if move_start(phys.qpos, self.creature, offsets, pitch):
                    phys.forward()
                return warp_loop.run_device_loop(phys, self.creature, policy, n, steps)
        return run_loop(phys, self.creature, policy, n, steps, None, offsets, pitch, femur=femur)
