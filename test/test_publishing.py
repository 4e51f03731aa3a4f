"""publish_with_retry: back-pressure is retried, a malformed message is not."""

import time

import pytest

from pos_common.errors import LockstepError
from pos_common.publishing import publish_with_retry


class RCLError(Exception):
    """Named like rclpy's (not exported) error for a refused publish."""


class Publisher:
    def __init__(self, failures):
        self.failures = list(failures)
        self.published = []

    def publish(self, message):
        if self.failures:
            raise self.failures.pop(0)
        self.published.append(message)


def test_if_the_history_is_full_for_a_while_then_the_message_is_published_after_retries():
    publisher = Publisher([RCLError('cannot publish data')] * 3)
    publish_with_retry(publisher, 'm', '/pos/command')
    assert publisher.published == ['m']


def test_if_the_message_is_malformed_then_the_error_is_raised_at_once():
    publisher = Publisher([TypeError("The 'step' field must be an integer")])
    start = time.monotonic()
    with pytest.raises(TypeError, match="'step' field"):
        publish_with_retry(publisher, 'm', '/pos/command')
    assert time.monotonic() - start < 1.0 and not publisher.published


def test_if_the_middleware_refuses_for_good_then_one_error_names_the_topic(monkeypatch):
    import pos_common.publishing as publishing
    monkeypatch.setattr(publishing, '_RETRY_LIMIT_S', 0.05)
    publisher = Publisher([RCLError('cannot publish data')] * 10_000)
    with pytest.raises(LockstepError, match="could not publish on '/pos/command' for 0.05 s"):
        publish_with_retry(publisher, 'm', '/pos/command')
