#!/usr/bin/env bash
# Regenerates the figures the README shows (docs/figures/) from a run of `bimanual reproduce`.
# Nothing in docs/figures is drawn by hand: rerun this after a change that moves the results.
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(mktemp -d)
bimanual reproduce --variant "${1:-paper}" --out "$out"
mkdir -p docs/figures
cp "$out/fig3_object_tracking.png" "$out/fig7_squeeze_force_rms.png" "$out/motion.gif" docs/figures/
echo "updated docs/figures from $out (report: $out/report.md)"
