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
# exactly (tests/symbolic/test_model_cache.py), whichever test comes first.  The workers of
# pytest-xdist share the one directory (the cache's lock makes each entry appear whole),
# so a robot one worker derived is loaded by the other.
_SESSION_CACHE = None
os.environ.pop("APPELL_CACHE", None)


def pytest_configure(config):
    global _SESSION_CACHE
    worker = getattr(config, "workerinput", None)
    if worker is None:                          # the controller, or a run without xdist
        _SESSION_CACHE = tempfile.mkdtemp(prefix="appell-test-cache-")
    os.environ["APPELL_CACHE_DIR"] = worker["appell_cache"] if worker else _SESSION_CACHE


@pytest.hookimpl(optionalhook=True)
def pytest_configure_node(node):
    """pytest-xdist: each worker is told the controller's cache directory."""
    node.workerinput["appell_cache"] = _SESSION_CACHE


def pytest_unconfigure(config):
    if _SESSION_CACHE is not None:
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


@pytest.hookimpl(optionalhook=True)
def pytest_xdist_auto_num_workers(config):
    """``-n auto``: a worker more than the cores.  Some tests wait on the wall clock while
    another process works (a real ROS 2 program, Chromium, the CLI's subprocesses): the
    extra worker keeps the cores busy meanwhile."""
    return (os.cpu_count() or 1) + 1


def pytest_collection_modifyitems(config, items):
    """The files that hold a test marked ``slow`` first (each file whole, so that its
    module fixtures are made once; the order otherwise kept): with the suite spread over
    the cores (pytest-xdist), a long test begun last would leave the other cores idle
    while it ends; begun first, the short ones fill in around it."""
    long = {item.path for item in items if item.get_closest_marker("slow") is not None}
    items.sort(key=lambda item: item.path not in long)
