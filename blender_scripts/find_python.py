"""Find a CPython of one minor version that can build kdcast's native module (standard library only).

    python3 blender_scripts/find_python.py 3.13      # prints its path, or says why none fits (exit 1)

Where it looks, in this order:
  1. the variable PYTHON313 (PYTHON311, PYTHON312, ...): an explicit choice, used or refused, never
     passed over;
  2. `python3.13`, then `python3`, on PATH;
  3. pyenv's versions folder, `$(pyenv root)/versions/3.13.*` (newest first; PYENV_ROOT or ~/.pyenv
     when pyenv itself is not on PATH).
A candidate counts when it runs, is that version, and has what a build needs: the venv module with
ensurepip, and the C headers (Python.h). A pyenv shim for a version that is not selected does not
run, so PATH may well name `python3.13` without there being one.
"""

import glob
import json
import os
import re
import shutil
import subprocess
import sys

# Run by each candidate: what it is and whether it can create a venv and compile an extension.
PROBE = r"""
import json, os, sys, sysconfig
try:
    import ensurepip, venv
    has_venv = True
except ImportError:
    has_venv = False
include = sysconfig.get_paths()["include"]
print(json.dumps({"version": "%d.%d" % sys.version_info[:2], "executable": sys.executable,
                  "implementation": sys.implementation.name, "venv": has_venv,
                  "headers": os.path.isfile(os.path.join(include, "Python.h"))}))
"""


class PythonNotFound(LookupError):
    """No usable interpreter of the version; the message says what was tried and how to get one."""


def variable(version):
    """PYTHON313 for "3.13"."""
    return "PYTHON" + version.replace(".", "")


def probe(command):
    """What `command` reports about itself, or the reason it cannot be used (a string)."""
    try:
        run = subprocess.run([command, "-c", PROBE], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return "does not run ({})".format(exc)
    if run.returncode != 0:
        first_line = (run.stderr.strip() or run.stdout.strip() or "no output").splitlines()[0]
        return "does not run ({})".format(first_line)
    try:
        return json.loads(run.stdout.strip().splitlines()[-1])
    except (ValueError, IndexError):
        return "printed no description of itself"


def pyenv_root():
    if shutil.which("pyenv"):
        run = subprocess.run(["pyenv", "root"], capture_output=True, text=True)
        if run.returncode == 0 and run.stdout.strip():
            return run.stdout.strip()
    return os.environ.get("PYENV_ROOT") or os.path.expanduser("~/.pyenv")


def _release(folder):
    """(3, 13, 1) for .../versions/3.13.1; None for 3.13-dev, 3.13.0t (free-threaded) and the like."""
    match = re.fullmatch(r"(\d+)\.(\d+)\.(\d+)", os.path.basename(folder))
    return tuple(int(part) for part in match.groups()) if match else None


def pyenv_candidates(version):
    folders = [f for f in glob.glob(os.path.join(pyenv_root(), "versions", version + ".*"))
               if _release(f)]
    folders.sort(key=_release, reverse=True)
    return [os.path.join(f, "bin", "python" + version) for f in folders]


def candidates(version):
    """[(where it came from, command)] in the order they are tried."""
    explicit = os.environ.get(variable(version))
    if explicit:
        return [(variable(version), explicit)]
    found = [("PATH", name) for name in ("python" + version, "python3") if shutil.which(name)]
    found += [("pyenv", path) for path in pyenv_candidates(version)]
    return found


def how_to_get(version):
    return ("Get one with `pyenv install {v}`, or your distribution's python{v}, python{v}-dev and "
            "python{v}-venv packages (Debian 12 has only 3.11), then run this again; or point {var} "
            "at an interpreter: {var}=/path/to/python{v}".format(v=version, var=variable(version)))


def find_python(version):
    """Path of a usable CPython `version` ("3.13"); raises PythonNotFound saying what was tried."""
    tried = []
    for source, command in candidates(version):
        info = probe(command)
        if isinstance(info, str):
            problem = info
        elif info["implementation"] != "cpython" or info["version"] != version:
            problem = "is {} {}".format(info["implementation"], info["version"])
        elif not info["venv"]:
            problem = "has no venv/ensurepip module (Debian: apt-get install python{}-venv)".format(
                version)
        elif not info["headers"]:
            problem = "has no C headers, Python.h (Debian: apt-get install python{}-dev)".format(
                version)
        else:
            return info["executable"]
        tried.append("{} from {} {}".format(command, source, problem))
        if source == variable(version):
            raise PythonNotFound("{}={} cannot build kdcast: it {}".format(
                source, command, problem))
    raise PythonNotFound("No Python {} to build kdcast's native module for: {}. {}".format(
        version, "; ".join(tried) if tried else "none on PATH, none in {}/versions".format(
            pyenv_root()), how_to_get(version)))


def main(argv):
    if len(argv) != 1 or not re.fullmatch(r"3\.\d+", argv[0]):
        sys.stderr.write("usage: find_python.py 3.X\n")
        return 2
    try:
        print(find_python(argv[0]))
    except PythonNotFound as exc:
        sys.stderr.write("find_python: {}\n".format(exc))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
