"""The suite's topic names (ROS-free, so cores and analysis can use them).

The constants are the names without a namespace (``/pos/measurement``): the keys of the
suite's tables and counts. Nodes create their endpoints with :func:`relative_name`, so that
an experiment run under a namespace (``/stage_a``) has its topics there
(``/stage_a/pos/measurement``); ``/clock`` stays global. A recording holds the names as
they were on the graph, and its readers map them back (:func:`suite_topic`).
"""

import re

__all__ = ['MEASUREMENT', 'COMMAND', 'TRUTH', 'REFERENCE', 'DIAGNOSTICS', 'PLANT_SAMPLES',
           'CONTROLLER_SAMPLES', 'STATUS', 'EVENTS', 'CLOCK', 'RECORDER_STATUS',
           'RECORDED_TOPICS', 'GLOBAL_TOPICS', 'relative_name', 'normalize_namespace',
           'in_namespace', 'suite_topic']

MEASUREMENT = '/pos/measurement'
COMMAND = '/pos/command'
TRUTH = '/pos/truth'
REFERENCE = '/pos/reference'
DIAGNOSTICS = '/pos/controller/diagnostics'
PLANT_SAMPLES = '/pos/plant/samples'
CONTROLLER_SAMPLES = '/pos/controller/samples'
STATUS = '/pos/status'
EVENTS = '/pos/events'
CLOCK = '/clock'
RECORDER_STATUS = '/pos/recorder/status'

RECORDED_TOPICS = (PLANT_SAMPLES, CONTROLLER_SAMPLES, REFERENCE, STATUS, EVENTS, CLOCK)
"""What the recorder records by default: every sample of a run, and what happened."""

GLOBAL_TOPICS = (CLOCK,)
"""Topics outside every namespace: ``/clock`` is what ``use_sim_time`` subscribes to."""

_NAME_TOKEN = re.compile(r'[A-Za-z_][A-Za-z0-9_]*')


def relative_name(topic: str) -> str:
    """The name a node creates its endpoint of suite topic ``topic`` with: relative
    (``pos/measurement``), so that it resolves under the node's namespace; a global topic
    (``/clock``) as it is."""
    return topic if topic in GLOBAL_TOPICS else topic.lstrip('/')


def normalize_namespace(namespace: str) -> str:
    """``namespace`` as an absolute ROS namespace without a trailing slash ('' for none).

    Raises
    ------
    ValueError
        Not a ROS namespace: tokens of letters, digits and _ (not starting with a digit)
        separated by single slashes.
    """
    text = str(namespace).strip('/')
    if not text:
        return ''
    if not all(_NAME_TOKEN.fullmatch(token) for token in text.split('/')):
        raise ValueError(f'{namespace!r} is not a ROS namespace: tokens of letters, digits '
                         'and _ (not starting with a digit) separated by /')
    return '/' + text


def in_namespace(topic: str, namespace: str) -> str:
    """The name suite topic ``topic`` (``/pos/...``) has under ``namespace`` (normalized)."""
    if not namespace or topic in GLOBAL_TOPICS:
        return topic
    return namespace + topic


def suite_topic(name: str, namespace: str) -> str:
    """The suite's name (``/pos/...``) of a topic recorded as ``name`` under ``namespace``;
    a name outside the namespace as it is."""
    if namespace and name.startswith(namespace + '/'):
        return name[len(namespace):]
    return name
