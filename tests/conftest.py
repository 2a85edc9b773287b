"""Shared test settings: the hypothesis profile of the fuzz tests (tests/test_fuzz_*.py).

``ci`` (the default) is derandomised (the same examples every run, no example database), so CI is
reproducible and fits its time budget; ``HYPOTHESIS_PROFILE=explore`` draws new examples each run.
"""

import os

from hypothesis import HealthCheck, settings

_COMMON = dict(deadline=None, database=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
settings.register_profile("ci", derandomize=True, **_COMMON)
settings.register_profile("explore", **_COMMON)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))
