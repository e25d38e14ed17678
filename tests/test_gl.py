"""The offscreen OpenGL choice: the order as a pure function, the fallback walk, real
tries in child processes, and the one-line error of the commands that render where
no backend opens."""

import ctypes.util
import json
import os
import subprocess
import sys

import pytest

from locustjump import gl

HIDE_ALL = {"LOCUSTJUMP_GL_HIDE": "osmesa,egl"}


def cli(*args, env=None, timeout=300):
    base = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM", "DISPLAY")}
    return subprocess.run(
        [sys.executable, "-m", "locustjump.cli", *map(str, args)],
        capture_output=True,
        text=True,
        env=base | (env or {}),
        timeout=timeout,
    )


def assert_one_line_gl_error(res, *words):
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert lines[0].startswith("locustjump: error: cannot open an offscreen OpenGL context"), lines[0]
    for w in ("libosmesa6", "libegl-mesa0", *words):
        assert w in lines[0], lines[0]


@pytest.fixture
def bogus_egl_vendor(tmp_path):
    """A glvnd vendor file whose library does not exist: libEGL is there, and looks
    usable, but opens no display (as libegl1 with a broken or missing driver)."""
    f = tmp_path / "50_nothing.json"
    f.write_text(json.dumps({"file_format_version": "1.0.0", "ICD": {"library_path": "libEGL_nothing.so.0"}}))
    return str(f)


@pytest.mark.parametrize(
    "user,osmesa,egl,gpu,display,want",
    [
        (None, True, True, False, False, ["osmesa", "egl"]),  # no GPU: OSMesa, then Mesa's EGL
        (None, False, True, False, False, ["egl"]),  # OSMesa missing: Mesa's EGL renders without a GPU
        (None, True, False, False, False, ["osmesa"]),
        (None, True, True, True, False, ["egl", "osmesa"]),  # a GPU: EGL first
        (None, True, False, True, False, ["osmesa"]),  # a GPU but no libEGL
        (None, False, False, False, False, []),
        (None, False, False, False, True, ["glfw"]),  # only a display: GLFW's hidden window
        (None, True, False, False, True, ["osmesa", "glfw"]),
        ("egl", True, False, False, False, ["egl"]),  # MUJOCO_GL always wins, even unusable
        ("osmesa", False, True, True, True, ["osmesa"]),
    ],
)
def test_candidates_order(user, osmesa, egl, gpu, display, want):
    assert gl.candidates(user, osmesa=osmesa, egl=egl, gpu=gpu, display=display) == want


def test_settle_takes_the_first_backend_that_opens_and_says_why_the_others_did_not():
    asked = []

    def opens(backend):
        asked.append(backend)
        return {"egl": "no EGL device", "osmesa": None}.get(backend, "not tried")

    assert gl.settle(["egl", "osmesa", "glfw"], opens) == ("osmesa", {"egl": "no EGL device"})
    assert asked == ["egl", "osmesa"]  # nothing after the one that opened
    assert gl.settle(["egl"], opens) == (None, {"egl": "no EGL device"})
    assert gl.settle([], opens) == (None, {})


def test_unavailable_message_is_one_line_naming_what_failed_and_what_to_install():
    msg = gl.unavailable_message({"egl": "ImportError: no display", "osmesa": "RuntimeError: no context"})
    assert "\n" not in msg
    assert "MUJOCO_GL=egl: ImportError: no display; MUJOCO_GL=osmesa: RuntimeError: no context" in msg
    assert "libosmesa6" in msg and "libegl1 and libegl-mesa0" in msg and "unset MUJOCO_GL" not in msg
    assert "found neither libOSMesa nor a usable libEGL" in gl.unavailable_message({})
    assert "unset MUJOCO_GL" in gl.unavailable_message({"egl": "x"}, user_set=True)


def test_short_reason_is_the_last_lines_first_sentence_and_bounded():
    err = "Traceback (most recent call last):\n  File x\nImportError: Cannot open. This likely means more.\n\n"
    assert gl.short_reason(err) == "ImportError: Cannot open"
    assert len(gl.short_reason("E: " + "x" * 500, limit=50)) == 50
    assert gl.short_reason("") == "failed with no message"


needs_osmesa = pytest.mark.skipif(not ctypes.util.find_library("OSMesa"), reason="libOSMesa not installed")
needs_egl = pytest.mark.skipif(not ctypes.util.find_library("EGL"), reason="libEGL not installed")


