"""Offscreen rendering with MuJoCo's own renderer (EGL or OSMesa, see locustjump.gl)."""

from __future__ import annotations

import contextlib
from pathlib import Path

import mujoco
import numpy as np

from locustjump.config import CONTROL_DT

VIDEO_FPS = 30
SIZE = (360, 480)  # height, width


@contextlib.contextmanager
def renderer(model: mujoco.MjModel, height: int = SIZE[0], width: int = SIZE[1]):
    """A Renderer that is always closed: an OSMesa context left open errors at exit."""
    try:
        r = mujoco.Renderer(model, height, width)
    except Exception as err:  # no GL at all: say what to install
        raise RuntimeError(
            f"cannot open an offscreen OpenGL context ({err}); install Debian's libosmesa6, "
            "or set MUJOCO_GL=egl on a machine with a GPU"
        ) from None
    try:
        yield r
    finally:
        r.close()


def frames(model: mujoco.MjModel, qpos: np.ndarray, indices, camera: str = "track", size=SIZE):
    """Render the states qpos[i] for i in indices; yields (i, HxWx3 uint8)."""
    data = mujoco.MjData(model)
    with renderer(model, *size) as r:
        for i in indices:
            data.qpos[:] = qpos[i]
            mujoco.mj_forward(model, data)
            r.update_scene(data, camera=camera)
            yield i, r.render().copy()


def video_indices(n_samples: int, fps: int = VIDEO_FPS) -> list[int]:
    every = max(1, round(1.0 / (fps * CONTROL_DT)))
    return list(range(0, n_samples, every))


def write_video(path: Path, model, qpos: np.ndarray, fps: int = VIDEO_FPS) -> Path:
    """MP4 (H.264) through imageio-ffmpeg; a GIF if ffmpeg is unavailable. Returns the path written."""
    import imageio.v2 as imageio

    idx = video_indices(len(qpos), fps)
    path = Path(path)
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
        for _, img in frames(model, qpos, idx):
            writer.append_data(img)
    return out


def filmstrip_indices(n_samples: int, count: int = 8) -> list[int]:
    return [int(round(x)) for x in np.linspace(0, n_samples - 1, count)]
