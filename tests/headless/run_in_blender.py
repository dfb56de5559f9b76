"""Run the GOAL scene tests inside Blender (Debian's 3.4.1 has no separate bpy module):

    blender -b --factory-startup --python-exit-code 1 -P tests/headless/run_in_blender.py

Blender's own Python runs pytest (Debian's Blender uses the system Python: apt-get install
python3-pytest). The exit status is pytest's.
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))

try:
    import pytest
except ImportError:
    sys.stderr.write("run_in_blender: pytest is not importable from Blender's Python ({}): install "
                     "python3-pytest (Debian) or pytest into that Python\n".format(sys.executable))
    sys.exit(2)

status = pytest.main(["-q", "-p", "no:cacheprovider", os.path.join(HERE, "test_goal_scene.py")])
sys.stdout.flush()
sys.exit(int(status))
