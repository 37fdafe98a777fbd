#!/usr/bin/env bash
# The main job on the embedded default: simulate the quick 2D scene (N=256, p~=0.05, to
# gamma=1 in the paper's steps of 1e-4), then inspect its final snapshot.
set -euo pipefail
build=${1:-build}
out=${DEMO_OUT:-demo-out}
bin="$build/yieldscale"
mkdir -p "$out"
run=$("$bin" simulate --scene data/scenes/quick-2d.toml --seed 1 --out "$out/runs" --resume)
echo "run file: $run"
"$bin" inspect "$run" | tee "$out/final-snapshot.json"
echo "demo output in $out/"
