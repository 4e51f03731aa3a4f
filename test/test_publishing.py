"""publish_with_retry: back-pressure is retried, a malformed message is not."""

import time

import pytest

from pos_common.errors import LockstepError
from pos_common.publishing import publish_with_retry
from pos_common.rcl_error import RCLError


class Publisher:
    def __init__(self, failures):
        self.failures = list(failures)
        self.published = []

    def publish(self, message):
        if self.failures:
            raise self.failures.pop(0)
        self.published.append(message)


@pytest.fixture
def running(monkeypatch):
    """The context is up (these tests need no rclpy.init: rclpy.ok() would say it is down)."""
    import pos_common.publishing as publishing
    monkeypatch.setattr(publishing.rclpy, 'ok', lambda: True)


def test_if_the_history_is_full_for_a_while_then_the_message_is_published_after_retries(
        running):
    import pos_common.publishing as publishing
    publisher = Publisher([RCLError('cannot publish data')] * 3)
    held_s = publish_with_retry(publisher, 'm', '/pos/command')
    assert publisher.published == ['m']
    # Three pauses at least: what the caller reports as the publish's delay.
    assert held_s >= 3 * publishing._RETRY_PAUSE_S
    assert publish_with_retry(Publisher([]), 'n', '/pos/command') == 0.0


def test_if_the_message_is_malformed_then_the_error_is_raised_at_once():
    publisher = Publisher([TypeError("The 'step' field must be an integer")])
    start = time.monotonic()
    with pytest.raises(TypeError, match="'step' field"):
        publish_with_retry(publisher, 'm', '/pos/command')
    assert time.monotonic() - start < 1.0 and not publisher.published


def test_if_the_middleware_refuses_for_good_then_one_error_names_the_topic(monkeypatch,
                                                                         running):
    import pos_common.publishing as publishing
    monkeypatch.setattr(publishing, '_RETRY_LIMIT_S', 0.05)
    publisher = Publisher([RCLError('cannot publish data')] * 10_000)
    with pytest.raises(LockstepError, match="could not publish on '/pos/command' for 0.05 s"):
        publish_with_retry(publisher, 'm', '/pos/command')


def test_if_the_context_is_shut_down_then_a_refused_publish_ends_the_node_at_once(
        monkeypatch):
    """A SIGINT shuts the context down while a node publishes: no retries for 5 s, no
    LockstepError, but the shutdown the node's entry point ends on (exit 0)."""
    from rclpy.executors import ExternalShutdownException
    import pos_common.publishing as publishing
    monkeypatch.setattr(publishing.rclpy, 'ok', lambda: False)
    publisher = Publisher([RCLError("publisher's context is invalid")] * 10_000)
    start = time.monotonic()
    with pytest.raises(ExternalShutdownException):
        publish_with_retry(publisher, 'm', '/pos/command')
    assert time.monotonic() - start < 0.5 and len(publisher.failures) == 9_999
