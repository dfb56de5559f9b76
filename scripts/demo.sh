#!/usr/bin/env bash
# Command 1 of the README: set everything up, then build the tree, render the preview and write the
# report for the built-in GOAL=10000 scene. Extra arguments go to kdcast_run.py, e.g.
#   bash scripts/demo.sh --shading shadows --boxes
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

bash scripts/setup.sh
blender=${BLENDER:-$(command -v blender)}
out=out/demo
"$blender" -b --factory-startup --python-exit-code 1 -P blender_scripts/kdcast_run.py \
  -- --goal 10000 --out "$out" "$@"

echo
echo "demo: preview image  $root/$out/preview.png"
echo "demo: report         $root/$out/report.md  (and report.json)"
