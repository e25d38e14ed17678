"""Pick MuJoCo's offscreen OpenGL backend before mujoco is first imported.

The order: EGL first where a GPU is visible; else OSMesa (software, Debian's
libosmesa6); else Mesa's EGL, which renders without a GPU too (llvmpipe, through
its software device). With a display, GLFW last. MUJOCO_GL, if set, always wins.

MuJoCo reads MUJOCO_GL when it is imported and binds PyOpenGL and its GL loader to
that backend for the life of the process: after a failed try, another backend
cannot be loaded beside it (the loader fails). So the choice is made in two steps:

- choose(), at package import (locustjump/__init__.py): cheap, it only looks for
  the libraries and opens nothing;
- ensure(), called by the commands that render before they import mujoco (cli):
  it tries each candidate in turn in a child process (settle, probe; about half a
  second each) and pins MUJOCO_GL to the first that opens a context.

LOCUSTJUMP_GL_HIDE=osmesa,egl makes choose() act as if those libraries were
absent (the tests, and checking the fallback by hand).
"""

from __future__ import annotations

import ctypes.util
import glob
import os
import subprocess
import sys

INSTALL_HINT = "install Debian's libosmesa6 (OSMesa), or libegl1 and libegl-mesa0 (EGL)"
PROBE_TIMEOUT_S = 120  # a child importing mujoco on a loaded 2-core machine
# glvnd's default vendor folders (its sysconfdir and datadir)
EGL_VENDOR_DIRS = ("/etc/glvnd/egl_vendor.d", "/usr/share/glvnd/egl_vendor.d")

# what a rendering try in a child process runs: mujoco's own path, on a 16 x 16 image
_PROBE = (
    "import mujoco\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"0.1\"/></worldbody></mujoco>')\n"
    "with mujoco.Renderer(m, 16, 16) as r:\n"
    "    r.update_scene(mujoco.MjData(m))\n"
    "    r.render()\n"
)

CANDIDATES: list[str] = []  # choose()'s order, tried in turn by settle()
USER_SET = False  # MUJOCO_GL came from the user, not from choose()
_pinned: str | None = None  # the MUJOCO_GL this module set, to tell it from the user's


class GLUnavailable(RuntimeError):
    """No offscreen OpenGL context can be opened here; the message says what to install."""


def candidates(user: str | None, osmesa: bool, egl: bool, gpu: bool, display: bool = False) -> list[str]:
    """The backends to try, in order, given what this machine has: `user` is MUJOCO_GL
    (None: unset), the rest say which libraries and devices exist."""
    if user is not None:
        return [user]
    order = ["egl", "osmesa"] if gpu else ["osmesa", "egl"]
    present = {"egl": egl, "osmesa": osmesa}
    return [b for b in order if present[b]] + (["glfw"] if display else [])


def settle(order: list[str], opens) -> tuple[str | None, dict[str, str]]:
    """The first backend of `order` for which opens(backend) returns None (it opened a
    context), and why each one before it failed (opens' message), in order."""
    failed = {}
    for backend in order:
        why = opens(backend)
        if why is None:
            return backend, failed
        failed[backend] = why
    return None, failed


def unavailable_message(failed: dict[str, str], user_set: bool = False) -> str:
    """One line: what was tried, why each failed, and what to install."""
    tried = (
        "; ".join(f"MUJOCO_GL={b}: {why}" for b, why in failed.items()) or "found neither libOSMesa nor a usable libEGL"
    )
    unset = " (or unset MUJOCO_GL to let locustjump choose)" if user_set else ""
    return f"cannot open an offscreen OpenGL context ({tried}); {INSTALL_HINT}{unset}"


def short_reason(text: str, limit: int = 120) -> str:
    """The last line of an error's output, its first sentence, at most `limit` characters."""
    lines = [line.strip() for line in text.strip().splitlines() if line.strip()]
    line = lines[-1] if lines else "failed with no message"
    line = line.split(". ")[0].rstrip(".")
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _hidden() -> set[str]:
    return {b.strip().lower() for b in os.environ.get("LOCUSTJUMP_GL_HIDE", "").split(",") if b.strip()}


