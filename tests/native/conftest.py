"""Shared set-up of the native tests: hypothesis profiles and the helper modules' import path.

KDCAST_HYPOTHESIS_PROFILE selects the profile: "ci" (default, keeps the suite at a few
minutes on a 2-core machine) or "long" (many more examples, for a run on demand).
"""
import os
import sys

from hypothesis import HealthCheck, settings

# geometry.py and reference.py sit next to the tests; make them importable however pytest is run.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

_common = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
               print_blob=True)
settings.register_profile("ci", max_examples=50, **_common)
settings.register_profile("long", max_examples=1000, **_common)
settings.load_profile(os.environ.get("KDCAST_HYPOTHESIS_PROFILE", "ci"))
