"""Pick MuJoCo's offscreen OpenGL backend before mujoco is first imported.

EGL where a GPU is visible, OSMesa (software, Debian's libosmesa6) where there is
none; MUJOCO_GL, if set, always wins. MuJoCo reads the variable at import time,
so this runs from locustjump/__init__.py.
"""

from __future__ import annotations

import ctypes.util
import glob
import os


def choose() -> str | None:
    if "MUJOCO_GL" in os.environ:
        return os.environ["MUJOCO_GL"]
    gpu = glob.glob("/dev/nvidia[0-9]*") or glob.glob("/dev/dri/renderD*")
    if gpu and ctypes.util.find_library("EGL"):
        choice = "egl"
    elif ctypes.util.find_library("OSMesa"):
        choice = "osmesa"
        os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
    else:
        return None
    os.environ["MUJOCO_GL"] = choice
    return choice
