"""Run the GOAL scene tests inside Blender (Debian's 3.4.1 has no separate bpy module):

    blender -b --factory-startup --python-exit-code 1 -P tests/headless/run_in_blender.py
"""

import os
import sys

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
status = pytest.main(["-q", "-p", "no:cacheprovider", os.path.join(HERE, "test_goal_scene.py")])
sys.exit(int(status))
