#!/usr/bin/env bash
# Set-up shared by scripts/demo.sh and scripts/test.sh. Safe to run again: each step checks first
# and does only what is missing, except the native build, which is incremental.
#
#   bash scripts/setup.sh           Blender, .venv, the kdcast module built for every supported
#                                   CPython found (3.11, 3.12, 3.13), the add-on's bundled copy
#   bash scripts/setup.sh --tests   also what scripts/test.sh needs: pytest in Blender's Python,
#                                   all three Pythons (missing ones stop it), and .venv-bpy45 /
#                                   .venv-bpy50 (Python 3.11) and .venv-bpy52 / .venv-bpy53 (3.13)
#                                   with the PyPI bpy 4.5, 5.0.1, 5.2 LTS and 5.3 wheels,
#                                   and for the window tests (ui-3.4) xvfb, xdotool, imagemagick, Mesa
#
# Environment: BLENDER=/path/to/blender picks a Blender. Pythons are found by
# blender_scripts/find_python.py: PYTHON311= / PYTHON312= / PYTHON313= (PYTHON= is read as
# PYTHON311), else python3.1x / python3 on PATH, else $(pyenv root)/versions/3.1x.*. Debian's
# Blender 3.4.1 and the bpy 4.5 / 5.0 wheels need 3.11, bpy 5.2 / 5.3 need 3.13. pip's own
# variables work too, e.g. PIP_FIND_LINKS=/folder/with/wheels.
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
export PYTHON311=${PYTHON311:-${PYTHON:-}}
find_python() {  # version: the interpreter's path on stdout, or the reason on stderr
  python3 blender_scripts/find_python.py "$1"
}
python=$(find_python 3.11 2>/dev/null || true)
python=${python:-${PYTHON311:-python3}}  # none yet: apt-get may bring it (python3 is 3.11 on Debian 12)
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

# --- 3. The native module: one build per CPython, each installed into the venvs of its Python ------
# build_addon_zip.py builds each (incrementally, one build at a time across clones) into
# build/wheelhouse/cp3XX/ and bundles them all into addon/_vendor/kdcast (ignored by git). The tests
# need every Python; a plain set-up (scripts/demo.sh) bundles those it finds and warns about the rest.
log "building kdcast for every supported Python (native/, incremental)"
skip_missing=(--skip-missing)
[ "$for_tests" = 1 ] && skip_missing=()
.venv/bin/python blender_scripts/build_addon_zip.py --vendor-only "${skip_missing[@]}" \
  || die "the native build failed (see above)"
wheel_for() {  # python version -> the wheel built for it
  ls build/wheelhouse/cp${1/./}/kdcast-*.whl 2>/dev/null | tail -n 1
}
install_kdcast() {  # python: the version number does not change between builds: force the new files in
  local version wheel
  version=$("$1" -c 'import sys; print("%d.%d" % sys.version_info[:2])')
  wheel=$(wheel_for "$version")
  [ -n "$wheel" ] || die "no kdcast build for Python $version (needed by $1)"
  "$1" -m pip install -q --force-reinstall --no-deps "$wheel"
  "$1" -c 'import kdcast' || die "kdcast does not import in $1"
}
install_kdcast .venv/bin/python

blender_version=${blender_info%% *}
[ -n "$(wheel_for "$blender_version")" ] \
  || die "$blender runs Python $blender_version, which has no kdcast build: the bundled add-on would not load there"
log "blender: $blender (Python $blender_version)"

# --- 4. Optional: venvs with the PyPI bpy wheels --------------------------------------------
bpy_venv() {  # folder, pip requirement, bpy version prefix, Python version
  local folder=$1 requirement=$2 prefix=$3 version=$4 base
  if [ -x "$folder/bin/python" ] \
      && ! "$folder/bin/python" -c "import sys; sys.exit('%d.%d' % sys.version_info[:2] != '$version')"; then
    log "$folder is not Python $version: creating it again"
    rm -rf "$folder"
  fi
  if [ ! -x "$folder/bin/python" ]; then
    base=$(find_python "$version") || die "$folder needs Python $version (see above)"
    log "creating $folder with Python $version ($base)"
    "$base" -m venv "$folder"
  fi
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
  bpy_venv .venv-bpy45 "bpy==4.5.*" "4.5." 3.11
  bpy_venv .venv-bpy50 "bpy==5.0.1" "5.0.1" 3.11
  bpy_venv .venv-bpy52 "bpy==5.2.*" "5.2." 3.13
  bpy_venv .venv-bpy53 "bpy==5.3.*" "5.3." 3.13
fi

log "ready"
