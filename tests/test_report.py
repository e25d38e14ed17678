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
from locustjump.config import CONTROL_DT
from locustjump.metrics import Trajectory, jump_metrics
from locustjump.report import build, plots, render

# one worker builds the reproduced run every test here reads (conftest.py)
pytestmark = pytest.mark.xdist_group("reported_run")

STAGES = ("takeoff", "landing", "compose")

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


def two_jumps() -> tuple[Trajectory, np.ndarray]:
    """A hand-made trial at the control step: on the ground 0-29, a short jump 30-49,
    ground 50-69, a long jump 70-99 (apex at 80), ground to 120; and the hind tibia's
    angle, folded deepest (-0.05) before the first jump, and folded (0, with a little
    jitter) from 52 to 62 before the second, extending from 63."""
    traj = Trajectory.empty(1, 120, CONTROL_DT)
    t = np.arange(121)
    traj.contacts[0] = 4
    traj.contacts[0, 30:50] = 0
    traj.contacts[0, 70:100] = 0
    traj.pos[0, :, 0] = np.interp(t, [29, 50, 69, 100], [0.0, 0.1, 0.1, 0.4])
    traj.pos[0, :, 2] = 0.02
    traj.pos[0, 30:50, 2] += 0.03 * np.sin(np.pi * (t[30:50] - 29) / 21)
    traj.pos[0, 70:100, 2] += 0.1 * np.exp(-(((t[70:100] - 80) / 6.0) ** 2))
    tibia = np.full(121, 1.0)
    tibia[10:20] = -0.05
    tibia[52:63] = 0.001 * (-1.0) ** t[52:63]
    tibia[63:70] = np.linspace(0.2, 1.4, 7)
    return traj, tibia


def test_longest_jump_phases_of_a_hand_made_trial():
    traj, tibia = two_jumps()
    jumps = jump_metrics(traj, body_length=0.15)["jumps"]
    assert len(jumps) == 2 and jumps[1]["distance_m"] > jumps[0]["distance_m"]
    k, phases = render.longest_jump_phases(jumps, traj.pos[0, :, 2], tibia, CONTROL_DT)
    assert k == 1
    # crouch: the last folded sample since the first jump's touchdown (50), not the
    # deeper fold before the first jump; take-off: the last sample on the ground
    assert phases == {"crouch": 62, "take-off": 69, "apex": 80, "touchdown": 100}
    # the first jump alone: its crouch is sought from the start of the trial
    k, phases = render.longest_jump_phases(jumps[:1], traj.pos[0, :, 2], tibia, CONTROL_DT)
    assert k == 0 and phases["crouch"] == 19 and phases["take-off"] == 29 and phases["touchdown"] == 50


def test_a_trial_without_a_jump_has_no_jump_cycle():
    traj = Trajectory.empty(1, 120, CONTROL_DT)
    traj.contacts[0] = 4
    jumps = jump_metrics(traj, body_length=0.15)["jumps"]
    assert jumps == [] and render.longest_jump_phases(jumps, traj.pos[0, :, 2], np.zeros(121), CONTROL_DT) is None


def test_jump_cycle_indices_keep_every_phase_and_halve_the_widest_gaps():
    phases = {"crouch": 62, "take-off": 69, "apex": 80, "touchdown": 100}
    idx = render.jump_cycle_indices(phases, count=8)
    assert idx == [62, 69, 74, 80, 85, 90, 95, 100]
    assert set(phases.values()) <= set(idx)
    assert render.phase_names(idx, phases) == ["crouch", "take-off", "", "apex", "", "", "", "touchdown"]
    # a cycle shorter than `count` samples: each sample once, no more
    short = {"crouch": 10, "take-off": 11, "apex": 13, "touchdown": 14}
    assert render.jump_cycle_indices(short, count=8) == [10, 11, 12, 13, 14]
    # two phases on one sample: one frame, both names
    same = {"crouch": 5, "take-off": 5, "apex": 9, "touchdown": 12}
    idx = render.jump_cycle_indices(same, count=4)
    assert idx == [5, 7, 9, 12] and render.phase_names(idx, same)[0] == "crouch, take-off"


def test_filmstrip_captions_each_frame_with_its_time_and_phase(tmp_path):
    images = [np.full((24, 32, 3), v, dtype=np.uint8) for v in (40, 120, 200)]
    labels = plots.frame_labels([0.5, 0.55, 0.625], ["crouch", "", "apex"], decimals=3)
    drawn = plots.filmstrip(tmp_path / "f.png", images, labels, "test")
    assert drawn == ["crouch\nt = 0.500 s", "t = 0.550 s", "apex\nt = 0.625 s"]
    assert plots.frame_labels([1.0]) == ["t = 1.00 s"]
    assert (tmp_path / "f.png").stat().st_size > 1000


def _stage_metrics(files, n_jumps):
    return {
        "render": {"files": files},
        "n_jumps": n_jumps,
        "distance_bl": 0.0,
        "fitness": 0.0,
        "fitness_kind": "paper",
        "jumps": [],
    }


def test_stage_html_puts_the_jump_cycle_first_or_says_there_is_no_jump(tmp_path):
    for name in ("s_jump_cycle.png", "s_filmstrip.png", "s_trajectory.png"):
        (tmp_path / name).write_bytes(b"png")
    files = {"jump_cycle": "s_jump_cycle.png", "filmstrip": "s_filmstrip.png", "trajectory": "s_trajectory.png"}
    page = "".join(build.stage_html("s", _stage_metrics(files, 1), tmp_path))
    assert 0 < page.index("id='jump-cycle-s'") < page.index("id='filmstrip-s'") < page.index("id='trajectory-s'")
    assert "no-jump" not in page
    del files["jump_cycle"]
    page = "".join(build.stage_html("s", _stage_metrics(files, 0), tmp_path))
    assert "id='jump-cycle-s'" not in page
    assert 0 < page.index("id='no-jump-s'") < page.index("id='filmstrip-s'")
    assert "No jump in this trial" in page


