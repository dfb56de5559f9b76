#!/usr/bin/env bash
# Set-up shared by scripts/demo.sh and scripts/test.sh. Safe to run again: each step checks first
# and does only what is missing, except the native build, which is incremental.
#
#   bash scripts/setup.sh           Blender, .venv, the kdcast module, the add-on's bundled copy
#   bash scripts/setup.sh --tests   also what scripts/test.sh needs: pytest in Blender's Python,
#                                   .venv-bpy45 / .venv-bpy50 with the PyPI bpy 4.5 and 5.0.1 wheels,
#                                   and for the window tests xvfb, xdotool, imagemagick, Mesa
#
# Environment: BLENDER=/path/to/blender picks a Blender; PYTHON=python3.11 picks the Python for the
# venvs (the bpy wheels and Debian's Blender 3.4.1 both need 3.11). pip's own variables work too,
# e.g. PIP_FIND_LINKS=/folder/with/wheels.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"

for_tests=0
for arg in "$@"; do
  case $arg in
    --tests) for_tests=1 ;;
    *) echo "usage: bash scripts/setup.sh [--tests]" >&2; exit 2 ;;
  esac
done

log() { echo "setup: $*"; }
die() { echo "setup: error: $*" >&2; exit 1; }
venv_packages=(numpy pytest hypothesis pybind11 scikit-build-core matplotlib)
bpy_packages=(numpy pytest hypothesis)

# --- 1. System packages: Blender, Python 3.11 with venv and headers, a C++ compiler, CMake -------
python=${PYTHON:-python3}
if ! "$python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' 2>/dev/null \
    && command -v python3.11 >/dev/null; then
  python=python3.11
fi
blender=${BLENDER:-$(command -v blender || true)}
[ -n "${BLENDER:-}" ] && [ ! -x "$BLENDER" ] && die "BLENDER=$BLENDER is not an executable file"

# Which of numpy and pytest Blender's Python imports, and its version ("3.11 numpy pytest").
blender_python() {
  "$blender" -b --factory-startup --python-exit-code 1 --python-expr '
import importlib.util, sys
found = [name for name in ("numpy", "pytest") if importlib.util.find_spec(name)]
print("KDCAST_PY=%d.%d %s" % (sys.version_info[0], sys.version_info[1], " ".join(found)))' \
    2>/dev/null | sed -n 's/^KDCAST_PY=//p' || true
}

missing=()
if [ -z "$blender" ]; then
  missing+=(blender python3-numpy)
  [ "$for_tests" = 1 ] && missing+=(python3-pytest)
else
  blender_info=$(blender_python)
  [[ " $blender_info " == *" numpy "* ]] || missing+=(python3-numpy)
  [ "$for_tests" = 1 ] && [[ " $blender_info " != *" pytest "* ]] && missing+=(python3-pytest)
fi
command -v "$python" >/dev/null || missing+=(python3)
"$python" -c 'import ensurepip, venv' 2>/dev/null || missing+=(python3-venv)
"$python" -c 'import os, sysconfig; assert os.path.isfile(os.path.join(sysconfig.get_paths()["include"], "Python.h"))' \
  2>/dev/null || missing+=(python3-dev)
command -v c++ >/dev/null || missing+=(g++)
command -v cmake >/dev/null || missing+=(cmake)
# The ui-3.4 suite (tests/ui): a virtual display, synthetic clicks and keys, screenshots, and
# Mesa's software OpenGL for Blender's window.
if [ "$for_tests" = 1 ]; then
  command -v Xvfb >/dev/null || missing+=(xvfb)
  command -v xdotool >/dev/null || missing+=(xdotool)
  command -v import >/dev/null || missing+=(imagemagick)
  compgen -G "/usr/lib/*/dri/swrast_dri.so" >/dev/null || missing+=(libgl1-mesa-dri)
fi

