"""`locustjump render` and `locustjump report`: files for one stage, one page per run."""

from __future__ import annotations

import base64
import csv
import html
import json
import time
from pathlib import Path

from locustjump import config as config_mod
from locustjump import creature, evaluate, runs
from locustjump.config import CONTROL_DT, STAGES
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


def render_stage(cfg, stage: str, genomes: dict, out: Path, label: str, video: bool = True, progress=None) -> dict:
    """Replay `stage` and write its video, filmstrip, trajectory plot, jump table and
    metrics; progress(message) hears when they are written."""
    out.mkdir(parents=True, exist_ok=True)
    metrics, traj, qpos = evaluate.replay(cfg, stage, genomes, with_qpos=True)
    model = creature.build(cfg.physics).model
    files = {}
    t0 = time.perf_counter()
    if video:
        files["video"] = render.write_video(out / f"{stage}", model, qpos).name
    video_s = time.perf_counter() - t0
    idx = render.filmstrip_indices(len(qpos))
    images = [img for _, img in render.frames(model, qpos, idx, camera="side", size=(240, 320))]
    plots.filmstrip(out / f"{stage}_filmstrip.png", images, [i * CONTROL_DT for i in idx], f"{label}: {stage}")
    files["filmstrip"] = f"{stage}_filmstrip.png"
    plots.trajectory(out / f"{stage}_trajectory.png", traj, f"{label}: {stage}, torso height against distance")
    files["trajectory"] = f"{stage}_trajectory.png"
    with open(out / f"{stage}_jumps.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(("jump",) + JUMP_FIELDS)
        for k, j in enumerate(metrics["jumps"], 1):
            w.writerow((k,) + tuple(f"{j[key]:.6g}" for key in JUMP_FIELDS))
    files["jumps"] = f"{stage}_jumps.csv"
    metrics["render"] = {"video_s": round(video_s, 2), "files": files}
    (out / f"{stage}_metrics.json").write_text(json.dumps(metrics, indent=1) + "\n")
    if progress:
        progress(f"[render] {stage}: {', '.join(files.values())} in {out} (video {video_s:.1f} s)")
    return metrics


def source(run: Path | None, pretrained: bool):
    if pretrained:
        cfg, genomes, provenance = evaluate.load_pretrained()
        return cfg, genomes, "pretrained", provenance
    cfg, genomes = evaluate.load_run(run)
    return cfg, genomes, Path(run).name, runs.read_info(run)


def render_all(run: Path | None, stages, out: Path, pretrained: bool = False, progress=None) -> dict:
    cfg, genomes, label, _ = source(run, pretrained)
    stages = [s for s in (stages or STAGES) if s in genomes]
    if not stages:
        raise runs.RunError(f"{run}: has no finished stage to render")
    result = {s: render_stage(cfg, s, genomes, out, label, progress=progress) for s in stages}
    if run is not None and not pretrained:
        rows = {
            s: runs.read_metrics(Path(run) / s / "metrics.csv")
            for s in STAGES
            if (Path(run) / s / "metrics.csv").exists()
        }
        if rows:
            plots.fitness_curves(out / "fitness.png", rows)
    return result


def _data_uri(path: Path, mime: str) -> str:
    return f"data:{mime};base64," + base64.b64encode(path.read_bytes()).decode()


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
    out = run / "render"
    metrics = render_all(run, None, out, progress=progress)
    last = [s for s in STAGES if s in metrics][-1]
    m = metrics[last]
    wall = sum(json.loads((run / s / "result.json").read_text())["wall_s"] for s in STAGES if runs.stage_done(run, s))
    headline = {k: m[k] for k, _, _ in HEADLINE} | {"wall_s": wall, "stage": last}
    (run / "report.json").write_text(json.dumps(headline, indent=1) + "\n")
    e = html.escape
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>locustjump report: {e(run.name)}</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}"
        "img,video{max-width:100%}pre{background:#f6f6f6;padding:1em;overflow:auto}</style></head><body>",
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
        files = sm["render"]["files"]
        parts.append(f"<h2>{e(stage)}</h2>")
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
        for key in ("filmstrip", "trajectory"):
            parts.append(f"<p><img alt='{stage} {key}' src='{_data_uri(out / files[key], 'image/png')}'></p>")
        parts.append(
            f"<p>{sm['n_jumps']} jumps, {sm['distance_bl']:.2f} body lengths, fitness {sm['fitness']:.5g} "
            f"({e(sm['fitness_kind'])})</p>"
        )
        if sm["jumps"]:
            parts.append(
                "<table class='jumps'><tr><th>#</th>" + "".join(f"<th>{e(k)}</th>" for k in JUMP_FIELDS) + "</tr>"
            )
            for k, j in enumerate(sm["jumps"], 1):
                parts.append(f"<tr><td>{k}</td>" + "".join(f"<td>{j[f]:.3g}</td>" for f in JUMP_FIELDS) + "</tr>")
            parts.append("</table>")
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
