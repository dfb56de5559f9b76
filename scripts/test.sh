#!/usr/bin/env bash
# Command 2 of the README (and CI's .ci/run): set everything up, then run every test suite, each
# under a time limit, and print a summary. Exits non-zero when the set-up or any suite fails.
#
#   native        .venv pytest tests/native                    (the kdcast module)
#   addon         .venv pytest tests/addon                     (the add-on's bpy-free modules)
#   docs          every relative link and picture of README.md and docs/ exists (check_doc_links.py)
#   sanitize      tests/native again on an ASan + UBSan build  (scripts/sanitize.sh)
#   headless      .venv pytest tests/headless                  (kdcast_run/kdcast_scaling in blender -b)
#   blender-3.4   tests/blender inside Debian's Blender        (blender -b -P run_in_blender.py)
#   goal-3.4      the GOAL scene tests inside the same Blender
#   ui-3.4        .venv pytest tests/ui: the add-on in Blender 3.4's real window (Xvfb, xdotool)
#   bpy-4.5/5.0   pytest tests/blender with the PyPI bpy wheels on Python 3.11 (4.5 LTS, 5.0.1)
#   bpy-5.2/5.3   the same with the bpy 5.2 LTS and 5.3 wheels on Python 3.13
#   goal-bpy-*    the GOAL scene tests with each bpy wheel
set -uo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

started=$(date +%s)
if ! bash scripts/setup.sh --tests; then
  echo "test: set-up failed (see above); no tests were run" >&2
  exit 1
fi
blender=${BLENDER:-$(command -v blender)}
# tests/headless runs this Blender and fails, instead of skipping, when it is missing.
export KDCAST_BLENDER=$blender KDCAST_REQUIRE_BLENDER=1

names=() results=() seconds=()
suite() {  # name, time limit in seconds, command...
  local name=$1 limit=$2
  shift 2
  echo
  echo "=== $name: $*"
  local begin rc
  begin=$(date +%s)
  timeout -k 30 "$limit" "$@"
  rc=$?
  if [ $rc = 124 ] || [ $rc = 137 ]; then
    echo "test: $name ran past its ${limit} s limit" >&2
    # The window suite's Blender runs in a session of its own (so Esc and the pointer reach only
    # it): a killed pytest leaves it behind, busy, slowing every later suite. Stop it.
    pkill -f "$root/tests/ui/window_channel.py" 2>/dev/null
  fi
  names+=("$name") results+=("$rc") seconds+=($(( $(date +%s) - begin )))
}

suite native 1800 .venv/bin/python -m pytest -q tests/native
suite addon 600 .venv/bin/python -m pytest -q tests/addon
suite docs 60 .venv/bin/python scripts/check_doc_links.py
suite sanitize 1800 bash scripts/sanitize.sh
suite headless 1200 .venv/bin/python -m pytest -q tests/headless
suite blender-3.4 1200 "$blender" -b --factory-startup --python-exit-code 1 -P tests/blender/run_in_blender.py
suite goal-3.4 600 "$blender" -b --factory-startup --python-exit-code 1 -P tests/headless/run_in_blender.py
# One real window for 45 tests (three of them build 1.2M triangles each on one thread): 16 min in
# a fresh-clone run on the 2-core machine (2026-12-18) beside a busy Blender left over from an
# earlier run, 20 min beside a benchmark; the limit only guards against a hang.
suite ui-3.4 2400 .venv/bin/python -m pytest -q -rxX --durations=10 tests/ui
for version in 45 50 52 53; do
  python=.venv-bpy$version/bin/python
  label="bpy-${version:0:1}.${version:1}"
  suite "$label" 1200 "$python" -m pytest -q tests/blender
  suite "goal-$label" 600 "$python" -m pytest -q tests/headless/test_goal_scene.py
done

echo
echo "=== summary ($(( $(date +%s) - started )) s in all, set-up included)"
failed=0
for i in "${!names[@]}"; do
  if [ "${results[$i]}" = 0 ]; then verdict=passed; else verdict="FAILED (status ${results[$i]})"; failed=1; fi
  printf '  %-14s %-22s %5s s\n' "${names[$i]}" "$verdict" "${seconds[$i]}"
done
if [ $failed = 0 ]; then echo "test: all suites passed"; else echo "test: some suites failed" >&2; fi
exit $failed
