#!/usr/bin/env bash
# Creates .venv-bench for the peer benchmark (bench/bench_peers.py): numpy, the peers embreex
# (Embree 4) and open3d (RaycastingScene), and kdcast built from ./native in its own build folder
# (native/build/bench), so it never collides with the project's .venv build. Safe to run again: each step
# checks first. The peers are benchmark-only; nothing in the add-on or native/ depends on them.
#
#   bash bench/setup_bench.sh            create/update .venv-bench
#   PYTHON=python3.11 bash bench/setup_bench.sh
#
# A peer that cannot be installed is reported and skipped (the benchmark then leaves it out).
set -uo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
python=${PYTHON:-python3}
venv=.venv-bench
log() { echo "setup_bench: $*"; }

if [ ! -x "$venv/bin/python" ]; then
  log "creating $venv with $("$python" --version)"
  "$python" -m venv "$venv" || { log "error: could not create $venv"; exit 1; }
fi
py=$venv/bin/python

"$py" -c 'import numpy' 2>/dev/null || "$py" -m pip install -q numpy || { log "error: numpy did not install"; exit 1; }

# The peers, one by one: a failure of one leaves the others usable.
for peer in embreex open3d; do
  if "$py" -c "import $peer" 2>/dev/null; then
    log "$peer present ($("$py" -c "import importlib.metadata as m; print(m.version('$peer'))"))"
  elif "$py" -m pip install -q "$peer"; then
    "$py" -c "import $peer" 2>/dev/null && log "installed $peer" || log "warning: $peer installed but does not import"
  else
    log "warning: $peer could not be installed; bench_peers.py will skip it"
  fi
done

# kdcast from ./native, in native/build/bench (scikit-build-core's build-dir is relative to native/),
# incremental, under the lock the project's other builds take so two compilations never share the cores.
log "building kdcast from native/ into $venv (build dir native/build/bench)"
flock /tmp/kdcast-build.lock "$py" -m pip install -q --force-reinstall --no-deps \
  -C build-dir=build/bench ./native || { log "error: kdcast did not build"; exit 1; }
"$py" -c 'import kdcast' || { log "error: kdcast does not import in $venv"; exit 1; }
log "ready: $venv ($("$py" -c 'import sys; print(sys.version.split()[0])'))"
