"""scripts/choose_again.py: a finished run's final choice made again in a copy, under
other select_* keys, the source left as it was."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from locustjump import backends, config, creature, train

SCRIPT = Path(__file__).parents[1] / "scripts" / "choose_again.py"
SELECT = ["randomize.draws=2", "compose.select_worlds=3", "compose.select_candidates=3", "ga.generations=3"]


def _run(*args):
    return subprocess.run([sys.executable, SCRIPT, *map(str, args)], capture_output=True, text=True, timeout=600)


def test_a_copy_chooses_again_with_the_gate_and_the_source_is_untouched(tmp_path):
    cfg = config.load("tiny", overrides=SELECT)
    be = backends.make(cfg.eval, creature.build(cfg.physics))
    src = tmp_path / "src"
    for stage in ("takeoff", "landing", "compose"):
        train.train_stage(cfg, stage, src, train.frozen_for(stage, src, cfg), be)
    (src / "config.toml").write_text(config.dumps_toml(cfg))
    before = {p: p.read_bytes() for p in src.rglob("*") if p.is_file()}

    out = tmp_path / "gated"
    gated = ["--set", "compose.select_gate=true", "--set", "compose.select_bar=seed"]
    res = _run(src, out, "compose", *gated)
    assert res.returncode == 0, res.stderr
    assert {p: p.read_bytes() for p in src.rglob("*") if p.is_file()} == before
    lines = (out / "compose" / "selection.csv").read_text().splitlines()
    champions = np.load(src / "compose" / train.CHAMPIONS)
    assert lines[0] == "generation,survives,score,chosen,gate" and len(lines) == 1 + min(3, len(champions))
    assert sum(int(line.split(",")[3]) for line in lines[1:]) == 1  # one chosen
    result = json.loads((out / "compose" / "result.json").read_text())
    assert result["chosen_again"] and set(result["selected"]) >= {"gate", "gate_passed"}
    assert res.stdout.splitlines()[-1] == json.dumps(result["selected"])
    kept = config.load(path=str(out / "config.toml"))
    assert kept.compose.select_gate and kept.compose.select_bar == "seed"
    for f in ("metrics.csv", "champions.npy"):  # its training, as it was
        assert (out / "compose" / f).read_bytes() == (src / "compose" / f).read_bytes()
    # the same choice again gives the same bytes
    again = _run(src, tmp_path / "again", "compose", *gated)
    assert again.returncode == 0, again.stderr
    for f in ("selection.csv", "best_genome.npy"):
        assert (tmp_path / "again" / "compose" / f).read_bytes() == (out / "compose" / f).read_bytes()

    refused = _run(src, out, "compose", *gated)  # never over what exists
    assert refused.returncode == 2 and refused.stderr == f"error: {out}: exists; choose a new folder\n"
    bad = _run(src, tmp_path / "bad", "compose", "--set", "compose.select_bar=nope")
    assert bad.returncode == 2 and len(bad.stderr.splitlines()) == 1 and "compose.select_bar" in bad.stderr
    assert not (tmp_path / "bad").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["again", "gated", "src"]  # no work folder left
    unfinished = _run(tmp_path / "nowhere", tmp_path / "x", "compose")
    assert unfinished.returncode == 2 and "has no finished compose stage" in unfinished.stderr
