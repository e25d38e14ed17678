#!/usr/bin/env bash
# Issue 17's GPU figures, on a machine with an NVIDIA GPU (about 10 minutes, most of it
# compiling Warp's kernels the first time): the card, the warp tests on the GPU
# (agreement with C MuJoCo, determinism, a world independent of its batch, the pooled
# study, the controller on the device against the host), the benchmark at 1k-64k worlds
# (both loops against the open loop: where the controller should run), and the engine
# axis of the shipped controllers. Everything lands in OUT; the benchmark's JSON goes in
# docs/performance.md.
#
# usage: bash scripts/gpu_check.sh [OUT]   (default: runs/gpu-check)
set -euo pipefail
out=${1:-runs/gpu-check}
mkdir -p "$out"
python3 -m pip install --quiet --disable-pip-version-check -e '.[test,warp]'
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv >"$out/gpu.csv"
LOCUSTJUMP_WARP_TEST_DEVICE=cuda:0 python3 -m pytest -q tests/test_warp.py >"$out/tests.txt" 2>&1 || echo "some warp tests failed on the GPU: $out/tests.txt"
locustjump bench --backend warp --device cuda:0 --json | tee "$out/bench.json"
locustjump fidelity --pretrained --engine warp --json >"$out/engine.json" || echo "the engine axis fails for a shipped controller: $out/engine.json"
echo "wrote $out"
