"""Offscreen rendering with MuJoCo's own renderer (EGL or OSMesa, see locustjump.gl),
and which samples of a trial to show."""

from __future__ import annotations

import contextlib
from pathlib import Path

import mujoco
import numpy as np

from locustjump import gl
from locustjump.config import CONTROL_DT

VIDEO_FPS = 30
SIZE = (360, 480)  # height, width
# within this of its most folded, the hind tibia counts as folded: resting on its
# joint limit it jitters a little, and the crouch is the last folded sample
FOLDED_TOL_RAD = np.radians(1.0)
PHASES = ("crouch", "take-off", "apex", "touchdown")


@contextlib.contextmanager
def renderer(model: mujoco.MjModel, height: int = SIZE[0], width: int = SIZE[1]):
    """A Renderer that is always closed: an OSMesa context left open errors at exit."""
    try:
        r = mujoco.Renderer(model, height, width)
    except (ImportError, RuntimeError, OSError, mujoco.FatalError) as err:  # no usable GL: say what to install
        why = gl.short_reason(f"{type(err).__name__}: {err}")
        raise gl.GLUnavailable(gl.unavailable_message({gl.current(): why}, gl.USER_SET)) from None
    try:
        yield r
    finally:
        r.close()


MARKER_RGBA = np.array([1.0, 0.8, 0.1, 1.0])  # the light
MARKER_RADIUS = 0.02  # m


def frames(model: mujoco.MjModel, qpos: np.ndarray, indices, camera: str = "track", size=SIZE, marker=None):
    """Render the states qpos[i] for i in indices; yields (i, HxWx3 uint8). With
    marker (n_samples, 2), a light is drawn on the ground at marker[i], and the
    camera looks down on it and the creature together, keeping both in view."""
    data = mujoco.MjData(model)
    free = None
    if marker is not None:
        free = mujoco.MjvCamera()
        free.type = mujoco.mjtCamera.mjCAMERA_FREE
        free.azimuth, free.elevation = 90.0, -55.0
    with renderer(model, *size) as r:
        for i in indices:
            data.qpos[:] = qpos[i]
            mujoco.mj_forward(model, data)
            if marker is None:
                r.update_scene(data, camera=camera)
            else:
                light = np.array([marker[i][0], marker[i][1], MARKER_RADIUS])
                body = data.subtree_com[0]
                free.lookat[:] = (light + body) / 2
                free.distance = float(np.clip(1.6 * np.linalg.norm(light[:2] - body[:2]) + 0.5, 0.5, 4.0))
                r.update_scene(data, camera=free)
                add_sphere(r.scene, light, MARKER_RADIUS, MARKER_RGBA)
            yield i, r.render().copy()


def add_sphere(scene: mujoco.MjvScene, pos, radius: float, rgba) -> None:
    """A sphere drawn into the scene (not simulated), if there is room for one."""
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom],
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([radius, 0.0, 0.0]),
        np.asarray(pos, dtype=float),
        np.eye(3).ravel(),
        np.asarray(rgba, dtype=np.float32),
    )
    scene.ngeom += 1


def video_indices(n_samples: int, fps: int = VIDEO_FPS) -> list[int]:
    every = max(1, round(1.0 / (fps * CONTROL_DT)))
    return list(range(0, n_samples, every))


def write_video(path: Path, model, qpos: np.ndarray, fps: int = VIDEO_FPS, marker=None) -> Path:
    """MP4 (H.264) through imageio-ffmpeg; a GIF if ffmpeg is unavailable. Returns the
    path written. marker: a light to draw and keep in view (frames)."""
    import imageio.v2 as imageio

    idx = video_indices(len(qpos), fps)
    path = Path(path)
    rendered = frames(model, qpos, idx, marker=marker)
    first = next(rendered)  # the context opens here: no empty video file where there is no GL
    try:
        import imageio_ffmpeg  # noqa: F401  (the maintained ffmpeg binary)

        writer = imageio.get_writer(
            path.with_suffix(".mp4"), fps=fps, codec="libx264", pixelformat="yuv420p", macro_block_size=8
        )
        out = path.with_suffix(".mp4")
    except ImportError:
        writer = imageio.get_writer(path.with_suffix(".gif"), duration=1.0 / fps, loop=0)
        out = path.with_suffix(".gif")
    with writer:
        writer.append_data(first[1])
        for _, img in rendered:
            writer.append_data(img)
    return out


def filmstrip_indices(n_samples: int, count: int = 8) -> list[int]:
    return [int(round(x)) for x in np.linspace(0, n_samples - 1, count)]


def _samples(jump: dict, dt: float) -> tuple[int, int]:
    """A jump's take-off sample (its last on the ground) and touchdown sample (the first
    on the ground again), from locustjump.metrics.jump_metrics' seconds."""
    takeoff = round(jump["takeoff_s"] / dt)
    return takeoff, takeoff + 1 + round(jump["flight_s"] / dt)


def longest_jump_phases(
    jumps: list[dict], z: np.ndarray, tibia: np.ndarray, dt: float
) -> tuple[int, dict[str, int]] | None:
    """The trial's longest jump (by distance_m), as (its index in `jumps`, {phase: sample})
    for the PHASES: the crouch (the last sample since the previous touchdown at which the
    hind tibia is folded, so where the push-off starts), take-off, apex (the torso's
    highest point in flight) and touchdown. `jumps` are jump_metrics', z the torso's
    height and tibia the hind femur-tibia angle phi2 (0: folded) at every sample. None
    when there is no jump."""
    if not jumps:
        return None
    k = max(range(len(jumps)), key=lambda j: jumps[j]["distance_m"])
    takeoff, touchdown = _samples(jumps[k], dt)
    start = _samples(jumps[k - 1], dt)[1] if k else 0
    ground = tibia[start : takeoff + 1]
    phases = {
        "crouch": start + int(np.flatnonzero(ground <= ground.min() + FOLDED_TOL_RAD)[-1]),
        "take-off": takeoff,
        "apex": takeoff + 1 + int(np.argmax(z[takeoff + 1 : touchdown])),
        "touchdown": touchdown,
    }
    return k, phases


def jump_cycle_indices(phases: dict[str, int], count: int = 8) -> list[int]:
    """About `count` samples from the first phase to the last, every phase among them:
    the widest gap is halved until there are `count` (or no gap is left to halve)."""
    picked = sorted(set(phases.values()))
    while len(picked) < count and len(picked) > 1:
        width, a, b = max((b - a, a, b) for a, b in zip(picked, picked[1:], strict=False))
        if width < 2:
            break
        picked.insert(picked.index(b), (a + b) // 2)
    return picked


def phase_names(indices: list[int], phases: dict[str, int]) -> list[str]:
    """What each sample of `indices` shows: its phase names (joined, where two fall on one
    sample), or '' between them."""
    return [", ".join(p for p in PHASES if phases.get(p) == i) for i in indices]
