import functools
import os
import shutil
import tempfile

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

# The suite never reads or writes the user's cache (~/.cache/appell): compiled libraries,
# derived models and generated sources go to a private directory of this session, which
# the commands the tests run inherit.  It starts empty, so no test sees what an earlier
# run left; within the session a model is derived once and loaded after, the same model
# exactly (tests/symbolic/test_model_cache.py), whichever test comes first.
_SESSION_CACHE = tempfile.mkdtemp(prefix="appell-test-cache-")
os.environ["APPELL_CACHE_DIR"] = _SESSION_CACHE
os.environ.pop("APPELL_CACHE", None)


def pytest_unconfigure(config):
    shutil.rmtree(_SESSION_CACHE, ignore_errors=True)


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


def pytest_collection_modifyitems(config, items):
    """The files that hold a test marked ``slow`` first (each file whole, so that its
    module fixtures are made once; the order otherwise kept): with the suite spread over
    the cores (pytest-xdist), a long test begun last would leave the other cores idle
    while it ends; begun first, the short ones fill in around it."""
    long = {item.path for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: item.path not in long)
