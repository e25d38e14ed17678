"""Pictures: real frames from MuJoCo's offscreen renderer, plots, and the HTML page
checked in a real headless Chromium."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from locustjump import creature, evaluate
from locustjump.report import plots, render

ARTIFACTS = Path(os.environ.get("LOCUSTJUMP_ARTIFACTS", Path(__file__).resolve().parents[1] / "test-artifacts"))


def cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "locustjump.cli", *map(str, args)], capture_output=True, text=True, timeout=900
    )


@pytest.fixture(scope="module")
def reported_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("report") / "tiny"
    res = cli("reproduce", "--preset", "tiny", "--seed", "2", "--out", run, "--quiet")
    assert res.returncode == 0, res.stderr
    assert (run / "report.html").exists(), res.stderr
    return run


@pytest.fixture(scope="module")
def takeoff_replay(reported_run):
    cfg, genomes = evaluate.load_run(reported_run)
    metrics, traj, qpos = evaluate.replay(cfg, "takeoff", genomes, with_qpos=True)
    return cfg, creature.build(cfg.physics).model, traj, qpos


def test_initial_frame_shows_the_creature(takeoff_replay):
    _, model, _, qpos = takeoff_replay
    data = mujoco.MjData(model)
    data.qpos[:] = qpos[0]
    mujoco.mj_forward(model, data)
    with render.renderer(model, 240, 320) as r:
        r.update_scene(data, camera="track")
        rgb = r.render().astype(float)
        r.enable_segmentation_rendering()
        seg = r.render()[..., 0]
    creature = np.isin(seg, [g for g in range(model.ngeom) if model.geom_bodyid[g] != 0])
    floor = seg == model.geom("floor").id
    assert creature.sum() > 500  # the locust covers a real part of the frame
    assert rgb.std() > 10  # not blank
    diff = np.abs(rgb[creature].mean(axis=0) - rgb[floor].mean(axis=0)).max()
    assert diff > 20  # its pixels differ from the ground's


def test_frames_at_different_times_differ(takeoff_replay):
    _, model, _, qpos = takeoff_replay
    (_, a), (_, b) = render.frames(model, qpos, [0, len(qpos) // 3], camera="side", size=(120, 160))
    assert np.abs(a.astype(int) - b.astype(int)).mean() > 1.0


def test_trajectory_plot_draws_the_recorded_trajectory(takeoff_replay, tmp_path):
    _, _, traj, _ = takeoff_replay
    drawn = plots.trajectory(tmp_path / "t.png", traj, "test")
    line = drawn["torso"]
    np.testing.assert_array_equal(line[:, 0], traj.pos[0, :, 0] - traj.pos[0, 0, 0])
    np.testing.assert_array_equal(line[:, 1], traj.pos[0, :, 2])
    assert (tmp_path / "t.png").stat().st_size > 10_000


def test_render_writes_every_file(reported_run):
    out = reported_run / "render"
    for stage in ("takeoff", "landing", "compose"):
        for suffix in (".mp4", "_filmstrip.png", "_trajectory.png", "_jumps.csv", "_metrics.json"):
            assert (out / f"{stage}{suffix}").stat().st_size > 0, stage + suffix
    assert (out / "fitness.png").exists()
    import imageio.v3 as iio

    frames = iio.imread(out / "takeoff.mp4", index=None)
    assert frames.shape[0] == len(render.video_indices(101))


def _chromium():
    for name in ("chromium", "chromium-browser"):
        if shutil.which(name):
            return shutil.which(name)
    return None


@pytest.mark.skipif(
    _chromium() is None and not os.environ.get("CI"), reason="Debian chromium not installed (CI installs it)"
)
def test_report_in_a_real_headless_browser(reported_run, tmp_path):
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.support.ui import WebDriverWait

    opts = Options()
    opts.binary_location = _chromium()
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--window-size=1200,2000",
    ):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    try:
        driver.get((reported_run / "report.html").resolve().as_uri())
        WebDriverWait(driver, 60).until(
            lambda d: d.execute_script("return Array.from(document.images).every(i => i.complete)")
        )
        sizes = driver.execute_script("return Array.from(document.images).map(i => [i.naturalWidth, i.naturalHeight])")
        assert len(sizes) >= 7 and all(w > 0 and h > 0 for w, h in sizes)
        WebDriverWait(driver, 60).until(
            lambda d: d.execute_script(
                "return Array.from(document.querySelectorAll('video')).every(v => v.readyState >= 1)"
            )
        )
        videos = driver.execute_script(
            "return Array.from(document.querySelectorAll('video')).map(v => [v.querySelector('source').type, "
            "v.canPlayType(v.querySelector('source').type), v.error === null, v.duration, v.videoWidth])"
        )
        assert len(videos) == 3
        for mime, can, ok, duration, width in videos:
            assert mime == "video/mp4" and can in ("maybe", "probably") and ok and duration > 0 and width > 0
        shown = driver.execute_script(
            "return Object.fromEntries(Array.from(document.querySelectorAll('.metric')).map(e => [e.dataset.key, "
            "JSON.parse(e.dataset.value)]))"
        )
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(ARTIFACTS / "report.png"))
    finally:
        driver.quit()
    metrics = json.loads((reported_run / "render" / "compose_metrics.json").read_text())
    for key in ("n_jumps", "distance_bl", "distance_m", "overturned", "min_up"):
        assert shown[key] == metrics[key], key
    wall = sum(
        json.loads((reported_run / s / "result.json").read_text())["wall_s"] for s in ("takeoff", "landing", "compose")
    )
    assert shown["wall_s"] == pytest.approx(wall)
    assert (ARTIFACTS / "report.png").stat().st_size > 10_000
