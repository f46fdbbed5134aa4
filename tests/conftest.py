import functools
import os

import pytest
from hypothesis import HealthCheck, settings

import appell

# No test may depend on the machine's speed: Hypothesis gets no deadline and no health
# check that times example generation, suite-wide (a test's own @settings inherits
# these; one that lists suppress_health_check itself must list these too).
settings.register_profile("appell", deadline=None,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.data_too_large])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "appell"))


@functools.lru_cache(maxsize=None)
def _model(name):
    return appell.derive(appell.load_robot(name))


@pytest.fixture(scope="session")
def derived():
    """derived(name) -> the (cached) DynamicModel of a built-in robot."""
    return _model


@pytest.fixture(scope="session")
def amigobot():
    return _model("amigobot")
