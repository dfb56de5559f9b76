"""Run the add-on's pytest suite inside Blender:

    blender -b --factory-startup --python-exit-code 1 -P tests/blender/run_in_blender.py -- [pytest args]

Blender's own Python runs pytest (Debian's Blender uses the system Python 3.11: install pytest
with `apt-get install python3-pytest`). Without test paths in the arguments it runs this folder.
The exit status is pytest's.
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))


def main():
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    try:
        import pytest
    except ImportError:
        sys.stderr.write("run_in_blender: pytest is not importable from Blender's Python ({}): "
                         "install python3-pytest (Debian) or pytest into that Python\n"
                         .format(sys.executable))
        return 2
    # Test paths become absolute: the run changes into the repository below.
    args = [os.path.abspath(a) if not a.startswith("-") and os.path.exists(a.split("::")[0])
            else a for a in args]
    if not any(os.path.isabs(a) for a in args):
        args.append(HERE)
    # Blender's working directory may be anywhere: make the repository the rootdir.
    os.chdir(os.path.dirname(os.path.dirname(HERE)))
    return int(pytest.main(["-p", "no:cacheprovider"] + args))


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    sys.stderr.flush()
    sys.exit(code)