def _egl_usable() -> bool:
    """libEGL is there, and, where it is glvnd's dispatcher, a vendor library for it to
    dispatch to (libegl1 without libegl-mesa0 or a GPU driver opens no display)."""
    if not ctypes.util.find_library("EGL"):
        return False
    files = os.environ.get("__EGL_VENDOR_LIBRARY_FILENAMES")
    if files:  # glvnd reads only these then
        return any(os.path.isfile(f) for f in files.split(":"))
    dirs = os.environ.get("__EGL_VENDOR_LIBRARY_DIRS", ":".join(EGL_VENDOR_DIRS)).split(":")
    if any(glob.glob(os.path.join(d, "*.json")) for d in dirs):
        return True
    return not ctypes.util.find_library("GLdispatch")  # a libEGL that is not glvnd's needs no vendor file


def _gpu_visible() -> bool:
    return bool(glob.glob("/dev/nvidia[0-9]*") or glob.glob("/dev/dri/renderD*"))


def _user_gl() -> str | None:
    """MUJOCO_GL as the user set it (None: unset, or the value this module set)."""
    value = os.environ.get("MUJOCO_GL")
    return None if value == _pinned else value


def machine_candidates() -> list[str]:
    """candidates() for this machine and environment (a few library look-ups, no GL)."""
    hidden = _hidden()
    return candidates(
        _user_gl(),
        osmesa="osmesa" not in hidden and bool(ctypes.util.find_library("OSMesa")),
        egl="egl" not in hidden and _egl_usable(),
        gpu=_gpu_visible(),
        display=bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")),
    )


def _select(env, backend: str) -> None:
    """Set MUJOCO_GL = backend in `env`, and PyOpenGL's platform to match: mujoco's EGL
    and OSMesa modules refuse to load under another one."""
    env["MUJOCO_GL"] = backend
    if backend in ("egl", "osmesa"):
        env["PYOPENGL_PLATFORM"] = backend
    else:
        env.pop("PYOPENGL_PLATFORM", None)


def _pin(backend: str) -> None:
    global _pinned
    if not USER_SET:
        _select(os.environ, backend)
        _pinned = backend


def probe(backend: str) -> str | None:
    """Open a context with `backend` in a child process: None if it rendered, else why not.
    PyOpenGL's platform is set to match even where the user set MUJOCO_GL: mujoco's EGL
    and OSMesa refuse any other, and a child of a locustjump process inherits the pin."""
    env = os.environ.copy()
    _select(env, backend)
    try:
        res = subprocess.run(
            [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=PROBE_TIMEOUT_S
        )
    except subprocess.TimeoutExpired:
        return f"no context after {PROBE_TIMEOUT_S} s"
    return None if res.returncode == 0 else short_reason(res.stderr or f"exit status {res.returncode}")


def choose() -> str | None:
    """Set MUJOCO_GL to the first candidate (unless the user set it); returns it."""
    global USER_SET, _pinned
    USER_SET = _user_gl() is not None
    if not USER_SET and _pinned is not None:  # chosen before: choose afresh
        for key in ("MUJOCO_GL", "PYOPENGL_PLATFORM"):
            if os.environ.get(key) == _pinned:
                del os.environ[key]
        _pinned = None
    CANDIDATES[:] = machine_candidates()
    if CANDIDATES:
        _pin(CANDIDATES[0])
    return CANDIDATES[0] if CANDIDATES else None


def ensure() -> None:
    """Before mujoco is imported, by a command about to render: pin MUJOCO_GL to the first
    candidate that opens a context, or raise GLUnavailable saying what to install."""
    if "mujoco" in sys.modules:  # bound already; the renderer will say if it cannot open
        return
    backend, failed = settle(CANDIDATES, probe)
    if backend is None:
        raise GLUnavailable(unavailable_message(failed, USER_SET))
    _pin(backend)


def current() -> str:
    """The backend mujoco uses (its default, with MUJOCO_GL unset, is GLFW)."""
    return os.environ.get("MUJOCO_GL") or "glfw"