def test_render_writes_every_file(reported_run):
    out = reported_run / "render"
    for stage in STAGES:
        for suffix in (".mp4", "_filmstrip.png", "_trajectory.png", "_jumps.csv", "_metrics.json"):
            assert (out / f"{stage}{suffix}").stat().st_size > 0, stage + suffix
        m = json.loads((out / f"{stage}_metrics.json").read_text())
        cycle = m["render"]["jump_cycle"]
        if m["n_jumps"]:  # the longest jump's strip, from its crouch to its touchdown
            assert (out / f"{stage}_jump_cycle.png").stat().st_size > 10_000
            longest = max(m["jumps"], key=lambda j: j["distance_m"])
            assert m["jumps"][cycle["jump"] - 1] == longest
            assert cycle["samples"][0] == cycle["phases"]["crouch"]
            assert cycle["samples"][-1] == cycle["phases"]["touchdown"]
            assert cycle["phases"]["take-off"] == round(longest["takeoff_s"] / CONTROL_DT)
        else:
            assert cycle is None and not (out / f"{stage}_jump_cycle.png").exists()
    assert (out / "fitness.png").exists()
    # the compose stage's robustness replay: its files, and its section in the page
    rob = json.loads((out / "robustness.json").read_text())
    assert rob["stage"] == "compose" and rob["steps"] == 240 and isinstance(rob["below_bar"], list)
    assert (out / "robustness.png").stat().st_size > 10_000
    page = (reported_run / "report.html").read_text()
    table = page[page.index("id='robustness-table'") : page.index("</table>", page.index("id='robustness-table'"))]
    assert table.count("<tr") == 1 + len(rob["rows"]) == 1 + sum(len(v) for v in rob["grid"].values())
    assert page.index("id='robustness-table'") < page.index("id='robustness-compose'")
    sampled = page[page.index("id='robustness-sampled'") : page.index("</pre>", page.index("id='robustness-sampled'"))]
    assert f"in {rob['sampled']['worlds']} worlds drawn over the randomized preset" in sampled  # tiny: no [randomize]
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
        assert all(w > 0 and h > 0 for w, h in sizes)
        # per stage: what comes first (the jump strip, or the note that there is none),
        # whether it comes before the whole-trial strip in the page and sits above it
        order = driver.execute_script(
            "return arguments[0].map(s => { const first = document.getElementById('jump-cycle-' + s) "
            "|| document.getElementById('no-jump-' + s); const strip = document.getElementById('filmstrip-' + s); "
            "return [first && first.id, Boolean(first && strip && (first.compareDocumentPosition(strip) & "
            "Node.DOCUMENT_POSITION_FOLLOWING)), Boolean(first && strip && first.getBoundingClientRect().bottom "
            "<= strip.getBoundingClientRect().top), first && first.tagName === 'IMG' ? first.naturalWidth : 0]; })",
            list(STAGES),
        )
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
        robust = driver.execute_script(
            "const t = document.getElementById('robustness-table'), i = document.getElementById('robustness-compose'),"
            " b = document.getElementById('robustness-bar'); return [t && t.rows.length, i && i.naturalWidth, "
            "b && b.querySelectorAll('li').length, Boolean(t && i && t.getBoundingClientRect().bottom <= "
            "i.getBoundingClientRect().top)]"
        )
        shown = driver.execute_script(
            "return Object.fromEntries(Array.from(document.querySelectorAll('.metric')).map(e => [e.dataset.key, "
            "JSON.parse(e.dataset.value)]))"
        )
        ARTIFACTS.mkdir(parents=True, exist_ok=True)
        driver.save_screenshot(str(ARTIFACTS / "report.png"))
    finally:
        driver.quit()
    jumped = [json.loads((reported_run / "render" / f"{s}_metrics.json").read_text())["n_jumps"] > 0 for s in STAGES]
    assert any(jumped), "no stage of the fixture's run jumps: the jump strip is not checked"
    # strips and locus per stage, fitness, jump strips, the compose stage's robustness plot
    assert len(sizes) == 2 * len(STAGES) + 1 + sum(jumped) + 1
    rob = json.loads((reported_run / "render" / "robustness.json").read_text())
    rows, plot_width, bar_lines, table_above = robust
    assert rows == 1 + len(rob["rows"]) and plot_width > 0 and table_above
    assert bar_lines == max(1, len(rob["below_bar"]))
    for stage, jumps, (first, before, above, width) in zip(STAGES, jumped, order, strict=True):
        assert first == (f"jump-cycle-{stage}" if jumps else f"no-jump-{stage}"), stage
        assert before and above, stage
        assert (width > 0) == jumps, stage
    metrics = json.loads((reported_run / "render" / "compose_metrics.json").read_text())
    for key in ("n_jumps", "distance_bl", "distance_m", "overturned", "min_up"):
        assert shown[key] == metrics[key], key
    wall = sum(
        json.loads((reported_run / s / "result.json").read_text())["wall_s"] for s in ("takeoff", "landing", "compose")
    )
    assert shown["wall_s"] == pytest.approx(wall)
    assert (ARTIFACTS / "report.png").stat().st_size > 10_000
