#!/usr/bin/env bash
# Developer helper: (re)build and install the kdcast module into .venv, one build at a time.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
py=${KDCAST_PYTHON:-$root/.venv/bin/python}
exec flock /tmp/kdcast-build.lock "$py" -m pip install -q --no-build-isolation "$root/native"
