#!/usr/bin/env bash
# The whole native test suite under AddressSanitizer + UndefinedBehaviorSanitizer.
#
#   bash scripts/sanitize.sh [pytest arguments...]     (default: tests/native)
#
# Builds kdcast with -DKDCAST_SANITIZE=ON in its own build directory (native/build/asan) and
# installs it into build/asan-site, so the ordinary Release module in .venv is left untouched.
# The tests then import that copy (PYTHONPATH) with the ASan runtime preloaded into the plain
# Python interpreter. Any sanitizer report aborts the process, which fails the run. Hypothesis
# uses the smaller "sanitize" profile: instrumented code is several times slower, and the point
# here is memory and UB errors on every code path, not example count.
#
# Environment: KDCAST_PYTHON (default .venv/bin/python), KDCAST_SANITIZE_EXAMPLES (default 8),
# KDCAST_FUZZ_SECONDS (default 5),
# KDCAST_SANITIZE_SKIP_BUILD=1 to reuse an existing build/asan-site.
set -euo pipefail

root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
py=${KDCAST_PYTHON:-$root/.venv/bin/python}
site=$root/build/asan-site
examples=${KDCAST_SANITIZE_EXAMPLES:-8}

log() { echo "sanitize: $*"; }

if [ "${KDCAST_SANITIZE_SKIP_BUILD:-0}" != 1 ]; then
  log "building kdcast with ASan + UBSan into $site (build dir native/build/asan)"
  # The same lock as scripts/build_native.sh: one native build at a time on this machine.
  rm -rf "$site"
  CMAKE_BUILD_PARALLEL_LEVEL=${CMAKE_BUILD_PARALLEL_LEVEL:-2} \
    flock /tmp/kdcast-build.lock "$py" -m pip install -q --no-build-isolation --no-deps \
      -C build-dir=native/build/asan \
      -C cmake.define.KDCAST_SANITIZE=ON \
      -C cmake.build-type=RelWithDebInfo \
      -C install.strip=false \
      --target "$site" ./native
fi

# ASan must be the first DSO loaded; the interpreter itself is not instrumented. libstdc++ is
# preloaded too: python is not a C++ program, and without it ASan's __cxa_throw interceptor finds
# no real __cxa_throw and aborts on the first C++ exception (every ValueError the bindings raise).
asan_runtime=$(gcc -print-file-name=libasan.so)
cxx_runtime=$(gcc -print-file-name=libstdc++.so)
[ -f "$asan_runtime" ] || { echo "sanitize: libasan.so not found (install gcc's libasan)" >&2; exit 1; }
preload="$asan_runtime $cxx_runtime"

# Prove the instrumented copy is the one imported before trusting a green run.
LD_PRELOAD=$preload ASAN_OPTIONS=detect_leaks=0 PYTHONPATH=$site "$py" - "$site" <<'EOF'
import os, sys
import kdcast
where = os.path.realpath(kdcast.__file__)
if not where.startswith(os.path.realpath(sys.argv[1])):
    sys.exit(f"sanitize: imported kdcast from {where}, not from the sanitized build")
print(f"sanitize: using {where}")
EOF

if [ $# -eq 0 ]; then
  set -- tests/native
fi

log "running pytest $* (hypothesis profile 'sanitize', $examples examples)"
# detect_leaks=0: CPython itself "leaks" interned objects at exit. abort_on_error / halt_on_error:
# the first report kills the process, so pytest cannot swallow it. allocator_may_return_null=1:
# an impossible malloc (the hostile-size tests ask for terabytes) returns NULL as it does without
# ASan (numpy then raises MemoryError). ASan's operator new still aborts instead of throwing
# std::bad_alloc; KDCAST_UNDER_ASAN=1 lets the one test that relies on bad_alloc skip itself.
# log_path: pytest captures file descriptor 2 while a test runs, and a report written there dies
# with the process; reports go to files instead, printed below when the run fails.
# Made before LD_PRELOAD is set: mktemp under ASan would report its own leaks and fail.
reports=$(mktemp -d "${TMPDIR:-/tmp}/kdcast-sanitize.XXXXXX")
export LD_PRELOAD=$preload
export ASAN_OPTIONS=detect_leaks=0:abort_on_error=1:allocator_may_return_null=1:log_path=$reports/asan
export UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1:log_path=$reports/ubsan
export KDCAST_UNDER_ASAN=1
export PYTHONPATH=$site${PYTHONPATH:+:$PYTHONPATH}
export KDCAST_HYPOTHESIS_PROFILE=sanitize
export KDCAST_FUZZ_SECONDS=${KDCAST_FUZZ_SECONDS:-5}
# The profile is registered before pytest imports tests/native/conftest.py, which loads the
# profile named by KDCAST_HYPOTHESIS_PROFILE.
rc=0
"$py" - "$examples" "$@" <<'EOF' || rc=$?
import sys
from hypothesis import HealthCheck, settings
settings.register_profile("sanitize", max_examples=int(sys.argv[1]), deadline=None, print_blob=True,
                          suppress_health_check=list(HealthCheck))
import pytest
sys.exit(pytest.main(["-q", "-p", "no:cacheprovider", "-W", "ignore::pytest.PytestAssertRewriteWarning", *sys.argv[2:]]))
EOF
if [ $rc != 0 ]; then
  for report in "$reports"/*; do
    [ -e "$report" ] || continue
    echo "sanitize: report $report" >&2
    cat "$report" >&2
  done
fi
rm -rf "$reports"
exit $rc
