"""`locustjump render` and `locustjump report`: files for one stage, one page per run."""

from __future__ import annotations

import base64
import csv
import html
import json
import time
from pathlib import Path

from locustjump import config as config_mod
from locustjump import creature, evaluate, experiments, gl, robustness, runs
from locustjump.backends.reference import rollout_with_qpos
from locustjump.config import ALL_STAGES, CONTROL_DT, STAGES, TASK_STAGES
from locustjump.creature import JOINTS
from locustjump.report import plots, render

JUMP_FIELDS = (
    "takeoff_s",
    "distance_m",
    "distance_bl",
    "apex_m",
    "apex_bl",
    "flight_s",
    "takeoff_speed_mps",
    "takeoff_angle_deg",
)


STRIP_SIZE = (240, 320)  # height, width of each filmstrip frame


def _side_views(model, qpos, idx) -> list:
    return [img for _, img in render.frames(model, qpos, idx, camera="side", size=STRIP_SIZE)]


def render_stage(cfg, stage: str, genomes: dict, out: Path, label: str, video: bool = True, progress=None) -> dict:
    """Replay `stage` and write its video, filmstrips (the longest jump's cycle, where
    there is a jump, and the whole trial), trajectory plot, jump table and metrics;
    progress(message) hears when they are written."""
    out.mkdir(parents=True, exist_ok=True)
    metrics, traj, qpos = evaluate.replay(cfg, stage, genomes, with_qpos=True)
    model = creature.build(cfg.physics).model
    files = {}
    t0 = time.perf_counter()
    if video:
        files["video"] = render.write_video(out / f"{stage}", model, qpos).name
    video_s = time.perf_counter() - t0
    cycle = None
    tibia = traj.angles[0, :, JOINTS.index("phi2")]
    longest = render.longest_jump_phases(metrics["jumps"], traj.pos[0, :, 2], tibia, CONTROL_DT)
    if longest is not None:
        k, phases = longest
        idx = render.jump_cycle_indices(phases)
        jump = metrics["jumps"][k]
        plots.filmstrip(
            out / f"{stage}_jump_cycle.png",
            _side_views(model, qpos, idx),
            plots.frame_labels([i * CONTROL_DT for i in idx], render.phase_names(idx, phases), decimals=3),
            f"{label}: {stage}, jump {k + 1} of {len(metrics['jumps'])}, the longest "
            f"({jump['distance_bl']:.2f} body lengths)",
        )
        files["jump_cycle"] = f"{stage}_jump_cycle.png"
        cycle = {"jump": k + 1, "samples": idx, "phases": phases}
    idx = render.filmstrip_indices(len(qpos))
    plots.filmstrip(
        out / f"{stage}_filmstrip.png",
        _side_views(model, qpos, idx),
        plots.frame_labels([i * CONTROL_DT for i in idx]),
        f"{label}: {stage}, the whole trial",
    )
    files["filmstrip"] = f"{stage}_filmstrip.png"
    plots.trajectory(out / f"{stage}_trajectory.png", traj, f"{label}: {stage}, torso height against distance")
    files["trajectory"] = f"{stage}_trajectory.png"
    with open(out / f"{stage}_jumps.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("jump",) + JUMP_FIELDS)
        for k, j in enumerate(metrics["jumps"], 1):
            w.writerow((k,) + tuple(f"{j[key]:.6g}" for key in JUMP_FIELDS))
    files["jumps"] = f"{stage}_jumps.csv"
    metrics["render"] = {"video_s": round(video_s, 2), "files": files, "jump_cycle": cycle}
    (out / f"{stage}_metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
    if progress:
        progress(f"[render] {stage}: {', '.join(files.values())} in {out} (video {video_s:.1f} s)")
    return metrics


def render_task(cfg, stage: str, genomes: dict, out: Path, label: str, video: bool = True, progress=None) -> dict:
    """A goal-directed stage on its evaluation targets: the top-down plot of every
    path, the table, and a video of the first trial with the light drawn, from a
    camera that keeps light and locust in view."""
    out.mkdir(parents=True, exist_ok=True)
    report, traj = evaluate.task_report(cfg, stage, genomes)
    files = {"paths": f"{stage}_paths.png"}
    plots.target_paths(out / files["paths"], traj, report, f"{label}: {stage}, the evaluation targets")
    t0 = time.perf_counter()
    if video:
        frozen = {s: genomes[s] for s in experiments.needs(stage)}
        exp = experiments.make(cfg, stage, frozen)
        policy = exp.policy(genomes[stage][None])
        policy.targets = exp.targets.take([0])
        cr = creature.build(cfg.physics)
        first, qpos = rollout_with_qpos(cr, policy, exp.steps)
        files["video"] = render.write_video(out / stage, cr.model, qpos, marker=first.target[0]).name
    report["render"] = {"video_s": round(time.perf_counter() - t0, 2), "files": files}
    (out / f"{stage}_report.json").write_text(json.dumps(report, indent=1) + "\n")
    if progress:
        progress(f"[render] {stage}: {', '.join(files.values())} in {out}")
    return report


def task_html(stage: str, report: dict, out: Path) -> list[str]:
    e = html.escape
    files = report["render"]["files"]
    lines = evaluate.task_lines(report)
    parts = [f"<h2 id='task-{stage}'>{e(stage)}</h2>", "<p>" + "<br>".join(e(x) for x in lines[:3]) + "</p>"]
    parts.append(_image(stage, "paths", "paths to the targets", out / files["paths"]))
    if "video" in files:
        vid = out / files["video"]
        if vid.suffix == ".mp4":
            parts.append(
                f"<video id='video-{stage}' controls loop muted preload='auto' width='480'><source "
                f"src='{_data_uri(vid, 'video/mp4')}' type='video/mp4'></video>"
            )
        else:
            parts.append(f"<img alt='{stage} animation' src='{_data_uri(vid, 'image/gif')}'>")
    head = ("target (m)", "reached", "time (s)", "path / straight", "overturns", "mean distance (BL)")
    parts.append(
        f"<table class='targets' id='targets-{stage}'><tr>" + "".join(f"<th>{e(h)}</th>" for h in head) + "</tr>"
    )
    for r in report["targets"]:
        t = "-" if r["time_to_reach_s"] is None else f"{r['time_to_reach_s']:.2f}"
        cells = (
            f"({r['target_m'][0]:+.2f}, {r['target_m'][1]:+.2f})",
            "yes" if r["reached"] else "no",
            t,
            f"{r['path_over_straight']:.2f}",
            str(r["overturns"]),
            f"{r['mean_distance_bl']:.2f}",
        )
        parts.append("<tr>" + "".join(f"<td>{e(c)}</td>" for c in cells) + "</tr>")
    parts.append("</table>")
    return parts


def source(run: Path | None, pretrained: str | None):
    """(config, genomes, label, provenance) of a run, or of a shipped controller by
    its --pretrained name."""
    if pretrained:
        cfg, genomes, provenance, _ = evaluate.load_named(pretrained)
        return cfg, genomes, "pretrained", provenance
    cfg, genomes = evaluate.load_run(run)
    return cfg, genomes, Path(run).name, runs.read_info(run)


def rendered_files(out: Path, stages, curves: bool = True) -> list[Path]:
    """The files in out that rendering `stages` writes again (each named for its
    stage, and a run's fitness curves)."""
    if not out.is_dir():
        return []
    names = tuple(stages or ALL_STAGES)
    return sorted(
        p
        for p in out.iterdir()
        if (curves and p.name == "fitness.png") or any(p.name.startswith((f"{s}.", f"{s}_")) for s in names)
    )


def check_out(out: Path, stages, curves: bool = True, force: bool = False) -> None:
    """RunError if out is not a folder to render into, or (unless force) holds files
    rendering would replace."""
    if out.exists() and not out.is_dir():
        raise runs.RunError(f"{out}: exists and is not a folder; choose another --out")
    there = [] if force else rendered_files(out, stages, curves)
    if there:
        listed = ", ".join(p.name for p in there[:3]) + (", ..." if len(there) > 3 else "")
        raise runs.RunError(f"{out}: {listed} exist; pass --force to replace them, or choose another --out")


def render_all(run: Path | None, stages, out: Path, pretrained: str | None = None, progress=None) -> dict:
    cfg, genomes, label, _ = source(run, pretrained)
    stages = [s for s in (stages or ALL_STAGES) if s in genomes]
    if not stages:
        raise runs.RunError(f"{run}: has no finished stage to render")
    rows = {}  # read first: a damaged metrics file is an error before anything is written
    if run is not None and not pretrained:
        rows = {
            s: runs.read_metrics(Path(run) / s / "metrics.csv")
            for s in ALL_STAGES
            if (Path(run) / s / "metrics.csv").exists()
        }
    if progress:
        progress(f"[render] offscreen OpenGL: MUJOCO_GL={gl.current()}")
    result = {
        s: (render_task if s in TASK_STAGES else render_stage)(cfg, s, genomes, out, label, progress=progress)
        for s in stages
    }
    if rows:
        plots.fitness_curves(out / "fitness.png", rows)
    return result


def _data_uri(path: Path, mime: str) -> str:
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode()


def _image(stage: str, key: str, what: str, path: Path) -> str:
    return f"<p><img id='{key}-{stage}' alt='{stage} {what}' src='{_data_uri(path, 'image/png')}'></p>"


def stage_html(stage: str, sm: dict, out: Path) -> list[str]:
    """One stage's part of the report page: the longest jump's cycle first (or why
    there is none), then the whole-trial filmstrip, the video, the locus and the jumps."""
    e = html.escape
    files = sm["render"]["files"]
    parts = [f"<h2>{e(stage)}</h2>"]
    if "jump_cycle" in files:
        parts.append(_image(stage, "jump-cycle", "jump cycle", out / files["jump_cycle"]))
    else:
        parts.append(f"<p class='no-jump' id='no-jump-{stage}'>No jump in this trial, so no jump-cycle filmstrip.</p>")
    parts.append(_image(stage, "filmstrip", "filmstrip", out / files["filmstrip"]))
    if "video" in files:
        vid = out / files["video"]
        mime = "video/mp4" if vid.suffix == ".mp4" else "image/gif"
        if mime == "video/mp4":
            parts.append(
                f"<video id='video-{stage}' controls loop muted preload='auto' width='480'><source "
                f"src='{_data_uri(vid, mime)}' type='video/mp4'></video>"
            )
        else:
            parts.append(f"<img alt='{stage} animation' src='{_data_uri(vid, mime)}'>")
    parts.append(_image(stage, "trajectory", "trajectory", out / files["trajectory"]))
    parts.append(
        f"<p>{sm['n_jumps']} jumps, {sm['distance_bl']:.2f} body lengths, fitness {sm['fitness']:.5g} "
        f"({e(sm['fitness_kind'])})</p>"
    )
    if sm["jumps"]:
        parts.append("<table class='jumps'><tr><th>#</th>" + "".join(f"<th>{e(k)}</th>" for k in JUMP_FIELDS) + "</tr>")
        for k, j in enumerate(sm["jumps"], 1):
            parts.append(f"<tr><td>{k}</td>" + "".join(f"<td>{j[f]:.3g}</td>" for f in JUMP_FIELDS) + "</tr>")
        parts.append("</table>")
    return parts


def robustness_html(result: dict, out: Path) -> list[str]:
    """The robustness section: the grid's table, the bar's verdict and the plot
    (robustness.write's files in out)."""
    e = html.escape
    parts = [
        f"<h2 id='robustness'>Robustness ({e(result['stage'])})</h2>",
        "<p>The controller replayed with one parameter of the world changed at a time "
        "(<code>locustjump robustness</code>); the bar: " + e(robustness.bar_text()) + ".</p>",
        "<table class='robustness' id='robustness-table'><tr>"
        + "".join(f"<th>{e(c)}</th>" for c in robustness.COLUMNS)
        + "</tr>",
    ]
    for r in result["rows"]:
        cls = " class='overturned'" if r["overturned"] else ""
        parts.append(f"<tr{cls}>" + "".join(f"<td>{e(c)}</td>" for c in robustness.cells(r)) + "</tr>")
    parts.append("</table>")
    parts.append(
        "<ul id='robustness-bar'>" + "".join(f"<li>{e(line)}</li>" for line in robustness.bar_lines(result)) + "</ul>"
    )
    parts.append(
        "<pre id='robustness-sampled'>" + e("\n".join(robustness.sampled_lines(result.get("sampled")))) + "</pre>"
    )
    parts.append(_image(result["stage"], "robustness", "robustness plot", out / robustness.FILES[1]))
    return parts


HEADLINE = (
    ("n_jumps", "jumps", "{:d}"),
    ("distance_bl", "distance (body lengths)", "{:.2f}"),
    ("distance_m", "distance (m)", "{:.3f}"),
    ("overturned", "ever overturned", "{}"),
    ("min_up", "minimum S_y", "{:.3f}"),
)


def write_report(run: Path, progress=None) -> Path:
    """RUN/report.html: one self-contained page (images and video inlined)."""
    run = Path(run)
    cfg = runs.read_config(run)
    for s in ALL_STAGES:  # every result read before the rendering writes anything
        if runs.stage_done(run, s):
            runs.read_result(run, s)
    out = run / "render"
    metrics = render_all(run, None, out, progress=progress)
    last = [s for s in STAGES if s in metrics][-1]
    m = metrics[last]
    wall = sum(runs.read_result(run, s)["wall_s"] for s in ALL_STAGES if runs.stage_done(run, s))
    headline = {k: m[k] for k, _, _ in HEADLINE} | {"wall_s": wall, "stage": last}
    headline["tasks"] = {s: metrics[s]["summary"] for s in TASK_STAGES if s in metrics}  # goal-directed stages
    (run / "report.json").write_text(json.dumps(headline, indent=1) + "\n")
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>locustjump report: {e(run.name)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}"
        "img,video{max-width:100%}pre{background:#f6f6f6;padding:1em;overflow:auto}"
        "tr.overturned td{color:#b00}</style></head><body>",
        f"<h1>locustjump: {e(run.name)}</h1>",
        f"<h2>Headline ({e(last)}, {m['duration_s']:.1f} s trial)</h2><table id='headline'>",
    ]
    for key, name, fmt in HEADLINE:
        val = m[key]
        shown = ("yes" if val else "no") if isinstance(val, bool) else fmt.format(val)
        parts.append(
            f"<tr><th>{e(name)}</th><td class='metric' data-key='{key}' "
            f"data-value='{json.dumps(val)}'>{e(shown)}</td></tr>"
        )
    parts.append(
        "<tr><th>training wall time (s)</th><td class='metric' data-key='wall_s' "
        f"data-value='{wall}'>{wall:.1f}</td></tr></table>"
    )
    for stage, sm in metrics.items():
        parts += task_html(stage, sm, out) if stage in TASK_STAGES else stage_html(stage, sm, out)
    if "compose" in metrics:  # one batch for the world axes, plus the finer timesteps
        _, genomes = evaluate.load_run(run)
        rob = robustness.run(cfg, "compose", genomes, source=run.name)
        robustness.write(rob, out, force=True)  # the render folder is the report's own, rewritten each time
        if progress:
            drawn = rob["sampled"]["worlds"] if rob["sampled"] else 0
            points = f"{len(rob['rows'])} grid points and {drawn} sampled worlds"
            progress(f"[report] robustness: {points} in {rob['wall_s']:.1f} s")
        parts += robustness_html(rob, out)
    if (out / "fitness.png").exists():
        parts.append(
            f"<h2>Fitness</h2><p><img alt='fitness curves' src='{_data_uri(out / 'fitness.png', 'image/png')}'></p>"
        )
    parts.append(f"<h2>Config</h2><pre>{e(config_mod.dumps_toml(cfg))}</pre></body></html>")
    page = run / "report.html"
    runs.atomic_write(page, "\n".join(parts).encode())
    if progress:
        progress(f"[report] {page}")
    return page
