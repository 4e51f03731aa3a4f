"""Test set-up shared by the whole suite, and the node harness fixtures.

Every ROS process the tests start runs with localhost-only discovery and a ROS_DOMAIN_ID of
this test session's own, claimed for as long as it runs (:mod:`domains`; an explicit
ROS_DOMAIN_ID in the environment is used as given), so two sessions side by side never
share a domain and no DDS traffic leaves the host. ``ROS_PYTHON_CHECK_FIELDS=1`` makes
rclpy reject a wrongly typed field instead of silently serialising it as NaN.

Hypothesis profiles (``HYPOTHESIS_PROFILE``): ``ci``, the default (``make test``), draws
each property test's cases from a fixed seed, the same every run
(:func:`harness.fuzzed`); ``explore`` (``make soak``) draws thousands, fresh every run, and
the session then runs the property tests only.
"""

import os

from pos_common.domains import session_domain_id

CLAIMED_DOMAIN = 'POS_TEST_CLAIMED_DOMAIN_ID'
"""The id this session claimed (not one the user gave), for the sessions it starts."""

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if (os.environ.get('PYTEST_XDIST_WORKER')
        and os.environ.get(CLAIMED_DOMAIN) == os.environ.get('ROS_DOMAIN_ID')):
    # A pytest-xdist worker inherits the id its controller claimed: each worker is a session
    # of its own, so it claims its own (two workers' nodes must not cross-talk either).
    del os.environ['ROS_DOMAIN_ID']
_DOMAIN_LOCK = session_domain_id(os.environ)     # held (open) until the session ends
if _DOMAIN_LOCK is not None:
    os.environ[CLAIMED_DOMAIN] = os.environ['ROS_DOMAIN_ID']
os.environ['ROS_PYTHON_CHECK_FIELDS'] = '1'

import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

from harness import NodeHarness  # noqa: E402

pytest_plugins = []

_SLOW_IS_FINE = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture]
settings.register_profile('ci', derandomize=True, deadline=None, database=None,
                          suppress_health_check=_SLOW_IS_FINE)
settings.register_profile('explore', derandomize=False, max_examples=5000, deadline=None,
                          database=None, print_blob=True, suppress_health_check=_SLOW_IS_FINE)
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'ci'))




NODE_MODULES = {'test_nodes', 'test_experiment', 'test_mvstc_nodes', 'test_hostile',
                'test_replay'}
"""Test modules whose every test starts ROS node processes (marker ``nodes``); elsewhere a
test is marked by using the ``harness`` fixture or by its own ``@pytest.mark.nodes``."""


def pytest_collection_modifyitems(config, items):
    """Marks the node tests; under the explore profile keeps the property tests only (the
    rest gains nothing from it)."""
    for item in items:
        if (item.module.__name__ in NODE_MODULES
                or 'harness' in getattr(item, 'fixturenames', ())):
            item.add_marker(pytest.mark.nodes)
    if settings.get_current_profile_name() != 'explore':
        return
    chosen = [item for item in items
              if getattr(getattr(item, 'obj', None), 'is_hypothesis_test', False)]
    config.hook.pytest_deselected(items=[item for item in items if item not in chosen])
    items[:] = chosen


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    setattr(item, f'rep_{report.when}', report)


@pytest.fixture
def harness(request, tmp_path):
    """Starts installed node executables as subprocesses; stops them by PID afterwards and
    prints their logs if the test failed."""
    nodes = NodeHarness(tmp_path)
    yield nodes
    failed = any(getattr(request.node, f'rep_{when}', None) is not None
                 and getattr(request.node, f'rep_{when}').failed
                 for when in ('setup', 'call'))
    nodes.stop_all()
    if failed:
        nodes.print_logs()
    nodes.close()