if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    log "installing ${missing[*]} with apt-get"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    blender=${BLENDER:-$(command -v blender || true)}
    [ -n "$blender" ] && blender_info=$(blender_python)
  else
    die "missing: ${missing[*]}
  On Debian/Ubuntu run:  sudo apt-get install ${missing[*]}
  (or point BLENDER=/path/to/blender at a Blender whose Python is 3.11), then run this again."
  fi
fi
[ -n "$blender" ] || die "no blender on PATH after installing it; set BLENDER=/path/to/blender"
[[ " $blender_info " == *" numpy "* ]] \
  || die "$blender cannot import numpy: install python3-numpy (Debian's Blender uses the system Python)"
if [ "$for_tests" = 1 ] && [[ " $blender_info " != *" pytest "* ]]; then
  die "$blender cannot import pytest: install python3-pytest (Debian's Blender uses the system Python)"
fi
"$python" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))' \
  || log "warning: $("$python" --version) is not Python 3.11: Debian's Blender 3.4.1 and the bpy wheels need 3.11"

# --- 2. The project venv ---------------------------------------------------------------------
if [ ! -x .venv/bin/python ]; then
  log "creating .venv with $("$python" --version)"
  "$python" -m venv .venv
fi
if ! .venv/bin/python -c 'import numpy, pytest, hypothesis, pybind11, scikit_build_core, matplotlib' 2>/dev/null; then
  log "installing ${venv_packages[*]} into .venv"
  .venv/bin/python -m pip install -q "${venv_packages[@]}"
fi

# --- 3. The native module: one wheel, installed into every venv that needs it -----------------
log "building kdcast (native/, incremental)"
rm -rf build/wheelhouse
# The lock keeps two builds (e.g. two clones on one machine) from running at once.
flock /tmp/kdcast-build.lock .venv/bin/python -m pip wheel -q --no-build-isolation --no-deps \
  -w build/wheelhouse ./native
wheel=$(ls build/wheelhouse/kdcast-*.whl)
install_kdcast() {  # the version number does not change between builds: force the new files in
  "$1" -m pip install -q --force-reinstall --no-deps "$wheel"
  "$1" -c 'import kdcast' || die "kdcast does not import in $1"
}
install_kdcast .venv/bin/python

# --- 4. The add-on's bundled copy of kdcast (addon/_vendor, ignored by git) ------------------
.venv/bin/python blender_scripts/build_addon_zip.py --vendor-only >/dev/null
blender_version=${blender_info%% *}
venv_python=$(.venv/bin/python -c 'import sys; print("%d.%d" % sys.version_info[:2])')
[ "$blender_version" = "$venv_python" ] \
  || die "$blender runs Python $blender_version but .venv is $venv_python: the bundled kdcast would not import; set PYTHON=python$blender_version, delete .venv and run again"
log "blender: $blender (Python $blender_version)"

# --- 5. Optional: venvs with the PyPI bpy wheels --------------------------------------------
bpy_venv() {  # folder, pip requirement, version prefix
  local folder=$1 requirement=$2 prefix=$3
  [ -x "$folder/bin/python" ] || { log "creating $folder"; "$python" -m venv "$folder"; }
  if ! "$folder/bin/python" - "$prefix" <<'EOF' 2>/dev/null
import importlib.metadata, sys
assert importlib.metadata.version("bpy").startswith(sys.argv[1])
import numpy, pytest, hypothesis
EOF
  then
    log "installing $requirement ${bpy_packages[*]} into $folder (the bpy wheel is ~370 MB)"
    "$folder/bin/python" -m pip install -q "$requirement" "${bpy_packages[@]}"
  fi
  install_kdcast "$folder/bin/python"
}
if [ "$for_tests" = 1 ]; then
  bpy_venv .venv-bpy45 "bpy==4.5.*" "4.5."
  bpy_venv .venv-bpy50 "bpy==5.0.1" "5.0.1"
fi

log "ready"