@needs_osmesa
@needs_egl
def test_machine_candidates_honour_hidden_libraries_and_egl_vendors(monkeypatch, bogus_egl_vendor):
    monkeypatch.setattr(gl, "_pinned", None)
    for key in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY", "LOCUSTJUMP_GL_HIDE", "__EGL_VENDOR_LIBRARY_FILENAMES"):
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setattr(gl, "_gpu_visible", lambda: False)  # whatever this machine has
    if not gl._egl_usable():
        pytest.skip("libEGL has no vendor library here")
    assert gl.machine_candidates() == ["osmesa", "egl"]
    monkeypatch.setenv("LOCUSTJUMP_GL_HIDE", "osmesa")
    assert gl.machine_candidates() == ["egl"]
    # glvnd reads only the files named here: one that is missing leaves EGL nothing to run
    monkeypatch.setenv("__EGL_VENDOR_LIBRARY_FILENAMES", bogus_egl_vendor + ".missing")
    assert gl.machine_candidates() == []
    monkeypatch.setenv("MUJOCO_GL", "egl")
    assert gl.machine_candidates() == ["egl"]


@needs_osmesa
def test_probe_opens_osmesa_here():
    assert gl.probe("osmesa") is None


@needs_egl
def test_probe_of_egl_opens_under_an_inherited_osmesa_pin(monkeypatch):
    # a child of a locustjump process (a pytest-xdist worker, a pool's worker) inherits
    # MUJOCO_GL and PyOpenGL's platform pinned to osmesa, and takes them for the user's
    for key in ("MUJOCO_GL", "PYOPENGL_PLATFORM"):
        monkeypatch.delenv(key, raising=False)
    monkeypatch.setattr(gl, "USER_SET", False)
    if gl.probe("egl") is not None:
        pytest.skip("EGL opens no context here")
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    monkeypatch.setenv("PYOPENGL_PLATFORM", "osmesa")
    monkeypatch.setattr(gl, "USER_SET", True)
    assert gl.probe("egl") is None


@needs_egl
def test_probe_says_why_egl_opens_no_display(monkeypatch, bogus_egl_vendor):
    monkeypatch.setenv("__EGL_VENDOR_LIBRARY_FILENAMES", bogus_egl_vendor)
    why = gl.probe("egl")
    assert why is not None and "EGL" in why and "\n" not in why


@pytest.mark.parametrize("command", [["render", "--pretrained", "takeoff"], ["report"]])
def test_no_library_is_a_one_line_error_and_writes_nothing(tmp_path, command):
    out = tmp_path / "render-out"
    args = [*command, "--out", out] if command[0] == "render" else [*command, tmp_path]
    res = cli(*args, env=HIDE_ALL)
    assert_one_line_gl_error(res, "found neither libOSMesa nor a usable libEGL")
    assert not out.exists() and not (tmp_path / "report.html").exists()


@needs_egl
def test_an_egl_that_opens_nothing_is_a_one_line_error(tmp_path, bogus_egl_vendor):
    res = cli(
        "render",
        "--pretrained",
        "takeoff",
        "--out",
        tmp_path / "r",
        env={"MUJOCO_GL": "egl", "__EGL_VENDOR_LIBRARY_FILENAMES": bogus_egl_vendor},
    )
    assert_one_line_gl_error(res, "MUJOCO_GL=egl:", "unset MUJOCO_GL")
    assert not (tmp_path / "r").exists()


def test_reproduce_without_gl_keeps_the_trained_run_and_says_how_to_report_it(tmp_path):
    run = tmp_path / "tiny"
    res = cli("reproduce", "--preset", "tiny", "--seed", "2", "--out", run, "--quiet", env=HIDE_ALL)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = res.stderr.strip().splitlines()
    errors = [line for line in lines if line.startswith("locustjump: error:")]
    assert errors == [lines[-1]], res.stderr  # one error line, and it is the last
    assert "libosmesa6" in errors[0] and "libegl-mesa0" in errors[0]
    assert errors[0].endswith(f"locustjump report {run}")
    assert any(line.startswith("locustjump: warning: the report at the end will fail") for line in lines)
    result = json.loads(res.stdout)  # the training's result is printed before the error
    for stage in ("takeoff", "landing", "compose"):
        for f in ("metrics.csv", "timing.csv", "best_genome.npy", "checkpoint.ckpt", "result.json"):
            assert (run / stage / f).stat().st_size > 0, stage + "/" + f
        assert stage in result
    assert (run / "config.toml").exists() and (run / "run.json").exists()
    assert not (run / "report.html").exists() and not (run / "render").exists()


@needs_egl
def test_without_osmesa_render_goes_through_mesas_egl(tmp_path):
    why = gl.probe("egl")
    if why is not None:
        pytest.skip(f"EGL opens no context here: {why}")
    out = tmp_path / "r"
    res = cli("render", "--pretrained", "takeoff", "--out", out, env={"LOCUSTJUMP_GL_HIDE": "osmesa"}, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "offscreen OpenGL: MUJOCO_GL=egl" in res.stderr
    assert (out / "takeoff.mp4").stat().st_size > 1000 and (out / "takeoff_filmstrip.png").stat().st_size > 10_000


def test_a_mujoco_gl_that_mujoco_refuses_is_a_one_line_error_for_every_command(tmp_path):
    res = cli("evaluate", "--pretrained", "takeoff", env={"MUJOCO_GL": "bogus"})
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert res.stderr.strip() == "locustjump: error: invalid value for environment variable MUJOCO_GL: bogus"
