"""Test set-up shared by the whole suite, and the node harness fixtures.

Every ROS process the tests start runs with localhost-only discovery and a ROS_DOMAIN_ID of
this test run's own, so parallel runs never cross-talk and no DDS traffic leaves the host.
``ROS_PYTHON_CHECK_FIELDS=1`` makes rclpy reject a wrongly typed field instead of silently
serialising it as NaN.
"""

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(20 + os.getpid() % 80))
os.environ['ROS_PYTHON_CHECK_FIELDS'] = '1'

import pytest  # noqa: E402

from harness import NodeHarness  # noqa: E402

pytest_plugins = []


NODE_MODULES = {'test_nodes', 'test_experiment', 'test_mvstc_nodes', 'test_hostile',
                'test_replay'}
"""Test modules whose every test starts ROS node processes (marker ``nodes``); elsewhere a
test is marked by using the ``harness`` fixture or by its own ``@pytest.mark.nodes``."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        if (item.module.__name__ in NODE_MODULES
                or 'harness' in getattr(item, 'fixturenames', ())):
            item.add_marker(pytest.mark.nodes)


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
