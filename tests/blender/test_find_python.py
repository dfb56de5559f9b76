"""find_python.py: which interpreter each native build uses, and what it says when there is none.

The interpreters here are tiny shell scripts that answer find_python's probe as a given Python
would (or fail the way a pyenv shim for an unselected version does), in a PATH and a pyenv root of
their own, so every case is the same on every machine.
"""

import json
import os

import pytest

import find_python


def fake_python(path, version="3.13", venv=True, headers=True, runs=True):
    os.makedirs(os.path.dirname(path), exist_ok=True)
    answer = json.dumps({"version": version, "executable": path, "implementation": "cpython",
                         "venv": venv, "headers": headers})
    body = ("echo '{}'".format(answer) if runs else
            "echo \"pyenv: $(basename $0): command not found\" >&2; exit 127")
    with open(path, "w") as handle:
        handle.write("#!/bin/sh\n" + body + "\n")
    os.chmod(path, 0o755)
    return path


@pytest.fixture
def machine(tmp_path, monkeypatch):
    """An empty PATH folder and pyenv root; no PYTHON3XX variables."""
    bin_dir, root = tmp_path / "bin", tmp_path / "pyenv"
    bin_dir.mkdir()
    (root / "versions").mkdir(parents=True)
    monkeypatch.setenv("PATH", str(bin_dir))
    monkeypatch.setenv("PYENV_ROOT", str(root))
    for version in ("3.11", "3.12", "3.13"):
        monkeypatch.delenv(find_python.variable(version), raising=False)
    return bin_dir, root


def test_a_pyenv_shim_on_path_is_passed_over_for_the_newest_pyenv_release(machine):
    bin_dir, root = machine
    fake_python(str(bin_dir / "python3.13"), runs=False)
    for release in ("3.13.2", "3.13.10", "3.13.0t", "3.13-dev"):  # free-threaded, dev: no
        fake_python(str(root / "versions" / release / "bin" / "python3.13"))
    assert find_python.find_python("3.13") == str(root / "versions" / "3.13.10" / "bin" /
                                                 "python3.13")


def test_path_comes_before_pyenv_and_python3_counts_when_it_is_that_version(machine):
    bin_dir, root = machine
    fake_python(str(root / "versions" / "3.12.1" / "bin" / "python3.12"), version="3.12")
    fake_python(str(bin_dir / "python3"), version="3.12")
    assert find_python.find_python("3.12") == str(bin_dir / "python3")


def test_an_explicit_variable_wins_and_a_wrong_one_is_refused(machine, monkeypatch, tmp_path):
    bin_dir, _ = machine
    fake_python(str(bin_dir / "python3.13"))
    chosen = fake_python(str(tmp_path / "custom" / "python"))
    monkeypatch.setenv("PYTHON313", chosen)
    assert find_python.find_python("3.13") == chosen
    monkeypatch.setenv("PYTHON313", fake_python(str(tmp_path / "old" / "python"), version="3.12"))
    with pytest.raises(find_python.PythonNotFound, match="PYTHON313=.* is cpython 3.12"):
        find_python.find_python("3.13")


def test_an_interpreter_without_headers_or_venv_is_passed_over(machine):
    bin_dir, root = machine
    fake_python(str(bin_dir / "python3.13"), headers=False)
    fake_python(str(bin_dir / "python3"), version="3.13", venv=False)
    with pytest.raises(find_python.PythonNotFound) as error:
        find_python.find_python("3.13")
    assert "python3.13-dev" in str(error.value) and "python3.13-venv" in str(error.value)
    good = fake_python(str(root / "versions" / "3.13.1" / "bin" / "python3.13"))
    assert find_python.find_python("3.13") == good


def test_none_anywhere_says_how_to_get_one(machine):
    with pytest.raises(find_python.PythonNotFound) as error:
        find_python.find_python("3.12")
    message = str(error.value)
    assert "No Python 3.12" in message and "pyenv install 3.12" in message
    assert "PYTHON312=/path/to/python3.12" in message
