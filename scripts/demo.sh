#!/usr/bin/env bash
# The main job on the embedded default: the quick study (data/studies/quick.toml: 2D, two
# pressures, four sizes, 16 runs each) with the local backend, then its analysis, fit and report.
# Re-running reuses every finished run and finishes in seconds.
set -euo pipefail
build=${1:-build}
out=${DEMO_OUT:-demo-out}
"$build/yieldscale" study data/studies/quick.toml --out "$out" -j "$(nproc)" >/dev/null
echo
echo "report: $out/report/report.md   (figures in $out/report/figures/, tables in $out/report/tables/)"
