"""Build the native kdcast module once per supported CPython, from the same sources and flags.

    python blender_scripts/native_builds.py [3.13 ...]    # build (incrementally), print the wheels

A pybind11 module is tied to one CPython minor version (pybind11 has no stable-ABI build), so each
Python gets its own build: CMake's folder is native/build/<wheel tag> (scikit-build-core's
build-dir), kept between runs, so a rebuild compiles only what changed. Every build uses the same
pybind11 and scikit-build-core versions: the checkout's .venv builds for its own Python, and a small
build venv per other Python (build/venv-3.13, ...) gets .venv's versions of both. The wheels land in
build/wheelhouse/cp313/ and so on.
"""

import fcntl
import glob
import importlib.metadata
import os
import shutil
import subprocess
import sys

from find_python import PythonNotFound, find_python

# blender.org's releases run 3.11 (4.1 - 5.0) and 3.13 (5.1 on); distributions' Blenders their
# system Python: 3.11 (Debian 12's 3.4.1), 3.12, 3.13. blender.org's 3.4 - 4.0 (3.10) are not built.
SUPPORTED = ("3.11", "3.12", "3.13")

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NATIVE = os.path.join(REPO, "native")
BUILD = os.path.join(REPO, "build")
PROJECT_VENV = os.path.join(REPO, ".venv")
BUILD_LOCK = "/tmp/kdcast-build.lock"  # one native build at a time, across clones (scripts/*.sh too)
BUILD_TOOLS = ("pybind11", "scikit-build-core")


class BuildError(RuntimeError):
    """A build failed or cannot start; the message says which and what to do."""


class PythonMissing(BuildError):
    """No usable interpreter of a supported version (the message says how to get one)."""


def tag(version):
    """cp313 for "3.13"."""
    return "cp" + version.replace(".", "")


def _log(message):
    print("native_builds: " + message, flush=True)


def _describe(python):
    """(minor version, {distribution: version} of the build tools and numpy) of an interpreter."""
    script = ("import importlib.metadata as m, sys\n"
              "def v(n):\n"
              "    try: return m.version(n)\n"
              "    except m.PackageNotFoundError: return None\n"
              "print('%d.%d' % sys.version_info[:2], *(v(n) or '-' for n in sys.argv[1:]))")
    run = subprocess.run([python, "-c", script, *BUILD_TOOLS, "numpy"], capture_output=True,
                         text=True)
    if run.returncode != 0:
        return None, {}
    version, *found = run.stdout.split()
    return version, {name: (None if v == "-" else v)
                     for name, v in zip(BUILD_TOOLS + ("numpy",), found)}


def tool_pins():
    """pybind11==X and scikit-build-core==Y as .venv (else the running Python) has them, so every
    build compiles with the same pybind11; unpinned where neither has them."""
    project = _venv_python(PROJECT_VENV)
    packages = _describe(project)[1] if os.path.isfile(project) else {}
    pins = []
    for name in BUILD_TOOLS:
        version = packages.get(name)
        if version is None:
            try:
                version = importlib.metadata.version(name)
            except importlib.metadata.PackageNotFoundError:
                pass
        pins.append("{}=={}".format(name, version) if version else name)
    return pins


def _run(command, what):
    if subprocess.run(command).returncode != 0:
        raise BuildError("{} failed: {}".format(what, " ".join(command)))


def _satisfied(packages, requirements):
    """Whether {distribution: version or None} meets "name" / "name==version" requirements."""
    for requirement in requirements:
        name, _, version = requirement.partition("==")
        have = packages.get(name)
        if have is None or (version and have != version):
            return False
    return True


def _venv_python(folder):
    return os.path.join(folder, "bin", "python")


def existing_build_python(version):
    """The interpreter build_python(version) would use, if it exists already with numpy; else
    None (creates nothing: for tests that run a bundled module with its own Python)."""
    for python in (_venv_python(PROJECT_VENV), _venv_python(os.path.join(BUILD, "venv-" + version))):
        if os.path.isfile(python):
            found, packages = _describe(python)
            if found == version and packages.get("numpy"):
                return python
    return None


def build_python(version):
    """An interpreter of `version` with pybind11, scikit-build-core and numpy: .venv when it is that
    version, else build/venv-<version>, created and filled on first use."""
    project = _venv_python(PROJECT_VENV)
    if os.path.isfile(project):
        found, packages = _describe(project)
        if found == version and all(packages.get(name) for name in BUILD_TOOLS):
            return project
    folder = os.path.join(BUILD, "venv-" + version)
    python = _venv_python(folder)
    pins = tool_pins()
    found, packages = _describe(python) if os.path.isfile(python) else (None, {})
    if found != version:
        try:
            base = find_python(version)
        except PythonNotFound as exc:
            raise PythonMissing(str(exc)) from None
        _log("creating {} with {}".format(os.path.relpath(folder, REPO), base))
        shutil.rmtree(folder, ignore_errors=True)
        _run([base, "-m", "venv", folder], "creating a build venv")
        packages = {}
    if not _satisfied(packages, pins + ["numpy"]):
        _log("installing {} numpy into {}".format(" ".join(pins), os.path.relpath(folder, REPO)))
        _run([python, "-m", "pip", "install", "-q", *pins, "numpy"], "installing the build tools")
    return python


def wheelhouse(version):
    return os.path.join(BUILD, "wheelhouse", tag(version))


def built_wheel(version):
    """The last wheel built for `version`, or None."""
    wheels = sorted(glob.glob(os.path.join(wheelhouse(version), "kdcast-*.whl")))
    return wheels[-1] if wheels else None


def build_wheel(version):
    """Build (incrementally) the kdcast wheel for CPython `version`; returns its path."""
    python = build_python(version)
    out = wheelhouse(version)
    _log("building kdcast for Python {} ({})".format(version, os.path.relpath(python, REPO)
                                                     if python.startswith(REPO) else python))
    with open(BUILD_LOCK, "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        shutil.rmtree(out, ignore_errors=True)
        run = subprocess.run([python, "-m", "pip", "wheel", "-q", "--no-build-isolation",
                              "--no-deps", "-w", out, NATIVE], cwd=REPO)
    wheel = built_wheel(version)
    if run.returncode != 0 or wheel is None:
        raise BuildError("building kdcast for Python {} failed (see the compiler output above)"
                         .format(version))
    return wheel


def build_all(versions=SUPPORTED, skip_missing=False):
    """{version: wheel} for every version. A missing Python raises PythonMissing (naming it and how
    to get it), unless skip_missing: then that version is left out with a warning."""
    wheels, missing = {}, []
    for version in versions:
        try:
            wheels[version] = build_wheel(version)
        except PythonMissing as exc:
            if not skip_missing:
                raise
            missing.append(str(exc))
    for message in missing:
        _log("warning: no module for this Python: " + message)
    return wheels


def main(argv):
    versions = argv or list(SUPPORTED)
    unknown = [v for v in versions if v not in SUPPORTED]
    if unknown:
        sys.stderr.write("native_builds: unsupported Python {}: choose from {}\n".format(
            ", ".join(unknown), ", ".join(SUPPORTED)))
        return 2
    try:
        for version, wheel in build_all(versions).items():
            print("{} {}".format(version, wheel))
    except BuildError as exc:
        sys.stderr.write("native_builds: error: {}\n".format(exc))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
